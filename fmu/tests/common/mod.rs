//! The loader shared by the integration tests and the bench: model paths, scratch folders,
//! unpacked resources and initialized instances through the exported C functions.
#![allow(dead_code)] // each test binary uses part of it

use std::ffi::{CStr, CString};
use std::path::{Path, PathBuf};

use fmi_sys::fmi2::*;
use fmu::ffi::*;
use fmu::variables::Kind;

/// A model file of the repository's `models/`.
pub fn model(stem: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("models")
        .join(format!("{stem}.toml"))
}

/// A fresh scratch folder, removed when dropped; `prefix` may contain spaces.
pub fn scratch(prefix: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(prefix)
        .tempdir()
        .expect("scratch folder")
}

/// An FMU's resources unpacked on disk.
pub struct Unpacked {
    /// The `file:` URI of the resources folder.
    pub uri: String,
    /// The GUID to pass to fmi2Instantiate.
    pub guid: String,
    /// The resources folder.
    pub resources: PathBuf,
}

/// Unpack the resources of the `kind` FMU of `model` into `dir/resources`.
pub fn unpack(kind: Kind, model: &Path, dir: &Path) -> Unpacked {
    let (uri, guid) = fmu::package::unpack_resources(kind, model, dir).expect("resources");
    let resources = std::fs::canonicalize(dir.join("resources")).expect("resources folder");
    Unpacked {
        uri,
        guid,
        resources,
    }
}

/// Callbacks without a logger (leaked: an instance may use them until it is freed).
pub fn silent_callbacks() -> &'static fmi2CallbackFunctions {
    Box::leak(Box::new(fmi2CallbackFunctions {
        logger: None,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }))
}

/// A co-simulation instance of the `kind` FMU of `model` (resources unpacked into `dir`),
/// set up at t = 0 without a stop time and through initialization mode.
pub fn initialized(name: &CStr, kind: Kind, model: &Path, dir: &Path) -> fmi2Component {
    initialized_with(name, kind, model, dir, &[])
}

/// [`initialized`], with Integer parameters (value reference, value) set before
/// initialization (asserts fmi2OK).
pub fn initialized_with(
    name: &CStr,
    kind: Kind,
    model: &Path,
    dir: &Path,
    ints: &[(usize, i32)],
) -> fmi2Component {
    let r = unpack(kind, model, dir);
    let (g, u) = (CString::new(r.guid).unwrap(), CString::new(r.uri).unwrap());
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            fmi2Type_fmi2CoSimulation,
            g.as_ptr(),
            u.as_ptr(),
            silent_callbacks(),
            0,
            0,
        );
        assert!(!c.is_null());
        for &(vr, v) in ints {
            assert_eq!(fmi2SetInteger(c, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        }
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        c
    }
}

/// An initialized instance, freed when dropped.
pub struct Fmu(pub fmi2Component);

impl Fmu {
    /// Instantiate and initialize `kind` for `model` (see [`initialized`]).
    pub fn initialized(name: &CStr, kind: Kind, model: &Path, dir: &Path) -> Fmu {
        Fmu(initialized(name, kind, model, dir))
    }
}

impl Drop for Fmu {
    fn drop(&mut self) {
        unsafe { fmi2FreeInstance(self.0) }
    }
}

/// One Real by value reference (asserts fmi2OK).
pub fn get(f: &Fmu, vr: usize) -> f64 {
    let mut v = [0.0];
    assert_eq!(
        unsafe { fmi2GetReal(f.0, [vr as u32].as_ptr(), 1, v.as_mut_ptr()) },
        0
    );
    v[0]
}

/// The first time derivative of one output (asserts fmi2OK).
pub fn der(f: &Fmu, vr: usize) -> f64 {
    let mut v = [0.0];
    let st = unsafe {
        fmi2GetRealOutputDerivatives(f.0, [vr as u32].as_ptr(), 1, [1].as_ptr(), v.as_mut_ptr())
    };
    assert_eq!(st, 0);
    v[0]
}

/// Set one input and its first time derivative (asserts fmi2OK for both).
pub fn set(f: &Fmu, vr: usize, v: f64, dv: f64) {
    unsafe {
        assert_eq!(fmi2SetReal(f.0, [vr as u32].as_ptr(), 1, [v].as_ptr()), 0);
        let st =
            fmi2SetRealInputDerivatives(f.0, [vr as u32].as_ptr(), 1, [1].as_ptr(), [dv].as_ptr());
        assert_eq!(st, 0);
    }
}

/// The FMI 3.0 API (fmi3FunctionTypes.h of the standard, all three interface types), written
/// out here, not taken from the library; a library may export any subset.
pub const FMI3_API: [&str; 75] = [
    "fmi3GetVersion",
    "fmi3SetDebugLogging",
    "fmi3InstantiateModelExchange",
    "fmi3InstantiateCoSimulation",
    "fmi3InstantiateScheduledExecution",
    "fmi3FreeInstance",
    "fmi3EnterInitializationMode",
    "fmi3ExitInitializationMode",
    "fmi3EnterEventMode",
    "fmi3Terminate",
    "fmi3Reset",
    "fmi3GetFloat32",
    "fmi3GetFloat64",
    "fmi3GetInt8",
    "fmi3GetUInt8",
    "fmi3GetInt16",
    "fmi3GetUInt16",
    "fmi3GetInt32",
    "fmi3GetUInt32",
    "fmi3GetInt64",
    "fmi3GetUInt64",
    "fmi3GetBoolean",
    "fmi3GetString",
    "fmi3GetBinary",
    "fmi3GetClock",
    "fmi3SetFloat32",
    "fmi3SetFloat64",
    "fmi3SetInt8",
    "fmi3SetUInt8",
    "fmi3SetInt16",
    "fmi3SetUInt16",
    "fmi3SetInt32",
    "fmi3SetUInt32",
    "fmi3SetInt64",
    "fmi3SetUInt64",
    "fmi3SetBoolean",
    "fmi3SetString",
    "fmi3SetBinary",
    "fmi3SetClock",
    "fmi3GetNumberOfVariableDependencies",
    "fmi3GetVariableDependencies",
    "fmi3GetFMUState",
    "fmi3SetFMUState",
    "fmi3FreeFMUState",
    "fmi3SerializedFMUStateSize",
    "fmi3SerializeFMUState",
    "fmi3DeserializeFMUState",
    "fmi3GetDirectionalDerivative",
    "fmi3GetAdjointDerivative",
    "fmi3EnterConfigurationMode",
    "fmi3ExitConfigurationMode",
    "fmi3GetIntervalDecimal",
    "fmi3GetIntervalFraction",
    "fmi3GetShiftDecimal",
    "fmi3GetShiftFraction",
    "fmi3SetIntervalDecimal",
    "fmi3SetIntervalFraction",
    "fmi3SetShiftDecimal",
    "fmi3SetShiftFraction",
    "fmi3EvaluateDiscreteStates",
    "fmi3UpdateDiscreteStates",
    "fmi3EnterContinuousTimeMode",
    "fmi3CompletedIntegratorStep",
    "fmi3SetTime",
    "fmi3SetContinuousStates",
    "fmi3GetContinuousStateDerivatives",
    "fmi3GetEventIndicators",
    "fmi3GetContinuousStates",
    "fmi3GetNominalsOfContinuousStates",
    "fmi3GetNumberOfEventIndicators",
    "fmi3GetNumberOfContinuousStates",
    "fmi3EnterStepMode",
    "fmi3GetOutputDerivatives",
    "fmi3DoStep",
    "fmi3ActivateModelPartition",
];
