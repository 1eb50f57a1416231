//! Check 4's decay rate: how fast the loop's period means approach the averaged equilibrium,
//! measured by a least-squares fit of the log of the envelope of their distance from it, and
//! judged against the rate the linearization predicts and against the same fit on the
//! closed-form averaged trajectory (either suffices).

use vocesc_core::metrics::period_means;

use super::{g, CheckResult, Context};

/// Time constants of the predicted slowest mode a horizon must span for the decay rate to be
/// measurable (a fit needs the period means to fall by e, after the transient).
pub const DECAY_SPAN: f64 = 3.0;

/// Accepted ratio between measured and predicted decay rates.
pub const RATE_RATIO: (f64, f64) = (0.5, 2.0);
/// Accepted ratio between the full loop's and the closed-form trajectory's measured rates.
pub const SAME_METHOD_RATIO: (f64, f64) = (0.67, 1.5);

/// Least-squares fit of the decay rate of the envelope of `d(t)` (suffix maximum), over the part
/// between 30% of its start (near the equilibrium, where the linearization holds) and 3× its
/// final level.
pub fn measured_decay_rate(series: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if series.len() < 8 {
        return None;
    }
    let mut env: Vec<f64> = series.iter().map(|p| p.1).collect();
    for k in (0..env.len() - 1).rev() {
        env[k] = env[k].max(env[k + 1]);
    }
    // The fit stops at 3× the final level: the noise floor if the means have flattened, or
    // the signal itself if it is still decaying at the end of the horizon.
    let floor = *env.last()?;
    let top = 0.3 * env[0];
    let lo = (3.0 * floor).max(1e-12 * env[0]);
    if top.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let pts: Vec<(f64, f64)> = series
        .iter()
        .zip(&env)
        .filter(|(_, &e)| e <= top && e >= lo && e > 0.0)
        .map(|(p, &e)| (p.0, e.ln()))
        .collect();
    if pts.len() < 32 || pts[0].1 - pts[pts.len() - 1].1 < 0.5 {
        return None;
    }
    let (t_first, t_last) = (pts[0].0, pts[pts.len() - 1].0);
    let m = pts.len() as f64;
    let (st, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, my) = (st / m, sy / m);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt) * (p.1 - my), a.1 + (p.0 - mt).powi(2))
    });
    if sxx <= 0.0 {
        return None;
    }
    Some((-sxy / sxx, t_first, t_last))
}

/// A fitted decay rate: (rate, first and last t of the fit).
pub(super) type Fit = Option<(f64, f64, f64)>;

/// The measured decay toward the equilibrium `x` over the non-cyclic coordinates: of the full
/// loop's period means, and the same fit on the closed-form averaged trajectory (the linear
/// rate holds only near x̄*, so a short horizon can end before the linear regime; this compares
/// like with like).
pub(super) fn measured_decay(cx: &Context, cyclic: &[bool], x: &[f64]) -> (Fit, Fit) {
    let n = cx.model.n();
    let mut measured = None;
    if let Ok(run) = &cx.base {
        let means: Vec<Vec<(f64, f64)>> = (0..n)
            .filter(|&i| !cyclic[i])
            .map(|i| period_means(&run.full.fine, i))
            .collect();
        let targets: Vec<f64> = (0..n).filter(|&i| !cyclic[i]).map(|i| x[i]).collect();
        if let Some(first) = means.first() {
            let series: Vec<(f64, f64)> = (0..first.len())
                .map(|k| {
                    let d = means
                        .iter()
                        .zip(&targets)
                        .map(|(m, q)| (m[k].1 - q).abs())
                        .fold(0.0, f64::max);
                    (first[k].0, d)
                })
                .collect();
            measured = measured_decay_rate(&series);
        }
    }
    let averaged_measured = cx.closed_run.as_ref().ok().and_then(|traj| {
        let series: Vec<(f64, f64)> = traj
            .iter()
            .map(|(t, row)| {
                let d = (0..n)
                    .filter(|&i| !cyclic[i])
                    .map(|i| (row[i] - x[i]).abs())
                    .fold(0.0, f64::max);
                (t, d)
            })
            .collect();
        measured_decay_rate(&series)
    });
    (measured, averaged_measured)
}

/// The two ratios the decay-rate verdict rests on.
pub(super) struct Rates {
    /// Measured/predicted, when both are known.
    pub(super) rate_ratio: Option<f64>,
    /// The full loop's measured rate over the closed-form trajectory's (NaN unless both).
    pub(super) same_method_ratio: f64,
}

