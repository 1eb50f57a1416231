//! Every function of the FMI 3.0 API, exported beside the fmi2 ones from the same library and
//! served by the same [`Instance`] and slaves: here instantiation, lifecycle, FMU states,
//! derivatives and stepping; the getters and setters are in [`crate::fmi3::values`], the
//! functions of features this FMU lacks in [`crate::fmi3::unsupported`], both re-exported here.
//! Each goes through `fmi3::call` (state table, panic catching: no panic crosses
//! `extern "C"`), and each signature is checked against its `fmi_sys::fmi3` typedef.
//!
//! # Safety
//! The contract of every function is the FMI 3.0 standard's: `instance` is null or a pointer
//! returned by [`fmi3InstantiateCoSimulation`] and not yet freed; array arguments point to at
//! least as many elements as their count says; strings are NUL-terminated. Null pointers, FMI
//! 2.0 instances and unknown FMU states are detected and answered with fmi3Error.
#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use std::ffi::c_char;
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi3::*;

use crate::fmi3::call::{floats, instance, out, scalar_count, text, traced, with};
use crate::fmi3::state::Call3;
pub use crate::fmi3::unsupported::*;
pub use crate::fmi3::values::*;
use crate::guard::{slice, slice_mut};
use crate::instance::{error, CallError, Instance, Status};
use crate::log::{Logger, CAT_ERROR};

// -- inquiry, logging -------------------------------------------------------------------------

/// fmi3GetVersion: "3.0".
#[no_mangle]
pub unsafe extern "C" fn fmi3GetVersion() -> *const c_char {
    c"3.0".as_ptr()
}
const _: fmi3GetVersionTYPE = Some(fmi3GetVersion);

/// fmi3SetDebugLogging: as fmi2SetDebugLogging (an unknown category is fmi3Warning, no
/// categories means all).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetDebugLogging(
    instance: fmi3Instance,
    loggingOn: fmi3Boolean,
    nCategories: usize,
    categories: *const fmi3String,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3SetDebugLogging",
            Call3::SetDebugLogging,
            |inst| {
                let cats = slice(categories, nCategories, "categories")?;
                let mut names = Vec::with_capacity(cats.len());
                for &p in cats {
                    names.push(text(p).ok_or_else(|| CallError::new("a category is NULL"))?);
                }
                let names: Vec<&str> = names.iter().map(|s| s.as_ref()).collect();
                inst.set_debug_logging_as("fmi3SetDebugLogging", loggingOn, &names)
            },
        )
    }
}
const _: fmi3SetDebugLoggingTYPE = Some(fmi3SetDebugLogging);

// -- instantiation ----------------------------------------------------------------------------

/// A logger for an instantiation that may fail before an instance exists.
unsafe fn early_logger(
    name: fmi3String,
    env: fmi3InstanceEnvironment,
    log: fmi3LogMessageCallback,
    on: bool,
) -> (Logger, Option<String>) {
    let name = unsafe { text(name) }.map(|s| s.into_owned());
    let logger = Logger::new3(log, env, name.as_deref().unwrap_or(""), on);
    (logger, name)
}

/// fmi3InstantiateModelExchange: NULL with a log line (co-simulation only).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateModelExchange(
    instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let (logger, _) =
            unsafe { early_logger(instanceName, instanceEnvironment, logMessage, true) };
        logger.log(
            Status::Error,
            CAT_ERROR,
            "fmi3InstantiateModelExchange: this FMU is co-simulation only (its modelDescription \
             has no <ModelExchange> element); use fmi3InstantiateCoSimulation",
        );
    }));
    std::ptr::null_mut()
}
const _: fmi3InstantiateModelExchangeTYPE = Some(fmi3InstantiateModelExchange);

/// fmi3InstantiateScheduledExecution: NULL with a log line (co-simulation only).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateScheduledExecution(
    instanceName: fmi3String,
    _instantiationToken: fmi3String,
    _resourcePath: fmi3String,
    _visible: fmi3Boolean,
    _loggingOn: fmi3Boolean,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _clockUpdate: fmi3ClockUpdateCallback,
    _lockPreemption: fmi3LockPreemptionCallback,
    _unlockPreemption: fmi3UnlockPreemptionCallback,
) -> fmi3Instance {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        let (logger, _) =
            unsafe { early_logger(instanceName, instanceEnvironment, logMessage, true) };
        logger.log(
            Status::Error,
            CAT_ERROR,
            "fmi3InstantiateScheduledExecution: this FMU is co-simulation only (its \
             modelDescription has no <ScheduledExecution> element); use \
             fmi3InstantiateCoSimulation",
        );
    }));
    std::ptr::null_mut()
}
const _: fmi3InstantiateScheduledExecutionTYPE = Some(fmi3InstantiateScheduledExecution);

