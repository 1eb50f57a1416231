//! Every function of the FMI 3.0 API, exported beside the fmi2 ones from the same library and
//! served by the same [`Instance`] and slaves. Each converts pointers to slices, checks the FMI
//! 3.0 state table ([`Call3`]), maps FMI 3.0 value references onto the variable table
//! ([`ValueRefs`]), and catches panics: no panic crosses `extern "C"`. Each signature is
//! checked against its typedef from `fmi_sys::fmi3` at compile time.
//!
//! Functions of features the FMU does not have (model exchange and scheduled execution
//! instantiation, event mode, clocks, configuration mode, adjoint derivatives, run-time
//! dependency queries) return fmi3Error (or NULL) with a log line that says why; the instance
//! then is in the error state, as after any other misuse.
//!
//! # Safety
//! The contract of every function is the FMI 3.0 standard's: `instance` is null or a pointer
//! returned by [`fmi3InstantiateCoSimulation`] and not yet freed; array arguments point to at
//! least as many elements as their count says; strings are NUL-terminated. Null pointers, FMI
//! 2.0 instances and unknown FMU states are detected and answered with fmi3Error.
#![allow(non_snake_case, clippy::missing_safety_doc, clippy::too_many_arguments)]

use std::ffi::{c_char, CStr};
use std::panic::{catch_unwind, AssertUnwindSafe};

use fmi_sys::fmi3::*;

use super::description::{ValueRefs, Vr3};
use super::state::{mode_name, Call3};
use crate::ffi::{guarded, slice, slice_mut};
use crate::instance::{error, CallError, Instance, Status, MAGIC3};
use crate::log::{Logger, CAT_ERROR};

const ERROR: fmi3Status = fmi3Status_fmi3Error;

/// The FMI 3.0 instance behind `c`, if `c` looks like one.
unsafe fn instance<'a>(c: fmi3Instance) -> Option<&'a mut Instance> {
    let p = c as *mut Instance;
    if p.is_null() || !p.is_aligned() {
        return None;
    }
    // SAFETY: per the module contract a non-null `c` came from fmi3InstantiateCoSimulation.
    let inst = unsafe { &mut *p };
    (inst.magic == MAGIC3).then_some(inst)
}

/// The name of an fmi3Status, for trace lines.
fn status_name(s: fmi3Status) -> &'static str {
    [
        "fmi3OK",
        "fmi3Warning",
        "fmi3Discard",
        "fmi3Error",
        "fmi3Fatal",
    ]
    .get(s as usize)
    .copied()
    .unwrap_or("unknown status")
}

/// Run `f` on the instance: state table check, failure logging and transition, panic catching,
/// and the `logCalls` trace line (`name`, `args()`, the status). [`Call3::Unsupported`] skips
/// the table (it allows nothing): `f` says why the call is refused.
unsafe fn traced(
    c: fmi3Instance,
    name: &str,
    args: impl FnOnce() -> String,
    call: Call3,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
) -> fmi3Status {
    // SAFETY: forwarded contract.
    let Some(inst) = (unsafe { instance(c) }) else {
        return ERROR;
    };
    let p: *mut Instance = inst;
    let allowed = |inst: &Instance| {
        if call == Call3::Unsupported || call.allowed_in(inst.mode()) {
            Ok(())
        } else {
            error(format!(
                "{name} is not allowed in {}",
                mode_name(inst.mode())
            ))
        }
    };
    // SAFETY: p is the live instance, not otherwise borrowed during the call.
    unsafe { guarded(p, name, args, allowed, f, status_name) }
}

/// [`traced`] without arguments in the trace line.
unsafe fn with(
    c: fmi3Instance,
    name: &str,
    call: Call3,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
) -> fmi3Status {
    unsafe { traced(c, name, String::new, call, f) }
}

/// One output argument (must not be NULL).
unsafe fn out<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T, CallError> {
    // SAFETY: caller's contract: a non-null p points to one T.
    Ok(&mut unsafe { slice_mut(p, 1, what) }?[0])
}

unsafe fn text<'a>(p: fmi3String) -> Option<std::borrow::Cow<'a, str>> {
    // SAFETY: caller's contract: non-null strings are NUL-terminated.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy())
}

