//! Judging a candidate by the averaged system (where averaging holds): its equilibrium and
//! linearization, its settling time from the averaged run, the lifted ripple and a peak force.

use vocesc_core::integrate::{integrate, Options};
use vocesc_core::metrics::settling_time;
use vocesc_core::{Model, Plant, RunOptions};

use crate::linear;
use crate::tune::prediction::{distance_to_target, Judge, Prediction};

/// Adaptive steps of one prediction's averaged run before it falls back to fixed-step RK4.
pub const PREDICTION_STEP_BUDGET: u64 = 20_000;

/// Predict a candidate (sweep case `case`, knob values `values`, at `distance` from the model
/// file's gains, largest validity indicator `validity`) from the averaged system. `None` when its
/// average does not compile or has no linearization.
pub(super) fn predict(
    model: &Model,
    options: &RunOptions,
    case: usize,
    values: Vec<f64>,
    distance: f64,
    validity: f64,
) -> Option<Prediction> {
    let lin = linear::linearize(model, options.average_nodes).ok()?;
    let n = model.n();
    let q0 = &model.initial.q;
    let d0 = distance_to_target(model, q0);
    let band = 0.05 * d0;
    let sigma = -lin.slowest.re;
    let linear_settle = if sigma > 0.0 && d0 > 0.0 {
        (d0 / band).ln() / sigma
    } else {
        f64::INFINITY
    };
    let mut p = Prediction {
        case,
        values,
        slowest: lin.slowest,
        linear_settle,
        settle: None,
        ripple: f64::INFINITY,
        force: f64::INFINITY,
        validity,
        distance,
        judge: Judge::Averaged,
        orbit: None,
    };
    if sigma.is_nan() || sigma <= 0.0 || lin.residual > 1e-6 {
        return Some(p);
    }
    // The averaged system from the initial state, as `simulate` starts it.
    let mut avg =
        vocesc_core::average::QuadratureAverage::new(model, options.average_nodes).ok()?;
    let period = options.period();
    let steps = ((options.t_end / period.min(0.01)).ceil() as usize).clamp(100, 20_000);
    let times: Vec<f64> = (0..=steps)
        .map(|i| options.t_end * i as f64 / steps as f64)
        .collect();
    // Within a step budget, as simulate's averaged run: an average that is rough in the state
    // (a steep friction term between quadrature nodes) makes DP5 crawl, so past the budget
    // fixed-step RK4 at simulate's fallback step, which cannot stall.
    let opts = Options::dp5(1e-8, 1e-10)
        .with_bound(options.bound)
        .with_max_steps(PREDICTION_STEP_BUDGET);
    let x0 = model.initial_state();
    let field = &mut vocesc_core::average::Autonomous(&mut avg);
    let traj = match integrate(field, 0.0, &x0, &times, &opts) {
        Ok((traj, _)) => traj,
        Err(vocesc_core::integrate::IntegrateError::TooManySteps { .. }) => {
            let fixed = Options::rk4(vocesc_core::simulate::fallback_step(options))
                .with_bound(options.bound);
            match integrate(field, 0.0, &x0, &times, &fixed) {
                Ok((traj, _)) => traj,
                Err(_) => return Some(p),
            }
        }
        Err(_) => return Some(p),
    };
    let errors: Vec<(f64, f64)> = (0..traj.len())
        .map(|r| (traj.t[r], distance_to_target(model, &traj.row(r)[..n])))
        .collect();
    // The loop's settling is judged on trailing period means, which lag the average by T/2.
    p.settle = settling_time(&errors, band)
        .map(|t| t + period / 2.0)
        .filter(|&t| t <= options.t_end);
    p.ripple = vocesc_core::lifted::Lift::from_model(model, vocesc_core::lifted::DEFAULT_PHASES)
        .map(|mut l| {
            l.predicted_ripple(&lin.equilibrium)
                .into_iter()
                .fold(0.0, f64::max)
        })
        .unwrap_or(f64::INFINITY);
    p.force = predicted_force(model, &traj);
    Some(p)
}

/// max_i max_t |c_i ū| + √((c_i k J(q̄))² + (a_i ω)²) along the averaged trajectory: û of the loop
/// is ū plus the dither's k J sin ωt, and the dither force a_i ω cos ωt is in quadrature with it.
fn predicted_force(model: &Model, traj: &vocesc_core::integrate::Trajectory) -> f64 {
    let n = model.n();
    let (c, a) = (model.gains.c_values(), model.gains.a_values());
    let (k, w) = (model.gains.k.value, model.gains.omega.value);
    let Ok(mut plant) = Plant::new(model) else {
        return f64::INFINITY;
    };
    let mut peak = 0.0f64;
    for r in 0..traj.len() {
        let row = traj.row(r);
        let j = plant.j(&row[..n]);
        let u = row[2 * n];
        for i in 0..n {
            peak = peak.max((c[i] * u).abs() + (c[i] * k * j).hypot(a[i] * w));
        }
    }
    peak
}
