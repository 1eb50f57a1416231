//! What the shared library asks of and offers to the system, read from its ELF dynamic
//! tables with `readelf` (binutils):
//!
//! - it exports only FMI functions: every defined dynamic symbol is one of the standard's
//!   function names (FMI 2.0 sections 2.1 and 4.2, the common and co-simulation functions;
//!   FMI 3.0 section 2.3, every `fmi3` function), all of FMI 2.0 co-simulation's are there,
//!   and nothing else (no `callback_log` of fmi-sys, no Rust runtime symbol);
//! - the library shipped in the FMUs runs on glibc 2.28 (RHEL 8, Ubuntu 20.04): every
//!   `GLIBC_x.y` version it needs is at most 2.28.
//!
//! The first is checked on the cdylib built with this test. The second on the library inside
//! the packaged FMUs: those in `VOCESC_FMU_DIR` (scripts/test-fmu sets it; there must be at
//! least one), else FMUs packaged here from the portable build
//! (`target/x86_64-unknown-linux-gnu/release/libfmu.so`, made by scripts/build-fmu-library;
//! without it that test says so and checks nothing). The name lists are the standards',
//! written out here, not taken from the library.

mod common;

use std::collections::BTreeSet;
use std::io::Read;
use std::path::{Path, PathBuf};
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

/// The newest glibc the shipped library may need (RHEL 8 and Ubuntu 20.04 have 2.28).
const GLIBC_MAX: [u32; 2] = [2, 28];

/// The portable build of scripts/build-fmu-library.
fn portable_library() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/x86_64-unknown-linux-gnu/release/libfmu.so")
}

/// The cdylib built for this test: `libfmu.so` beside the test binary in `deps/` (the copy
/// one level up is `cargo build`'s and may be older).
fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    exe.parent().unwrap().join("libfmu.so")
}

/// `readelf` with `args` on `lib`, its standard output.
fn readelf(args: &[&str], lib: &Path) -> String {
    let out = Command::new("readelf")
        .args(args)
        .arg(lib)
        .output()
        .expect("readelf (binutils) must be installed to read the dynamic tables");
    assert!(
        out.status.success(),
        "readelf {args:?} failed on {}: {}",
        lib.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// One row of `readelf --dyn-syms -W`: `Num: Value Size Type Bind Vis Ndx Name`.
struct DynSym {
    bind: String,
    ndx: String,
    name: String,
}

fn dyn_syms(lib: &Path) -> Vec<DynSym> {
    readelf(&["--dyn-syms", "-W"], lib)
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            // Rows start with "N:"; the name may be absent (the null symbol).
            (f.len() >= 8 && f[0].ends_with(':') && f[0][..f[0].len() - 1].parse::<u32>().is_ok())
                .then(|| DynSym {
                    bind: f[4].to_owned(),
                    ndx: f[6].to_owned(),
                    // "memcpy@GLIBC_2.14 (3)": the name before the version.
                    name: f[7].split('@').next().unwrap_or("").to_owned(),
                })
        })
        .collect()
}

/// Names the library defines and makes visible to the dynamic linker.
fn exported(lib: &Path) -> BTreeSet<String> {
    dyn_syms(lib)
        .into_iter()
        .filter(|s| s.ndx != "UND" && s.bind != "LOCAL" && !s.name.is_empty())
        .map(|s| s.name)
        .collect()
}

/// The `GLIBC_x.y[.z]` versions of the version-needs section (`.gnu.version_r`), as numbers.
fn glibc_versions_needed(lib: &Path) -> BTreeSet<Vec<u32>> {
    readelf(&["-V", "-W"], lib)
        .lines()
        .filter_map(|l| {
            let name = l.split("Name: ").nth(1)?.split_whitespace().next()?;
            parse_glibc(name)
        })
        .collect()
}

/// `GLIBC_2.2.5` -> [2, 2, 5]; other version names -> None.
fn parse_glibc(name: &str) -> Option<Vec<u32>> {
    let v = name.strip_prefix("GLIBC_")?;
    v.split('.').map(|p| p.parse().ok()).collect()
}

/// Problems of `lib`'s exports: names that are no FMI function, FMI 2.0 co-simulation
/// functions that are missing.
fn export_problems(lib: &Path) -> Vec<String> {
    let got = exported(lib);
    let allowed: BTreeSet<&str> = FMI2_CS
        .iter()
        .chain(common::FMI3_API.iter())
        .copied()
        .collect();
    let mut problems: Vec<String> = got
        .iter()
        .filter(|n| !allowed.contains(n.as_str()))
        .map(|n| format!("exports `{n}`, not an FMI function"))
        .collect();
    for f in FMI2_CS {
        if !got.contains(f) {
            problems.push(format!("does not export `{f}`"));
        }
    }
    problems
}