/// fmi3InstantiateCoSimulation: reads the resources at `resourcePath` (a folder path, not a
/// URI), checks the instantiationToken; NULL (with a log line) on failure, also when the host
/// asks for event mode or intermediate variables, which this FMU does not provide. An allowed
/// early return is accepted (the FMU never returns early).
#[no_mangle]
pub unsafe extern "C" fn fmi3InstantiateCoSimulation(
    instanceName: fmi3String,
    instantiationToken: fmi3String,
    resourcePath: fmi3String,
    _visible: fmi3Boolean,
    loggingOn: fmi3Boolean,
    eventModeUsed: fmi3Boolean,
    earlyReturnAllowed: fmi3Boolean,
    _requiredIntermediateVariables: *const fmi3ValueReference,
    nRequiredIntermediateVariables: usize,
    instanceEnvironment: fmi3InstanceEnvironment,
    logMessage: fmi3LogMessageCallback,
    _intermediateUpdate: fmi3IntermediateUpdateCallback,
) -> fmi3Instance {
    let r = catch_unwind(AssertUnwindSafe(|| {
        let (logger, name) =
            unsafe { early_logger(instanceName, instanceEnvironment, logMessage, loggingOn) };
        let refuse = |why: &str| {
            logger.log(
                Status::Error,
                CAT_ERROR,
                &format!("fmi3InstantiateCoSimulation: {why}"),
            );
            std::ptr::null_mut()
        };
        if name.is_none() {
            return refuse("instanceName is NULL");
        }
        if eventModeUsed {
            return refuse(
                "eventModeUsed is true, but this FMU has no event mode (hasEventMode=\"false\")",
            );
        }
        if nRequiredIntermediateVariables != 0 {
            return refuse(&format!(
                "{nRequiredIntermediateVariables} required intermediate variables, but this FMU \
                 provides no intermediate update (providesIntermediateUpdate=\"false\")"
            ));
        }
        let token = unsafe { text(instantiationToken) };
        let path = unsafe { text(resourcePath) };
        match Instance::instantiate3(logger, token.as_deref(), path.as_deref()) {
            Some(b) => {
                b.trace(|| {
                    format!(
                        "fmi3InstantiateCoSimulation(instantiationToken={}, resourcePath={}, \
                         eventModeUsed=false, earlyReturnAllowed={earlyReturnAllowed}) -> instance",
                        token.as_deref().unwrap_or(""),
                        path.as_deref().unwrap_or("")
                    )
                });
                Box::into_raw(b) as fmi3Instance
            }
            None => std::ptr::null_mut(),
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}
const _: fmi3InstantiateCoSimulationTYPE = Some(fmi3InstantiateCoSimulation);

/// fmi3FreeInstance: frees the instance and every FMU state it handed out.
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeInstance(instance: fmi3Instance) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(inst) = unsafe { self::instance(instance) } {
            inst.trace(|| {
                "fmi3FreeInstance() -> (the instance and its FMU states are freed)".into()
            });
            inst.magic = 0;
            // SAFETY: instance came from Box::into_raw in fmi3InstantiateCoSimulation.
            drop(unsafe { Box::from_raw(instance as *mut Instance) });
        }
    }));
}
const _: fmi3FreeInstanceTYPE = Some(fmi3FreeInstance);

// -- lifecycle --------------------------------------------------------------------------------

/// fmi3EnterInitializationMode: the experiment (FMI 2.0's fmi2SetupExperiment) and the entry
/// into Initialization Mode in one call. A defined tolerance must be positive and finite; it
/// is not used (the plant's rtol/atol are parameters).
#[no_mangle]
pub unsafe extern "C" fn fmi3EnterInitializationMode(
    instance: fmi3Instance,
    toleranceDefined: fmi3Boolean,
    tolerance: fmi3Float64,
    startTime: fmi3Float64,
    stopTimeDefined: fmi3Boolean,
    stopTime: fmi3Float64,
) -> fmi3Status {
    unsafe {
        traced(
            instance,
            "fmi3EnterInitializationMode",
            || {
                format!(
                    "toleranceDefined={toleranceDefined}, tolerance={tolerance}, \
                     startTime={startTime}, stopTimeDefined={stopTimeDefined}, stopTime={stopTime}"
                )
            },
            Call3::EnterInitializationMode,
            |inst| {
                if toleranceDefined && !(tolerance.is_finite() && tolerance > 0.0) {
                    return error(format!(
                        "tolerance must be positive and finite, got {tolerance}"
                    ));
                }
                inst.setup_experiment(startTime, stopTimeDefined.then_some(stopTime))?;
                inst.enter_initialization()
            },
        )
    }
}
const _: fmi3EnterInitializationModeTYPE = Some(fmi3EnterInitializationMode);

