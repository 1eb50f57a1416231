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
//! without it that test checks nothing and says so loudly on stderr). The name lists are the
//! standards', written out here, not taken from the library.
//!
//! The docs' facts about the exports are checked here too: `docs/fmu.md` lists exactly the
//! exported functions of each version, and `README.md` states their counts.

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

/// The portable build of scripts/build-fmu-library, in its target folder
/// (`$CARGO_TARGET_DIR`, relative to the workspace root, else `target`).
fn portable_library() -> PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let target = match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) if Path::new(&d).is_absolute() => PathBuf::from(d),
        Some(d) => root.join(d),
        None => root.join("target"),
    };
    target.join("x86_64-unknown-linux-gnu/release/libfmu.so")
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
                // Straight to stderr: libtest captures eprintln! of a passing test.
                let note = format!(
                    "\n*** the_packaged_library_runs_on_glibc_2_28_and_exports_only_fmi \
                     CHECKED NOTHING ***\n\
                     VOCESC_FMU_DIR is unset and the portable library {} is missing, so no \
                     library that ships in an FMU was read (the glibc 2.28 limit is unchecked).\n\
                     To check: `bash scripts/build-fmu-library` and run this test again, or \
                     set VOCESC_FMU_DIR to a folder of .fmu files (scripts/test-fmu, which CI \
                     runs, does: VOCESC_FMU_DIR=$target/fmu-hosts cargo test -p fmu --test \
                     exports).\n",
                    lib.display()
                );
                let _ = std::io::Write::write_all(&mut std::io::stderr(), note.as_bytes());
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
    let libraries = packaged_libraries(dir.path());
    println!("{} packaged libraries to check", libraries.len());
    for (fmu, lib) in libraries {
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

/// The docs' claims about the exports that do not hold for `exported` (the library's names):
/// in `fmu_md` (docs/fmu.md) the sections `### FMI 2.0 (N)` and `### FMI 3.0 (N)`, whose
/// bullets `- what (k): `name`, ...` together list exactly that version's exported functions,
/// with N and each k the counts, and whose bullet starting `fmi3Error` lists exactly the
/// `unsupported!` table of `unsupported_rs`; in `readme` every "N FMI 2.0 functions" and
/// "N FMI 3.0 functions" (at least one of each) with N the exported count.
fn docs_problems(
    exported: &BTreeSet<String>,
    fmu_md: &str,
    readme: &str,
    unsupported_rs: &str,
) -> Vec<String> {
    let mut problems = Vec::new();
    for (version, prefix) in [("2.0", "fmi2"), ("3.0", "fmi3")] {
        let want: BTreeSet<&str> = exported
            .iter()
            .map(String::as_str)
            .filter(|n| n.starts_with(prefix))
            .collect();
        let heading = format!("### FMI {version} (");
        let Some(start) = fmu_md.find(&heading) else {
            problems.push(format!("docs/fmu.md has no `{heading}N)` section"));
            continue;
        };
        let section = &fmu_md[start..];
        let end = section[1..].find("\n#").map_or(section.len(), |e| e + 1);
        let mut lines = section[..end].lines();
        let stated = lines.next().and_then(|h| {
            h.strip_prefix(&heading)?
                .strip_suffix(')')?
                .parse::<usize>()
                .ok()
        });
        if stated != Some(want.len()) {
            problems.push(format!(
                "docs/fmu.md: `{heading}` states {stated:?}, the library exports {} {prefix} \
                 functions",
                want.len()
            ));
        }
        let mut listed = BTreeSet::new();
        let mut refused_listed = false;
        for line in lines.filter_map(|l| l.strip_prefix("- ")) {
            let Some((label, names)) = line.split_once("): ") else {
                problems.push(format!("docs/fmu.md: bullet without `(count): `: {line}"));
                continue;
            };
            let names: Vec<&str> = names.split(", ").map(|n| n.trim_matches('`')).collect();
            let count = label
                .rsplit_once('(')
                .and_then(|(_, k)| k.parse::<usize>().ok());
            if count != Some(names.len()) {
                problems.push(format!(
                    "docs/fmu.md: `{label})` states {count:?} but lists {} names",
                    names.len()
                ));
            }
            if label.starts_with("fmi3Error") {
                refused_listed = true;
                let table = unsupported_table(unsupported_rs);
                let got: BTreeSet<&str> = names.iter().copied().collect();
                if got != table {
                    problems.push(format!(
                        "docs/fmu.md: the fmi3Error list differs from the unsupported! table: \
                         only in the docs {:?}, only in the table {:?}",
                        got.difference(&table).collect::<Vec<_>>(),
                        table.difference(&got).collect::<Vec<_>>()
                    ));
                }
            }
            for n in names {
                if !listed.insert(n) {
                    problems.push(format!("docs/fmu.md lists `{n}` twice"));
                }
            }
        }
        if prefix == "fmi3" && !refused_listed {
            problems.push("docs/fmu.md: no `- fmi3Error ...` list of the refused functions".into());
        }
        for n in want.difference(&listed) {
            problems.push(format!(
                "docs/fmu.md does not list `{n}`, which the library exports"
            ));
        }
        for n in listed.difference(&want) {
            problems.push(format!(
                "docs/fmu.md lists `{n}`, which the library does not export"
            ));
        }
        let phrase = format!(" FMI {version} functions");
        let counts: Vec<Option<usize>> = readme
            .match_indices(&phrase)
            .map(|(at, _)| readme[..at].split_whitespace().last()?.parse().ok())
            .collect();
        if counts.is_empty() {
            problems.push(format!("README.md never says \"N{phrase}\""));
        }
        for c in counts.into_iter().filter(|&c| c != Some(want.len())) {
            problems.push(format!(
                "README.md says {c:?}{phrase}, the library exports {}",
                want.len()
            ));
        }
    }
    problems
}

/// The names in the `unsupported! { ... }` table: each entry's first identifier.
fn unsupported_table(source: &str) -> BTreeSet<&str> {
    let Some(at) = source.find("unsupported! {") else {
        return BTreeSet::new();
    };
    source[at..]
        .lines()
        .skip(1)
        .take_while(|l| *l != "}")
        .filter_map(|l| {
            let l = l.strip_prefix("    ")?;
            let end = l
                .find(|c: char| !c.is_ascii_alphanumeric())
                .unwrap_or(l.len());
            l.starts_with("fmi3").then(|| &l[..end])
        })
        .collect()
}

fn repo_file(path: &str) -> String {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn the_docs_list_exactly_the_exported_functions() {
    let lib = library();
    assert!(lib.exists(), "{} not built", lib.display());
    let got = exported(&lib);
    let problems = docs_problems(
        &got,
        &repo_file("../docs/fmu.md"),
        &repo_file("README.md"),
        &repo_file("src/fmi3/unsupported.rs"),
    );
    println!("docs checked against {} exported functions", got.len());
    assert!(problems.is_empty(), "{problems:#?}");
}

/// The check above fails when the docs drift: a name missing from a list, a wrong count, a
/// refused function listed as implemented.
#[test]
fn the_docs_check_notices_drift() {
    let exported: BTreeSet<String> = ["fmi2A", "fmi2B", "fmi3C", "fmi3D"]
        .map(String::from)
        .into();
    let table = "unsupported! {\n    fmi3D: fmi3DTYPE = WHY;\n}\n";
    let md = "### FMI 2.0 (2)\n\n- all (2): `fmi2A`, `fmi2B`\n\n### FMI 3.0 (2)\n\n\
              - implemented (1): `fmi3C`\n- fmi3Error (1): `fmi3D`\n\n## next\n";
    let readme = "exports 2 FMI 2.0 functions and 2 FMI 3.0 functions";
    assert_eq!(
        docs_problems(&exported, md, readme, table),
        Vec::<String>::new()
    );
    let drifted = [
        md.replace(", `fmi2B`", ""),
        md.replace("### FMI 3.0 (2)", "### FMI 3.0 (3)"),
        md.replace(
            "(1): `fmi3C`\n- fmi3Error (1): `fmi3D`",
            "(2): `fmi3C`, `fmi3D`",
        ),
        md.replace("`fmi3C`", "`fmi3C`, `fmi3E`"),
    ];
    for bad in &drifted {
        assert!(
            !docs_problems(&exported, bad, readme, table).is_empty(),
            "not noticed:\n{bad}"
        );
    }
    let stale = "exports only the 1 FMI 2.0 functions";
    assert!(!docs_problems(&exported, md, stale, table).is_empty());
}
