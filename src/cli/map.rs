//! `vocesc map MODEL [--omega-range LO:HI] [--k-range LO:HI] [--points NxM] [--t-end T]
//! [--tolerance E] [--integrator ...] [--out DIR] [--jobs N] [--shard I/N]` and
//! `vocesc map --merge DIR... --out DIR`.

use std::path::PathBuf;

use anyhow::{bail, Result};
use vocesc_core::model::IntegratorChoice;

use crate::integrator::IntegratorArg;
use crate::map::{self, case::Averaged, onset, Map, Settings};
use crate::sweep::Shard;

/// Options of `vocesc map`.
#[derive(clap::Args)]
#[command(
    long_about = "The validity map of averaging: for every (ω, k) on a log grid of multipliers of \
the model's own ω and k, run the full loop once (as `vocesc simulate` runs it, with the map's \
integrator and horizon) and compare it with each averaged model: the closed form (verify's \
Z + Σ ⟨sin^j⟩/j!·ad^j Z), the exact first-order average (the one `simulate` integrates beside the \
loop) and the lifted trajectory (that average mapped back through the dither and the first \
near-identity correction). The error is |q − q_model| of the loop itself at the output samples, \
per coordinate, its largest value and its value at t_end; beside it the loop's settling time, \
final error and ripple and the status of the loop and of each model (diverged at t = …).\n\n\
Writes DIR/map.csv (one row per case, appended as each finishes: rerun the same command after \
an interruption and only the missing cases run), DIR/map.json (the map's definition; a rerun \
with other arguments into the same folder is refused) and one figure per averaged model, \
DIR/map_closed_form.png, DIR/map_exact.png and DIR/map_lifted.png: the largest error over \
log10 ω× and log10 k×, the model file's point (×1, ×1) ringed, the region where the error is \
below --tolerance outlined in white. Prints, per averaged model, the ω multiplier from which on \
(at k ×1) it describes the loop within the tolerance, and what the loop does there.",
    after_help = "Examples:\n  vocesc map models/mass_spring.toml\n  \
vocesc map models/flapper.toml --t-end 5 --omega-range 0.25:256 --tolerance 0.1\n  \
vocesc map models/flapper.toml --t-end 5 --shard 1/4 --out m1   # one of 4 jobs\n  \
vocesc map --merge m1 m2 m3 m4 --out whole"
)]
pub struct MapArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    #[arg(required_unless_present = "merge")]
    pub model: Option<PathBuf>,
    /// Multipliers of the model's ω, LO:HI, log-spaced [default: the model file's
    /// map.omega_range, else 0.25:256].
    #[arg(long, value_name = "LO:HI")]
    pub omega_range: Option<String>,
    /// Multipliers of the model's k, LO:HI, log-spaced [default: the model file's map.k_range,
    /// else 0.25:4].
    #[arg(long, value_name = "LO:HI")]
    pub k_range: Option<String>,
    /// Points along ω and along k, NxM [default: the model file's map.points, else 16x16].
    #[arg(long, value_name = "NxM")]
    pub points: Option<String>,
    /// End time in seconds of every case [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    pub t_end: Option<f64>,
    /// Largest error (in each coordinate's unit) at which an averaged model counts as
    /// describing the loop; outlined in the figures [default: 0.1].
    #[arg(long, value_name = "E")]
    pub tolerance: Option<f64>,
    /// Integrator of the full loop [default: rk4 with 128 steps per period at every ω, whatever
    /// the model file's simulation.integrator].
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// RK4 steps per dither period [default: 128, one per metric-grid sample].
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Relative tolerance of dp5/dop853 [default: 1e-8, not the model file's].
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of dp5/dop853 [default: 1e-10, not the model file's].
    #[arg(long)]
    pub atol: Option<f64>,
    /// Output directory [default: results/(model file stem)/map].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Run only shard I of N (1-based; the cases whose index is I−1 modulo N), e.g. for a job
    /// array; join the shards' folders with --merge.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Join the map.csv of these shard folders into --out (checks they are shards of one map,
    /// with no case missing or twice), and draw the figures.
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["model", "omega_range", "k_range", "points", "t_end", "integrator", "steps_per_period", "rtol", "atol", "jobs", "shard"])]
    pub merge: Vec<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The map's integrator: its own default ([`map::DEFAULT_STEPS_PER_PERIOD`] RK4 steps per
/// period at every ω, not the model file's), with the flags applied as `vocesc simulate`
/// applies them to a model file's.
fn integrator(a: &MapArgs) -> Result<IntegratorChoice> {
    crate::integrator::Flags {
        integrator: a.integrator,
        steps_per_period: a.steps_per_period,
        rtol: a.rtol,
        atol: a.atol,
    }
    .apply(map::default_integrator())
}

