//! Judging a candidate by the loop's exact periodic orbit (where averaging does not hold): its
//! stability, its mean against the settling band, a settling time from the Floquet decay rate,
//! and the orbit's ripple and peak force.

use vocesc_core::orbit::{find_orbit, warm_up, Orbit, PeriodMap, Settings};
use vocesc_core::Model;

use crate::linear;
use crate::tune::prediction::{distance_to_target, Judge, OrbitVerdict, Prediction};

/// Periods of the loop run from the initial state for Newton's first guess of an orbit-judged
/// candidate: short, so that one candidate costs milliseconds (averaging's equilibrium is the
/// second guess).
pub const ORBIT_WARM_UP_PERIODS: usize = 200;

/// The fewest warm-up periods, however short the horizon.
pub const ORBIT_MIN_WARM_UP_PERIODS: usize = 10;

/// The shooting settings of an orbit-judged candidate: looser than `vocesc orbit`'s (a verdict
/// on stability, offset and decay rate, not a reference orbit), and a coarser dense period.
pub fn orbit_settings() -> Settings {
    Settings {
        rtol: 1e-9,
        atol: 1e-11,
        tolerance: 1e-7,
        max_iterations: 20,
        samples: 256,
        max_steps: 200_000,
        ..Settings::default()
    }
}

/// The exact orbit of `model`: Newton from the loop's state after [`ORBIT_WARM_UP_PERIODS`]
/// periods (at most a quarter of simulation.t_end, at least [`ORBIT_MIN_WARM_UP_PERIODS`]), then from averaging's equilibrium `equilibrium` (when there is one). The reasons
/// each start failed, when none converged.
pub fn exact_orbit(model: &Model, equilibrium: Option<&[f64]>) -> Result<Orbit, String> {
    let settings = orbit_settings();
    let mut map = PeriodMap::new(model, settings.options()).map_err(|e| e.to_string())?;
    let mut guesses: Vec<(&str, Vec<f64>)> = Vec::new();
    let mut why = Vec::new();
    // At most a quarter of the run's horizon: a low-ω candidate's 200 periods can be longer than
    // the run itself (the flapper at ω = 16.5: 76 s against t_end = 25 s).
    let quarter = (model.simulation.t_end / 4.0 / map.period()).ceil() as usize;
    let periods = ORBIT_WARM_UP_PERIODS
        .min(quarter)
        .max(ORBIT_MIN_WARM_UP_PERIODS);
    match warm_up(&mut map, model, periods) {
        Ok(x) => guesses.push(("the warm-up", x)),
        Err(e) => why.push(format!("the warm-up diverged ({e})")),
    }
    if let Some(eq) = equilibrium.filter(|e| e.iter().all(|v| v.is_finite())) {
        let mut x = eq.to_vec();
        for (i, c) in map.cyclic().iter().enumerate() {
            if *c {
                x[i] = 0.0;
            }
        }
        guesses.push(("averaging's equilibrium", x));
    }
    for (what, guess) in &guesses {
        match find_orbit(&mut map, guess, &settings) {
            Ok(orbit) => return Ok(orbit),
            Err(e) => why.push(format!("from {what}: {e}")),
        }
    }
    if why.is_empty() {
        why.push("no starting guess".into());
    }
    Err(why.join("; "))
}

/// Judge a candidate where averaging does not hold by its exact orbit (docs/tune.md, step 2).
pub(super) fn predict(
    model: &Model,
    options: &vocesc_core::RunOptions,
    case: usize,
    values: Vec<f64>,
    distance: f64,
    validity: f64,
) -> Prediction {
    let n = model.n();
    let q0 = &model.initial.q;
    let d0 = distance_to_target(model, q0);
    let band = 0.05 * d0;
    // Averaging's linearization, for the table only (it does not decide here).
    let lin = linear::linearize(model, options.average_nodes).ok();
    let slowest = lin
        .as_ref()
        .map_or(nalgebra::Complex::new(f64::NAN, f64::NAN), |l| l.slowest);
    let sigma = -slowest.re;
    let linear_settle = if sigma > 0.0 && d0 > 0.0 {
        (d0 / band).ln() / sigma
    } else {
        f64::INFINITY
    };
    let mut p = Prediction {
        case,
        values,
        slowest,
        linear_settle,
        settle: None,
        ripple: f64::INFINITY,
        force: f64::INFINITY,
        validity,
        distance,
        judge: Judge::Orbit,
        orbit: None,
    };
    let equilibrium = lin
        .as_ref()
        .filter(|l| l.residual <= 1e-6)
        .map(|l| &l.equilibrium[..]);
    let orbit = match exact_orbit(model, equilibrium) {
        Ok(o) => o,
        Err(why) => {
            p.orbit = Some(OrbitVerdict {
                stability: None,
                offset: f64::NAN,
                band,
                decay_rate: f64::NAN,
                max_multiplier: f64::NAN,
                failure: Some(why),
            });
            return p;
        }
    };
    let mean = &orbit.mean[..n];
    let offset = distance_to_target(model, mean);
    let verdict = OrbitVerdict {
        stability: Some(orbit.stability.clone()),
        offset,
        band,
        decay_rate: orbit.decay_rate,
        max_multiplier: orbit.max_multiplier,
        failure: None,
    };
    if verdict.admissible() && orbit.decay_rate > 0.0 {
        // The slowest mode brings the period mean from ‖q0 − q̄‖ to within band − offset of
        // q̄; the loop's trailing period means lag by T/2, as on the averaged path.
        let start: f64 = model
            .minimizer
            .iter()
            .zip(q0.iter().zip(mean))
            .filter_map(|(t, (q, m))| t.map(|_| (q - m).powi(2)))
            .sum::<f64>()
            .sqrt();
        // Kept past t_end (unlike the averaged run's, which ends there), so that a shortfall
        // can say how far off a slow orbit is; a target is never beyond t_end.
        p.settle =
            Some((start / (band - offset)).ln().max(0.0) / orbit.decay_rate + orbit.period / 2.0);
    }
    p.ripple = orbit_ripple(&orbit, n);
    p.force = orbit_force(model, &orbit);
    p.orbit = Some(verdict);
    p
}

/// The largest peak-to-peak ripple of a position over the orbit; a cyclic position's about its
/// advance (as the loop's metrics take it).
fn orbit_ripple(orbit: &Orbit, n: usize) -> f64 {
    let ripple = orbit.ripple();
    let samples = &orbit.period_samples;
    let rows = samples.len();
    (0..n)
        .map(|i| match orbit.drift[i] {
            None => ripple[i],
            Some(_) if rows > 1 => {
                let first = samples.row(0)[i];
                let slope = (samples.row(rows - 1)[i] - first) / (rows - 1) as f64;
                let (lo, hi) = (0..rows)
                    .map(|r| samples.row(r)[i] - slope * r as f64)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    });
                hi - lo
            }
            Some(_) => 0.0,
        })
        .fold(0.0, f64::max)
}

/// Peak |u_i| = |c_i û + a_i ω cos ωt| over the orbit (the transient's is not predicted; the
/// full-loop run measures it).
fn orbit_force(model: &Model, orbit: &Orbit) -> f64 {
    let n = model.n();
    let Ok(law) = vocesc_core::EscLaw::from_model(model) else {
        return f64::INFINITY;
    };
    let s = &orbit.period_samples;
    let mut peak = 0.0f64;
    for r in 0..s.len() {
        let row = s.row(r);
        let d = law.dither(s.t[r]);
        for i in 0..n {
            peak = peak.max(law.force(i, row[2 * n], d).abs());
        }
    }
    peak
}
