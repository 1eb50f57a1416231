//! Metrics of a run, computed on the fine metric grid (spacing T/128, ending at t_end).
//!
//! A *period mean* at time t is the mean over the trailing window [t − T, t], by the trapezoid
//! rule, which is spectrally accurate for the periodic part of the signal.

use serde::Serialize;

use crate::esc::ClosedLoop;
use crate::integrate::Trajectory;
use crate::model::Model;
use crate::plant::Plant;

/// Samples per dither period of the grid the metrics are computed on. Period means on it are
/// spectrally accurate (trapezoid rule on a periodic signal); peak-to-peak ripple is
/// underestimated by at most 1 − cos(π/128) ≈ 3e-4 of the amplitude.
pub const METRIC_SAMPLES_PER_PERIOD: usize = 128;

/// Fraction of |q0 − q*| that defines the settling band.
pub const SETTLING_FRACTION: f64 = 0.05;

/// Statistics of the Lyapunov rate V̇ = ∇J(q̄)·q̄̇ along the averaged trajectory.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Lyapunov {
    /// Largest V̇.
    pub max: f64,
    /// Smallest V̇.
    pub min: f64,
    /// V̇ at t_end.
    pub last: f64,
    /// Fraction of grid samples where V̇ ≤ 1e-9·max|V̇| (i.e. non-increasing V).
    pub fraction_nonpositive: f64,
}

/// Per-run metrics (full loop unless named otherwise).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Period mean of each q over the last dither period.
    pub final_mean_q: Vec<f64>,
    /// The averaged system's q̄ at t_end.
    pub final_q_averaged: Vec<f64>,
    /// The minimizer q* (null for free coordinates).
    pub target: Vec<Option<f64>>,
    /// ‖period mean of q − q*‖ at t_end over the coordinates with a target.
    pub final_error: Option<f64>,
    /// Half-width of the settling band: 5% of ‖q0 − q*‖.
    pub settling_band: Option<f64>,
    /// First time after which the period mean of q stays within the band (null: never settles).
    pub settling_time: Option<f64>,
    /// Peak-to-peak of each q over the last dither period.
    pub ripple: Vec<f64>,
    /// The ripple the lifted trajectory predicts at the averaged system's final state (its
    /// equilibrium once it has settled): 2|A_i|/ω to leading order ([`crate::lifted`]).
    pub predicted_ripple: Vec<f64>,
    /// Period mean of û over the last dither period.
    pub final_mean_u_hat: f64,
    /// ∫‖u‖² dt over the run, u = C·û + A·ω·cos ωt.
    pub control_effort: f64,
    /// max over the run of ‖q(t) − q̄(t)‖ (full loop vs averaged system).
    pub max_deviation: f64,
    /// Lyapunov rate along the averaged trajectory.
    pub lyapunov: Lyapunov,
}

/// Trailing period means of column `col` of a fine-grid trajectory: (t_k, mean over [t_k − T, t_k])
/// for every k ≥ 128.
pub fn period_means(fine: &Trajectory, col: usize) -> Vec<(f64, f64)> {
    let p = METRIC_SAMPLES_PER_PERIOD;
    let v: Vec<f64> = fine.column(col).collect();
    if v.len() <= p {
        return Vec::new();
    }
    let mut out = Vec::with_capacity(v.len() - p);
    // Running sum of the window's interior plus half ends.
    let mut inner: f64 = v[1..p].iter().sum();
    for k in p..v.len() {
        if k > p {
            inner += v[k - 1] - v[k - p];
        }
        let mean = (0.5 * (v[k - p] + v[k]) + inner) / p as f64;
        out.push((fine.t[k], mean));
    }
    out
}

/// Peak-to-peak of column `col` over the last period of the fine grid.
pub fn last_period_ripple(fine: &Trajectory, col: usize) -> f64 {
    let v: Vec<f64> = fine.column(col).collect();
    let tail = &v[v.len().saturating_sub(METRIC_SAMPLES_PER_PERIOD + 1)..];
    let max = tail.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = tail.iter().cloned().fold(f64::INFINITY, f64::min);
    max - min
}