/// The measured rates' numbers and details, and their ratios.
pub(super) fn report_rates(
    r: &mut CheckResult,
    measured: Fit,
    averaged_measured: Fit,
    predicted: f64,
) -> Rates {
    let same_method_ratio = match (measured, averaged_measured) {
        (Some((m, _, _)), Some((a, _, _))) => m / a,
        _ => f64::NAN,
    };
    r.num(
        "averaged_measured_decay_rate",
        averaged_measured.map_or(f64::NAN, |a| a.0),
    );
    r.num("same_method_ratio", same_method_ratio);
    if let Some((a, t0, t1)) = averaged_measured {
        r.details.push(format!(
            "the same fit on the closed-form averaged trajectory: {} 1/s (t = {}..{} s); \
             full/averaged = {}",
            g(a),
            g(t0),
            g(t1),
            g(same_method_ratio)
        ));
    }
    // measured/predicted, once: for the number, the detail, the sub-criterion and the
    // statement.
    let rate_ratio = measured
        .filter(|_| predicted > 0.0)
        .map(|(m, _, _)| m / predicted);
    match measured {
        Some((rate, t0, t1)) => {
            r.num("measured_decay_rate", rate);
            r.num("rate_ratio", rate_ratio.unwrap_or(f64::NAN));
            r.details.push(format!(
                "measured decay rate of the full loop's period means toward q*: {} 1/s \
                 (fit over t = {}..{} s); measured/predicted = {}",
                g(rate),
                g(t0),
                g(t1),
                rate_ratio.map_or("none (no decay predicted)".to_string(), g)
            ));
        }
        None => {
            r.num("measured_decay_rate", f64::NAN);
            r.num("rate_ratio", f64::NAN);
            r.details.push(
                "decay rate not measurable: the full loop's period means do not decay by a \
                 factor e toward q* within the horizon"
                    .into(),
            );
        }
    }
    Rates {
        rate_ratio,
        same_method_ratio,
    }
}

/// The verdict on the decay rate.
pub(super) struct Decay {
    /// The sub-criterion `decay_rate`.
    pub(super) ok: bool,
    /// The horizon that would measure the rate, when the run's is too short for it.
    pub(super) needed: Option<f64>,
}

