//! `vocesc orbit MODEL [--omega W] [--k K] [--continue omega=LO:HI]`.

use std::path::PathBuf;

use anyhow::Context;
use vocesc_core::orbit::{
    continue_orbit, find_orbit, warm_up, Continuation, MapError, Orbit, OrbitError, Parameter,
    PeriodMap, Settings,
};
use vocesc_core::Model;

use crate::orbit::{self as report, with_parameter, Prediction};

/// What `vocesc orbit --help` says before the options.
pub const LONG_ABOUT: &str =
    "The loop's exact periodic steady state. The closed loop is periodic in t with the dither's \
period T = 2π/ω, so its steady state is a fixed point of the period map P (one period integrated \
from dither phase 0, DOP853). Damped Newton solves P(x) = x, with DP from the variational \
equations (central differences of P where f has a sign of the state); a cyclic coordinate (neither \
f nor J depends on its position) is left out and its drift per period reported. Printed: the \
residual, each coordinate's mean and ripple over the orbit beside averaging's predictions, the \
Floquet multipliers (eigenvalues of DP), the stability in words and the decay rate −ln max|μ| / T. \
Written: DIR/orbit.csv (one dense period) and DIR/orbit.json (docs/orbit.md).\n\n\
Newton starts from the loop run from the model's initial state for --warm-up seconds, then from \
averaging's equilibrium.\n\n\
--continue omega=LO:HI follows the orbit from HI down to LO (k=LO:HI: from LO up), by \
natural-parameter steps and pseudo-arclength where they fail, and stops at a fold or where a \
multiplier crosses the unit circle, naming it (fold, period doubling, Neimark–Sacker). Written: \
DIR/continuation.csv, continuation.json and continuation.png (mean offset, ripple and max|μ| \
against the parameter, averaging's predictions overlaid).\n\n\
Exit status: 0 an orbit was found (and followed); 1 none was found (the best residual and iterate \
are printed) or the loop diverged within a period (at what time is printed); 2 bad input.";

/// Options of `vocesc orbit`.
#[derive(clap::Args)]
#[command(
    long_about = LONG_ABOUT,
    after_help = "Examples:\n  vocesc orbit models/mass_spring.toml\n  \
vocesc orbit models/flapper.toml --omega 80\n  \
vocesc orbit models/mass_spring.toml --continue omega=12.5:200"
)]
pub struct OrbitArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    pub model: PathBuf,
    /// Dither frequency in rad/s [default: the model's esc.omega].
    #[arg(long, value_name = "W")]
    pub omega: Option<f64>,
    /// Learning rate [default: the model's esc.k].
    #[arg(long, value_name = "K")]
    pub k: Option<f64>,
    /// Follow the orbit in omega or k over LO:HI (omega from HI down, k from LO up).
    #[arg(long = "continue", value_name = "PARAM=LO:HI")]
    pub continuation: Option<String>,
    /// Orbits along the continuation, geometrically spaced, both ends included.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub points: usize,
    /// Start the continuation at this value of the parameter and follow it both ways to LO and
    /// HI [default: HI for omega, LO for k].
    #[arg(long, value_name = "P")]
    pub from: Option<f64>,
    /// Wall-clock budget in seconds, of each Newton solve and of the continuation; past it the
    /// solve or the branch ends, said so.
    #[arg(long, default_value_t = 60.0, value_name = "S")]
    pub budget: f64,
    /// Seconds of the loop run from the model's initial state for Newton's first guess
    /// [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    pub warm_up: Option<f64>,
    /// DOP853 relative tolerance of the period map.
    #[arg(long, default_value_t = 1e-11)]
    pub rtol: f64,
    /// DOP853 absolute tolerance of the period map.
    #[arg(long, default_value_t = 1e-13)]
    pub atol: f64,
    /// Output directory [default: results/STEM/orbit, STEM the model file stem].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print nothing but errors and the reason for exit status 1.
    #[arg(long, short)]
    pub quiet: bool,
}

/// How `vocesc orbit` ended, for the exit status.
pub enum OrbitFailure {
    /// Bad input or a file that cannot be written (exit 2).
    BadInput(anyhow::Error),
    /// No orbit was found, or the loop diverged within a period (exit 1).
    NotFound(String),
}

impl<E: Into<anyhow::Error>> From<E> for OrbitFailure {
    fn from(e: E) -> Self {
        OrbitFailure::BadInput(e.into())
    }
}

