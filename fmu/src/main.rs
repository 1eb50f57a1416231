//! `fmu MODEL.toml [--out DIR]`: build `<stem>_esc.fmu`, `<stem>_plant.fmu` and `<stem>.ssp`.
//! `--reference FILE` also writes the in-process reference (core's `vocesc_core::simulate`): the
//! period means of each coordinate and of û on the T/128 metric grid, for the host tests.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::Parser;

#[derive(Parser)]
#[command(
    about = "Build the ESC and plant FMUs (FMI 2.0 co-simulation) and the SSP of a model file"
)]
struct Args {
    /// The model file.
    model: PathBuf,
    /// Output directory.
    #[arg(long, default_value = "target/fmu")]
    out: PathBuf,
    /// The shared library to package (default: libfmu.so next to this executable).
    #[arg(long)]
    library: Option<PathBuf>,
    /// Also write the in-process reference period means (CSV: t, one column per coordinate, u_hat).
    #[arg(long)]
    reference: Option<PathBuf>,
}

fn main() -> Result<()> {
    let args = Args::parse();
    let library = match args.library {
        Some(l) => l,
        None => {
            let exe = std::env::current_exe().context("cannot locate this executable")?;
            let dir = exe.parent().context("executable has no directory")?;
            let cand = [dir.join("libfmu.so"), dir.join("../libfmu.so")];
            match cand.iter().find(|p| p.is_file()) {
                Some(p) => p.clone(),
                None => bail!(
                    "libfmu.so not found next to {} (build with `cargo build --release -p fmu`, or pass --library)",
                    exe.display()
                ),
            }
        }
    };
    let built = fmu::package::build(&args.model, &library, &args.out)?;
    for p in [&built.esc, &built.plant, &built.ssp] {
        println!("wrote {}", p.display());
    }
    if let Some(path) = args.reference {
        write_reference(&args.model, &path)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

fn write_reference(model: &std::path::Path, path: &std::path::Path) -> Result<()> {
    let model = vocesc_core::Model::load(model)?;
    let run = vocesc_core::simulate(&model, &vocesc_core::RunOptions::from_model(&model))
        .map_err(|f| anyhow::anyhow!("{f}"))?;
    // State columns: q (0..n), q_dot (n..2n), u_hat (2n).
    let n = model.n();
    let cols: Vec<Vec<(f64, f64)>> = (0..n)
        .chain([2 * n])
        .map(|i| vocesc_core::metrics::period_means(&run.full.fine, i))
        .collect();
    let mut s = String::from("t");
    for q in &model.coordinates {
        s.push_str(&format!(",{q}"));
    }
    s.push_str(",u_hat");
    s.push('\n');
    for k in 0..cols[0].len() {
        s.push_str(&format!("{:?}", cols[0][k].0));
        for c in &cols {
            s.push_str(&format!(",{:?}", c[k].1));
        }
        s.push('\n');
    }
    std::fs::write(path, s).with_context(|| path.display().to_string())?;
    Ok(())
}
