//! `cargo run -p fmu -- MODEL.toml [--out DIR] [--cross-check DIR] [--library PATH]`: the
//! packager without the application. Builds `<stem>_esc.fmu`, `<stem>_plant.fmu` and
//! `<stem>.ssp` into `--out` (default `target/fmu`) and, with `--cross-check DIR`, the FMI
//! cross-check entries (`fmu::crosscheck`). The same library functions as `vocesc fmu`; the
//! arguments are read by hand so that this crate depends on neither clap nor anyhow.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

const USAGE: &str =
    "usage: fmu MODEL.toml [--out DIR] [--cross-check DIR [--cross-check-t-end SECONDS]] [--library PATH]\n\
     \n\
     --out DIR          where the two FMUs and the SSP go (default target/fmu)\n\
     --cross-check DIR  also write the FMI cross-check layout under DIR\n\
     --cross-check-t-end SECONDS\n\
     \x20                  its end time (default: the model's t_end)\n\
     --library PATH     the shared library to package (default: libfmu.so next to this\n\
     \x20                  executable; ship the glibc 2.28 build of scripts/build-fmu-library)";

/// The command line, read.
struct Args {
    model: PathBuf,
    out: PathBuf,
    cross_check: Option<PathBuf>,
    library: Option<PathBuf>,
    cross_check_t_end: Option<f64>,
}

fn parse(mut args: impl Iterator<Item = String>) -> Result<Args, String> {
    let mut model = None;
    let mut out = PathBuf::from("target/fmu");
    let mut cross_check = None;
    let mut library = None;
    let mut cross_check_t_end = None;
    while let Some(a) = args.next() {
        let mut value = |flag: &str| {
            args.next()
                .map(PathBuf::from)
                .ok_or_else(|| format!("{flag} needs a value"))
        };
        match a.as_str() {
            "-h" | "--help" => return Err(String::new()),
            "--out" => out = value("--out")?,
            "--cross-check" => cross_check = Some(value("--cross-check")?),
            "--library" => library = Some(value("--library")?),
            "--cross-check-t-end" => {
                let v = value("--cross-check-t-end")?;
                let v = v.to_string_lossy();
                cross_check_t_end = Some(
                    v.parse::<f64>()
                        .map_err(|e| format!("--cross-check-t-end `{v}`: {e}"))?,
                );
            }
            s if s.starts_with('-') => return Err(format!("unknown option `{s}`")),
            s if model.is_none() => model = Some(PathBuf::from(s)),
            s => return Err(format!("unexpected argument `{s}` (one model file only)")),
        }
    }
    Ok(Args {
        model: model.ok_or("no model file given")?,
        out,
        cross_check,
        library,
        cross_check_t_end,
    })
}

/// libfmu.so next to this executable, or one folder up (for `deps/`).
fn default_library() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this executable: {e}"))?;
    let dir = exe.parent().unwrap_or(Path::new("."));
    [dir.join("libfmu.so"), dir.join("../libfmu.so")]
        .into_iter()
        .find(|p| p.is_file())
        .ok_or_else(|| {
            format!(
                "libfmu.so not found next to {} (build with `cargo build -p fmu`, or pass --library)",
                exe.display()
            )
        })
}

fn run(args: Args) -> Result<(), String> {
    let library = match args.library {
        Some(l) => l,
        None => default_library()?,
    };
    let built = fmu::package::build(&args.model, &library, &args.out).map_err(|e| e.to_string())?;
    for p in [&built.esc, &built.plant, &built.ssp] {
        println!("wrote {}", p.display());
    }
    if let Some(dir) = args.cross_check {
        let cc =
            fmu::crosscheck::write_cross_check(&args.model, &library, &dir, args.cross_check_t_end)
                .map_err(|e| e.to_string())?;
        for p in [&cc.esc, &cc.plant] {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let args = match parse(std::env::args().skip(1)) {
        Ok(a) => a,
        Err(e) if e.is_empty() => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("fmu: {e}\n\n{USAGE}");
            return ExitCode::from(2);
        }
    };
    match run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu: {e}");
            ExitCode::FAILURE
        }
    }
}
