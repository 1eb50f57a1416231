//! `vocesc simulate MODEL`: one run of the closed loop beside its averaged system, written as CSV
//! trajectories, a JSON summary and a figure (see [`crate::files`]).

use std::path::{Path, PathBuf};

use anyhow::Context;
use clap::ValueEnum;
use vocesc_core::model::IntegratorChoice;
use vocesc_core::{Model, RunOptions};

use crate::cli::failure::Failure;
use crate::files;
use crate::integrator::{self, IntegratorArg};
use crate::summary::Style;

/// Which averaged system `simulate` runs beside the loop.
#[derive(Clone, Copy, ValueEnum)]
pub enum AveragedArg {
    /// Core's exact first-order average, by quadrature over the dither phase (split at the kinks
    /// of f).
    Quadrature,
    /// The same average in closed form, as derived by verify (kinks by asin/√, sin/cos of a
    /// velocity by Bessel functions); integrated with fixed steps where it is only piecewise
    /// smooth.
    Exact,
}

/// Options of `vocesc simulate`.
// The field docs are the --help text: `[..]` and `<..>` there are plain text, not links or HTML.
#[allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]
#[derive(clap::Args)]
pub struct SimulateArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    pub model: PathBuf,
    /// Output directory [default: results/<model file stem>].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// End time in seconds [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    pub t_end: Option<f64>,
    /// Dither frequency ω in rad/s [default: the model's esc.omega].
    #[arg(long, value_name = "W")]
    pub omega: Option<f64>,
    /// Output samples, evenly spaced on [0, t_end] [default: the model's simulation.samples].
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// Integrator of the closed loop [default: the model's simulation.integrator].
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// RK4 steps per dither period [default: smallest with h ≤ 1e-4 s].
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Relative tolerance of dp5/dop853 [default: the model's, else 1e-8].
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of dp5/dop853 [default: the model's, else 1e-10].
    #[arg(long)]
    pub atol: Option<f64>,
    /// The averaged system simulated beside the loop.
    #[arg(long, value_enum, default_value = "quadrature")]
    pub averaged: AveragedArg,
    /// Overlay the lifted trajectory (the average mapped back through the dither flow and the
    /// first near-identity correction, ripple included) on figure.png.
    #[arg(long)]
    pub lifted: bool,
    /// Write the trajectories and summary.json but not figure.png, which takes most of a short
    /// run's time (a figure.png left from an earlier run is removed).
    #[arg(long, conflicts_with = "lifted")]
    pub no_figure: bool,
    /// Print nothing but errors.
    #[arg(long, short, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Also print step counts, control effort, deviation from the average and the Lyapunov
    /// rate (all of them are in summary.json either way).
    #[arg(long, short)]
    pub verbose: bool,
}

/// `results/<model file stem>`, where a run of `model_path` is written unless `--out` says.
pub fn default_out(model_path: &Path) -> PathBuf {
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

/// Run `vocesc simulate`.
pub fn run(a: SimulateArgs) -> Result<(), Failure> {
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
                match crate::figures::lifted_for_figure(&run) {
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
            // Judged once, for summary.json and the printed summary.
            let judged = crate::settle::judge(&run);
            let written = if a.no_figure {
                // A figure of an earlier run would no longer show this one.
                let _ = std::fs::remove_file(out.join(files::RUN_FIGURE));
                files::write_run_data(&run, &judged, &out)?
            } else {
                let written = files::write_run_with(&run, lifted.as_ref(), &judged, &out)?;
                if let Err(e) = &written.figure {
                    eprintln!("warning: no figure: {e}");
                }
                written.files()
            };
            if !a.quiet {
                print!(
                    "{}",
                    crate::summary::simulate_summary(&run, &judged, a.verbose, Style::detect())
                );
                println!("  wrote {}", files::listing(&out, &written));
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

/// A progress bar for one simulation, drawn from another thread once the run has taken more than
/// two seconds (short runs stay quiet); it ends when dropped, at once (a run of 10 ms must not
/// wait out the display's 100 ms tick).
struct ProgressDisplay {
    /// Dropped to stop the display: its thread wakes on the disconnection.
    stop: Option<std::sync::mpsc::Sender<()>>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl ProgressDisplay {
    fn start(progress: vocesc_core::simulate::Progress) -> ProgressDisplay {
        use std::sync::mpsc::RecvTimeoutError;
        let (stop, stopped) = std::sync::mpsc::channel::<()>();
        let thread = std::thread::spawn(move || {
            let start = std::time::Instant::now();
            let mut bar: Option<indicatif::ProgressBar> = None;
            while let Err(RecvTimeoutError::Timeout) =
                stopped.recv_timeout(std::time::Duration::from_millis(100))
            {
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
            stop: Some(stop),
            thread: Some(thread),
        }
    }
}

impl Drop for ProgressDisplay {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}
