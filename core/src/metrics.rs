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
    ripple_about_chord(tail.len(), METRIC_SAMPLES_PER_PERIOD + 1, |i| tail[i])
}

/// Peak-to-peak of the `count` values `at(0)`, …, `at(count − 1)` (oldest first) about the
/// chord from the first to the last when they span a whole period (`count == period`): a
/// coordinate that advances each period (a cyclic one, such as a spinning rotor's angle) shows
/// its oscillation, not its advance. For a periodic signal the ends agree and the chord is flat.
/// Less than a period is taken as it is.
fn ripple_about_chord(count: usize, period: usize, at: impl Fn(usize) -> f64) -> f64 {
    if count == 0 {
        return f64::NEG_INFINITY;
    }
    let slope = if count > 1 && count == period {
        (at(count - 1) - at(0)) / (count - 1) as f64
    } else {
        0.0
    };
    let (mut max, mut min) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..count {
        let v = at(i) - slope * i as f64;
        max = max.max(v);
        min = min.min(v);
    }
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

/// Compute every metric of a run of `model`'s loop `sys` from its two stored metric grids
/// (through [`MetricStream`]).
pub fn compute(
    model: &Model,
    sys: &mut ClosedLoop,
    full: &Trajectory,
    avg: &Trajectory,
) -> Metrics {
    let mut stream = MetricStream::new(model);
    for (t, x) in full.iter() {
        stream.full(t, x, &mut |t, x, u| sys.control(t, x, u));
    }
    for (_, x) in avg.iter() {
        stream.averaged(x, sys.plant_mut());
    }
    for k in 0..full.len().min(avg.len()) {
        stream.deviation(full.row(k), avg.row(k));
    }
    stream.finish(model)
}

/// One signal on the metric grid, sample by sample: its trailing period means (the same sums, in
/// the same order, as [`period_means`]) and the last period's values (for the ripple).
#[derive(Clone, Debug)]
pub struct PeriodWindow {
    /// The last 129 values, a ring: `ring[k % 129]` is sample k.
    ring: Vec<f64>,
    /// Samples seen.
    k: usize,
    /// `k % 129`, kept as it advances (a division per sample was a tenth of a sweep's cost).
    slot: usize,
    /// The window's interior sum, as [`period_means`] keeps it.
    inner: f64,
    /// The latest period mean.
    mean: Option<f64>,
}

impl Default for PeriodWindow {
    fn default() -> Self {
        PeriodWindow {
            ring: vec![0.0; METRIC_SAMPLES_PER_PERIOD + 1],
            k: 0,
            slot: 0,
            inner: 0.0,
            mean: None,
        }
    }
}

impl PeriodWindow {
    /// Add the next sample; returns the period mean ending at it, once a period has been seen.
    #[inline]
    pub fn push(&mut self, v: f64) -> Option<f64> {
        let p = METRIC_SAMPLES_PER_PERIOD;
        let w = p + 1;
        let k = self.k;
        let slot = self.slot;
        // The ring holds w = p + 1 values: sample k − p (the oldest) sits in the slot after k's,
        // sample k − 1 in the one before.
        let previous = if slot == 0 { w - 1 } else { slot - 1 };
        let oldest = if slot + 1 == w { 0 } else { slot + 1 };
        self.ring[slot] = v;
        self.k += 1;
        self.slot = oldest;
        if k < p {
            return None;
        }
        if k == p {
            // Not yet wrapped: the ring is samples 0..=p in order, summed as the batch does.
            self.inner = self.ring[1..p].iter().sum();
        } else {
            self.inner += self.ring[previous] - self.ring[oldest];
        }
        let mean = (0.5 * (self.ring[oldest] + v) + self.inner) / p as f64;
        self.mean = Some(mean);
        self.mean
    }

    /// The latest period mean (`None` before a full period).
    pub fn mean(&self) -> Option<f64> {
        self.mean
    }

    /// Peak-to-peak over the last period about its chord, as [`last_period_ripple`].
    pub fn ripple(&self) -> f64 {
        let w = self.ring.len();
        let count = self.k.min(w);
        let first = self.k - count;
        ripple_about_chord(count, w, |i| self.ring[(first + i) % w])
    }
}

/// [`settling_time`] over a stream of (t, error): the start of the current stay inside the band.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SettlingRule {
    band: f64,
    since: Option<f64>,
}

