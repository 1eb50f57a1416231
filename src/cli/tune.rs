//! `vocesc tune MODEL --settle T [--ripple R] [--max-force U] [--vary NAME=lo:hi ...]`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context;

use crate::tune::{self, sig, Measured, Outcome, Prediction, Targets, Tuner};

/// What `vocesc tune --help` says before the options.
pub const LONG_ABOUT: &str = "Propose ESC gains that meet the targets. Every candidate on a log grid over the \
allowed ranges is first judged on the averaged system alone: the linearization at its equilibrium \
(slowest eigenvalue), the averaged system's settling time into the loop's 5% band, the lifted \
trajectory's ripple (≈ 2|a|/ω), a peak force, and the validity indicators of first-order averaging \
(largest < 1 required). Where those indicators say averaging does not hold (largest ≥ 1), the \
candidate is judged by the loop's exact periodic orbit instead (as `vocesc orbit` finds it, from a \
short warm-up run): it must be stable (Floquet multipliers inside the unit circle) with its mean \
within the settling band of the target, its settling time is estimated from the Floquet decay \
rate (the time the slowest mode takes to bring the period mean into the band), and its ripple and \
peak force are the orbit's. Which judge was used is printed for the proposal, and the full-loop \
run of an orbit-judged candidate is held to the settling rule with the orbit's decay rate. The \
candidates predicted to meet every target with a 10% margin that lie \
nearest the model file's gains are then run as full loops (as `vocesc simulate` runs a model file); \
the first that meets the targets, measured, is the proposal. It is printed with the predicted and \
measured values side by side and written as DIR/<stem>_tuned.toml: the model file's text with the \
changed gains and a comment saying how it was made. Every candidate predicted, with its judge \
and verdict, is written to DIR/<stem>_candidates.csv (also when nothing meets the targets).\n\n\
Tuned by default: k, omega and every a[i], each within ×1/10…×10 of the model file's value. \
--vary NAME=lo:hi replaces a default range or adds a gain of [esc] (c[i]); NAME=value fixes it.\n\n\
Exit status: 0 a proposal was written; 1 no gains in the ranges meet the targets (which target \
failed and by how much is printed); 2 bad input.";

/// Options of `vocesc tune`.
#[derive(clap::Args)]
#[command(
    long_about = LONG_ABOUT,
    after_help = "Examples:\n  vocesc tune models/mass_spring.toml --settle 7\n  \
vocesc tune models/mass_spring.toml --settle 7 --ripple 0.01 --vary omega=50:200\n  \
vocesc tune models/mass_spring.toml --settle 7 --vary a=0.3 --max-force 250   # tune k and omega only"
)]
pub struct TuneArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    pub model: PathBuf,
    /// Settling time target in seconds: the period mean stays within 5% of the initial distance
    /// from the minimizer from then on.
    #[arg(long, value_name = "T")]
    pub settle: f64,
    /// Largest peak-to-peak ripple of every coordinate over the last dither period.
    #[arg(long, value_name = "R")]
    pub ripple: Option<f64>,
    /// Largest |u_i| = |c_i·û + a_i·ω·cos ωt| over the run.
    #[arg(long, value_name = "U")]
    pub max_force: Option<f64>,
    /// A gain and its allowed range, NAME=lo:hi (log-searched), or NAME=value to fix it;
    /// repeat for more.
    #[arg(long, value_name = "NAME=lo:hi")]
    pub vary: Vec<String>,
    /// Output directory for STEM_tuned.toml [default: results/STEM, STEM the model file stem].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print nothing but errors and the reason for exit status 1.
    #[arg(long, short)]
    pub quiet: bool,
}

/// How `vocesc tune` ended, for the exit status.
pub enum TuneError {
    /// Bad input or a file that cannot be written (exit 2).
    BadInput(anyhow::Error),
    /// Nothing in the ranges meets the targets (exit 1).
    NotMet(String),
}

impl<E: Into<anyhow::Error>> From<E> for TuneError {
    fn from(e: E) -> Self {
        TuneError::BadInput(e.into())
    }
}

fn command_line(a: &TuneArgs) -> String {
    let mut s = format!("vocesc tune {} --settle {}", a.model.display(), a.settle);
    if let Some(r) = a.ripple {
        let _ = write!(s, " --ripple {r}");
    }
    if let Some(u) = a.max_force {
        let _ = write!(s, " --max-force {u}");
    }
    for v in &a.vary {
        let _ = write!(s, " --vary {v}");
    }
    s
}

fn settle_text(t: Option<f64>) -> String {
    t.map_or("not settled".into(), |t| format!("{t:.3} s"))
}

