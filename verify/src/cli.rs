//! The command line of verify, as a clap argument group: the `verify` binary flattens
//! [`VerifyArgs`] into its parser, and the application can offer the same as `vocesc verify MODEL`.
//!
//! Exit status: 0 when every check passes or fails exactly as the model file's `[verify]` table
//! declares; 1 when a check fails otherwise (a declared failure disappears, a sub-criterion's
//! verdict differs from `failing`, or a declared number leaves its tolerance; each is also printed
//! to stderr with its place in the model file); 2 for bad input (command line, model file,
//! `[verify]` table, unwritable report).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;

use crate::lang::Limits;
use crate::{report, verify_with_progress, Settings};

/// The options of `verify MODEL`.
#[derive(clap::Args, Debug, Clone)]
pub struct VerifyArgs {
    /// The model file (TOML, see models/README.md).
    pub model: PathBuf,
    /// Write the derivation (fields, brackets, averaged system) as a standalone LaTeX document
    /// to this file.
    #[arg(long, value_name = "FILE")]
    pub latex: Option<PathBuf>,
    /// Write the JSON report to this file.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Only derive (no numerical checks); exit 0 unless the input is bad.
    #[arg(long)]
    pub derive_only: bool,
    /// Highest bracket order tried before flagging a series that does not vanish.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=32))]
    pub max_order: u16,
    /// E-graph time limit per simplification, milliseconds (a safety net; the node limit
    /// normally ends saturation first, so output does not depend on machine speed).
    #[arg(long, default_value_t = 100)]
    pub egg_ms: u64,
    /// E-graph node limit per simplification.
    #[arg(long, default_value_t = 3000)]
    pub egg_nodes: usize,
    /// Print only the result line.
    #[arg(long, short, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Print the full report: every bracket with its e-graph statistics, every number and
    /// sub-criterion of every check, the sampled states and the declared expected failures
    /// (the default view shows the averaged system, one line per check and the verdict).
    #[arg(long, short)]
    pub verbose: bool,
}

impl VerifyArgs {
    /// The settings these options ask for.
    pub fn settings(&self) -> Settings {
        Settings {
            max_order: usize::from(self.max_order),
            limits: Limits::default()
                .with_time(Duration::from_millis(self.egg_ms))
                .with_nodes(self.egg_nodes),
            derive_only: self.derive_only,
        }
    }
}

/// Verify, print and write the report; `Ok(true)` when verify should exit 0.
fn run_inner(args: VerifyArgs) -> anyhow::Result<bool> {
    // The stage and the time so far, on stderr while verify works (drawn only on a terminal,
    // and cleared before the report).
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new_spinner()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {elapsed} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    let verified = verify_with_progress(&args.model, &args.settings(), &|stage| {
        bar.set_message(format!("{stage} …"))
    });
    bar.finish_and_clear();
    let v = verified?;
    if args.quiet {
        println!("{}: {}", v.model.file, report::result_line(&v));
    } else if args.verbose {
        print!("{}", report::text(&v));
    } else {
        print!(
            "{}",
            report::short::summary(&v, report::short::Style::detect())
        );
    }
    // What differs from a declared expected failure, located in the model file, also on stderr
    // (so it shows with --quiet).
    for (r, o) in &v.results {
        if let Some(d) = o.description() {
            for part in d.split("; ") {
                eprintln!("verify: {}: {part}", r.id);
            }
        }
    }
    if let Some(path) = &args.latex {
        std::fs::write(path, report::latex::document(&v))
            .with_context(|| format!("cannot write the LaTeX document to {}", path.display()))?;
    }
    if let Some(path) = &args.json {
        let body = serde_json::to_string_pretty(&report::json(&v))?;
        std::fs::write(path, body + "\n")
            .with_context(|| format!("cannot write the JSON report to {}", path.display()))?;
    }
    Ok(args.derive_only || v.ok())
}

/// Run verify with these options, printing the report to stdout and problems to stderr.
/// Exit status 0: every check passes or fails as declared; 1: a check failed; 2: bad input.
pub fn run(args: VerifyArgs) -> ExitCode {
    // Derived expressions can be deeper than parsed ones; tree walks get a large stack.
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || run_inner(args));
    let result = match worker {
        Ok(handle) => handle.join(),
        Err(e) => {
            eprintln!("verify: cannot start: {e}");
            return ExitCode::from(2);
        }
    };
    match result {
        Ok(Ok(true)) => ExitCode::SUCCESS,
        Ok(Ok(false)) => ExitCode::from(1),
        Ok(Err(e)) => {
            eprintln!("verify: {e:#}");
            ExitCode::from(2)
        }
        Err(_) => {
            eprintln!("verify: internal error (panic); please report it");
            ExitCode::from(2)
        }
    }
}