/// All variables are scalars: `nValues` must equal `nValueReferences`.
fn scalar_count(n_vr: usize, n_values: usize, what: &str) -> Result<(), CallError> {
    if n_vr != n_values {
        return error(format!(
            "{what} = {n_values}, but the {n_vr} value references name {n_vr} scalars \
             (every variable of this FMU is a scalar)"
        ));
    }
    Ok(())
}

/// What a value reference names, for messages: "`name` (Float64)", "`time` (the independent
/// variable)" or "nothing".
fn describe(inst: &Instance, vr: u32) -> String {
    let t = inst.table();
    match ValueRefs::of(t).resolve(vr) {
        Vr3::Float(r) => t
            .real(r)
            .map_or("nothing".into(), |v| format!("`{}` (Float64)", v.name)),
        Vr3::Int(i) => t
            .integer(i)
            .map_or("nothing".into(), |v| format!("`{}` (Int32)", v.name)),
        Vr3::Time => "`time` (the independent variable, Float64)".into(),
        Vr3::Unknown => "no variable".into(),
    }
}

/// The FMI 2.0 Real value references of `vrs`, which must all name Float64 variables other
/// than `time` (which `allow_time` admits as `None`).
fn floats(inst: &Instance, vrs: &[u32], allow_time: bool) -> Result<Vec<Option<u32>>, CallError> {
    let refs = ValueRefs::of(inst.table());
    vrs.iter()
        .map(|&vr| match refs.resolve(vr) {
            Vr3::Float(r) => Ok(Some(r)),
            Vr3::Time if allow_time => Ok(None),
            Vr3::Time => error(format!(
                "value reference {vr} is the independent variable `time`, which cannot be set \
                 or used here"
            )),
            _ => error(format!(
                "value reference {vr} names {}, not a Float64",
                describe(inst, vr)
            )),
        })
        .collect()
}

/// The FMI 2.0 Integer value references of `vrs`, which must all name Int32 variables.
fn ints(inst: &Instance, vrs: &[u32]) -> Result<Vec<u32>, CallError> {
    let refs = ValueRefs::of(inst.table());
    vrs.iter()
        .map(|&vr| match refs.resolve(vr) {
            Vr3::Int(i) => Ok(i),
            _ => error(format!(
                "value reference {vr} names {}, not an Int32",
                describe(inst, vr)
            )),
        })
        .collect()
}

/// A getter or setter of a type the FMU has no variables of: fine for no value references,
/// fmi3Error naming what each value reference is otherwise.
fn no_such_type(
    inst: &Instance,
    vrs: &[u32],
    n_values: usize,
    ty: &str,
) -> Result<Status, CallError> {
    scalar_count(vrs.len(), n_values, "nValues")?;
    match vrs.first() {
        None => Ok(Status::Ok),
        Some(&vr) => error(format!(
            "value reference {vr} names {}: this FMU has no {ty} variables (only Float64 and \
             Int32)",
            describe(inst, vr)
        )),
    }
}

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

// -- values -----------------------------------------------------------------------------------

/// fmi3GetFloat64: the FMI 2.0 Reals, and `time`.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3GetFloat64", Call3::Get, |inst| {
            scalar_count(nValueReferences, nValues, "nValues")?;
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            let out = slice_mut(values, nValues, "values")?;
            let map = floats(inst, vr, true)?;
            if map.iter().all(Option::is_some) {
                return inst.get_real(vr, out);
            }
            for (o, r) in out.iter_mut().zip(map) {
                match r {
                    Some(r) => {
                        inst.get_real(&[r], std::slice::from_mut(o))?;
                    }
                    None => *o = inst.time(),
                }
            }
            Ok(Status::Ok)
        })
    }
}
const _: fmi3GetFloat64TYPE = Some(fmi3GetFloat64);

/// fmi3SetFloat64: inputs and parameters, as fmi2SetReal (all or nothing; finite, in range,
/// parameters only before Step Mode, calculated parameters never).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetFloat64(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Float64,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3SetFloat64", Call3::Set, |inst| {
            scalar_count(nValueReferences, nValues, "nValues")?;
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            let v = slice(values, nValues, "values")?;
            floats(inst, vr, false)?;
            // Float64 value references are the FMI 2.0 Real ones.
            inst.set_real(vr, v)
        })
    }
}
const _: fmi3SetFloat64TYPE = Some(fmi3SetFloat64);