/// The side-by-side table of a proposal.
pub fn table(tuner: &Tuner, p: &Prediction, m: &Measured) -> String {
    let mut out = String::new();
    let t = &tuner.targets;
    let _ = writeln!(
        out,
        "  {:<14} {:>14} {:>14} {:>14}",
        "", "target", "predicted", "measured"
    );
    let _ = writeln!(
        out,
        "  {:<14} {:>14} {:>14} {:>14}",
        "settling",
        format!("≤ {} s", t.settle),
        settle_text(p.settle),
        settle_text(m.settle)
    );
    let _ = writeln!(
        out,
        "  {:<14} {:>14} {:>14} {:>14}",
        "ripple",
        t.ripple.map_or("-".into(), |r| format!("≤ {}", sig(r))),
        sig(p.ripple),
        sig(m.ripple)
    );
    let _ = writeln!(
        out,
        "  {:<14} {:>14} {:>14} {:>14}",
        "peak force",
        t.max_force.map_or("-".into(), |u| format!("≤ {}", sig(u))),
        sig(p.force),
        sig(m.force)
    );
    let _ = writeln!(out, "  {}", p.judge.words(p.validity));
    if let Some(o) = &p.orbit {
        let _ = writeln!(out, "  {}", o.words());
    }
    let _ = writeln!(
        out,
        "  slowest averaged eigenvalue {:.4}{:+.4}i (slowest mode alone: {:.3} s); largest \
         validity indicator {:.3}",
        p.slowest.re, p.slowest.im, p.linear_settle, p.validity
    );
    out
}

/// One row per predicted candidate: its gains, which system judged it, and the verdict.
pub fn candidates_csv(tuner: &Tuner, candidates: &[Prediction]) -> String {
    let mut out = String::from("case");
    for k in &tuner.knobs {
        let _ = write!(out, ",{}", k.name);
    }
    out.push_str(
        ",judge,largest_validity_indicator,averaged_slowest_re,orbit_stability,orbit_offset,\
         orbit_band,orbit_decay_rate,orbit_max_multiplier,predicted_settle,predicted_ripple,\
         predicted_force,admissible,meets_targets\n",
    );
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:e}")
        } else {
            String::new()
        }
    };
    for p in candidates {
        let _ = write!(out, "{}", p.case);
        for v in &p.values {
            let _ = write!(out, ",{v:?}");
        }
        let judge = match p.judge {
            tune::Judge::Averaged => "averaged",
            tune::Judge::Orbit => "orbit",
        };
        let (stability, offset, band, rate, mu) = match &p.orbit {
            None => (String::new(), f64::NAN, f64::NAN, f64::NAN, f64::NAN),
            Some(o) => (
                o.stability
                    .as_ref()
                    .map_or("not_found", |s| match s {
                        vocesc_core::orbit::Stability::Stable => "stable",
                        vocesc_core::orbit::Stability::Unstable => "unstable",
                        vocesc_core::orbit::Stability::Undetermined => "undetermined",
                    })
                    .to_string(),
                o.offset,
                o.band,
                o.decay_rate,
                o.max_multiplier,
            ),
        };
        let _ = writeln!(
            out,
            ",{judge},{},{},{stability},{},{},{},{},{},{},{},{},{}",
            num(p.validity),
            num(p.slowest.re),
            num(offset),
            num(band),
            num(rate),
            num(mu),
            p.settle.map_or(String::new(), num),
            num(p.ripple),
            num(p.force),
            tune::admissible(p),
            tuner.predicted_ok(p)
        );
    }
    out
}

