//! The flappers' exact periodic orbits in REPORT.md: what `vocesc orbit` finds at the paper's
//! gains, how each stable orbit continues in ω, and the sentence that answers whether they
//! explain the height seeking first-order averaging cannot.

use std::fmt::Write as _;
use std::path::Path;

use vocesc_core::orbit::{
    continue_orbit, find_orbit, warm_up, BranchEnd, Continuation, Orbit, Parameter, PeriodMap,
    Settings, Stability,
};
use vocesc_core::Model;

use crate::orbit::{Prediction, Traced};

/// The scenarios that get the section.
pub const MODELS: [&str; 2] = ["flapper", "flapper_authors"];
/// Warm-ups for Newton's guesses, in multiples of the model's horizon (25 s).
const WARM_UPS: [f64; 2] = [1.0, 40.0];
/// Continuation over ω × 1/4 … × 4, this many orbits each way.
const POINTS: usize = 33;
/// Wall-clock budget per direction (s).
const BUDGET: f64 = 20.0;
/// Orbits whose mean z differ by less than this are the same orbit.
const SAME: f64 = 1e-6;

/// One orbit found at the paper's gains.
#[derive(Clone, Debug)]
pub struct Found {
    /// Newton's guess, in words.
    pub from: String,
    /// The orbit.
    pub orbit: Orbit,
    /// For a stable orbit, its branch over ω × 1/4 … × 4.
    pub branch: Option<Traced>,
}

/// The section's numbers for one flapper model.
#[derive(Clone, Debug)]
pub struct Orbits {
    /// The scenario (file stem).
    pub stem: String,
    /// The model.
    pub model: Model,
    /// Distinct orbits found.
    pub found: Vec<Found>,
    /// Averaging's predictions at the paper's gains.
    pub prediction: Prediction,
    /// Wall time (s).
    pub seconds: f64,
}