/// fmi3GetInt32: the FMI 2.0 Integers.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *mut fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3GetInt32", Call3::Get, |inst| {
            scalar_count(nValueReferences, nValues, "nValues")?;
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            let out = slice_mut(values, nValues, "values")?;
            let vr = ints(inst, vr)?;
            inst.get_integer(&vr, out)
        })
    }
}
const _: fmi3GetInt32TYPE = Some(fmi3GetInt32);

/// fmi3SetInt32: the FMI 2.0 Integers (in their declared range, all or nothing).
#[no_mangle]
pub unsafe extern "C" fn fmi3SetInt32(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    values: *const fmi3Int32,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3SetInt32", Call3::Set, |inst| {
            scalar_count(nValueReferences, nValues, "nValues")?;
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            let v = slice(values, nValues, "values")?;
            let vr = ints(inst, vr)?;
            inst.set_integer(&vr, v)
        })
    }
}
const _: fmi3SetInt32TYPE = Some(fmi3SetInt32);

/// A getter and a setter of a type this FMU has no variables of.
macro_rules! no_variables_of {
    ($get:ident, $get_ty:ident, $set:ident, $set_ty:ident, $t:ty, $name:literal) => {
        /// The getter of a type this FMU has no variables of: fmi3OK for no value
        /// references, fmi3Error (naming what each value reference is) otherwise.
        #[no_mangle]
        pub unsafe extern "C" fn $get(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *mut $t,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                with(instance, stringify!($get), Call3::Get, |inst| {
                    let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
                    slice_mut(values, nValues, "values")?;
                    no_such_type(inst, vr, nValues, $name)
                })
            }
        }
        const _: $get_ty = Some($get);

        /// The setter of a type this FMU has no variables of: fmi3OK for no value
        /// references, fmi3Error (naming what each value reference is) otherwise.
        #[no_mangle]
        pub unsafe extern "C" fn $set(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *const $t,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                with(instance, stringify!($set), Call3::Set, |inst| {
                    let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
                    slice(values, nValues, "values")?;
                    no_such_type(inst, vr, nValues, $name)
                })
            }
        }
        const _: $set_ty = Some($set);
    };
}

no_variables_of!(
    fmi3GetFloat32,
    fmi3GetFloat32TYPE,
    fmi3SetFloat32,
    fmi3SetFloat32TYPE,
    fmi3Float32,
    "Float32"
);
no_variables_of!(
    fmi3GetInt8,
    fmi3GetInt8TYPE,
    fmi3SetInt8,
    fmi3SetInt8TYPE,
    fmi3Int8,
    "Int8"
);
no_variables_of!(
    fmi3GetUInt8,
    fmi3GetUInt8TYPE,
    fmi3SetUInt8,
    fmi3SetUInt8TYPE,
    fmi3UInt8,
    "UInt8"
);
no_variables_of!(
    fmi3GetInt16,
    fmi3GetInt16TYPE,
    fmi3SetInt16,
    fmi3SetInt16TYPE,
    fmi3Int16,
    "Int16"
);
no_variables_of!(
    fmi3GetUInt16,
    fmi3GetUInt16TYPE,
    fmi3SetUInt16,
    fmi3SetUInt16TYPE,
    fmi3UInt16,
    "UInt16"
);
no_variables_of!(
    fmi3GetUInt32,
    fmi3GetUInt32TYPE,
    fmi3SetUInt32,
    fmi3SetUInt32TYPE,
    fmi3UInt32,
    "UInt32"
);
no_variables_of!(
    fmi3GetInt64,
    fmi3GetInt64TYPE,
    fmi3SetInt64,
    fmi3SetInt64TYPE,
    fmi3Int64,
    "Int64"
);
no_variables_of!(
    fmi3GetUInt64,
    fmi3GetUInt64TYPE,
    fmi3SetUInt64,
    fmi3SetUInt64TYPE,
    fmi3UInt64,
    "UInt64"
);
no_variables_of!(
    fmi3GetBoolean,
    fmi3GetBooleanTYPE,
    fmi3SetBoolean,
    fmi3SetBooleanTYPE,
    fmi3Boolean,
    "Boolean"
);
no_variables_of!(
    fmi3GetString,
    fmi3GetStringTYPE,
    fmi3SetString,
    fmi3SetStringTYPE,
    fmi3String,
    "String"
);