fn statuses(counts: &std::collections::BTreeMap<crate::sweep::case::Status, usize>) -> String {
    counts
        .iter()
        .map(|(s, n)| format!("{n} {}", s.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Run `vocesc map`. Every error is bad input (or a file that cannot be written).
pub fn run(a: MapArgs) -> Result<()> {
    // The messages name their causes already; the error chain would repeat them.
    run_inner(a).map_err(|e| anyhow::anyhow!("{e}"))
}

fn print_report(report: &map::Report, out: &std::path::Path, tolerance: f64, k_points: usize) {
    for f in &report.figures {
        if let Err(e) = f {
            eprintln!("warning: a figure was not drawn: {e}");
        }
    }
    if let Ok(text) = std::fs::read_to_string(out.join(map::TABLE)) {
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap_or_default()
            .split(',')
            .map(String::from)
            .collect();
        let rows: Vec<(usize, String)> = lines
            .filter_map(|l| Some((l.split(',').next()?.parse().ok()?, l.to_string())))
            .collect();
        if rows.len() == report.total && report.total > 0 {
            for m in Averaged::ALL {
                if let Some(o) = onset::onset(m, &header, &rows, k_points, tolerance) {
                    println!("{}: {}", m.name(), o.sentence());
                }
            }
        }
    }
    let mut files = vec![map::TABLE.to_string(), map::DEFINITION.to_string()];
    files.extend(
        report
            .figures
            .iter()
            .filter_map(|f| f.as_ref().ok())
            .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned())),
    );
    let names: Vec<&str> = files.iter().map(String::as_str).collect();
    println!("wrote {}", crate::files::listing(out, &names));
}

fn run_inner(a: MapArgs) -> Result<()> {
    let tolerance = a.tolerance.unwrap_or(map::DEFAULT_TOLERANCE);
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(map::MapError::Tolerance { value: tolerance }.into());
    }
    if !a.merge.is_empty() {
        let Some(out) = &a.out else {
            bail!("--merge needs --out DIR, the folder the whole map is written to");
        };
        let report = map::merge(&a.merge, out, tolerance)?;
        let k_points =
            map::run::axes_of(&crate::sweep::definition::read(&out.join(map::DEFINITION))?)
                .map_or(1, |ax| ax.k.len());
        if !a.quiet {
            println!(
                "merged {} folders: {} cases ({})",
                a.merge.len(),
                report.total,
                statuses(&report.statuses)
            );
            print_report(&report, out, tolerance, k_points);
        }
        return Ok(());
    }
    let Some(model) = &a.model else {
        bail!("give a model file, or --merge DIR...");
    };
    if a.jobs == Some(0) {
        bail!("--jobs 0: give at least 1 worker thread");
    }
    let integrator = integrator(&a)?;
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    // The model's own `[map]` defaults, then the flags.
    let loaded = vocesc_core::Model::load(model).map_err(crate::sweep::SweepError::from)?;
    let mut settings = Settings {
        t_end: a.t_end,
        integrator: Some(integrator),
        shard,
        ..Settings::for_model(&loaded)
    };
    if let Some(r) = &a.omega_range {
        settings.omega_range = map::parse_range("--omega-range", r)?;
    }
    if let Some(r) = &a.k_range {
        settings.k_range = map::parse_range("--k-range", r)?;
    }
    if let Some(p) = &a.points {
        settings.points = map::parse_points(p)?;
    }
    let m = Map::new(model, settings)?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        PathBuf::from("results").join(stem).join("map")
    });
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} cases, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    if !a.quiet {
        eprintln!(
            "mapping {} over ω ×{}…×{} and k ×{}…×{} ({} × {} cases{}), 0 … {} s, {}",
            m.sweep.model.name,
            m.settings.omega_range.0,
            m.settings.omega_range.1,
            m.settings.k_range.0,
            m.settings.k_range.1,
            m.settings.points.0,
            m.settings.points.1,
            m.settings
                .shard
                .map_or(String::new(), |s| format!(", shard {s}")),
            m.t_end(),
            m.integrator_flags().join(" ")
        );
    }
    let report = map::run(&m, &out, a.jobs, tolerance, &|done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    if !a.quiet {
        println!(
            "ran {} of {} cases ({} already in {}): {}",
            report.ran,
            report.total,
            report.already_done,
            map::TABLE,
            statuses(&report.statuses)
        );
        print_report(&report, &out, tolerance, m.settings.points.1);
    }
    Ok(())
}