/// Run `vocesc tune`.
pub fn run(a: TuneArgs) -> Result<(), TuneError> {
    let started = std::time::Instant::now();
    let targets = Targets {
        settle: a.settle,
        ripple: a.ripple,
        max_force: a.max_force,
    };
    let tuner = Tuner::new(&a.model, &a.vary, targets).map_err(|e| anyhow::anyhow!("{e}"))?;
    let total = tuner.sweep.cases();
    if !a.quiet {
        let ranges: Vec<String> = tuner
            .knobs
            .iter()
            .map(|k| {
                if k.lo == k.hi {
                    format!("{} = {}", k.name, sig(k.lo))
                } else {
                    format!(
                        "{} in [{}, {}] (file: {})",
                        k.name,
                        sig(k.lo),
                        sig(k.hi),
                        sig(k.own)
                    )
                }
            })
            .collect();
        eprintln!(
            "tuning {}: {}; {total} candidates on the averaged system (or on the exact periodic \
             orbit where averaging does not hold), then up to {} full-loop runs ...",
            tuner.sweep.model.name,
            ranges.join(", "),
            tune::CONFIRM
        );
    }
    let bar = (!a.quiet).then(|| {
        let b = indicatif::ProgressBar::new(total as u64);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {pos}/{len} candidates {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    });
    let progress = |done: usize, total: usize| {
        if let Some(b) = &bar {
            b.set_position(done as u64);
            if done == total {
                b.set_message("");
                b.finish_and_clear();
                eprintln!("confirming by full-loop runs ...");
            }
        }
    };
    let (outcome, unpredicted) = tuner.search_within(&progress, tune::PREDICTION_SECONDS);
    let (judged, by_orbit) = (outcome.judged(), outcome.by_orbit());
    let stem = a
        .model
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| std::path::Path::new("results").join(&stem));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let csv = out.join(format!("{stem}_candidates.csv"));
    std::fs::write(&csv, candidates_csv(&tuner, outcome.candidates()))
        .with_context(|| format!("cannot write {}", csv.display()))?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    if unpredicted > 0 {
        eprintln!(
            "tune: {unpredicted} of {} candidates were not predicted within the budget ({} s of \
             predictions, nearest the file's gains first: the averaged system or the exact \
             orbits are costly to evaluate here, or the machine is busy); the result covers \
             the others",
            tuner.sweep.cases(),
            tune::PREDICTION_SECONDS
        );
    }
    match outcome {
        Outcome::Found {
            prediction,
            measured,
            tried,
            ..
        } => {
            let path = out.join(format!("{stem}_tuned.toml"));
            let text = tuner.tuned_text(&prediction, &measured, &command_line(&a))?;
            std::fs::write(&path, text)
                .with_context(|| format!("cannot write {}", path.display()))?;
            if !a.quiet {
                println!(
                    "{}: proposal {}",
                    tuner.sweep.model.name,
                    tuner.describe(&prediction.values)
                );
                print!("{}", table(&tuner, &prediction, &measured));
                if !tried.is_empty() {
                    println!(
                        "  ({} other candidate(s) run as full loops; {} met the targets)",
                        tried.len(),
                        tried.iter().filter(|(_, m)| tuner.measured_ok(m)).count()
                    );
                    for (p, m) in &tried {
                        println!(
                            "    {}: {}; measured settling {}",
                            tuner.describe(&p.values),
                            p.judge.words(p.validity),
                            settle_text(m.settle)
                        );
                    }
                }
                if by_orbit > 0 {
                    println!(
                        "  {by_orbit} of {judged} candidates judged by the exact periodic orbit \
                         (averaging does not hold there), {} by the averaged system",
                        judged - by_orbit
                    );
                }
                println!(
                    "  wrote {} (and every candidate's verdict, with its judge, to {}) in {:.1} s",
                    path.display(),
                    csv.display(),
                    started.elapsed().as_secs_f64()
                );
            }
            Ok(())
        }
        Outcome::NotMet {
            shortfalls,
            tried,
            admissible,
            unstable,
            by_orbit,
            orbit_unstable,
            orbit_off_target,
            ..
        } => {
            let mut why = String::new();
            let _ = write!(
                why,
                "no gains in the ranges meet the targets ({admissible} of the {judged} \
                 candidates predicted admissible; {} judged by the averaged system, {unstable} of them unstable or \
                 without an isolated equilibrium; {by_orbit} judged by the exact periodic orbit \
                 (averaging does not hold there), {orbit_unstable} of them without a stable \
                 orbit, {orbit_off_target} with a stable orbit whose mean is outside the \
                 settling band",
                judged - by_orbit
            );
            if !tried.is_empty() {
                let _ = write!(
                    why,
                    "; {} predicted to meet them failed in the full loop",
                    tried.len()
                );
            }
            why.push(')');
            let _ = write!(
                why,
                "\n  every candidate's judge and verdict: {}",
                csv.display()
            );
            let cyclic: Vec<&str> = tune::linear::cyclic(&tuner.sweep.model)
                .into_iter()
                .zip(&tuner.sweep.model.coordinates)
                .filter(|(c, _)| *c)
                .map(|(_, q)| q.as_str())
                .collect();
            if !cyclic.is_empty() && unstable > 0 && by_orbit < judged {
                let _ = write!(
                    why,
                    "\n  {} cyclic (f and J do not depend on its position): left out of the \
                     equilibrium, which may drift in it at a constant velocity; the averaged \
                     system has no such relative equilibrium, or an unstable one, at {unstable} \
                     of the candidates",
                    cyclic.join(", ")
                );
            }
            for s in &shortfalls {
                let source = if s.measured { "measured" } else { "predicted" };
                if !s.best.is_finite() {
                    let _ = write!(
                        why,
                        "\n  {}: target {} not reached by any candidate that meets the other \
                         targets",
                        s.target,
                        sig(s.wanted)
                    );
                } else if !s.measured && s.best <= s.wanted && s.best > tune::MARGIN * s.wanted {
                    let _ = write!(
                        why,
                        "\n  {}: target {}, best {source} {} at {} — inside the target but not by \
                         the {:.0}% margin a prediction needs",
                        s.target,
                        sig(s.wanted),
                        sig(s.best),
                        tuner.describe(&s.at),
                        100.0 * (1.0 - tune::MARGIN)
                    );
                } else if s.measured || s.best > tune::MARGIN * s.wanted {
                    let _ = write!(
                        why,
                        "\n  {}: target {}, best {source} {} at {} — {} over ({:.0}%)",
                        s.target,
                        sig(s.wanted),
                        sig(s.best),
                        tuner.describe(&s.at),
                        sig(s.best - s.wanted),
                        100.0 * (s.best - s.wanted) / s.wanted
                    );
                } else {
                    let _ = write!(
                        why,
                        "\n  {}: met on its own ({source} {} at {}), but not together with the \
                         other targets",
                        s.target,
                        sig(s.best),
                        tuner.describe(&s.at)
                    );
                }
            }
            Err(TuneError::NotMet(why))
        }
    }
}