/// fmi3GetBinary: this FMU has no Binary variables.
#[no_mangle]
pub unsafe extern "C" fn fmi3GetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    valueSizes: *mut usize,
    values: *mut fmi3Binary,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3GetBinary", Call3::Get, |inst| {
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            slice_mut(valueSizes, nValues, "valueSizes")?;
            slice_mut(values, nValues, "values")?;
            no_such_type(inst, vr, nValues, "Binary")
        })
    }
}
const _: fmi3GetBinaryTYPE = Some(fmi3GetBinary);

/// fmi3SetBinary: this FMU has no Binary variables.
#[no_mangle]
pub unsafe extern "C" fn fmi3SetBinary(
    instance: fmi3Instance,
    valueReferences: *const fmi3ValueReference,
    nValueReferences: usize,
    valueSizes: *const usize,
    values: *const fmi3Binary,
    nValues: usize,
) -> fmi3Status {
    unsafe {
        with(instance, "fmi3SetBinary", Call3::Set, |inst| {
            let vr = slice(valueReferences, nValueReferences, "valueReferences")?;
            slice(valueSizes, nValues, "valueSizes")?;
            slice(values, nValues, "values")?;
            no_such_type(inst, vr, nValues, "Binary")
        })
    }
}
const _: fmi3SetBinaryTYPE = Some(fmi3SetBinary);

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

// -- what this FMU does not have --------------------------------------------------------------

/// Why event-mode functions are refused.
const NO_EVENT_MODE: &str = "this FMU has no event mode (hasEventMode=\"false\"): in \
     co-simulation it goes from Initialization Mode straight to Step Mode";
/// Why clock functions are refused.
const NO_CLOCKS: &str = "this FMU has no clocks";
/// Why model exchange functions are refused.
const NOT_ME: &str =
    "this FMU is co-simulation only (its modelDescription has no <ModelExchange> element)";

/// A function of a feature this FMU does not have: fmi3Error, logged with `why`.
macro_rules! unsupported {
    ($name:ident, $ty:ident, $why:expr $(, $arg:ty)*) => {
        #[doc = concat!(stringify!($name), ": fmi3Error with a log line (a feature this FMU does not have).")]
        #[no_mangle]
        pub unsafe extern "C" fn $name(instance: fmi3Instance $(, _: $arg)*) -> fmi3Status {
            unsafe {
                with(instance, stringify!($name), Call3::Unsupported, |_| {
                    error(format!("not supported: {}", $why))
                })
            }
        }
        const _: $ty = Some($name);
    };
}