/// fmi3ExitInitializationMode: to Step Mode (there is no event mode).
#[no_mangle]
pub unsafe extern "C" fn fmi3ExitInitializationMode(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3ExitInitializationMode",
            Call3::ExitInitializationMode,
            |i| i.exit_initialization(),
        )
    }
}
const _: fmi3ExitInitializationModeTYPE = Some(fmi3ExitInitializationMode);

/// fmi3Terminate.
#[no_mangle]
pub unsafe extern "C" fn fmi3Terminate(instance: fmi3Instance) -> fmi3Status {
    unsafe {
        with(instance, "fmi3Terminate", Call3::Terminate, |i| {
            i.terminate()
        })
    }
}
const _: fmi3TerminateTYPE = Some(fmi3Terminate);

/// fmi3Reset: back to Instantiated with the description's start values.
#[no_mangle]
pub unsafe extern "C" fn fmi3Reset(instance: fmi3Instance) -> fmi3Status {
    unsafe { with(instance, "fmi3Reset", Call3::Reset, |i| i.reset()) }
}
const _: fmi3ResetTYPE = Some(fmi3Reset);

// -- FMU states -------------------------------------------------------------------------------

/// fmi3GetFMUState: a new state if `*FMUState` is NULL, else overwrites it.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3GetFMUState", Call3::GetFmuState, |inst| {
            let slot = out(FMUState, "FMUState")?;
            *slot = inst.get_state(*slot)?;
            Ok(Status::Ok)
        })
    }
}
const _: fmi3GetFMUStateTYPE = Some(fmi3GetFMUState);

/// fmi3SetFMUState.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3SetFMUState", Call3::SetFmuState, |inst| {
            inst.set_state(FMUState)
        })
    }
}
const _: fmi3SetFMUStateTYPE = Some(fmi3SetFMUState);

/// fmi3FreeFMUState: frees `*FMUState` and sets it to NULL (NULL is ignored).
#[no_mangle]
pub unsafe extern "C" fn fmi3FreeFMUState(
    instance: fmi3Instance,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3FreeFMUState", Call3::SetFmuState, |inst| {
            let slot = out(FMUState, "FMUState")?;
            inst.free_state(*slot)?;
            *slot = std::ptr::null_mut();
            Ok(Status::Ok)
        })
    }
}
const _: fmi3FreeFMUStateTYPE = Some(fmi3FreeFMUState);

/// fmi3SerializedFMUStateSize.
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializedFMUStateSize(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    size: *mut usize,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3SerializedFMUStateSize",
            Call3::GetFmuState,
            |inst| {
                *out(size, "size")? = inst.serialized_size(FMUState)?;
                Ok(Status::Ok)
            },
        )
    }
}
const _: fmi3SerializedFMUStateSizeTYPE = Some(fmi3SerializedFMUStateSize);

/// fmi3SerializeFMUState (the FMI 2.0 FMU's format: the same instance behind both).
#[no_mangle]
pub unsafe extern "C" fn fmi3SerializeFMUState(
    instance: fmi3Instance,
    FMUState: fmi3FMUState,
    serializedState: *mut fmi3Byte,
    size: usize,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3SerializeFMUState",
            Call3::GetFmuState,
            |inst| {
                let buf = slice_mut(serializedState, size, "serializedState")?;
                inst.serialize(FMUState, buf)
            },
        )
    }
}
const _: fmi3SerializeFMUStateTYPE = Some(fmi3SerializeFMUState);

/// fmi3DeserializeFMUState: bytes that are not a valid state of this FMU give fmi3Error and
/// change nothing, not even the mode (as in FMI 2.0).
#[no_mangle]
pub unsafe extern "C" fn fmi3DeserializeFMUState(
    instance: fmi3Instance,
    serializedState: *const fmi3Byte,
    size: usize,
    FMUState: *mut fmi3FMUState,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3DeserializeFMUState",
            Call3::SetFmuState,
            |inst| {
                let bytes = slice(serializedState, size, "serializedState")?;
                let slot = out(FMUState, "FMUState")?;
                match inst.deserialize(bytes, *slot) {
                    Ok(h) => *slot = h,
                    Err(e) => {
                        inst.refuse("fmi3DeserializeFMUState", &e);
                        return Ok(Status::Error);
                    }
                }
                Ok(Status::Ok)
            },
        )
    }
}
const _: fmi3DeserializeFMUStateTYPE = Some(fmi3DeserializeFMUState);

