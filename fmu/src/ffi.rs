//! Every exported FMI 2.0 function (common and co-simulation). Each converts pointers to
//! slices, checks the state table, calls [`Instance`], and catches panics: no panic crosses
//! `extern "C"`. Each signature is checked against its typedef from `fmi-sys` at compile time.
//!
//! # Safety
//! The contract of every function is the FMI 2.0 standard's: `c` is null or a pointer returned
//! by [`fmi2Instantiate`] and not yet freed; array arguments point to at least as many elements
//! as their count says; strings are NUL-terminated. Null pointers and unknown FMU states are
//! detected and answered with fmi2Error.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi2::*;

use crate::guard::{guarded, slice, slice_mut};
use crate::instance::{error, Call, CallError, Instance, Status, MAGIC};
use crate::log::Logger;

const OK: fmi2Status = fmi2Status_fmi2OK;
const ERROR: fmi2Status = fmi2Status_fmi2Error;

/// The instance behind `c`, if `c` looks like one.
unsafe fn instance<'a>(c: fmi2Component) -> Option<&'a mut Instance> {
    let p = c as *mut Instance;
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: per the module contract a non-null `c` came from fmi2Instantiate.
    let inst = unsafe { &mut *p };
    (inst.magic == MAGIC).then_some(inst)
}

/// Run `f` on the instance: state table check, failure logging and transition, panic catching,
/// and the `logCalls` trace line (`name`, no arguments, the status).
unsafe fn with(
    c: fmi2Component,
    name: &str,
    call: Call,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
) -> fmi2Status {
    unsafe { traced(c, name, String::new, call, f) }
}

/// The name of an fmi2Status, for trace lines.
fn status_name(s: fmi2Status) -> &'static str {
    [
        "fmi2OK",
        "fmi2Warning",
        "fmi2Discard",
        "fmi2Error",
        "fmi2Fatal",
        "fmi2Pending",
    ]
    .get(s as usize)
    .copied()
    .unwrap_or("unknown status")
}

/// [`with`], its trace line showing `args()` after the name.
unsafe fn traced(
    c: fmi2Component,
    name: &str,
    args: impl FnOnce() -> String,
    call: Call,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
) -> fmi2Status {
    // SAFETY: forwarded contract.
    let Some(inst) = (unsafe { instance(c) }) else {
        return ERROR;
    };
    let p: *mut Instance = inst;
    // SAFETY: p is the live instance, not otherwise borrowed during the call.
    unsafe { guarded(p, name, args, |inst| inst.check(call, name), f, status_name) }
}

unsafe fn text<'a>(p: fmi2String) -> Option<std::borrow::Cow<'a, str>> {
    // SAFETY: caller's contract: non-null strings are NUL-terminated.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy())
}

// -- inquiry ----------------------------------------------------------------------------------

/// fmi2GetTypesPlatform: "default".
#[no_mangle]
pub unsafe extern "C" fn fmi2GetTypesPlatform() -> *const c_char {
    c"default".as_ptr()
}
const _: fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);

/// fmi2GetVersion: "2.0".
#[no_mangle]
pub unsafe extern "C" fn fmi2GetVersion() -> *const c_char {
    c"2.0".as_ptr()
}
const _: fmi2GetVersionTYPE = Some(fmi2GetVersion);

/// fmi2SetDebugLogging.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetDebugLogging(
    c: fmi2Component,
    loggingOn: fmi2Boolean,
    nCategories: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetDebugLogging", Call::SetDebugLogging, |inst| {
            let cats = slice(categories, nCategories, "categories")?;
            let mut names = Vec::with_capacity(cats.len());
            for &p in cats {
                names.push(text(p).ok_or_else(|| CallError {
                    status: Status::Error,
                    message: "a category is NULL".into(),
                })?);
            }
            let names: Vec<&str> = names.iter().map(|s| s.as_ref()).collect();
            inst.set_debug_logging(loggingOn != 0, &names)
        })
    }
}
const _: fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);

// -- lifecycle --------------------------------------------------------------------------------