unsupported!(fmi3EnterEventMode, fmi3EnterEventModeTYPE, NO_EVENT_MODE);
unsupported!(fmi3EnterStepMode, fmi3EnterStepModeTYPE, NO_EVENT_MODE);
unsupported!(
    fmi3EvaluateDiscreteStates,
    fmi3EvaluateDiscreteStatesTYPE,
    NO_EVENT_MODE
);
unsupported!(
    fmi3UpdateDiscreteStates,
    fmi3UpdateDiscreteStatesTYPE,
    NO_EVENT_MODE,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Float64
);
unsupported!(
    fmi3EnterConfigurationMode,
    fmi3EnterConfigurationModeTYPE,
    "this FMU has no structural parameters, so no Configuration Mode"
);
unsupported!(
    fmi3ExitConfigurationMode,
    fmi3ExitConfigurationModeTYPE,
    "this FMU has no structural parameters, so no Configuration Mode"
);
unsupported!(
    fmi3GetClock,
    fmi3GetClockTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *mut fmi3Clock
);
unsupported!(
    fmi3SetClock,
    fmi3SetClockTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *const fmi3Clock
);
unsupported!(
    fmi3GetIntervalDecimal,
    fmi3GetIntervalDecimalTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *mut fmi3Float64,
    *mut fmi3IntervalQualifier
);
unsupported!(
    fmi3GetIntervalFraction,
    fmi3GetIntervalFractionTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *mut fmi3UInt64,
    *mut fmi3UInt64,
    *mut fmi3IntervalQualifier
);
unsupported!(
    fmi3GetShiftDecimal,
    fmi3GetShiftDecimalTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *mut fmi3Float64
);
unsupported!(
    fmi3GetShiftFraction,
    fmi3GetShiftFractionTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *mut fmi3UInt64,
    *mut fmi3UInt64
);
unsupported!(
    fmi3SetIntervalDecimal,
    fmi3SetIntervalDecimalTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *const fmi3Float64
);
unsupported!(
    fmi3SetIntervalFraction,
    fmi3SetIntervalFractionTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *const fmi3UInt64,
    *const fmi3UInt64
);
unsupported!(
    fmi3SetShiftDecimal,
    fmi3SetShiftDecimalTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *const fmi3Float64
);
unsupported!(
    fmi3SetShiftFraction,
    fmi3SetShiftFractionTYPE,
    NO_CLOCKS,
    *const fmi3ValueReference,
    usize,
    *const fmi3UInt64,
    *const fmi3UInt64
);
unsupported!(
    fmi3ActivateModelPartition,
    fmi3ActivateModelPartitionTYPE,
    "this FMU is co-simulation only (its modelDescription has no <ScheduledExecution> element)",
    fmi3ValueReference,
    fmi3Float64
);
unsupported!(
    fmi3GetAdjointDerivative,
    fmi3GetAdjointDerivativeTYPE,
    "providesAdjointDerivatives is false (directional derivatives are provided)",
    *const fmi3ValueReference,
    usize,
    *const fmi3ValueReference,
    usize,
    *const fmi3Float64,
    usize,
    *mut fmi3Float64,
    usize
);
unsupported!(
    fmi3GetNumberOfVariableDependencies,
    fmi3GetNumberOfVariableDependenciesTYPE,
    "providesPerElementDependencies is false: the dependencies are those of the \
     <ModelStructure> in modelDescription.xml",
    fmi3ValueReference,
    *mut usize
);
unsupported!(
    fmi3GetVariableDependencies,
    fmi3GetVariableDependenciesTYPE,
    "providesPerElementDependencies is false: the dependencies are those of the \
     <ModelStructure> in modelDescription.xml",
    fmi3ValueReference,
    *mut usize,
    *mut fmi3ValueReference,
    *mut usize,
    *mut fmi3DependencyKind,
    usize
);
unsupported!(
    fmi3EnterContinuousTimeMode,
    fmi3EnterContinuousTimeModeTYPE,
    NOT_ME
);
unsupported!(
    fmi3CompletedIntegratorStep,
    fmi3CompletedIntegratorStepTYPE,
    NOT_ME,
    fmi3Boolean,
    *mut fmi3Boolean,
    *mut fmi3Boolean
);
unsupported!(fmi3SetTime, fmi3SetTimeTYPE, NOT_ME, fmi3Float64);
unsupported!(
    fmi3SetContinuousStates,
    fmi3SetContinuousStatesTYPE,
    NOT_ME,
    *const fmi3Float64,
    usize
);
unsupported!(
    fmi3GetContinuousStateDerivatives,
    fmi3GetContinuousStateDerivativesTYPE,
    NOT_ME,
    *mut fmi3Float64,
    usize
);
unsupported!(
    fmi3GetEventIndicators,
    fmi3GetEventIndicatorsTYPE,
    NOT_ME,
    *mut fmi3Float64,
    usize
);
unsupported!(
    fmi3GetContinuousStates,
    fmi3GetContinuousStatesTYPE,
    NOT_ME,
    *mut fmi3Float64,
    usize
);
unsupported!(
    fmi3GetNominalsOfContinuousStates,
    fmi3GetNominalsOfContinuousStatesTYPE,
    NOT_ME,
    *mut fmi3Float64,
    usize
);
unsupported!(
    fmi3GetNumberOfEventIndicators,
    fmi3GetNumberOfEventIndicatorsTYPE,
    NOT_ME,
    *mut usize
);
unsupported!(
    fmi3GetNumberOfContinuousStates,
    fmi3GetNumberOfContinuousStatesTYPE,
    NOT_ME,
    *mut usize
);
