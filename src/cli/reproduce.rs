//! `vocesc reproduce [--models DIR] [--out DIR]`: every scenario of a models folder, the paper's
//! claims evaluated on them, and REPORT.md (see [`crate::reproduce`]).

use std::path::PathBuf;

use anyhow::Context;

use crate::cli::failure::Failure;

/// Options of `vocesc reproduce`.
#[derive(clap::Args)]
pub struct ReproduceArgs {
    /// Output directory for REPORT.md and every scenario's files.
    #[arg(long, default_value = "results/reproduce")]
    pub out: PathBuf,
    /// Folder of model files.
    #[arg(long, default_value = "models")]
    pub models: PathBuf,
    /// No progress bar or summary.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run `vocesc reproduce`.
pub fn run(a: ReproduceArgs) -> Result<(), Failure> {
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let report = crate::reproduce::reproduce(&a.models, &a.out, &|done, total, what| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    let path = a.out.join("REPORT.md");
    std::fs::write(&path, crate::reproduce::markdown(&report))
        .with_context(|| format!("cannot write {}", path.display()))?;
    if !a.quiet {
        for c in &report.claims {
            println!("{:>14}  [{}] {}", c.verdict(), c.source, c.text);
        }
        println!(
            "{} scenarios in {:.1} s; wrote {}",
            report.scenarios.len(),
            report.seconds,
            path.display()
        );
    }
    Ok(())
}
