//! What every fmi3 export goes through: the instance behind a pointer, the FMI 3.0 state table
//! check with panic catching and the `logCalls` line ([`traced`]), and the argument checks of an
//! API whose variables are all scalars (counts, value references resolved by [`ValueRefs`]).

use std::ffi::CStr;

use fmi_sys::fmi3::*;

use crate::fmi3::description::{ValueRefs, Vr3};
use crate::fmi3::state::Call3;
use crate::guard::{guarded, slice_mut};
use crate::instance::{error, CallError, Instance, Status, MAGIC3};

pub(super) const ERROR: fmi3Status = fmi3Status_fmi3Error;

/// The FMI 3.0 instance behind `c`, if `c` looks like one.
pub(super) unsafe fn instance<'a>(c: fmi3Instance) -> Option<&'a mut Instance> {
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
pub(super) unsafe fn traced(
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
                inst.mode().fmi3_name()
            ))
        }
    };
    // SAFETY: p is the live instance, not otherwise borrowed during the call.
    unsafe { guarded(p, name, args, allowed, f, status_name) }
}

/// [`traced`] without arguments in the trace line.
pub(super) unsafe fn with(
    c: fmi3Instance,
    name: &str,
    call: Call3,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
) -> fmi3Status {
    unsafe { traced(c, name, String::new, call, f) }
}

/// One output argument (must not be NULL).
pub(super) unsafe fn out<'a, T>(p: *mut T, what: &str) -> Result<&'a mut T, CallError> {
    // SAFETY: caller's contract: a non-null p points to one T.
    Ok(&mut unsafe { slice_mut(p, 1, what) }?[0])
}

pub(super) unsafe fn text<'a>(p: fmi3String) -> Option<std::borrow::Cow<'a, str>> {
    // SAFETY: caller's contract: non-null strings are NUL-terminated.
    (!p.is_null()).then(|| unsafe { CStr::from_ptr(p) }.to_string_lossy())
}

/// All variables are scalars: `nValues` must equal `nValueReferences`.
pub(super) fn scalar_count(n_vr: usize, n_values: usize, what: &str) -> Result<(), CallError> {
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
pub(super) fn floats(
    inst: &Instance,
    vrs: &[u32],
    allow_time: bool,
) -> Result<Vec<Option<u32>>, CallError> {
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
pub(super) fn ints(inst: &Instance, vrs: &[u32]) -> Result<Vec<u32>, CallError> {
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
pub(super) fn no_such_type(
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