/// The settling time of `means` (t, ‖mean − q*‖) for a band: the first window end after which
/// every later value stays inside; `None` if the last value is outside.
pub fn settling_time(errors: &[(f64, f64)], band: f64) -> Option<f64> {
    let last_out = errors.iter().rposition(|&(_, e)| e > band);
    match last_out {
        None => errors.first().map(|&(t, _)| t),
        Some(i) if i + 1 < errors.len() => Some(errors[i + 1].0),
        Some(_) => None,
    }
}

/// Trapezoid rule on a (not necessarily uniform) grid.
pub fn trapezoid(t: &[f64], y: &[f64]) -> f64 {
    t.windows(2)
        .zip(y.windows(2))
        .map(|(t, y)| 0.5 * (t[1] - t[0]) * (y[0] + y[1]))
        .sum()
}

/// The Lyapunov rate V̇ = ∇J(q̄)·q̄̇ (Proposition 1) at every sample of an averaged trajectory.
pub fn lyapunov_rate(plant: &mut Plant, avg: &Trajectory) -> Vec<f64> {
    let n = plant.n();
    let mut g = vec![0.0; n];
    (0..avg.len())
        .map(|k| {
            let x = avg.row(k);
            plant.grad_j(&x[..n], &mut g);
            g.iter().zip(&x[n..2 * n]).map(|(g, v)| g * v).sum()
        })
        .collect()
}

/// The lifted trajectory's ripple at the last state of the averaged trajectory `avg` (NaN when
/// there is none).
fn predicted_ripple(model: &Model, avg: &Trajectory) -> Vec<f64> {
    let lift = crate::lifted::Lift::from_model(model, crate::lifted::DEFAULT_PHASES);
    match (lift, avg.last()) {
        (Ok(mut lift), Some((_, z))) => lift.predicted_ripple(z),
        _ => vec![f64::NAN; model.n()],
    }
}