/// fmi2Instantiate: reads resources/, checks the GUID; NULL (with a log line) on failure.
#[no_mangle]
pub unsafe extern "C" fn fmi2Instantiate(
    instanceName: fmi2String,
    fmuType: fmi2Type,
    fmuGUID: fmi2String,
    fmuResourceLocation: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    loggingOn: fmi2Boolean,
) -> fmi2Component {
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: module contract (functions is null or valid).
        let (callback, env) = match unsafe { functions.as_ref() } {
            Some(f) => (f.logger, f.componentEnvironment),
            None => (None, std::ptr::null_mut()),
        };
        let name = unsafe { text(instanceName) }.map(|s| s.into_owned());
        let logger = Logger::new(callback, env, name.as_deref().unwrap_or(""), loggingOn != 0);
        if name.is_none() {
            logger.log(
                Status::Error,
                crate::log::CAT_ERROR,
                "fmi2Instantiate: instanceName is NULL",
            );
            return std::ptr::null_mut();
        }
        if functions.is_null() {
            return std::ptr::null_mut();
        }
        let guid = unsafe { text(fmuGUID) };
        let loc = unsafe { text(fmuResourceLocation) };
        match Instance::instantiate(logger, fmuType, guid.as_deref(), loc.as_deref()) {
            Some(b) => {
                b.trace(|| {
                    format!(
                        "fmi2Instantiate(fmuType={fmuType}, fmuGUID={}, fmuResourceLocation={}) -> instance",
                        guid.as_deref().unwrap_or(""),
                        loc.as_deref().unwrap_or("")
                    )
                });
                Box::into_raw(b) as fmi2Component
            }
            None => std::ptr::null_mut(),
        }
    }));
    r.unwrap_or(std::ptr::null_mut())
}
const _: fmi2InstantiateTYPE = Some(fmi2Instantiate);

/// fmi2FreeInstance: frees the instance and every FMU state it handed out.
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeInstance(c: fmi2Component) {
    let _ = catch_unwind(AssertUnwindSafe(|| {
        if let Some(inst) = unsafe { instance(c) } {
            inst.trace(|| {
                "fmi2FreeInstance() -> (the instance and its FMU states are freed)".into()
            });
            inst.magic = 0;
            // SAFETY: c came from Box::into_raw in fmi2Instantiate.
            drop(unsafe { Box::from_raw(c as *mut Instance) });
        }
    }));
}
const _: fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);

/// fmi2SetupExperiment. The tolerance is not used, and the log says so (category logEvents)
/// when the host defines one: the ESC steps exactly, and the plant's error control takes its
/// tolerances from its parameters rtol and atol, which a host sets like any other.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetupExperiment(
    c: fmi2Component,
    toleranceDefined: fmi2Boolean,
    tolerance: fmi2Real,
    startTime: fmi2Real,
    stopTimeDefined: fmi2Boolean,
    stopTime: fmi2Real,
) -> fmi2Status {
    unsafe {
        traced(
            c,
            "fmi2SetupExperiment",
            || {
                format!(
                    "toleranceDefined={toleranceDefined}, tolerance={tolerance}, \
                     startTime={startTime}, stopTimeDefined={stopTimeDefined}, stopTime={stopTime}"
                )
            },
            Call::SetupExperiment,
            |inst| {
                let status =
                    inst.setup_experiment(startTime, (stopTimeDefined != 0).then_some(stopTime))?;
                if toleranceDefined != 0 {
                    inst.event(&format!(
                        "fmi2SetupExperiment: tolerance {tolerance} ignored (the ESC steps \
                         exactly; the plant's DP5 steps use its parameters rtol and atol)"
                    ));
                }
                Ok(status)
            },
        )
    }
}
const _: fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);

/// fmi2EnterInitializationMode.
#[no_mangle]
pub unsafe extern "C" fn fmi2EnterInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(
            c,
            "fmi2EnterInitializationMode",
            Call::EnterInitializationMode,
            |i| i.enter_initialization(),
        )
    }
}
const _: fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);

/// fmi2ExitInitializationMode.
#[no_mangle]
pub unsafe extern "C" fn fmi2ExitInitializationMode(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(
            c,
            "fmi2ExitInitializationMode",
            Call::ExitInitializationMode,
            |i| i.exit_initialization(),
        )
    }
}
const _: fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);