impl SettlingRule {
    /// For a band's half-width.
    pub fn new(band: f64) -> Self {
        SettlingRule { band, since: None }
    }

    /// The next (t, ‖period mean − q*‖).
    pub fn push(&mut self, t: f64, error: f64) {
        if error > self.band {
            self.since = None;
        } else if self.since.is_none() {
            self.since = Some(t);
        }
    }

    /// The settling time so far (`None`: outside the band at the last value, or no values).
    pub fn time(&self) -> Option<f64> {
        self.since
    }
}

/// [`trapezoid`] over a stream of (t, y), summed in the same order.
#[derive(Clone, Copy, Debug)]
pub struct Trapezoid {
    last: Option<(f64, f64)>,
    sum: f64,
}

impl Default for Trapezoid {
    fn default() -> Self {
        // The batch rule is an iterator `sum`, which starts from −0.0.
        Trapezoid {
            last: None,
            sum: -0.0,
        }
    }
}

impl Trapezoid {
    /// The next sample.
    pub fn push(&mut self, t: f64, y: f64) {
        if let Some((t0, y0)) = self.last {
            self.sum += 0.5 * (t - t0) * (y0 + y);
        }
        self.last = Some((t, y));
    }

    /// The integral so far.
    pub fn value(&self) -> f64 {
        self.sum
    }
}

/// The [`Lyapunov`] statistics over a stream of V̇ values. The non-positive fraction compares each
/// value with 1e-9 of the largest |V̇| of the whole run, which is known only at the end: values
/// below the threshold of the largest so far are counted at once (the threshold only grows), the
/// others wait in a list that is thinned whenever the largest grows. The list holds only the
/// positive values above 1e-9 of the running scale (none once V̇ has decayed, as on a converging
/// run); a run whose V̇ stays positive keeps them all.
#[derive(Clone, Debug)]
pub struct LyapunovStats {
    count: usize,
    nonpositive: usize,
    pending: Vec<f64>,
    thinned_at: usize,
    scale: f64,
    max: f64,
    min: f64,
    last: f64,
}

impl Default for LyapunovStats {
    fn default() -> Self {
        LyapunovStats {
            count: 0,
            nonpositive: 0,
            pending: Vec::new(),
            thinned_at: 0,
            scale: 0.0,
            max: f64::NEG_INFINITY,
            min: f64::INFINITY,
            last: f64::NAN,
        }
    }
}

impl LyapunovStats {
    /// The next V̇.
    pub fn push(&mut self, v: f64) {
        self.count += 1;
        self.scale = self.scale.max(v.abs());
        self.max = self.max.max(v);
        self.min = self.min.min(v);
        self.last = v;
        if v <= 1e-9 * self.scale {
            self.nonpositive += 1;
        } else if !v.is_nan() {
            self.pending.push(v);
            if self.pending.len() >= 2 * self.thinned_at.max(1024) {
                self.thin();
            }
        }
    }

    fn thin(&mut self) {
        let threshold = 1e-9 * self.scale;
        let before = self.pending.len();
        self.pending.retain(|&v| v > threshold);
        self.nonpositive += before - self.pending.len();
        self.thinned_at = self.pending.len();
    }

    /// The statistics of every value pushed.
    pub fn finish(mut self) -> Lyapunov {
        self.thin();
        Lyapunov {
            max: self.max,
            min: self.min,
            last: self.last,
            fraction_nonpositive: self.nonpositive as f64 / self.count.max(1) as f64,
        }
    }
}

