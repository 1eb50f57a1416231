//! `verify`: derive the Lie brackets and the closed-form averaged system of a model file with an
//! e-graph, and check them numerically (issue 4).
//!
//! Exit status: 0 when every check passes or fails exactly as the model file's `[verify]` table
//! declares; 1 when a check fails otherwise (or a declared failure disappears or moves past its
//! bound); 2 for bad input (command line, model file, `[verify]` table, unwritable report).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context as _;
use clap::Parser;

use verify::lang::Limits;
use verify::{report, verify, Settings};

/// Derive ad_Ŷ^j Z (paper eq. 3, bracket convention ad_Y Z = (∂Z/∂x)Y − (∂Y/∂x)Z) and the
/// closed-form VOC-averaged system of a model file, then check them numerically.
///
/// Checks: 1 symbolic vs numerical brackets; 2 closed form vs the exact (quadrature) average;
/// 3 full loop vs closed-form average at ω, 2ω, 4ω (Corollary 1); 4 equilibrium, eigenvalues and
/// decay rate; 5 assumptions A2 and A3. Expected failures are declared in the model file under
/// `[verify.expect.<check>]` (see the crate docs). Exit status 0: all checks pass or fail as
/// declared; 1: a check failed; 2: bad input.
#[derive(Parser, Debug)]
#[command(name = "verify", version)]
struct Cli {
    /// The model file (TOML, see models/README.md).
    model: PathBuf,
    /// Also print the brackets and the averaged system as LaTeX.
    #[arg(long)]
    latex: bool,
    /// Write the JSON report to this file.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Only derive (no numerical checks); exit 0 unless the input is bad.
    #[arg(long)]
    derive_only: bool,
    /// Highest bracket order tried before flagging a series that does not vanish.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=32))]
    max_order: u16,
    /// E-graph time limit per simplification, milliseconds (a safety net; the node limit
    /// normally ends saturation first, so output does not depend on machine speed).
    #[arg(long, default_value_t = 100)]
    egg_ms: u64,
    /// E-graph node limit per simplification.
    #[arg(long, default_value_t = 3000)]
    egg_nodes: usize,
    /// Print only the result line.
    #[arg(long, short)]
    quiet: bool,
}

fn run(cli: Cli) -> anyhow::Result<bool> {
    let settings = Settings {
        max_order: usize::from(cli.max_order),
        limits: Limits::default()
            .with_time(Duration::from_millis(cli.egg_ms))
            .with_nodes(cli.egg_nodes),
        derive_only: cli.derive_only,
    };
    let v = verify(&cli.model, &settings)?;
    let text = report::text(&v);
    if cli.quiet {
        if let Some(last) = text.lines().last() {
            println!("{}: {}", v.model.file, last.trim());
        }
    } else {
        print!("{text}");
    }
    if cli.latex {
        print!("{}", report::latex_text(&v.derivation));
    }
    if let Some(path) = &cli.json {
        let body = serde_json::to_string_pretty(&report::json(&v))?;
        std::fs::write(path, body + "\n")
            .with_context(|| format!("cannot write the JSON report to {}", path.display()))?;
    }
    Ok(cli.derive_only || v.ok())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Derived expressions can be deeper than parsed ones; tree walks get a large stack.
    let worker = std::thread::Builder::new()
        .stack_size(256 << 20)
        .spawn(move || run(cli));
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