/// Parse `omega=LO:HI` or `k=LO:HI`.
fn parse_range(text: &str) -> anyhow::Result<(Parameter, f64, f64)> {
    let (name, range) = text
        .split_once('=')
        .with_context(|| format!("--continue {text}: expected PARAM=LO:HI, e.g. omega=10:200"))?;
    let parameter = match name.trim() {
        "omega" | "w" => Parameter::Omega,
        "k" => Parameter::K,
        other => anyhow::bail!("--continue {text}: unknown parameter {other:?} (omega or k)"),
    };
    let (lo, hi) = range
        .split_once(':')
        .with_context(|| format!("--continue {text}: expected LO:HI after '='"))?;
    let parse = |s: &str| -> anyhow::Result<f64> {
        s.trim()
            .parse::<f64>()
            .with_context(|| format!("--continue {text}: {s:?} is not a number"))
    };
    let (lo, hi) = (parse(lo)?, parse(hi)?);
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo) {
        anyhow::bail!("--continue {text}: need 0 < LO < HI");
    }
    Ok((parameter, lo, hi))
}

/// Find the orbit of `model`: Newton from the warm-up's end, then from averaging's equilibrium.
pub fn solve(
    model: &Model,
    settings: &Settings,
    warm_up_seconds: f64,
    prediction: &Prediction,
) -> Result<(Orbit, PeriodMap), OrbitFailure> {
    let mut map = PeriodMap::new(model, settings.options())?;
    let periods = (warm_up_seconds / map.period()).ceil().clamp(1.0, 1e7) as usize;
    let mut guesses: Vec<(&str, Vec<f64>)> = Vec::new();
    let mut diverged: Option<String> = None;
    match warm_up(&mut map, model, periods) {
        Ok(x) => guesses.push(("the loop's state after the warm-up", x)),
        Err(e) => diverged = Some(format!("the warm-up from the initial state: {e}")),
    }
    if prediction.equilibrium.iter().all(|v| v.is_finite()) {
        let mut x = prediction.equilibrium.clone();
        for (i, c) in map.cyclic().iter().enumerate() {
            if *c {
                x[i] = 0.0;
            }
        }
        guesses.push(("averaging's equilibrium", x));
    }
    let mut failures = Vec::new();
    for (what, guess) in &guesses {
        match find_orbit(&mut map, guess, settings) {
            Ok(orbit) => return Ok((orbit, map)),
            Err(OrbitError::NotFound(nf)) => failures.push(format!(
                "from {what}: {} (best residual {:.3e} after {} iterations, at {})",
                nf.reason,
                nf.best_residual,
                nf.iterations,
                state_text(model, &nf.best_iterate)
            )),
            Err(OrbitError::Map(MapError::Diverged { start, source })) => failures.push(format!(
                "from {what}: the loop diverged within one period ({source}) started at {}",
                state_text(model, &start)
            )),
            Err(OrbitError::Map(e)) => return Err(OrbitFailure::BadInput(e.into())),
        }
    }
    if let Some(d) = diverged {
        failures.insert(0, d);
    }
    if failures.is_empty() {
        failures.push(
            "no starting guess: the warm-up diverged and averaging has no equilibrium".into(),
        );
    }
    Err(OrbitFailure::NotFound(format!(
        "{}: no periodic orbit found at ω = {}, k = {}:\n  {}",
        model.name,
        model.gains.omega.value,
        model.gains.k.value,
        failures.join("\n  ")
    )))
}