/// Every [`Metrics`] value of a run, accumulated sample by sample on the metric grid, so a run of
/// any length needs memory for one period, not for the whole grid. Feed it the full loop's
/// samples ([`MetricStream::full`]), the averaged system's ([`MetricStream::averaged`]) and, at
/// each grid time, both ([`MetricStream::deviation`]), each in time order; [`compute`] is this
/// over two stored grids.
#[derive(Clone, Debug)]
pub struct MetricStream {
    n: usize,
    /// q_1..q_n, then û.
    windows: Vec<PeriodWindow>,
    means: Vec<f64>,
    distance: Option<(Vec<usize>, Vec<f64>)>,
    settling: Option<SettlingRule>,
    band: Option<f64>,
    effort: Trapezoid,
    u: Vec<f64>,
    max_deviation: f64,
    lyapunov: LyapunovStats,
    gradient: Vec<f64>,
    last_averaged: Option<Vec<f64>>,
}

impl MetricStream {
    /// For a model's n coordinates, initial q0 and minimizer.
    pub fn new(model: &Model) -> Self {
        let n = model.n();
        let constrained: Vec<usize> = (0..n).filter(|&i| model.minimizer[i].is_some()).collect();
        let (distance, band) = if constrained.is_empty() {
            (None, None)
        } else {
            let target: Vec<f64> = model.minimizer.iter().map(|t| t.unwrap_or(0.0)).collect();
            let d = TargetDistance {
                target: &model.minimizer,
                constrained: constrained.clone(),
            };
            let band = SETTLING_FRACTION * d.of(&|i| model.initial.q[i]);
            (Some((constrained, target)), Some(band))
        };
        MetricStream {
            n,
            windows: vec![PeriodWindow::default(); n + 1],
            means: vec![0.0; n],
            distance,
            settling: band.map(SettlingRule::new),
            band,
            effort: Trapezoid::default(),
            u: vec![0.0; n],
            max_deviation: 0.0,
            lyapunov: LyapunovStats::default(),
            gradient: vec![0.0; n],
            last_averaged: None,
        }
    }

