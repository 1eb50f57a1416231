//! The shared library exports exactly the FMI 2.0 co-simulation functions: the dynamic symbol
//! table (`nm -D --defined-only`) of the cdylib built with this test holds no other name.
//! The list is the standard's (FMI 2.0, sections 2.1 and 4.2: the common functions and those
//! of co-simulation), written out here, not taken from the library.

use std::collections::BTreeSet;
use std::path::PathBuf;
use std::process::Command;

const FMI2_CS: [&str; 34] = [
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
];

/// The cdylib built for this test: `libfmu.so` beside the test binary in `deps/` (the copy
/// one level up is `cargo build`'s and may be older).
fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().join("libfmu.so")
}

/// Defined dynamic symbols of `lib` (text, data, anything with an address).
pub fn exported(lib: &std::path::Path) -> BTreeSet<String> {
    let out = Command::new("nm")
        .args(["-D", "--defined-only"])
        .arg(lib)
        .output()
        .expect("nm (binutils) must be installed to read the dynamic symbol table");
    assert!(out.status.success(), "nm failed on {}", lib.display());
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2).map(str::to_owned))
        .collect()
}

#[test]
fn only_the_fmi2_functions_are_exported() {
    let lib = library();
    assert!(lib.exists(), "{} not built", lib.display());
    let got = exported(&lib);
    let want: BTreeSet<String> = FMI2_CS.iter().map(|s| s.to_string()).collect();
    let extra: Vec<&String> = got.difference(&want).collect();
    let missing: Vec<&String> = want.difference(&got).collect();
    println!("{}: {} exported symbols", lib.display(), got.len());
    assert!(
        extra.is_empty() && missing.is_empty(),
        "extra exports {extra:?}, missing {missing:?}"
    );
}
