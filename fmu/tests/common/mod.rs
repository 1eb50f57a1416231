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
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), 0);
        assert_eq!(fmi2EnterInitializationMode(c), 0);
        assert_eq!(fmi2ExitInitializationMode(c), 0);
        c
    }
}