// -- derivatives ------------------------------------------------------------------------------

/// fmi3GetDirectionalDerivative: sensitivity = (∂unknowns/∂knowns)·seed at the current time,
/// from the slave's Jacobian (unknowns: outputs and state derivatives; knowns: inputs and
/// states; all scalars, so nSeed = nKnowns and nSensitivity = nUnknowns).
#[no_mangle]
pub unsafe extern "C" fn fmi3GetDirectionalDerivative(
    instance: fmi3Instance,
    unknowns: *const fmi3ValueReference,
    nUnknowns: usize,
    knowns: *const fmi3ValueReference,
    nKnowns: usize,
    seed: *const fmi3Float64,
    nSeed: usize,
    sensitivity: *mut fmi3Float64,
    nSensitivity: usize,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3GetDirectionalDerivative",
            Call3::GetDirectionalDerivative,
            |inst| {
                scalar_count(nKnowns, nSeed, "nSeed")?;
                scalar_count(nUnknowns, nSensitivity, "nSensitivity")?;
                let u = slice(unknowns, nUnknowns, "unknowns")?;
                let k = slice(knowns, nKnowns, "knowns")?;
                let s = slice(seed, nSeed, "seed")?;
                let out = slice_mut(sensitivity, nSensitivity, "sensitivity")?;
                floats(inst, u, false)?;
                floats(inst, k, false)?;
                inst.directional_derivative(u, k, s, out)
            },
        )
    }
}
const _: fmi3GetDirectionalDerivativeTYPE = Some(fmi3GetDirectionalDerivative);

/// fmi3GetOutputDerivatives (order 1) at the current time.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetOutputDerivatives(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    orders: *const fmi3Int32,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(
            instance,
            "fmi3GetOutputDerivatives",
            Call3::GetOutputDerivatives,
            |inst| {
                scalar_count(nValueReferences, nValues, "nValues")?;
                let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
                let o = slice(orders, nValueReferences, "orders")?;
                let out = slice_mut(values, nValues, "values")?;
                floats(inst, vr, false)?;
                inst.get_output_derivatives(vr, o, out)
            },
        )
    }
}
const _: fmi3GetOutputDerivativesTYPE = Some(fmi3GetOutputDerivatives);

// -- stepping ---------------------------------------------------------------------------------

/// fmi3DoStep: synchronous, never returns early, never needs event handling. fmi3Discard (a
/// plant step not possible to tolerance) leaves the values at `lastSuccessfulTime` = the
/// step's start and sets `terminateSimulation` if no shorter step helps; the instance stays in
/// Step Mode, so a shorter step may follow.
#[no_mangle]
pub unsafe extern "C" fn fmi3DoStep(
    instance: fmi3Instance,
    currentCommunicationPoint: fmi3Float64,
    communicationStepSize: fmi3Float64,
    _noSetFMUStatePriorToCurrentPoint: fmi3Boolean,
    eventHandlingNeeded: *mut fmi3Boolean,
    terminateSimulation: *mut fmi3Boolean,
    earlyReturn: *mut fmi3Boolean,
    lastSuccessfulTime: *mut fmi3Float64,
) -> fmi3Status {
    unsafe {
        traced(
            instance,
            "fmi3DoStep",
            || format!("t={currentCommunicationPoint}, h={communicationStepSize}"),
            Call3::DoStep,
            |inst| {
                let event = out(eventHandlingNeeded, "eventHandlingNeeded")?;
                let terminate = out(terminateSimulation, "terminateSimulation")?;
                let early = out(earlyReturn, "earlyReturn")?;
                let last = out(lastSuccessfulTime, "lastSuccessfulTime")?;
                let r = inst.do_step(currentCommunicationPoint, communicationStepSize);
                if matches!(
                    &r,
                    Ok(_)
                        | Err(CallError {
                            status: Status::Discard,
                            ..
                        })
                ) {
                    *event = false;
                    *early = false;
                    *last = inst.time();
                    *terminate = r.is_err() && inst.discard_asks_to_terminate();
                }
                r
            },
        )
    }
}
const _: fmi3DoStepTYPE = Some(fmi3DoStep);
