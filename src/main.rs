//! The `vocesc` command line: parse the arguments, run the subcommand (`vocesc::cli`), exit with
//! its status.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use vocesc::cli::failure::Failure;

/// Exit status for a run that failed (divergence, step-size underflow).
const EXIT_RUN_FAILED: u8 = 1;
/// Exit status for bad input (model file, options).
const EXIT_BAD_INPUT: u8 = 2;

#[derive(Parser)]
#[command(
    name = "vocesc",
    version,
    about = "Single-dither extremum-seeking control of mechanical systems (Elgohary & Eisa 2025)",
    long_about = "Simulate the single-dither extremum-seeking loop of Elgohary & Eisa (IEEE CSL 2025)\n\
                  on a plant written as a model file, beside its VOC-averaged system.\n\n\
                  Exit status: 0 ok, 1 the run failed (e.g. diverged), 2 bad input."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate the closed loop and its averaged system; write CSV trajectories and a JSON summary.
    Simulate(vocesc::cli::simulate::SimulateArgs),
    /// Run the proposed ESC against the model's [baseline] controller (paper Section III.C).
    Compare(vocesc::cli::compare::CompareArgs),
    /// Run every scenario in a models folder, evaluate the paper's claims, write REPORT.md.
    Reproduce(vocesc::cli::reproduce::ReproduceArgs),
    /// Derive the Lie brackets and the closed-form averaged system, and check them (as `verify`).
    Verify(verify::cli::VerifyArgs),
    /// Sweep gains, parameters or initial values: one simulate run per case on all cores, into a
    /// resumable sweep.csv and a heatmap per metric.
    Sweep(vocesc::cli::sweep::SweepArgs),
    /// The validity map: the full loop against each averaged model over multipliers of ω and k,
    /// with settling, final error and ripple; map.csv (resumable) and a PNG per model.
    Map(vocesc::cli::map::MapArgs),
    /// Propose gains that meet a settling time (ripple, peak force), from the averaged system,
    /// confirmed by full-loop runs; writes <stem>_tuned.toml.
    #[command(long_about = vocesc::cli::tune::LONG_ABOUT)]
    Tune(vocesc::cli::tune::TuneArgs),
    /// The loop's exact periodic steady state: shooting, Floquet multipliers, continuation in ω or
    /// k; orbit.csv, orbit.json (continuation.csv and a figure).
    #[command(long_about = vocesc::cli::orbit::LONG_ABOUT)]
    Orbit(vocesc::cli::orbit::OrbitArgs),
    /// Build the ESC and plant FMUs (FMI 2.0 co-simulation) and the SSP of a model file.
    Fmu(vocesc::cli::fmu::FmuArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        // verify has its own exit statuses (0 ok, 1 a check failed, 2 bad input).
        Command::Verify(args) => return verify::cli::run(args),
        Command::Simulate(args) => vocesc::cli::simulate::run(args),
        Command::Compare(args) => vocesc::cli::compare::run(args),
        Command::Reproduce(args) => vocesc::cli::reproduce::run(args),
        Command::Fmu(args) => vocesc::cli::fmu::run(args).map_err(Failure::from),
        Command::Sweep(args) => vocesc::cli::sweep::run(args).map_err(Failure::from),
        Command::Map(args) => vocesc::cli::map::run(args).map_err(Failure::from),
        Command::Orbit(args) => vocesc::cli::orbit::run(args).map_err(|e| match e {
            vocesc::cli::orbit::OrbitFailure::BadInput(e) => Failure::BadInput(e),
            vocesc::cli::orbit::OrbitFailure::NotFound(why) => {
                Failure::RunFailed(anyhow::anyhow!(why))
            }
        }),
        Command::Tune(args) => vocesc::cli::tune::run(args).map_err(|e| match e {
            vocesc::cli::tune::TuneError::BadInput(e) => Failure::BadInput(e),
            vocesc::cli::tune::TuneError::NotMet(why) => Failure::RunFailed(anyhow::anyhow!(why)),
        }),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::BadInput(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
        Err(Failure::RunFailed(e)) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_RUN_FAILED)
        }
    }
}