/// Compute every metric of a run of `model`'s loop `sys`.
pub fn compute(
    model: &Model,
    sys: &mut ClosedLoop,
    full: &Trajectory,
    avg: &Trajectory,
) -> Metrics {
    let n = model.n();
    let common = controller_metrics(
        full,
        n,
        &model.initial.q,
        &model.minimizer,
        &mut |t, x, u| sys.control(t, x, u),
    );
    let max_deviation = (0..full.len().min(avg.len()))
        .map(|k| {
            (0..n)
                .map(|i| (full.row(k)[i] - avg.row(k)[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let v_dot = lyapunov_rate(sys.plant_mut(), avg);
    let scale = v_dot.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let lyapunov = Lyapunov {
        max: v_dot.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
        min: v_dot.iter().cloned().fold(f64::INFINITY, f64::min),
        last: v_dot.last().copied().unwrap_or(f64::NAN),
        fraction_nonpositive: v_dot.iter().filter(|&&v| v <= 1e-9 * scale).count() as f64
            / v_dot.len().max(1) as f64,
    };
    Metrics {
        final_mean_q: common.final_mean_q,
        final_q_averaged: avg
            .last()
            .map_or(vec![f64::NAN; n], |(_, x)| x[..n].to_vec()),
        target: model.minimizer.clone(),
        final_error: common.final_error,
        settling_band: common.settling_band,
        settling_time: common.settling_time,
        ripple: (0..n).map(|i| last_period_ripple(full, i)).collect(),
        predicted_ripple: predicted_ripple(model, avg),
        final_mean_u_hat: period_means(full, 2 * n)
            .last()
            .map_or(f64::NAN, |&(_, m)| m),
        control_effort: common.control_effort,
        max_deviation,
        lyapunov,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fine_of(f: impl Fn(f64) -> f64, periods: usize) -> Trajectory {
        let p = METRIC_SAMPLES_PER_PERIOD;
        let n = periods * p + 1;
        let t: Vec<f64> = (0..n).map(|k| k as f64 / p as f64).collect();
        Trajectory {
            dim: 1,
            x: t.iter().map(|&t| f(t)).collect(),
            t,
        }
    }

    #[test]
    fn period_mean_removes_the_oscillation_exactly() {
        // Period 1: mean of 2 + sin(2πt) + 0.3 cos(4πt) over any full period is 2.
        let tr = fine_of(
            |t| {
                2.0 + (std::f64::consts::TAU * t).sin()
                    + 0.3 * (2.0 * std::f64::consts::TAU * t).cos()
            },
            3,
        );
        let m = period_means(&tr, 0);
        assert_eq!(m.len(), 2 * METRIC_SAMPLES_PER_PERIOD + 1);
        for (_, v) in m {
            assert!((v - 2.0).abs() < 1e-13, "{v}");
        }
        // A linear trend's trailing mean lags by half a period.
        let tr = fine_of(|t| t, 3);
        let (t, v) = *period_means(&tr, 0).last().unwrap();
        assert!((v - (t - 0.5)).abs() < 1e-12);
    }

    #[test]
    fn ripple_is_peak_to_peak_of_the_last_period() {
        let g = |t: f64| (1.0 + t) * (std::f64::consts::TAU * t).sin();
        let tr = fine_of(g, 4);
        let r = last_period_ripple(&tr, 0);
        // Reference: the same window sampled 100x finer.
        let dense: Vec<f64> = (0..=12800).map(|i| g(3.0 + i as f64 / 12800.0)).collect();
        let exact = dense.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - dense.iter().cloned().fold(f64::INFINITY, f64::min);
        assert!(
            r <= exact + 1e-12 && r > exact * (1.0 - 4e-4),
            "{r} vs {exact}"
        );
    }

    #[test]
    fn settling_time_is_the_start_of_the_last_stay() {
        let e = [(1.0, 5.0), (2.0, 0.1), (3.0, 2.0), (4.0, 0.5), (5.0, 0.2)];
        assert_eq!(settling_time(&e, 1.0), Some(4.0));
        assert_eq!(settling_time(&e, 0.01), None);
        assert_eq!(settling_time(&e, 10.0), Some(1.0));
    }

    #[test]
    fn trapezoid_is_exact_for_linear_functions() {
        let t = [0.0, 0.5, 2.0, 3.0];
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t + 1.0).collect();
        assert!((trapezoid(&t, &y) - (1.5 * 9.0 + 3.0)).abs() < 1e-12);
    }
}

/// Metrics of one controller in a comparison (Section III.C), from its fine grid (128 samples
/// per its own dither period, ending at t_end).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ControllerMetrics {
    /// Period mean of each q over the last dither period.
    pub final_mean_q: Vec<f64>,
    /// ‖period mean of q − q*‖ at t_end over the coordinates with a target.
    pub final_error: Option<f64>,
    /// Half-width of the settling band: 5% of ‖q0 − q*‖ (this controller's own q0).
    pub settling_band: Option<f64>,
    /// First time after which the period mean stays within the band.
    pub settling_time: Option<f64>,
    /// Peak-to-peak of each q over the last 10 dither periods.
    pub ripple_last_10_periods: Vec<f64>,
    /// Peak-to-peak of each q over the second half of the run.
    pub ripple_second_half: Vec<f64>,
    /// ∫‖u‖² dt of the force u entering q̈.
    pub control_effort: f64,
    /// max ‖u‖∞ over the run.
    pub peak_force: f64,
}

/// A closure writing the force vector u(t, x) (len n).
pub type ForceFn<'a> = dyn FnMut(f64, &[f64], &mut [f64]) + 'a;

/// Settling times of the period means of q (from a fine grid, 128 samples per period) toward
/// the targets, for bands of `fractions`·‖q0 − q*‖ each: the time after which the period mean
/// stays inside the band up to t_end, `None` if it is outside at t_end (or nothing has a
/// target). [`SETTLING_FRACTION`] is the one the metrics report.
pub fn settling_times(
    fine: &Trajectory,
    n: usize,
    q0: &[f64],
    target: &[Option<f64>],
    fractions: &[f64],
) -> Vec<Option<f64>> {
    let means: Vec<Vec<(f64, f64)>> = (0..n).map(|c| period_means(fine, c)).collect();
    match TargetDistance::new(target, &means) {
        Some(d) => {
            let errors = d.errors(&means);
            let d0 = d.of(&|i| q0[i]);
            fractions
                .iter()
                .map(|f| settling_time(&errors, f * d0))
                .collect()
        }
        None => vec![None; fractions.len()],
    }
}

/// ‖q − q*‖ over the coordinates that have a target.
struct TargetDistance<'a> {
    target: &'a [Option<f64>],
    constrained: Vec<usize>,
}

impl<'a> TargetDistance<'a> {
    /// `None` when no coordinate has a target or there are no period means.
    fn new(target: &'a [Option<f64>], means: &[Vec<(f64, f64)>]) -> Option<Self> {
        let constrained: Vec<usize> = (0..target.len()).filter(|&i| target[i].is_some()).collect();
        (!constrained.is_empty() && means.first().is_some_and(|m| !m.is_empty())).then_some(
            TargetDistance {
                target,
                constrained,
            },
        )
    }

    fn of(&self, q: &dyn Fn(usize) -> f64) -> f64 {
        self.constrained
            .iter()
            .map(|&i| (q(i) - self.target[i].unwrap_or(0.0)).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// (t, ‖period mean − q*‖) at every period-mean time.
    fn errors(&self, means: &[Vec<(f64, f64)>]) -> Vec<(f64, f64)> {
        (0..means[0].len())
            .map(|k| (means[0][k].0, self.of(&|i| means[i][k].1)))
            .collect()
    }
}

/// Compute [`ControllerMetrics`]; `force(t, x, u)` writes the force vector (len n).
pub fn controller_metrics(
    fine: &Trajectory,
    n: usize,
    q0: &[f64],
    target: &[Option<f64>],
    force: &mut ForceFn,
) -> ControllerMetrics {
    let p = METRIC_SAMPLES_PER_PERIOD;
    let means: Vec<Vec<(f64, f64)>> = (0..n).map(|c| period_means(fine, c)).collect();
    let final_mean_q: Vec<f64> = means
        .iter()
        .map(|m| m.last().map_or(f64::NAN, |&(_, v)| v))
        .collect();
    let (final_error, settling_band, settling) = match TargetDistance::new(target, &means) {
        None => (None, None, None),
        Some(d) => {
            let band = SETTLING_FRACTION * d.of(&|i| q0[i]);
            (
                Some(d.of(&|i| final_mean_q[i])),
                Some(band),
                settling_time(&d.errors(&means), band),
            )
        }
    };
    let t_end = fine.t.last().copied().unwrap_or(0.0);
    let peak_to_peak = |col: usize, from: usize| -> f64 {
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for v in fine.column(col).skip(from) {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        hi - lo
    };
    let last10 = fine.len().saturating_sub(10 * p + 1);
    let half = fine.t.partition_point(|&t| t < 0.5 * t_end);
    let mut u = vec![0.0; n];
    let mut sq = Vec::with_capacity(fine.len());
    let mut peak: f64 = 0.0;
    for k in 0..fine.len() {
        force(fine.t[k], fine.row(k), &mut u);
        sq.push(u.iter().map(|v| v * v).sum::<f64>());
        peak = u.iter().fold(peak, |m, v| m.max(v.abs()));
    }
    ControllerMetrics {
        final_mean_q,
        final_error,
        settling_band,
        settling_time: settling,
        ripple_last_10_periods: (0..n).map(|c| peak_to_peak(c, last10)).collect(),
        ripple_second_half: (0..n).map(|c| peak_to_peak(c, half)).collect(),
        control_effort: trapezoid(&fine.t, &sq),
        peak_force: peak,
    }
}