/// The sub-criterion `decay_rate`: either ratio within its bounds, or undetermined because the
/// horizon `horizon` is too short to measure the predicted decay.
pub(super) fn decay_criterion(
    r: &mut CheckResult,
    horizon: f64,
    rates: &Rates,
    predicted: f64,
) -> Decay {
    let Rates {
        rate_ratio,
        same_method_ratio,
    } = *rates;
    let rate_ok = rate_ratio.is_some_and(|q| (RATE_RATIO.0..=RATE_RATIO.1).contains(&q));
    let same_ok = (SAME_METHOD_RATIO.0..=SAME_METHOD_RATIO.1).contains(&same_method_ratio);
    // A loop that cannot decay by e within the horizon (shorter than DECAY_SPAN time constants
    // of the predicted slowest mode) leaves the rate undetermined, not wrong: the run to decide
    // it is named instead.
    let needed = (rate_ratio.is_none() && !same_ok && predicted > 0.0)
        .then(|| DECAY_SPAN / predicted)
        .filter(|&t| horizon < t);
    // The sub-criterion and the statement: one verdict on the decay rate.
    let decay_ok = rate_ok || same_ok || needed.is_some();
    if let Some(t) = needed {
        r.criterion(
            "decay_rate",
            true,
            format!(
                "does not apply: undetermined, the horizon t_end = {} s is shorter than \
                 {DECAY_SPAN} time constants of the predicted slowest mode ({} s), so the decay \
                 is not measurable; a run to t_end ≥ {} s would decide",
                g(horizon),
                g(1.0 / predicted),
                g(t)
            ),
        );
    } else {
        r.criterion(
            "decay_rate",
            decay_ok,
            format!(
            "measured/predicted decay rate {} {} [{}, {}], full/averaged measured {} {} [{}, {}] \
             (either suffices)",
            rate_ratio.map_or(
                if predicted > 0.0 {
                    "not measurable"
                } else {
                    "not predicted"
                }
                .to_string(),
                g
            ),
            if rate_ok { "within" } else { "not within" },
            RATE_RATIO.0,
            RATE_RATIO.1,
            g(same_method_ratio),
            if same_ok { "within" } else { "not within" },
            SAME_METHOD_RATIO.0,
            SAME_METHOD_RATIO.1,
        ),
        );
    }
    Decay {
        ok: decay_ok,
        needed,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fits_an_exponential_envelope() {
        // d(t) = e^{-0.8 t}|cos 3t| + 1e-9: oscillating decay with rate 0.8.
        let series: Vec<(f64, f64)> = (0..4000)
            .map(|k| {
                let t = k as f64 * 0.005;
                (t, (-0.8 * t).exp() * (3.0 * t).cos().abs() + 1e-9)
            })
            .collect();
        let (rate, _, _) = measured_decay_rate(&series).unwrap();
        assert!((rate - 0.8).abs() < 0.05, "{rate}");
    }

    #[test]
    fn no_decay_is_not_measurable() {
        let series: Vec<(f64, f64)> = (0..1000).map(|k| (k as f64 * 0.01, 1.0)).collect();
        assert!(measured_decay_rate(&series).is_none());
    }

    /// The fit needs at least 32 points between 30% of the start and 3× the floor, and half a
    /// unit of ln d across them. d = e^{−t} over 10 s (floor e^{−10}) puts the window at
    /// t ∈ [ln(10/3), 10 − ln 3] = [1.20, 8.90]: 7.7 units of ln d. With 20 samples (dt = 0.526)
    /// 15 fall in it: too few, whatever the span. With 200 they suffice, and the envelope of a
    /// decreasing exponential is itself, so the fit is exact: rate 1 (to rounding).
    /// cargo-mutants: `pts.len() < 32 || span < 0.5` → `&&` fitted the 15.
    #[test]
    fn a_decay_fit_needs_32_points() {
        let series = |n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|k| {
                    let t = 10.0 * k as f64 / (n - 1) as f64;
                    (t, (-t).exp())
                })
                .collect()
        };
        assert_eq!(measured_decay_rate(&series(20)), None);
        // No series, or one of a single sample, is no fit (not a panic on an empty envelope).
        // cargo-mutants: `len < 8` → `len == 8` went on with the empty series.
        assert_eq!(measured_decay_rate(&[]), None);
        assert_eq!(measured_decay_rate(&[(0.0, 1.0)]), None);
        let (rate, first, last) = measured_decay_rate(&series(200)).unwrap();
        assert!((rate - 1.0).abs() <= 1e-12, "{rate}");
        assert!(
            (1.20..=1.30).contains(&first) && (8.80..=8.90).contains(&last),
            "fit over [{first}, {last}]"
        );
        // At the bound, with h = 0.25: over [0, 10] the window [1.204, 8.901] holds samples 5
        // to 35, 31 of them (too few); over [0, 10.25] it reaches 9.151, sample 36: 32.
        // cargo-mutants: `< 32` → `<= 32`.
        let sampled = |n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|k| (0.25 * k as f64, (-0.25 * k as f64).exp()))
                .collect()
        };
        assert_eq!(measured_decay_rate(&sampled(41)), None);
        let (rate, first, last) = measured_decay_rate(&sampled(42)).unwrap();
        assert!((rate - 1.0).abs() <= 1e-12, "{rate}");
        assert_eq!((first, last), (1.25, 9.0));
    }

    /// Half a unit of ln d across the window, however many points: d = b + (1 − b)e^{−t} over
    /// 10 s in steps of 5 ms flattens at b, so the window runs from 0.3 down to 3b (3× the
    /// floor). For b = 0.08 that is ln(0.3/0.24) = 0.22 units over t ∈ [1.43, 1.75], 64
    /// samples: too little decay to fit. For b = 0.03, ln(0.3/0.09) = 1.2 units: fitted.
    /// cargo-mutants: `span < 0.5` → `span == 0.5` fitted the first.
    #[test]
    fn a_decay_fit_needs_half_a_unit_of_log_decay() {
        let series = |b: f64| -> Vec<(f64, f64)> {
            (0..=2000)
                .map(|k| {
                    let t = 0.005 * k as f64;
                    (t, b + (1.0 - b) * (-t).exp())
                })
                .collect()
        };
        assert_eq!(measured_decay_rate(&series(0.08)), None);
        let (_, first, last) = measured_decay_rate(&series(0.03)).unwrap();
        // e^{−t} from (0.3 − b)/(1 − b) down to (3·d(10) − b)/(1 − b): t from 1.279 to 2.781.
        assert!(
            (1.27..=1.29).contains(&first) && (2.77..=2.79).contains(&last),
            "fit over [{first}, {last}]"
        );
    }

    /// Values below 10⁻¹² of the first are rounding, not decay, and are left out of the fit. A
    /// series falling from 10³ at rate 1 to 10⁻¹⁰ (t = 30), then at rate 0.3 down to an exact 0
    /// at the end (floor 0), is fitted only down to 10⁻⁹ (t = 27.6): rate 1. Fitting the slow
    /// tail as well gives about 0.6. cargo-mutants: `1e-12 * env[0]` → `/`.
    #[test]
    fn a_decay_fit_stops_at_a_relative_rounding_floor() {
        let d = |t: f64| {
            if t <= 30.0 {
                1e3 * (-t).exp()
            } else {
                1e3 * (-30.0f64).exp() * (-0.3 * (t - 30.0)).exp()
            }
        };
        let mut series: Vec<(f64, f64)> = (0..1000)
            .map(|k| (0.1 * k as f64, d(0.1 * k as f64)))
            .collect();
        series.push((100.0, 0.0));
        let (rate, first, last) = measured_decay_rate(&series).unwrap();
        assert!(
            (rate - 1.0).abs() <= 1e-9,
            "rate {rate} over [{first}, {last}]"
        );
        // 300 (0.3 of the first) at t = ln(1e3/300) = 1.20; 1e-9 at t = ln(1e12) = 27.63.
        assert!(
            (1.2..=1.3).contains(&first) && (27.5..=27.7).contains(&last),
            "fit over [{first}, {last}]"
        );
    }
}