/// Find the orbits of `model_file` at its gains and continue the stable ones.
pub fn run(model_file: &Path, stem: &str) -> Result<Orbits, String> {
    let start = std::time::Instant::now();
    let model = Model::load(model_file).map_err(|e| e.to_string())?;
    let settings = Settings::default();
    let mut map = PeriodMap::new(&model, settings.options()).map_err(|e| e.to_string())?;
    let prediction = Prediction::of(&model);
    let mut guesses = Vec::new();
    for m in WARM_UPS {
        let t = m * model.simulation.t_end;
        let periods = (t / map.period()).ceil() as usize;
        if let Ok(x) = warm_up(&mut map, &model, periods) {
            guesses.push((format!("the loop at t = {t} s"), x));
        }
    }
    if prediction.equilibrium.iter().all(|v| v.is_finite()) {
        guesses.push((
            "averaging's equilibrium".into(),
            prediction.equilibrium.clone(),
        ));
    }
    let mut found: Vec<Found> = Vec::new();
    for (from, guess) in guesses {
        let Ok(orbit) = find_orbit(&mut map, &guess, &settings) else {
            continue;
        };
        if found
            .iter()
            .any(|f| (f.orbit.mean[0] - orbit.mean[0]).abs() < SAME)
        {
            continue;
        }
        found.push(Found {
            from,
            orbit,
            branch: None,
        });
    }
    let omega = model.gains.omega.value;
    for f in found
        .iter_mut()
        .filter(|f| f.orbit.stability == Stability::Stable)
    {
        let mut branches = Vec::new();
        for to in [omega / 4.0, omega * 4.0] {
            let spec = Continuation {
                parameter: Parameter::Omega,
                to,
                points: POINTS,
                max_seconds: BUDGET,
            };
            let b = continue_orbit(
                &mut map,
                f.orbit.clone(),
                &spec,
                &settings,
                &mut |_, _, _| {},
            );
            branches.push((to, b));
        }
        f.branch = Some(Traced::join(branches));
    }
    Ok(Orbits {
        stem: stem.into(),
        model,
        found,
        prediction,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn g(v: f64) -> String {
    if !v.is_finite() {
        "—".into()
    } else if v == 0.0 || (1e-3..1e4).contains(&v.abs()) {
        format!("{v:.5}")
    } else {
        format!("{v:.3e}")
    }
}

/// Where along ω a stable orbit's branch stays stable, and how it ends each way.
fn range_words(t: &Traced) -> String {
    let stable: Vec<f64> = t
        .branch
        .points
        .iter()
        .filter(|p| p.orbit.stability == Stability::Stable)
        .map(|p| p.value)
        .collect();
    let (lo, hi) = (
        stable.iter().copied().fold(f64::INFINITY, f64::min),
        stable.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    );
    let ends: Vec<String> = t
        .ends
        .iter()
        .map(|(toward, end)| match end {
            BranchEnd::Reached => format!("persists to ω = {}", g(*toward)),
            other => other.words(Parameter::Omega),
        })
        .collect();
    format!(
        "stable for ω in [{}, {}]; {}",
        g(lo),
        g(hi),
        ends.join("; ")
    )
}

/// The section.
pub fn markdown(o: &Orbits) -> String {
    let mut md = String::new();
    let m = &o.model;
    let omega = m.gains.omega.value;
    let target = m.minimizer.first().copied().flatten().unwrap_or(f64::NAN);
    let _ = writeln!(
        md,
        "#### The exact periodic orbits (`vocesc orbit`)\n\nAt the paper's gains (ω = {} rad/s, \
         k = {}) Newton on the period map, started from the loop's state after {} s and {} s and \
         from averaging's equilibrium, found {} distinct relative periodic orbits (φ is cyclic: \
         it advances a constant amount each period). Multipliers from the variational \
         equations, DOP853 at rtol {:.0e}; each stable orbit is followed in ω over ×1/4 … ×4 \
         ({} s in all).\n",
        g(omega),
        g(m.gains.k.value),
        WARM_UPS[0] * m.simulation.t_end,
        WARM_UPS[1] * m.simulation.t_end,
        o.found.len(),
        Settings::default().rtol,
        g(o.seconds)
    );
    let _ = writeln!(
        md,
        "|orbit | found from | mean z | mean z − z* | φ drift per period | max abs μ | stability | decay rate (1/s) | time constant (s) | along ω |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for (i, f) in o.found.iter().enumerate() {
        let orb = &f.orbit;
        let drift = orb
            .drift
            .iter()
            .flatten()
            .next()
            .copied()
            .unwrap_or(f64::NAN);
        let tau = if orb.decay_rate > 0.0 {
            g(1.0 / orb.decay_rate)
        } else {
            "—".into()
        };
        let _ = writeln!(
            md,
            "|{} | {} | {} | {} | {} | {:.6} | {} | {} | {} | {} |",
            i + 1,
            f.from,
            g(orb.mean[0]),
            g(orb.mean[0] - target),
            g(drift),
            orb.max_multiplier,
            orb.stability.words(),
            g(orb.decay_rate),
            tau,
            f.branch.as_ref().map_or("—".into(), range_words)
        );
    }
    let _ =
        writeln!(
        md,
        "\nAveraging at the same gains: equilibrium z̄* = {}, decay rate of its linearization {} \
         1/s ({}).\n",
        g(o.prediction.equilibrium.first().copied().unwrap_or(f64::NAN)),
        g(o.prediction.decay_rate),
        if o.prediction.decay_rate > 0.0 {
            "stable"
        } else {
            "not stable: averaging predicts no settling"
        }
    );
    let near: Vec<&Found> = o
        .found
        .iter()
        .filter(|f| {
            f.orbit.stability == Stability::Stable && (f.orbit.mean[0] - target).abs() < 0.05
        })
        .collect();
    if near.is_empty() {
        let _ = writeln!(
            md,
            "**No stable orbit near z* = {} was found**: the exact orbits do not explain the \
             height seeking at these gains.\n",
            g(target)
        );
    } else {
        let means: Vec<String> = near.iter().map(|f| g(f.orbit.mean[0])).collect();
        let slowest = near
            .iter()
            .map(|f| 1.0 / f.orbit.decay_rate)
            .fold(0.0, f64::max);
        let _ =
            writeln!(
            md,
            "**Yes: stable relative periodic orbits explain the height seeking.** At the paper's \
             gains the loop has {} stable orbit{} with mean z = {} (target {}), which \
             first-order averaging cannot show. {} slowly: the slowest time constant is {} s, \
             against the paper's {} s horizon, so a {}-s run ends before the loop has settled.{}\n",
            near.len(),
            if near.len() == 1 { "" } else { "s" },
            means.join(" and "),
            g(target),
            if near.len() == 1 { "It settles" } else { "They settle" },
            g(slowest),
            m.simulation.t_end,
            m.simulation.t_end,
            if near.len() == 1 {
                ""
            } else {
                " Which one the loop reaches depends on where it starts."
            }
        );
    }
    let _ = writeln!(
        md,
        "Reproduce: `vocesc orbit models/{}.toml --warm-up {}` and `vocesc orbit models/{}.toml \
         --continue omega={}:{} --from {} --warm-up {}`.\n",
        o.stem,
        WARM_UPS[1] * m.simulation.t_end,
        o.stem,
        g(omega / 4.0),
        g(omega * 4.0),
        g(omega),
        WARM_UPS[1] * m.simulation.t_end
    );
    md
}
