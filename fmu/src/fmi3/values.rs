//! The fmi3Get*/fmi3Set* exports, one per FMI 3.0 type. Float64 and Int32 are the FMI 2.0 Reals
//! and Integers (value references through [`ValueRefs`](crate::fmi3::description::ValueRefs));
//! every other type has no variables, so its getter and setter accept only an empty list.
#![allow(non_snake_case, clippy::missing_safety_doc)]

use fmi_sys::fmi3::*;

use crate::fmi3::call::{floats, ints, no_such_type, scalar_count, with};
use crate::fmi3::state::Call3;
use crate::guard::{slice, slice_mut};
use crate::instance::Status;

/// A getter of a type this FMU has variables of: the state check, `nValues` = the number of
/// value references, the arrays as slices (`vr`, `out`), then `body`.
macro_rules! getter {
    (
        $(#[$doc:meta])* $name:ident, $typedef:ident, $t:ty,
        |$inst:ident, $vr:ident, $out:ident| $body:block
    ) => {
        $(#[$doc])*
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *mut $t,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                with(instance, stringify!($name), Call3::Get, |$inst| {
                    scalar_count(nValueReferences, nValues, "nValues")?;
                    let $vr = slice(valueReferences, nValueReferences, "valueReferences")?;
                    let $out = slice_mut(values, nValues, "values")?;
                    $body
                })
            }
        }
        const _: $typedef = Some($name);
    };
}

/// A setter of a type this FMU has variables of, as [`getter!`] with the values (`v`) read.
macro_rules! setter {
    (
        $(#[$doc:meta])* $name:ident, $typedef:ident, $t:ty,
        |$inst:ident, $vr:ident, $v:ident| $body:block
    ) => {
        $(#[$doc])*
        #[no_mangle]
        pub unsafe extern "C" fn $name(
            instance: fmi3Instance,
            valueReferences: *const fmi3ValueReference,
            nValueReferences: usize,
            values: *const $t,
            nValues: usize,
        ) -> fmi3Status {
            unsafe {
                with(instance, stringify!($name), Call3::Set, |$inst| {
                    scalar_count(nValueReferences, nValues, "nValues")?;
                    let $vr = slice(valueReferences, nValueReferences, "valueReferences")?;
                    let $v = slice(values, nValues, "values")?;
                    $body
                })
            }
        }
        const _: $typedef = Some($name);
    };
}

getter! {
    /// fmi3GetFloat64: the FMI 2.0 Reals, and `time`.
    fmi3GetFloat64, fmi3GetFloat64TYPE, fmi3Float64, |inst, vr, out| {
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
    }
}

setter! {
    /// fmi3SetFloat64: inputs and parameters, as fmi2SetReal (all or nothing; finite, in range,
    /// parameters only before Step Mode, calculated parameters never).
    fmi3SetFloat64, fmi3SetFloat64TYPE, fmi3Float64, |inst, vr, v| {
        floats(inst, vr, false)?;
        // Float64 value references are the FMI 2.0 Real ones.
        inst.set_real(vr, v)
    }
}

getter! {
    /// fmi3GetInt32: the FMI 2.0 Integers.
    fmi3GetInt32, fmi3GetInt32TYPE, fmi3Int32, |inst, vr, out| {
        let vr = ints(inst, vr)?;
        inst.get_integer(&vr, out)
    }
}

setter! {
    /// fmi3SetInt32: the FMI 2.0 Integers (in their declared range, all or nothing).
    fmi3SetInt32, fmi3SetInt32TYPE, fmi3Int32, |inst, vr, v| {
        let vr = ints(inst, vr)?;
        inst.set_integer(&vr, v)
    }
}

/// A getter and a setter of each type this FMU has no variables of (one line per type:
/// getter, its typedef, setter, its typedef, the C type, the type's name).
macro_rules! no_variables_of {
    ($($get:ident, $get_ty:ident, $set:ident, $set_ty:ident, $t:ty, $name:literal;)*) => {$(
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
    )*};
}

no_variables_of! {
    fmi3GetFloat32, fmi3GetFloat32TYPE, fmi3SetFloat32, fmi3SetFloat32TYPE, fmi3Float32, "Float32";
    fmi3GetInt8, fmi3GetInt8TYPE, fmi3SetInt8, fmi3SetInt8TYPE, fmi3Int8, "Int8";
    fmi3GetUInt8, fmi3GetUInt8TYPE, fmi3SetUInt8, fmi3SetUInt8TYPE, fmi3UInt8, "UInt8";
    fmi3GetInt16, fmi3GetInt16TYPE, fmi3SetInt16, fmi3SetInt16TYPE, fmi3Int16, "Int16";
    fmi3GetUInt16, fmi3GetUInt16TYPE, fmi3SetUInt16, fmi3SetUInt16TYPE, fmi3UInt16, "UInt16";
    fmi3GetUInt32, fmi3GetUInt32TYPE, fmi3SetUInt32, fmi3SetUInt32TYPE, fmi3UInt32, "UInt32";
    fmi3GetInt64, fmi3GetInt64TYPE, fmi3SetInt64, fmi3SetInt64TYPE, fmi3Int64, "Int64";
    fmi3GetUInt64, fmi3GetUInt64TYPE, fmi3SetUInt64, fmi3SetUInt64TYPE, fmi3UInt64, "UInt64";
    fmi3GetBoolean, fmi3GetBooleanTYPE, fmi3SetBoolean, fmi3SetBooleanTYPE, fmi3Boolean, "Boolean";
    fmi3GetString, fmi3GetStringTYPE, fmi3SetString, fmi3SetStringTYPE, fmi3String, "String";
}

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