fn state_text(model: &Model, x: &[f64]) -> String {
    model
        .state_names()
        .iter()
        .zip(x)
        .map(|(n, v)| format!("{n} = {v:.6e}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Check a condition on the options (exit 2 when it fails).
fn ensure(ok: bool, why: String) -> Result<(), OrbitFailure> {
    if ok {
        Ok(())
    } else {
        Err(OrbitFailure::BadInput(anyhow::anyhow!(why)))
    }
}

/// Run `vocesc orbit`.
pub fn run(a: OrbitArgs) -> Result<(), OrbitFailure> {
    let mut model = Model::load(&a.model)?;
    if let Some(w) = a.omega {
        ensure(
            w.is_finite() && w > 0.0,
            format!("--omega {w}: must be positive"),
        )?;
        model = with_parameter(&model, Parameter::Omega, w);
    }
    if let Some(k) = a.k {
        ensure(k.is_finite(), format!("--k {k}: must be finite"))?;
        model = with_parameter(&model, Parameter::K, k);
    }
    ensure(
        a.rtol > 0.0 && a.atol > 0.0 && a.rtol.is_finite() && a.atol.is_finite(),
        "--rtol and --atol must be positive".into(),
    )?;
    ensure(
        a.budget.is_finite() && a.budget > 0.0,
        format!("--budget {}: must be positive", a.budget),
    )?;
    let settings = Settings {
        rtol: a.rtol,
        atol: a.atol,
        max_seconds: a.budget,
        ..Settings::default()
    };
    let warm = a.warm_up.unwrap_or(model.simulation.t_end);
    ensure(
        warm.is_finite() && warm >= 0.0,
        format!("--warm-up {warm}: must be ≥ 0"),
    )?;
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = a
            .model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        PathBuf::from("results").join(stem).join("orbit")
    });
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    match &a.continuation {
        None => single(&a, &model, &settings, warm, &out),
        Some(text) => {
            let range = parse_range(text)?;
            branch(&a, &model, &settings, warm, &out, range)
        }
    }
}

fn single(
    a: &OrbitArgs,
    model: &Model,
    settings: &Settings,
    warm: f64,
    out: &std::path::Path,
) -> Result<(), OrbitFailure> {
    let prediction = Prediction::of(model);
    let (orbit, _) = solve(model, settings, warm, &prediction)?;
    report::write_csv(model, &orbit, &out.join("orbit.csv"))?;
    let json = report::orbit_json(model, &orbit, &prediction);
    std::fs::write(out.join("orbit.json"), serde_json::to_string_pretty(&json)?)
        .with_context(|| format!("cannot write {}", out.join("orbit.json").display()))?;
    if !a.quiet {
        print!("{}", report::summary(model, &orbit, &prediction));
        println!("\nwrote {}/orbit.csv, orbit.json", out.display());
    }
    Ok(())
}

fn branch(
    a: &OrbitArgs,
    model: &Model,
    settings: &Settings,
    warm: f64,
    out: &std::path::Path,
    (parameter, lo, hi): (Parameter, f64, f64),
) -> Result<(), OrbitFailure> {
    let from = a.from.unwrap_or(match parameter {
        Parameter::Omega => hi,
        Parameter::K => lo,
    });
    ensure(
        from.is_finite() && from >= lo && from <= hi,
        format!("--from {from}: must lie in the range {lo}:{hi}"),
    )?;
    let towards: Vec<f64> = [lo, hi].into_iter().filter(|t| *t != from).collect();
    let start_model = with_parameter(model, parameter, from);
    let start_prediction = Prediction::of(&start_model);
    let (orbit, mut map) = solve(&start_model, settings, warm, &start_prediction)?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(a.points as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} orbits, {elapsed} elapsed, {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    // The points are shared out over the directions by their span in ln p.
    let span: f64 = towards.iter().map(|t| (t / from).ln().abs()).sum();
    let mut branches = Vec::new();
    let mut done_before = 0;
    for &to in &towards {
        let share = ((t_share(to, from, span) * a.points as f64).round() as usize).max(2);
        let spec = Continuation {
            parameter,
            to,
            points: share,
            max_seconds: a.budget / towards.len() as f64,
        };
        let b = continue_orbit(
            &mut map,
            orbit.clone(),
            &spec,
            settings,
            &mut |done, _, value| {
                bar.set_position((done_before + done) as u64);
                bar.set_message(format!("{} = {value:.6}", parameter.name()));
            },
        );
        done_before += b.points.len();
        branches.push((to, b));
    }
    bar.finish_and_clear();
    let traced = report::Traced::join(branches);
    let branch = &traced.branch;
    let predictions: Vec<Prediction> = branch
        .points
        .iter()
        .map(|b| Prediction::of(&with_parameter(model, parameter, b.value)))
        .collect();
    report::write_branch_csv(model, branch, &predictions, &out.join("continuation.csv"))?;
    let json = report::branch_json(model, &traced, &predictions);
    std::fs::write(
        out.join("continuation.json"),
        serde_json::to_string_pretty(&json)?,
    )
    .with_context(|| format!("cannot write {}", out.join("continuation.json").display()))?;
    report::branch_figure(model, &traced, &predictions, &out.join("continuation.png"))?;
    if !a.quiet {
        print!("{}", report::branch_table(model, &traced, &predictions));
        println!(
            "\nwrote {}/continuation.csv, continuation.json, continuation.png",
            out.display()
        );
    }
    Ok(())
}

/// The fraction of the points for the direction toward `to`.
fn t_share(to: f64, from: f64, span: f64) -> f64 {
    if span > 0.0 {
        (to / from).ln().abs() / span
    } else {
        1.0
    }
}