    fn error_of<Q: Fn(usize) -> f64>(&self, q: Q) -> Option<f64> {
        self.distance.as_ref().map(|(constrained, target)| {
            constrained
                .iter()
                .map(|&i| (q(i) - target[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
    }

    /// The full loop's next grid sample (state q, q̇, û); `force` writes u(t, x).
    pub fn full(&mut self, t: f64, x: &[f64], force: &mut ForceFn) {
        let n = self.n;
        let mut all = true;
        for ((w, mean), &v) in self.windows.iter_mut().zip(&mut self.means).zip(&x[..n]) {
            match w.push(v) {
                Some(m) => *mean = m,
                None => all = false,
            }
        }
        self.windows[n].push(x[2 * n]);
        if all && n > 0 {
            let means = &self.means;
            if let (Some(e), Some(s)) = (self.error_of(|i| means[i]), &mut self.settling) {
                s.push(t, e);
            }
        }
        force(t, x, &mut self.u);
        self.effort
            .push(t, self.u.iter().map(|v| v * v).sum::<f64>());
    }

    /// The averaged system's next grid sample; `plant` gives ∇J for V̇.
    pub fn averaged(&mut self, x: &[f64], plant: &mut Plant) {
        let n = self.n;
        plant.grad_j(&x[..n], &mut self.gradient);
        let v: f64 = self
            .gradient
            .iter()
            .zip(&x[n..2 * n])
            .map(|(g, v)| g * v)
            .sum();
        self.lyapunov.push(v);
        match &mut self.last_averaged {
            Some(last) => last.copy_from_slice(x),
            None => self.last_averaged = Some(x.to_vec()),
        }
    }

    /// The full loop's and the averaged system's states at the same grid time.
    pub fn deviation(&mut self, full: &[f64], averaged: &[f64]) {
        let d = (0..self.n)
            .map(|i| (full[i] - averaged[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        self.max_deviation = self.max_deviation.max(d);
    }

    /// Take the averaged system's share (V̇, its last state, the deviation) from a stream that
    /// was fed [`MetricStream::averaged`] and [`MetricStream::deviation`].
    pub fn take_averaged(&mut self, other: MetricStream) {
        self.max_deviation = other.max_deviation;
        self.lyapunov = other.lyapunov;
        self.last_averaged = other.last_averaged;
    }

    /// The metrics of everything fed in.
    pub fn finish(self, model: &Model) -> Metrics {
        let n = self.n;
        let final_mean_q: Vec<f64> = self.windows[..n]
            .iter()
            .map(|w| w.mean().unwrap_or(f64::NAN))
            .collect();
        let any_mean = self.windows.first().is_some_and(|w| w.mean().is_some());
        let final_error = if any_mean {
            self.error_of(|i| final_mean_q[i])
        } else {
            None
        };
        let (settling_band, settling_time) = match (any_mean, self.band) {
            (true, Some(b)) => (Some(b), self.settling.and_then(|s| s.time())),
            _ => (None, None),
        };
        let predicted_ripple = match (
            crate::lifted::Lift::from_model(model, crate::lifted::DEFAULT_PHASES),
            &self.last_averaged,
        ) {
            (Ok(mut lift), Some(z)) => lift.predicted_ripple(z),
            _ => vec![f64::NAN; n],
        };
        Metrics {
            final_q_averaged: self
                .last_averaged
                .as_ref()
                .map_or(vec![f64::NAN; n], |x| x[..n].to_vec()),
            target: model.minimizer.clone(),
            final_error,
            settling_band,
            settling_time,
            ripple: self.windows[..n].iter().map(|w| w.ripple()).collect(),
            predicted_ripple,
            final_mean_u_hat: self.windows[n].mean().unwrap_or(f64::NAN),
            control_effort: self.effort.value(),
            max_deviation: self.max_deviation,
            lyapunov: self.lyapunov.finish(),
            final_mean_q,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::esc::ClosedLoop;

    /// The lifted trajectory's ripple at the last state of the averaged trajectory `avg` (NaN when
    /// there is none).
    fn predicted_ripple(model: &Model, avg: &Trajectory) -> Vec<f64> {
        let lift = crate::lifted::Lift::from_model(model, crate::lifted::DEFAULT_PHASES);
        match (lift, avg.last()) {
            (Ok(mut lift), Some((_, z))) => lift.predicted_ripple(z),
            _ => vec![f64::NAN; model.n()],
        }
    }

    /// The batch metrics as they were before [`MetricStream`] (the reference it must equal).
    fn batch_compute(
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
            lyapunov: batch_lyapunov(&v_dot),
        }
    }

    fn batch_lyapunov(v_dot: &[f64]) -> Lyapunov {
        let scale = v_dot.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        Lyapunov {
            max: v_dot.iter().cloned().fold(f64::NEG_INFINITY, f64::max),
            min: v_dot.iter().cloned().fold(f64::INFINITY, f64::min),
            last: v_dot.last().copied().unwrap_or(f64::NAN),
            fraction_nonpositive: v_dot.iter().filter(|&&v| v <= 1e-9 * scale).count() as f64
                / v_dot.len().max(1) as f64,
        }
    }

    /// Bit for bit, as their debug text (so NaN equals NaN and −0 differs from 0).
    fn bits<T: std::fmt::Debug>(v: &T) -> String {
        format!("{v:?}")
    }

    fn model(name: &str) -> Model {
        let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        Model::parse(&std::fs::read_to_string(&path).unwrap(), &path, name).unwrap()
    }

    /// The streamed metrics of real runs equal the batch metrics on the stored grids, bit for bit
    /// (one coordinate with a target; two coordinates; a run shorter than one period).
    #[test]
    fn streamed_metrics_equal_the_batch_metrics_of_real_runs() {
        for (name, t_end) in [
            ("mass_spring", 20.0),
            ("inverted_pendulum", 10.0),
            ("flapper", 2.0),
            ("mass_spring", 0.001),
        ] {
            let m = model(name);
            let mut options = crate::simulate::RunOptions::from_model(&m);
            options.t_end = t_end;
            let run = crate::simulate::simulate(&m, &options).unwrap();
            let mut sys = ClosedLoop::new(&run.model).unwrap();
            let batch = batch_compute(&run.model, &mut sys, &run.full.fine, &run.averaged.fine);
            assert_eq!(bits(&run.metrics), bits(&batch), "{name} to {t_end}");
            // The settling rule is exercised: mass_spring settles at 10.2 s.
            assert_eq!(
                run.metrics.settling_time.is_some(),
                t_end == 20.0,
                "{name} to {t_end}"
            );
        }
    }

    /// Random signals: each accumulator against its batch function, bit for bit.
    #[test]
    fn each_accumulator_equals_its_batch_function() {
        let mut rng = crate::test_rng::Rng::new(11);
        for case in 0..40 {
            let len = rng.below(700);
            let t: Vec<f64> = (0..len)
                .map(|k| k as f64 * 0.01 + rng.range(0.0, 1e-3))
                .collect();
            let v: Vec<f64> = (0..len)
                .map(|k| (k as f64 * 0.07).sin() * rng.range(-3.0, 3.0) + rng.range(-1.0, 1.0))
                .collect();
            let tr = Trajectory {
                dim: 1,
                t: t.clone(),
                x: v.clone(),
            };
            let mut w = PeriodWindow::default();
            let streamed: Vec<(f64, f64)> = t
                .iter()
                .zip(&v)
                .filter_map(|(&t, &v)| w.push(v).map(|m| (t, m)))
                .collect();
            assert_eq!(bits(&streamed), bits(&period_means(&tr, 0)), "case {case}");
            if len > 0 {
                assert_eq!(bits(&w.ripple()), bits(&last_period_ripple(&tr, 0)));
            }
            let band = rng.range(0.0, 2.0);
            let errors: Vec<(f64, f64)> = t.iter().zip(&v).map(|(&t, &v)| (t, v.abs())).collect();
            let mut s = SettlingRule::new(band);
            errors.iter().for_each(|&(t, e)| s.push(t, e));
            assert_eq!(s.time(), settling_time(&errors, band), "case {case}");
            let mut z = Trapezoid::default();
            t.iter().zip(&v).for_each(|(&t, &v)| z.push(t, v));
            assert_eq!(bits(&z.value()), bits(&trapezoid(&t, &v)), "case {case}");
            // V̇: a growing scale with positive values near 1e-9 of it, zeros and a NaN.
            let v_dot: Vec<f64> = (0..len * 20)
                .map(|k| match rng.below(6) {
                    0 => -rng.unit() * k as f64,
                    1 => 0.0,
                    2 if k == 7 => f64::NAN,
                    _ => rng.range(0.0, 2e-9) * k as f64,
                })
                .collect();
            let mut l = LyapunovStats::default();
            v_dot.iter().for_each(|&v| l.push(v));
            assert_eq!(
                bits(&l.finish()),
                bits(&batch_lyapunov(&v_dot)),
                "case {case}"
            );
        }
    }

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

    /// A coordinate that advances each period (a cyclic one: 2 per period) carrying an
    /// oscillation 0.1·sin 2πt: its ripple is the oscillation's 0.2 (the peaks fall on samples 32
    /// and 96 of 128), not the advance of 2. Without the chord it would be 2.0.
    #[test]
    fn the_ripple_of_a_drifting_coordinate_is_its_oscillation() {
        let g = |t: f64| 2.0 * t + 0.1 * (std::f64::consts::TAU * t).sin();
        let tr = fine_of(g, 4);
        let r = last_period_ripple(&tr, 0);
        assert!((r - 0.2).abs() < 1e-12, "{r}");
    }

    #[test]
    fn settling_time_is_the_start_of_the_last_stay() {
        let e = [(1.0, 5.0), (2.0, 0.1), (3.0, 2.0), (4.0, 0.5), (5.0, 0.2)];
        assert_eq!(settling_time(&e, 1.0), Some(4.0));
        assert_eq!(settling_time(&e, 0.01), None);
        assert_eq!(settling_time(&e, 10.0), Some(1.0));
    }

    /// A one-coordinate state (q(t), 0, 0) on the metric grid of period T from 0 to t_end.
    fn one_coordinate_grid(period: f64, t_end: f64, q: impl Fn(f64) -> f64) -> Trajectory {
        let dt = period / METRIC_SAMPLES_PER_PERIOD as f64;
        let t: Vec<f64> = (0..=(t_end / dt) as usize).map(|k| k as f64 * dt).collect();
        let x = t.iter().flat_map(|&t| [q(t), 0.0, 0.0]).collect();
        Trajectory { dim: 3, t, x }
    }

    /// q(t) = 1 + 2e^{−t} + 0.01·sin(2πt/T) on the metric grid (T = 0.5): its period mean is
    /// 1 + 2e^{−t}(e^T − 1)/T exactly (the sine averages out), so with q0 = 3 and q* = 1 it
    /// enters the band f·|q0 − q*| at t_f = ln((e^T − 1)/(T f)) and stays: the settling time of
    /// each fraction is the first grid time at or after t_f.
    #[test]
    fn settling_times_of_an_exponential_approach_are_analytic() {
        let period: f64 = 0.5;
        let dt = period / METRIC_SAMPLES_PER_PERIOD as f64;
        let fine = one_coordinate_grid(period, 12.0, |t| {
            1.0 + 2.0 * (-t).exp() + 0.01 * (std::f64::consts::TAU * t / period).sin()
        });
        let fractions = [0.02, 0.05, 0.1];
        let got = settling_times(&fine, 1, &[3.0], &[Some(1.0)], &fractions);
        assert_eq!(got.len(), 3, "{got:?}");
        for (g, f) in got.iter().zip(fractions) {
            let want = ((period.exp() - 1.0) / (period * f)).ln();
            let g = g.unwrap_or_else(|| panic!("fraction {f}: not settled"));
            assert!(
                g >= want - 1e-9 && g <= want + dt + 1e-9,
                "fraction {f}: settled at {g}, analytic {want} (grid {dt})"
            );
        }
        // No target: one None per fraction.
        assert_eq!(
            settling_times(&fine, 1, &[3.0], &[None], &fractions),
            [None; 3]
        );
    }

    /// ripple_second_half is the peak-to-peak over t ≥ t_end/2 only: a signal with a jump of 5
    /// in its first half and a sine of amplitude 0.1 (sampled at its peaks) in the second.
    #[test]
    fn the_second_half_ripple_ignores_the_first_half() {
        let period: f64 = 1.0;
        let fine = one_coordinate_grid(period, 20.0, |t| {
            (if t < 3.0 { 5.0 } else { 0.0 }) + 0.1 * (std::f64::consts::TAU * t / period).sin()
        });
        let m = controller_metrics(&fine, 1, &[5.0], &[Some(0.0)], &mut |_, _, u| u[0] = 0.0);
        assert!(
            (m.ripple_second_half[0] - 0.2).abs() < 1e-12,
            "{:?}",
            m.ripple_second_half
        );
        assert!((m.ripple_last_10_periods[0] - 0.2).abs() < 1e-12);
    }

    /// The second half starts at t_end/2 itself: a spike of 3 on exactly that sample (t = 10 of
    /// 20, a grid point) is its ripple. cargo-mutants: `t < t_end/2` → `<=` left it out.
    #[test]
    fn the_second_half_starts_at_half_the_horizon() {
        let fine = one_coordinate_grid(1.0, 20.0, |t| if t == 10.0 { 3.0 } else { 0.0 });
        let m = controller_metrics(&fine, 1, &[5.0], &[Some(0.0)], &mut |_, _, u| u[0] = 0.0);
        assert_eq!(m.ripple_second_half, [3.0]);
    }

    /// The last ten periods of a 25 s run (T = 1) are t ∈ [15, 25], ten periods of samples and
    /// both ends: a spike of 3 on t = 15 itself is their ripple, and a spike of −7 one sample
    /// earlier is not. cargo-mutants: `10·p + 1` → `10·p − 1` samples started the window two
    /// samples late and gave 0.
    #[test]
    fn the_last_ten_periods_start_ten_periods_before_the_end() {
        let dt = 1.0 / METRIC_SAMPLES_PER_PERIOD as f64;
        let fine = one_coordinate_grid(1.0, 25.0, |t| {
            if t == 15.0 {
                3.0
            } else if t == 15.0 - dt {
                -7.0
            } else {
                0.0
            }
        });
        let m = controller_metrics(&fine, 1, &[5.0], &[Some(0.0)], &mut |_, _, u| u[0] = 0.0);
        assert_eq!(m.ripple_last_10_periods, [3.0]);
        assert_eq!(m.ripple_second_half, [10.0]);
    }

    /// V̇ values already at or below the threshold 1e-9·(largest |V̇| so far) are counted at
    /// once, not kept for the final count, so the stream's memory stays bounded: after 100.0,
    /// a thousand values of 1e-9 (below 1e-7) leave only the 100.0 pending. cargo-mutants:
    /// `1e-9 * scale` → `/` kept them all (the final count was still right: `finish` judges
    /// the pending values again).
    #[test]
    fn lyapunov_values_below_the_threshold_are_not_kept() {
        let mut s = LyapunovStats::default();
        s.push(100.0);
        for _ in 0..1000 {
            s.push(1e-9);
        }
        assert_eq!((s.pending.len(), s.nonpositive), (1, 1000));
        let l = s.finish();
        assert_eq!(l.fraction_nonpositive, 1000.0 / 1001.0);
    }

    #[test]
    fn trapezoid_is_exact_for_linear_functions() {
        let t = [0.0, 0.5, 2.0, 3.0];
        let y: Vec<f64> = t.iter().map(|t| 3.0 * t + 1.0).collect();
        assert!((trapezoid(&t, &y) - (1.5 * 9.0 + 3.0)).abs() < 1e-12);
    }

    /// Within the first period the window's ripple is max − min of every sample so far, the
    /// first included (by hand: −3, 1, 2 give 5). cargo-mutants: `self.k - count` → `/` in the
    /// second fold started it at sample 1, which no test saw (from one period on, both folds
    /// visit every slot of the ring, so the change is equivalent there).
    #[test]
    fn the_window_ripple_of_a_first_period_counts_its_first_sample() {
        let mut w = PeriodWindow::default();
        for v in [-3.0, 1.0, 2.0] {
            w.push(v);
        }
        assert_eq!(w.ripple(), 5.0);
        let mut w = PeriodWindow::default();
        for v in [4.0, -1.0, 0.5] {
            w.push(v);
        }
        assert_eq!(w.ripple(), 5.0);
    }

    /// A mean exactly on the band's edge is inside it, in the stream as in the batch rule (by
    /// hand: band 0.1, errors 0.5, 0.1, 0.05, 0.1 at t = 0 … 3 settle at t = 1).
    #[test]
    fn a_mean_on_the_band_edge_is_inside() {
        let errors = [(0.0, 0.5), (1.0, 0.1), (2.0, 0.05), (3.0, 0.1)];
        assert_eq!(settling_time(&errors, 0.1), Some(1.0));
        let mut rule = SettlingRule::new(0.1);
        for (t, e) in errors {
            rule.push(t, e);
        }
        assert_eq!(rule.time(), Some(1.0));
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