/// fmi2Terminate.
#[no_mangle]
pub unsafe extern "C" fn fmi2Terminate(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, "fmi2Terminate", Call::Terminate, |i| i.terminate()) }
}
const _: fmi2TerminateTYPE = Some(fmi2Terminate);

/// fmi2Reset.
#[no_mangle]
pub unsafe extern "C" fn fmi2Reset(c: fmi2Component) -> fmi2Status {
    unsafe { with(c, "fmi2Reset", Call::Reset, |i| i.reset()) }
}
const _: fmi2ResetTYPE = Some(fmi2Reset);

// -- values -----------------------------------------------------------------------------------

/// fmi2GetReal.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetReal", Call::Get, |inst| {
            let vr = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            inst.get_real(vr, out)
        })
    }
}
const _: fmi2GetRealTYPE = Some(fmi2GetReal);

/// fmi2GetInteger.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetInteger", Call::Get, |inst| {
            let vr = slice(vr, nvr, "vr")?;
            let out = slice_mut(value, nvr, "value")?;
            inst.get_integer(vr, out)
        })
    }
}
const _: fmi2GetIntegerTYPE = Some(fmi2GetInteger);

/// There are no Boolean or String variables: any value reference is unknown.
fn no_variables(vr: &[u32], ty: &str) -> Result<Status, CallError> {
    match vr.first() {
        None => Ok(Status::Ok),
        Some(v) => error(format!(
            "unknown {ty} value reference {v} (this FMU has no {ty} variables)"
        )),
    }
}

/// fmi2GetBoolean.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetBoolean", Call::Get, |_| {
            let vr = slice(vr, nvr, "vr")?;
            slice_mut(value, nvr, "value")?;
            no_variables(vr, "Boolean")
        })
    }
}
const _: fmi2GetBooleanTYPE = Some(fmi2GetBoolean);

/// fmi2GetString.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetString", Call::Get, |_| {
            let vr = slice(vr, nvr, "vr")?;
            slice_mut(value, nvr, "value")?;
            no_variables(vr, "String")
        })
    }
}
const _: fmi2GetStringTYPE = Some(fmi2GetString);

/// fmi2SetReal.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetReal(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetReal", Call::Set, |inst| {
            let vr = slice(vr, nvr, "vr")?;
            let v = slice(value, nvr, "value")?;
            inst.set_real(vr, v)
        })
    }
}
const _: fmi2SetRealTYPE = Some(fmi2SetReal);

/// fmi2SetInteger.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetInteger(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetInteger", Call::Set, |inst| {
            let vr = slice(vr, nvr, "vr")?;
            let v = slice(value, nvr, "value")?;
            inst.set_integer(vr, v)
        })
    }
}
const _: fmi2SetIntegerTYPE = Some(fmi2SetInteger);

/// fmi2SetBoolean.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetBoolean(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetBoolean", Call::Set, |_| {
            let vr = slice(vr, nvr, "vr")?;
            slice(value, nvr, "value")?;
            no_variables(vr, "Boolean")
        })
    }
}
const _: fmi2SetBooleanTYPE = Some(fmi2SetBoolean);

/// fmi2SetString.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetString(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    value: *const fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetString", Call::Set, |_| {
            let vr = slice(vr, nvr, "vr")?;
            slice(value, nvr, "value")?;
            no_variables(vr, "String")
        })
    }
}
const _: fmi2SetStringTYPE = Some(fmi2SetString);

// -- FMU states -------------------------------------------------------------------------------

/// fmi2GetFMUstate: a new state if `*FMUstate` is NULL, else overwrites it.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetFMUstate", Call::GetFmuState, |inst| {
            let slot = slice_mut(FMUstate, 1, "FMUstate")?;
            slot[0] = inst.get_state(slot[0])?;
            Ok(Status::Ok)
        })
    }
}
const _: fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);

/// fmi2SetFMUstate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SetFMUstate(c: fmi2Component, FMUstate: fmi2FMUstate) -> fmi2Status {
    unsafe {
        with(c, "fmi2SetFMUstate", Call::SetFmuState, |inst| {
            inst.set_state(FMUstate)
        })
    }
}
const _: fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);

