//! The `vocesc` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};

use vocesc::cli::integrator::{self, IntegratorArg};
use vocesc::files;
use vocesc::summary::Style;
use vocesc_core::baseline::Variant;
use vocesc_core::model::IntegratorChoice;
use vocesc_core::{Model, RunOptions};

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

#[derive(Clone, Copy, ValueEnum)]
enum AveragedArg {
    /// Core's exact first-order average, by quadrature over the dither phase (split at the kinks
    /// of f).
    Quadrature,
    /// The same average in closed form, as derived by verify (kinks by asin/√, sin/cos of a
    /// velocity by Bessel functions); integrated with fixed steps where it is only piecewise
    /// smooth.
    Exact,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate the closed loop and its averaged system; write CSV trajectories and a JSON summary.
    Simulate(SimulateArgs),
    /// Run the proposed ESC against the model's [baseline] controller (paper Section III.C).
    Compare(CompareArgs),
    /// Run every scenario in a models folder, evaluate the paper's claims, write REPORT.md.
    Reproduce(ReproduceArgs),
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

#[derive(clap::Args)]
struct ReproduceArgs {
    /// Output directory for REPORT.md and every scenario's files.
    #[arg(long, default_value = "results/reproduce")]
    out: PathBuf,
    /// Folder of model files.
    #[arg(long, default_value = "models")]
    models: PathBuf,
    /// No progress bar or summary.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Clone, Copy, ValueEnum)]
enum VariantArg {
    /// As the paper's text states the baseline.
    Paper,
    /// As the authors' published comparison model implements it.
    Authors,
}

#[derive(clap::Args)]
struct CompareArgs {
    /// Model file with a [baseline] section, e.g. models/compare_pendulum.toml.
    model: PathBuf,
    /// Output directory [default: results/<model file stem>/compare].
    #[arg(long)]
    out: Option<PathBuf>,
    /// End time in seconds [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    t_end: Option<f64>,
    /// Output samples [default: the model's simulation.samples].
    #[arg(long, value_name = "N")]
    samples: Option<usize>,
    /// Baseline variant [default: the model's baseline.variant].
    #[arg(long, value_enum)]
    variant: Option<VariantArg>,
    /// Print nothing but errors.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    model: PathBuf,
    /// Output directory [default: results/<model file stem>].
    #[arg(long)]
    out: Option<PathBuf>,
    /// End time in seconds [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    t_end: Option<f64>,
    /// Dither frequency ω in rad/s [default: the model's esc.omega].
    #[arg(long, value_name = "W")]
    omega: Option<f64>,
    /// Output samples, evenly spaced on [0, t_end] [default: the model's simulation.samples].
    #[arg(long, value_name = "N")]
    samples: Option<usize>,
    /// Integrator of the closed loop [default: the model's simulation.integrator].
    #[arg(long, value_enum)]
    integrator: Option<IntegratorArg>,
    /// RK4 steps per dither period [default: smallest with h ≤ 1e-4 s].
    #[arg(long, value_name = "N")]
    steps_per_period: Option<u64>,
    /// Relative tolerance of dp5/dop853 [default: the model's, else 1e-8].
    #[arg(long)]
    rtol: Option<f64>,
    /// Absolute tolerance of dp5/dop853 [default: the model's, else 1e-10].
    #[arg(long)]
    atol: Option<f64>,
    /// The averaged system simulated beside the loop.
    #[arg(long, value_enum, default_value = "quadrature")]
    averaged: AveragedArg,
    /// Overlay the lifted trajectory (the average mapped back through the dither flow and the
    /// first near-identity correction, ripple included) on figure.png.
    #[arg(long)]
    lifted: bool,
    /// Print nothing but errors.
    #[arg(long, short, conflicts_with = "verbose")]
    quiet: bool,
    /// Also print step counts, control effort, deviation from the average and the Lyapunov
    /// rate (all of them are in summary.json either way).
    #[arg(long, short)]
    verbose: bool,
}

enum Failure {
    BadInput(anyhow::Error),
    RunFailed(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::BadInput(e.into())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        // verify has its own exit statuses (0 ok, 1 a check failed, 2 bad input).
        Command::Verify(args) => return verify::cli::run(args),
        Command::Simulate(args) => simulate(args),
        Command::Compare(args) => compare(args),
        Command::Reproduce(args) => reproduce(args),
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

fn default_out(model_path: &Path) -> PathBuf {
    let stem = model_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    Path::new("results").join(stem)
}

fn run_options(model: &Model, a: &SimulateArgs) -> anyhow::Result<RunOptions> {
    let mut o = RunOptions::from_model(model);
    if let Some(t) = a.t_end {
        o.t_end = t;
    }
    if let Some(w) = a.omega {
        o.omega = w;
    }
    if let Some(n) = a.samples {
        o.samples = n;
    }
    o.integrator = integrator::Flags {
        integrator: a.integrator,
        steps_per_period: a.steps_per_period,
        rtol: a.rtol,
        atol: a.atol,
    }
    .apply(o.integrator)?;
    o.validate()?;
    Ok(o)
}

fn simulate(a: SimulateArgs) -> Result<(), Failure> {
    let model = Model::load(&a.model)?;
    let opts = run_options(&model, &a)?;
    let out = a.out.clone().unwrap_or_else(|| default_out(&a.model));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    if !a.quiet {
        let step = match opts.integrator {
            IntegratorChoice::Rk4 { .. } => format!(
                "RK4, h = {:.4e} s ({} steps per period)",
                opts.rk4_step().unwrap_or(f64::NAN),
                opts.steps_per_period()
            ),
            IntegratorChoice::Dp5 { rtol, atol } => {
                format!("DP5, rtol = {rtol:e}, atol = {atol:e}")
            }
            IntegratorChoice::Dop853 { rtol, atol } => {
                format!("DOP853, rtol = {rtol:e}, atol = {atol:e}")
            }
        };
        eprintln!(
            "simulating {} to t = {} s at ω = {} rad/s, {step} ...",
            model.name, opts.t_end, opts.omega
        );
    }
    let display = (!a.quiet).then(|| ProgressDisplay::start(opts.progress.clone()));
    let result = match a.averaged {
        AveragedArg::Quadrature => vocesc_core::simulate(&model, &opts),
        AveragedArg::Exact => {
            let fields = verify::bracket::Fields::of(&model).map_err(anyhow::Error::from)?;
            let exact = verify::exact::derive(&fields).map_err(anyhow::Error::from)?;
            let mut field = verify::exact::ExactField::new(&model, &exact)
                .map_err(|e| anyhow::anyhow!("the exact average does not compile: {e}"))?;
            vocesc_core::simulate_with(&model, &opts, &mut field)
        }
    };
    drop(display);
    match result {
        Ok(run) => {
            // A figure that cannot be drawn only costs the figure: the data files are the result.
            let lifted = if a.lifted {
                match vocesc::figures::lifted_for_figure(&run) {
                    Ok(l) => {
                        if let Some(how) = &l.fallback {
                            eprintln!("note: {how}");
                        }
                        Some(l.lifted)
                    }
                    Err(e) => {
                        eprintln!("warning: no lifted trajectory: {e}");
                        None
                    }
                }
            } else {
                None
            };
            let written = files::write_run_with(&run, lifted.as_ref(), &out)?;
            if let Err(e) = &written.figure {
                eprintln!("warning: no figure: {e}");
            }
            if !a.quiet {
                print!(
                    "{}",
                    vocesc::summary::simulate_summary(&run, a.verbose, Style::detect())
                );
                println!("  wrote {}", files::listing(&out, &written.files()));
            }
            Ok(())
        }
        Err(failure) => {
            // Keep what was computed: the partial trajectory and a summary saying where it stopped.
            let written = files::write_failure(&failure, &out)?;
            if !a.quiet {
                eprintln!(
                    "wrote the samples computed before the failure to {}",
                    files::listing(&out, &written)
                );
            }
            Err(Failure::RunFailed(anyhow::anyhow!("{failure}")))
        }
    }
}

fn compare(a: CompareArgs) -> Result<(), Failure> {
    let mut model = Model::load(&a.model)?;
    if let (Some(v), Some(spec)) = (a.variant, &model.baseline) {
        model.baseline = Some(spec.with_variant(match v {
            VariantArg::Paper => Variant::Paper,
            VariantArg::Authors => Variant::Authors,
        }));
    }
    let mut opts = RunOptions::from_model(&model);
    if let Some(t) = a.t_end {
        opts.t_end = t;
    }
    if let Some(n) = a.samples {
        opts.samples = n;
    }
    opts.validate()?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&a.model).join("compare"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    if !a.quiet {
        eprintln!(
            "comparing the proposed ESC with {} on {} to t = {} s ...",
            model.baseline.as_ref().map_or("no baseline", |b| b.name()),
            model.name,
            opts.t_end
        );
    }
    let c = match vocesc_core::compare::compare(&model, &opts) {
        Ok(c) => c,
        Err(e @ vocesc_core::Error::Run { .. }) => return Err(Failure::RunFailed(e.into())),
        Err(e) => return Err(Failure::BadInput(e.into())),
    };
    let written = files::write_comparison(&c, &out)?;
    if let Err(e) = &written.figure {
        eprintln!("warning: no comparison.png: {e}");
    }
    if !a.quiet {
        print!("{}", vocesc::summary::compare_summary(&c, Style::detect()));
        println!("  wrote {}", files::listing(&out, &written.files()));
    }
    match &c.baseline.failure {
        Some(f) => Err(Failure::RunFailed(anyhow::anyhow!("{f}"))),
        None => Ok(()),
    }
}

/// A progress bar for one simulation, drawn from another thread once the run has taken more than
/// two seconds (short runs stay quiet); it ends when dropped.
struct ProgressDisplay {
    done: std::sync::Arc<std::sync::atomic::AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ProgressDisplay {
    fn start(progress: vocesc_core::simulate::Progress) -> ProgressDisplay {
        use std::sync::atomic::Ordering;
        let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let flag = done.clone();
        let thread = std::thread::spawn(move || {
            let start = std::time::Instant::now();
            let mut bar: Option<indicatif::ProgressBar> = None;
            while !flag.load(Ordering::Relaxed) {
                std::thread::sleep(std::time::Duration::from_millis(100));
                if start.elapsed() < std::time::Duration::from_secs(2) {
                    continue;
                }
                let b = bar.get_or_insert_with(|| {
                    let b = indicatif::ProgressBar::new(1000).with_elapsed(start.elapsed());
                    b.set_style(
                        indicatif::ProgressStyle::with_template(
                            "{bar:30} {percent:>3}% {elapsed} {msg}",
                        )
                        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                    );
                    b
                });
                let f = progress.fraction();
                b.set_position((f * 1000.0) as u64);
                if f > 0.0 {
                    let eta = start.elapsed().as_secs_f64() * (1.0 - f) / f;
                    b.set_message(format!("(about {eta:.0} s left)"));
                }
            }
            if let Some(b) = bar {
                b.finish_and_clear();
            }
        });
        ProgressDisplay {
            done,
            thread: Some(thread),
        }
    }
}

impl Drop for ProgressDisplay {
    fn drop(&mut self) {
        self.done.store(true, std::sync::atomic::Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn reproduce(a: ReproduceArgs) -> Result<(), Failure> {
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
    let report = vocesc::reproduce::reproduce(&a.models, &a.out, &|done, total, what| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(what.to_string());
    })?;
    bar.finish_and_clear();
    let path = a.out.join("REPORT.md");
    std::fs::write(&path, vocesc::reproduce::markdown(&report))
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
