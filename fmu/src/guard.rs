//! What every exported FMI function of both versions goes through: [`guarded`] runs a call on
//! a live instance so that no panic crosses `extern "C"` and a failure is logged and moves the
//! instance to its error state; [`slice`] and [`slice_mut`] turn C arrays into slices,
//! refusing NULL with a nonzero count.

use std::panic::{catch_unwind, AssertUnwindSafe};

use crate::instance::Instance;
use crate::state::{error, status_code, CallError, Status};

/// One FMI call on a live instance, for both versions' wrappers: `allowed` (the state table),
/// then `f`; a failure is logged and moves the instance to Error or Fatal; the `logCalls` trace
/// line shows `name`, `args()` and the status (`status_name`); a panic is caught, poisons the
/// instance and returns Fatal (4 in both versions).
///
/// # Safety
/// `p` points to a live [`Instance`] that nothing else borrows during the call.
pub(crate) unsafe fn guarded(
    p: *mut Instance,
    name: &str,
    args: impl FnOnce() -> String,
    allowed: impl FnOnce(&Instance) -> Result<(), CallError>,
    f: impl FnOnce(&mut Instance) -> Result<Status, CallError>,
    status_name: fn(u32) -> &'static str,
) -> u32 {
    let r = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: p is the live instance; no other reference to it is used meanwhile.
        let inst = unsafe { &mut *p };
        let code = match allowed(inst).and_then(|()| f(inst)) {
            Ok(s) => status_code(s),
            Err(fail) => {
                inst.fail(name, &fail);
                status_code(fail.status)
            }
        };
        inst.trace(|| format!("{name}({}) -> {}", args(), status_name(code)));
        code
    }));
    match r {
        Ok(s) => s,
        Err(_) => {
            let _ = catch_unwind(AssertUnwindSafe(|| {
                // SAFETY: as above; the panicking borrow has ended.
                unsafe { &mut *p }.poison(name)
            }));
            status_code(Status::Fatal)
        }
    }
}

/// A slice from a C array; null with a nonzero count is an error (FMI 2.0 and 3.0 wrappers).
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: usize, what: &str) -> Result<&'a [T], CallError> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() || !p.is_aligned() || n > (isize::MAX as usize) / std::mem::size_of::<T>().max(1)
    {
        return error(format!("{what} is NULL or misaligned (count {n})"));
    }
    // SAFETY: caller's contract: p points to n elements.
    Ok(unsafe { std::slice::from_raw_parts(p, n) })
}

/// A mutable slice from a C array.
pub(crate) unsafe fn slice_mut<'a, T>(
    p: *mut T,
    n: usize,
    what: &str,
) -> Result<&'a mut [T], CallError> {
    if n == 0 {
        return Ok(&mut []);
    }
    if p.is_null() || !p.is_aligned() || n > (isize::MAX as usize) / std::mem::size_of::<T>().max(1)
    {
        return error(format!("{what} is NULL or misaligned (count {n})"));
    }
    // SAFETY: caller's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(p, n) })
}