/// fmi2FreeFMUstate: frees `*FMUstate` and sets it to NULL (NULL is ignored).
#[no_mangle]
pub unsafe extern "C" fn fmi2FreeFMUstate(
    c: fmi2Component,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2FreeFMUstate", Call::SetFmuState, |inst| {
            let slot = slice_mut(FMUstate, 1, "FMUstate")?;
            inst.free_state(slot[0])?;
            slot[0] = std::ptr::null_mut();
            Ok(Status::Ok)
        })
    }
}
const _: fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);

/// fmi2SerializedFMUstateSize.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializedFMUstateSize(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SerializedFMUstateSize", Call::GetFmuState, |inst| {
            let out = slice_mut(size, 1, "size")?;
            out[0] = inst.serialized_size(FMUstate)?;
            Ok(Status::Ok)
        })
    }
}
const _: fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);

/// fmi2SerializeFMUstate.
#[no_mangle]
pub unsafe extern "C" fn fmi2SerializeFMUstate(
    c: fmi2Component,
    FMUstate: fmi2FMUstate,
    serializedState: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2SerializeFMUstate", Call::GetFmuState, |inst| {
            let buf = slice_mut(serializedState as *mut u8, size, "serializedState")?;
            inst.serialize(FMUstate, buf)
        })
    }
}
const _: fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);

/// fmi2DeSerializeFMUstate.
#[no_mangle]
pub unsafe extern "C" fn fmi2DeSerializeFMUstate(
    c: fmi2Component,
    serializedState: *const fmi2Byte,
    size: usize,
    FMUstate: *mut fmi2FMUstate,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2DeSerializeFMUstate", Call::SetFmuState, |inst| {
            let bytes = slice(serializedState as *const u8, size, "serializedState")?;
            let slot = slice_mut(FMUstate, 1, "FMUstate")?;
            // Bytes that are not a state of this FMU are refused without effect: the handle
            // keeps its content and the instance its mode (it was not used, nothing broke).
            match inst.deserialize(bytes, slot[0]) {
                Ok(h) => slot[0] = h,
                Err(e) => {
                    inst.refuse("fmi2DeSerializeFMUstate", &e);
                    return Ok(Status::Error);
                }
            }
            Ok(Status::Ok)
        })
    }
}
const _: fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);

/// fmi2GetDirectionalDerivative: the partial derivatives of outputs and state derivatives with
/// respect to inputs and states at the current communication point, times dvKnown
/// (providesDirectionalDerivative="true").
#[no_mangle]
pub unsafe extern "C" fn fmi2GetDirectionalDerivative(
    c: fmi2Component,
    vUnknown_ref: *const fmi2ValueReference,
    nUnknown: usize,
    vKnown_ref: *const fmi2ValueReference,
    nKnown: usize,
    dvKnown: *const fmi2Real,
    dvUnknown: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(
            c,
            "fmi2GetDirectionalDerivative",
            Call::GetDirectionalDerivative,
            |inst| {
                let unknowns = slice(vUnknown_ref, nUnknown, "vUnknown_ref")?;
                let knowns = slice(vKnown_ref, nKnown, "vKnown_ref")?;
                let dv_known = slice(dvKnown, nKnown, "dvKnown")?;
                let dv_unknown = slice_mut(dvUnknown, nUnknown, "dvUnknown")?;
                inst.directional_derivative(unknowns, knowns, dv_known, dv_unknown)
            },
        )
    }
}
const _: fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);

// -- co-simulation ----------------------------------------------------------------------------

/// fmi2SetRealInputDerivatives (order 1).
#[no_mangle]
pub unsafe extern "C" fn fmi2SetRealInputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *const fmi2Real,
) -> fmi2Status {
    unsafe {
        with(
            c,
            "fmi2SetRealInputDerivatives",
            Call::SetRealInputDerivatives,
            |inst| {
                let vr = slice(vr, nvr, "vr")?;
                let o = slice(order, nvr, "order")?;
                let v = slice(value, nvr, "value")?;
                inst.set_input_derivatives(vr, o, v)
            },
        )
    }
}
const _: fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);