#[test]
fn glibc_versions_compare_numerically() {
    assert_eq!(parse_glibc("GLIBC_2.2.5"), Some(vec![2, 2, 5]));
    assert_eq!(parse_glibc("GCC_3.0"), None);
    assert_eq!(parse_glibc("GLIBC_PRIVATE"), None);
    // 2.3.4 < 2.28 < 2.29 as numbers (as strings "2.3.4" > "2.28").
    assert!(parse_glibc("GLIBC_2.3.4").unwrap().as_slice() <= GLIBC_MAX.as_slice());
    assert!(parse_glibc("GLIBC_2.28").unwrap().as_slice() <= GLIBC_MAX.as_slice());
    assert!(parse_glibc("GLIBC_2.29").unwrap().as_slice() > GLIBC_MAX.as_slice());
    assert!(parse_glibc("GLIBC_2.34").unwrap().as_slice() > GLIBC_MAX.as_slice());
}

#[test]
fn only_fmi_functions_are_exported() {
    let lib = library();
    assert!(lib.exists(), "{} not built", lib.display());
    let problems = export_problems(&lib);
    println!(
        "{}: {} exported symbols",
        lib.display(),
        exported(&lib).len()
    );
    assert!(problems.is_empty(), "{}: {problems:#?}", lib.display());
}

/// The library inside each FMU to check: (FMU path, unpacked library path).
fn packaged_libraries(scratch: &Path) -> Vec<(PathBuf, PathBuf)> {
    let fmus: Vec<PathBuf> = match std::env::var_os("VOCESC_FMU_DIR") {
        Some(dir) => {
            let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
                .unwrap_or_else(|e| panic!("VOCESC_FMU_DIR {dir:?}: {e}"))
                .map(|e| e.unwrap().path())
                .filter(|p| p.extension().is_some_and(|x| x == "fmu"))
                .collect();
            v.sort();
            assert!(!v.is_empty(), "VOCESC_FMU_DIR {dir:?} holds no .fmu");
            v
        }
        None => {
            let lib = portable_library();
            if !lib.is_file() {
                println!(
                    "not checked: {} missing (scripts/build-fmu-library builds it; \
                     scripts/test-fmu checks the FMUs it packages)",
                    lib.display()
                );
                return Vec::new();
            }
            let built = fmu::package::build(&common::model("mass_spring"), &lib, scratch)
                .expect("package mass_spring");
            vec![built.esc, built.plant]
        }
    };
    fmus.into_iter()
        .enumerate()
        .map(|(i, fmu)| {
            let file = std::fs::File::open(&fmu).unwrap();
            let mut zip = zip::ZipArchive::new(file).unwrap();
            let name = (0..zip.len())
                .map(|k| zip.by_index(k).unwrap().name().to_owned())
                // FMI 2.0 names the platform linux64, FMI 3.0 x86_64-linux.
                .find(|n| {
                    (n.starts_with("binaries/linux64/") || n.starts_with("binaries/x86_64-linux/"))
                        && n.ends_with(".so")
                })
                .unwrap_or_else(|| panic!("{}: no Linux x86-64 binary", fmu.display()));
            let mut bytes = Vec::new();
            zip.by_name(&name).unwrap().read_to_end(&mut bytes).unwrap();
            let out = scratch.join(format!("lib{i}.so"));
            std::fs::write(&out, bytes).unwrap();
            (fmu, out)
        })
        .collect()
}

#[test]
fn the_packaged_library_runs_on_glibc_2_28_and_exports_only_fmi() {
    let dir = common::scratch("vocesc exports ");
    for (fmu, lib) in packaged_libraries(dir.path()) {
        let needed = glibc_versions_needed(&lib);
        assert!(
            !needed.is_empty(),
            "{}: no GLIBC version read",
            fmu.display()
        );
        let newest = needed.iter().max().unwrap();
        println!("{}: newest GLIBC needed {newest:?}", fmu.display());
        let too_new: Vec<&Vec<u32>> = needed
            .iter()
            .filter(|v| v.as_slice() > GLIBC_MAX.as_slice())
            .collect();
        assert!(
            too_new.is_empty(),
            "{} needs glibc {too_new:?}, newer than 2.28",
            fmu.display()
        );
        let problems = export_problems(&lib);
        assert!(problems.is_empty(), "{}: {problems:#?}", fmu.display());
    }
}
