//! `vocesc fmu MODEL.toml [--out DIR] [--fmi 2|3]`: build `<stem>_esc.fmu`, `<stem>_plant.fmu` and
//! `<stem>.ssp`. `--reference FILE` also writes the in-process reference (core's
//! `vocesc_core::simulate`): the period means of each coordinate and of û on the T/128 metric
//! grid, for the host tests. `--cross-check DIR` also writes the FMI cross-check entries
//! (`fmu::crosscheck`).

use std::path::PathBuf;

use anyhow::{bail, Context, Result};

/// Options of `vocesc fmu`.
#[derive(clap::Args)]
pub struct FmuArgs {
    /// The model file.
    pub model: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "target/fmu")]
    pub out: PathBuf,
    /// The shared library to package (default: libfmu.so next to this executable, built for
    /// this machine's glibc). FMUs to ship: `--library
    /// target/x86_64-unknown-linux-gnu/release/libfmu.so`, the glibc 2.28 build of
    /// scripts/build-fmu-library.
    #[arg(long)]
    pub library: Option<PathBuf>,
    /// FMI version of the FMUs: 2 (FMI 2.0 co-simulation) or 3 (FMI 3.0 co-simulation).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(2..=3))]
    pub fmi: u8,
    /// Also write the in-process reference period means (CSV: t, one column per coordinate, u_hat).
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Also write both FMUs with their reference files in the FMI cross-check layout under
    /// DIR: `fmus/2.0/cs/linux64/vocesc/VERSION/MODEL/` with `MODEL.fmu`, `MODEL_in.csv`,
    /// `MODEL_ref.csv` (from the in-process run), `MODEL_ref.opt` and `ReadMe.md`.
    #[arg(long, value_name = "DIR")]
    pub cross_check: Option<PathBuf>,
    /// End time of the cross-check entries (default: the model's t_end).
    #[arg(long, value_name = "SECONDS", requires = "cross_check")]
    pub cross_check_t_end: Option<f64>,
}

/// libfmu.so next to the running executable (target/release/libfmu.so for
/// target/release/vocesc), or one folder up (for executables in deps/ or examples/).
fn default_library() -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot locate this executable")?;
    let dir = exe.parent().context("executable has no directory")?;
    let cand = [dir.join("libfmu.so"), dir.join("../libfmu.so")];
    match cand.iter().find(|p| p.is_file()) {
        Some(p) => Ok(p.clone()),
        None => bail!(
            "libfmu.so not found next to {} (build with `cargo build --release -p fmu`, or pass --library)",
            exe.display()
        ),
    }
}

/// Run `vocesc fmu`.
pub fn run(args: FmuArgs) -> Result<()> {
    let library = match args.library {
        Some(l) => l,
        None => default_library()?,
    };
    let fmi = match args.fmi {
        3 => fmu::package::FmiVersion::V3,
        _ => fmu::package::FmiVersion::V2,
    };
    let built = fmu::package::build_for(fmi, &args.model, &library, &args.out)?;
    for p in [&built.esc, &built.plant, &built.ssp] {
        println!("wrote {}", p.display());
    }
    if let Some(path) = args.reference {
        fmu::package::write_reference(&args.model, &path)?;
        println!("wrote {}", path.display());
    }
    if let Some(dir) = args.cross_check {
        let cc = fmu::crosscheck::write_cross_check(
            &args.model,
            &library,
            &dir,
            args.cross_check_t_end,
        )?;
        for p in [&cc.esc, &cc.plant] {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