/// fmi2GetRealOutputDerivatives (order 1).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealOutputDerivatives(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    nvr: usize,
    order: *const fmi2Integer,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(
            c,
            "fmi2GetRealOutputDerivatives",
            Call::GetRealOutputDerivatives,
            |inst| {
                let vr = slice(vr, nvr, "vr")?;
                let o = slice(order, nvr, "order")?;
                let out = slice_mut(value, nvr, "value")?;
                inst.get_output_derivatives(vr, o, out)
            },
        )
    }
}
const _: fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);

/// fmi2DoStep (synchronous; never returns fmi2Pending).
#[no_mangle]
pub unsafe extern "C" fn fmi2DoStep(
    c: fmi2Component,
    currentCommunicationPoint: fmi2Real,
    communicationStepSize: fmi2Real,
    _noSetFMUStatePriorToCurrentPoint: fmi2Boolean,
) -> fmi2Status {
    unsafe {
        traced(
            c,
            "fmi2DoStep",
            || format!("t={currentCommunicationPoint}, h={communicationStepSize}"),
            Call::DoStep,
            |inst| inst.do_step(currentCommunicationPoint, communicationStepSize),
        )
    }
}
const _: fmi2DoStepTYPE = Some(fmi2DoStep);

/// fmi2CancelStep: steps never pend, so there is nothing to cancel.
#[no_mangle]
pub unsafe extern "C" fn fmi2CancelStep(c: fmi2Component) -> fmi2Status {
    unsafe {
        with(c, "fmi2CancelStep", Call::CancelStep, |_| {
            error("no step is pending")
        })
    }
}
const _: fmi2CancelStepTYPE = Some(fmi2CancelStep);

/// fmi2GetStatus(fmi2DoStepStatus): the status of the last fmi2DoStep, fmi2OK or fmi2Discard
/// (steps complete synchronously, never fmi2Pending).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetStatus", Call::GetStatus, |inst| {
            let out = slice_mut(value, 1, "value")?;
            if s != fmi2StatusKind_fmi2DoStepStatus {
                return Ok(Status::Discard);
            }
            // Steps never pend: the status of the last fmi2DoStep.
            out[0] = if inst.mode() == crate::instance::Mode::StepFailed {
                fmi2Status_fmi2Discard
            } else {
                OK
            };
            Ok(Status::Ok)
        })
    }
}
const _: fmi2GetStatusTYPE = Some(fmi2GetStatus);

/// fmi2GetRealStatus(fmi2LastSuccessfulTime): the end of the last completed step; after
/// fmi2Discard the start of the discarded one, where the values still are.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetRealStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetRealStatus", Call::GetStatus, |inst| {
            let out = slice_mut(value, 1, "value")?;
            if s != fmi2StatusKind_fmi2LastSuccessfulTime {
                return Ok(Status::Discard);
            }
            out[0] = inst.time();
            Ok(Status::Ok)
        })
    }
}
const _: fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);

/// fmi2GetIntegerStatus: no integer status is defined.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetIntegerStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetIntegerStatus", Call::GetStatus, |_| {
            slice_mut(value, 1, "value")?;
            Ok(Status::Discard)
        })
    }
}
const _: fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);

/// fmi2GetBooleanStatus(fmi2Terminated): true after an fmi2Discard from which no shorter
/// step helps (FMI 2.0, section 4.2.3: "fmi2True, if the slave wants to terminate the
/// simulation"; meaningful after fmi2Discard).
#[no_mangle]
pub unsafe extern "C" fn fmi2GetBooleanStatus(
    c: fmi2Component,
    s: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetBooleanStatus", Call::GetStatus, |inst| {
            let out = slice_mut(value, 1, "value")?;
            if s != fmi2StatusKind_fmi2Terminated {
                return Ok(Status::Discard);
            }
            out[0] = inst.terminate_requested() as fmi2Boolean;
            Ok(Status::Ok)
        })
    }
}
const _: fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);

/// fmi2GetStringStatus: no string status is defined.
#[no_mangle]
pub unsafe extern "C" fn fmi2GetStringStatus(
    c: fmi2Component,
    _s: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    unsafe {
        with(c, "fmi2GetStringStatus", Call::GetStatus, |_| {
            slice_mut(value, 1, "value")?;
            Ok(Status::Discard)
        })
    }
}
const _: fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
