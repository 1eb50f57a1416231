//! One run: the full closed loop and its averaged system from the same initial state, sampled
//! for output and on a fine grid for the metrics.

use std::time::Instant;

use crate::average::{Autonomous, AveragedField, QuadratureAverage};
use crate::error::{Error, Result};
use crate::esc::ClosedLoop;
use crate::integrate::{IntegrateError, Options, Stats, Trajectory};
use crate::lifted::{lift_within, LiftedRun};
use crate::metrics::{self, Metrics};
use crate::model::{IntegratorChoice, Model, DEFAULT_MAX_STEP};

pub use crate::metrics::METRIC_SAMPLES_PER_PERIOD;

/// Most output samples a run keeps in memory; also the default number of metric-grid samples
/// kept in [`Sampled::fine`] (the last ones: 31,250 dither periods). The metrics see the whole grid
/// whatever is kept, so a run's length is not limited by memory.
pub const MAX_SAMPLES: usize = 4_000_000;

/// Settings of one run; start from [`RunOptions::from_model`] and override.
#[derive(Clone, Debug, PartialEq)]
pub struct RunOptions {
    /// End time (s).
    pub t_end: f64,
    /// Dither frequency ω (rad/s); overrides the model's.
    pub omega: f64,
    /// Output samples on [0, t_end].
    pub samples: usize,
    /// Integrator of the full loop.
    pub integrator: IntegratorChoice,
    /// Divergence bound on every state component.
    pub bound: f64,
    /// Gauss–Chebyshev nodes of the averaged system (at most: fewer when f is a polynomial in
    /// the velocities whose degree fewer are exact for, [`QuadratureAverage::from_parts`]).
    pub average_nodes: usize,
    /// Where the run is, for a progress display in another thread (shared by clones).
    pub progress: Progress,
    /// Most metric-grid samples kept in [`Sampled::fine`]: the last ones (the whole grid when it
    /// is shorter). The metrics are computed on the whole grid as it is produced.
    pub fine_kept: usize,
}

/// The fraction of a run done, written by the simulator and read by a display (another thread).
/// Every clone shares one counter; comparing two is always equal (it is not a setting).
#[derive(Clone, Debug, Default)]
pub struct Progress(std::sync::Arc<std::sync::atomic::AtomicU64>);

impl PartialEq for Progress {
    fn eq(&self, _: &Progress) -> bool {
        true
    }
}

impl Progress {
    /// The fraction done, in [0, 1].
    pub fn fraction(&self) -> f64 {
        f64::from_bits(self.0.load(std::sync::atomic::Ordering::Relaxed))
    }

    fn set(&self, f: f64) {
        self.0.store(
            f.clamp(0.0, 1.0).to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    /// Move forward to `f` (never back: a system integrated again does not rewind the display).
    /// Non-negative f64s order as their bits do.
    fn advance(&self, f: f64) {
        self.0.fetch_max(
            f.clamp(0.0, 1.0).to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
    }
}

/// An ODE system that reports its time to a [`Progress`] every 4096 right-hand sides, as the
/// fraction `offset + weight·t/t_end`.
struct Probed<'a, S: ?Sized> {
    inner: &'a mut S,
    progress: &'a Progress,
    offset: f64,
    weight: f64,
    t_end: f64,
    calls: u32,
}

impl<S: crate::integrate::OdeSystem + ?Sized> crate::integrate::OdeSystem for Probed<'_, S> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        self.calls = self.calls.wrapping_add(1);
        if self.calls.is_multiple_of(4096) {
            self.progress
                .advance(self.offset + self.weight * t / self.t_end);
        }
        self.inner.rhs(t, x, dx)
    }
    #[inline(always)]
    fn upcoming(&mut self, times: &[f64]) {
        self.inner.upcoming(times)
    }
}

/// Share of the progress bar given to the full loop (the averaged system, integrated alongside,
/// and the end of the run get the rest).
const FULL_LOOP_SHARE: f64 = 0.8;

impl RunOptions {
    /// The model file's own settings.
    pub fn from_model(model: &Model) -> Self {
        let s = &model.simulation;
        RunOptions {
            t_end: s.t_end,
            omega: model.gains.omega.value,
            samples: s.samples,
            integrator: s.integrator,
            bound: s.bound,
            average_nodes: s.average_nodes,
            progress: Progress::default(),
            fine_kept: MAX_SAMPLES,
        }
    }

    /// Check ranges (values from the command line are not validated elsewhere).
    pub fn validate(&self) -> Result<()> {
        let bad = |setting, value, expected| {
            Err(Error::InvalidSetting {
                setting,
                value,
                expected,
            })
        };
        if !(self.t_end.is_finite() && self.t_end > 0.0) {
            return bad("t_end", self.t_end, "positive");
        }
        if !(self.omega.is_finite() && self.omega > 0.0) {
            return bad("omega", self.omega, "positive");
        }
        if self.samples < 2 {
            return bad("samples", self.samples as f64, "at least 2");
        }
        if let IntegratorChoice::Rk4 {
            steps_per_period: Some(n),
        } = self.integrator
        {
            if n < 4 {
                return bad("steps per period", n as f64, "at least 4");
            }
        }
        if self.samples > MAX_SAMPLES {
            return Err(Error::TooManySamples {
                requested: self.samples,
                limit: MAX_SAMPLES,
            });
        }
        let steps = self.t_end / self.period() * self.steps_per_period() as f64;
        if matches!(self.integrator, IntegratorChoice::Rk4 { .. }) && steps > 2e9 {
            return Err(Error::TooManyFixedSteps {
                steps,
                t_end: self.t_end,
                omega: self.omega,
            });
        }
        Ok(())
    }

    /// Refuse a run whose whole metric grid would not fit in [`MAX_SAMPLES`]: for callers that
    /// store it ([`run_sampled`], the comparison's controller metrics), not for [`simulate`].
    pub fn validate_stored_grid(&self) -> Result<()> {
        let fine = self.t_end / self.period() * METRIC_SAMPLES_PER_PERIOD as f64;
        if fine > MAX_SAMPLES as f64 {
            return Err(Error::TooManyPeriods {
                t_end: self.t_end,
                omega: self.omega,
                periods: self.t_end / self.period(),
                per_period: METRIC_SAMPLES_PER_PERIOD,
                limit: MAX_SAMPLES / METRIC_SAMPLES_PER_PERIOD,
            });
        }
        Ok(())
    }

    /// T = 2π/ω.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.omega
    }

    /// RK4 steps per period (given, or the smallest with h ≤ 1e-4 s).
    pub fn steps_per_period(&self) -> u64 {
        match self.integrator {
            IntegratorChoice::Rk4 {
                steps_per_period: Some(n),
            } => n,
            _ => ((self.period() / DEFAULT_MAX_STEP).ceil() as u64).max(4),
        }
    }

    /// The RK4 step h = T/N, if the integrator is RK4.
    pub fn rk4_step(&self) -> Option<f64> {
        match self.integrator {
            IntegratorChoice::Rk4 { .. } => Some(self.period() / self.steps_per_period() as f64),
            IntegratorChoice::Dp5 { .. } | IntegratorChoice::Dop853 { .. } => None,
        }
    }

    /// The integrator's name: "rk4", "dp5" or "dop853".
    pub fn integrator_name(&self) -> &'static str {
        self.integrator.name()
    }

    /// Integrator options of the closed loop for these settings.
    pub fn integrator_options(&self) -> Options {
        let mut o = match self.integrator {
            IntegratorChoice::Rk4 { .. } => Options::rk4(self.rk4_step().unwrap_or(1e-4)),
            IntegratorChoice::Dp5 { rtol, atol } | IntegratorChoice::Dop853 { rtol, atol } => {
                let mut o = if matches!(self.integrator, IntegratorChoice::Dp5 { .. }) {
                    Options::dp5(rtol, atol)
                } else {
                    Options::dop853(rtol, atol)
                };
                // Keep several steps per dither period so no oscillation is stepped over.
                if let crate::integrate::Method::Dp5 { h_max, .. }
                | crate::integrate::Method::Dop853 { h_max, .. } = &mut o.method
                {
                    *h_max = self.period() / 8.0;
                }
                o
            }
        };
        o.bound = self.bound;
        o
    }
}

/// A sampled solution: output samples and the fine metric grid.
#[derive(Clone, Debug, Default)]
pub struct Sampled {
    /// At the output sample times.
    pub output: Trajectory,
    /// On the metric grid t_end − (K−k)·T/128, k = 0..K: the last [`RunOptions::fine_kept`]
    /// samples of it (from [`simulate`]; all of them for runs up to 31,250 periods by default).
    pub fine: Trajectory,
    /// Integrator statistics.
    pub stats: Stats,
    /// Wall time of the integration (s).
    pub seconds: f64,
}

/// A completed run.
#[derive(Clone, Debug)]
pub struct Run {
    /// The model as run (with the run's ω).
    pub model: Model,
    /// Settings.
    pub options: RunOptions,
    /// The full closed loop.
    pub full: Sampled,
    /// The averaged system.
    pub averaged: Sampled,
    /// What the averaged system is.
    pub averaged_method: String,
    /// Metrics of both.
    pub metrics: Metrics,
}

impl Run {
    /// The lifted trajectory of this run on `times` (with its ω, quadrature nodes and bound),
    /// within the step budget of its own averaged system: adaptive DP5 for at most
    /// [`averaged_step_budget`] of the full loop's steps, then fixed-step RK4 at the loop's step
    /// ([`fallback_step`]), which cannot stall ([`lift_within`]). An average whose kinks are too
    /// dense for its quadrature to resolve (sign(sin 1000 q̇)) is rough in the state, and the
    /// adaptive method then crawls: with the integrator's default budget it took hours.
    pub fn lift(&self, times: &[f64]) -> std::result::Result<LiftedRun, IntegrateError> {
        lift_within(
            &self.model,
            self.options.average_nodes,
            times,
            self.options.bound,
            averaged_step_budget(self.full.stats.steps),
            fallback_step(&self.options),
        )
    }
}

/// A run that failed part-way: the error and what was computed before it.
#[derive(Debug)]
pub struct RunFailure {
    /// The model as run.
    pub model: Model,
    /// Settings.
    pub options: RunOptions,
    /// Which system failed ("closed loop" or "averaged system").
    pub system: &'static str,
    /// The integrator's error (with the time).
    pub error: IntegrateError,
    /// Output samples computed before the failure.
    pub partial: Trajectory,
    /// The full loop's output samples when it ran to t_end and only the averaged system failed
    /// (the loop is the result a user asked for; an averaged system outside its regime, such as
    /// that of a stiff spring, must not cost it).
    pub full_loop: Option<Trajectory>,
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} of {}: {}", self.system, self.model.name, self.error)
    }
}

impl std::error::Error for RunFailure {}

impl RunFailure {
    /// The failure as a core [`Error`] (what and when; the partial trajectory stays here).
    pub fn into_error(self) -> Error {
        Error::Run {
            system: self.system,
            model: self.model.name,
            error: Box::new(self.error),
        }
    }
}

/// Output sample times: `samples` evenly spaced points on [0, t_end].
pub fn output_times(t_end: f64, samples: usize) -> Vec<f64> {
    let last = (samples - 1) as f64;
    (0..samples)
        .map(|i| {
            if i + 1 == samples {
                t_end
            } else {
                t_end * i as f64 / last
            }
        })
        .collect()
}

/// The metric grid: spacing T/128 ending exactly at t_end.
pub fn metric_times(t_end: f64, period: f64) -> Vec<f64> {
    let dt = period / METRIC_SAMPLES_PER_PERIOD as f64;
    let k = (t_end / dt).floor() as usize;
    (0..=k).map(|i| t_end - (k - i) as f64 * dt).collect()
}

/// How one integration ended: it reached its last sample, or it stopped early (diverged at a
/// time, step size underflow, step limit) and keeps what it computed before. Simulate, compare
/// and verify all read their runs through this.
#[derive(Debug)]
pub enum Outcome {
    /// Every sample was computed.
    Completed(Sampled),
    /// The integrator stopped at the time its error names.
    Stopped {
        /// Why and when.
        error: IntegrateError,
        /// The samples computed before.
        partial: Sampled,
    },
}

impl Outcome {
    /// The samples, complete or partial.
    pub fn sampled(&self) -> &Sampled {
        match self {
            Outcome::Completed(s) | Outcome::Stopped { partial: s, .. } => s,
        }
    }

    /// Why it stopped, if it did.
    pub fn error(&self) -> Option<&IntegrateError> {
        match self {
            Outcome::Completed(_) => None,
            Outcome::Stopped { error, .. } => Some(error),
        }
    }

    /// The samples and, if the run stopped early, why.
    pub fn into_parts(self) -> (Sampled, Option<IntegrateError>) {
        match self {
            Outcome::Completed(s) => (s, None),
            Outcome::Stopped { error, partial } => (partial, Some(error)),
        }
    }
}

/// Integrate `sys` on the union of the two time grids, each sample put in its own list as it
/// is computed.
pub fn run_sampled<S: crate::integrate::OdeSystem + ?Sized>(
    sys: &mut S,
    x0: &[f64],
    output: &[f64],
    fine: &[f64],
    opts: &Options,
) -> Outcome {
    // Merge the two sorted grids, remembering which list each time came from.
    let mut times = Vec::with_capacity(output.len() + fine.len());
    let mut from_output = Vec::with_capacity(times.capacity());
    let (mut i, mut j) = (0, 0);
    while i < output.len() || j < fine.len() {
        if j >= fine.len() || (i < output.len() && output[i] <= fine[j]) {
            times.push(output[i]);
            from_output.push(true);
            i += 1;
        } else {
            times.push(fine[j]);
            from_output.push(false);
            j += 1;
        }
    }
    let mut sink = SplitSink {
        from_output: &from_output,
        k: 0,
        output: Trajectory::new(sys.dim()),
        fine: Trajectory::new(sys.dim()),
    };
    let start = Instant::now();
    let result = crate::integrate::integrate_into(sys, 0.0, x0, times.as_slice(), opts, &mut sink);
    let seconds = start.elapsed().as_secs_f64();
    match result {
        Ok(stats) => Outcome::Completed(Sampled {
            output: sink.output,
            fine: sink.fine,
            stats,
            seconds,
        }),
        Err(e) => {
            // As `integrate` reports it: the error holds every sample in merged order, and
            // an error before any sampling (bad input) leaves both lists empty.
            let e = match e.partial() {
                Some(_) => e.with_partial(sink.merged()),
                None => e,
            };
            let (output, fine) = match e.partial() {
                Some(_) => (sink.output, sink.fine),
                None => Default::default(),
            };
            let partial = Sampled {
                output,
                fine,
                stats: e.stats().unwrap_or_default(),
                seconds,
            };
            Outcome::Stopped { error: e, partial }
        }
    }
}

/// [`run_sampled`]'s samples, each put in its list (output or metric grid) as it is computed.
struct SplitSink<'a> {
    from_output: &'a [bool],
    k: usize,
    output: Trajectory,
    fine: Trajectory,
}

impl SplitSink<'_> {
    /// The samples so far in their merged order.
    fn merged(&self) -> Trajectory {
        let dim = self.output.dim;
        let mut all = Trajectory::new(dim);
        let (mut i, mut j) = (0, 0);
        for &out in &self.from_output[..self.k] {
            let (list, at) = if out {
                i += 1;
                (&self.output, i - 1)
            } else {
                j += 1;
                (&self.fine, j - 1)
            };
            all.t.push(list.t[at]);
            all.x.extend_from_slice(list.row(at));
        }
        all
    }
}

impl crate::integrate::Sink for SplitSink<'_> {
    fn reserve(&mut self, dim: usize, samples: usize) -> std::result::Result<(), IntegrateError> {
        let outputs = self.from_output.iter().filter(|&&o| o).count();
        // The same checks, and errors, as one trajectory of all the samples.
        samples
            .checked_mul(dim)
            .ok_or(IntegrateError::OutputOverflow { samples, dim })?;
        for (list, len) in [
            (&mut self.output, outputs),
            (&mut self.fine, samples - outputs),
        ] {
            *list = Trajectory::new(dim);
            list.t
                .try_reserve_exact(len)
                .and_then(|_| list.x.try_reserve_exact(len * dim))
                .map_err(|error| IntegrateError::Allocation { samples, error })?;
        }
        Ok(())
    }

    fn sample(&mut self, t: f64, x: &[f64]) {
        let list = if self.from_output[self.k] {
            &mut self.output
        } else {
            &mut self.fine
        };
        list.push(t, x);
        self.k += 1;
    }
}

/// Options of the averaged system's integrator: it is usually smooth and slow, so an adaptive
/// method with a tight tolerance is both faster and more accurate than the loop's fixed step.
/// Its step budget is a small multiple of the full loop's ([`AVERAGED_STEP_BUDGET`]).
fn averaged_options(bound: f64, full_steps: u64) -> Options {
    let mut o = Options::dp5(1e-10, 1e-12).with_max_steps(averaged_step_budget(full_steps));
    o.bound = bound;
    o
}

/// The averaged system may take at most this many times the full loop's steps adaptively (times
/// 7 right-hand sides per DP5 step against RK4's 4: about 2× its cost). A field that is only
/// piecewise smooth (a jump, a kink) can make the adaptive method crawl, and so can a stiff one
/// (a spring far faster than the dither); it is then integrated again with fixed-step RK4 at the
/// full loop's step, at most T/[`AVERAGED_FALLBACK_STEPS_PER_PERIOD`] (T the dither period),
/// which cannot stall. The loop's step resolves the plant's own time scales (the loop ran
/// with it); T/8 alone made the averaged system of a spring with ω_n = 1000 rad/s ≫ ω = 50
/// diverge in its second step.
pub const AVERAGED_STEP_BUDGET: u64 = 1;

/// The adaptive averaged system's step budget (steps and rejected attempts) beside a full loop
/// of `full_steps` steps: [`AVERAGED_STEP_BUDGET`] times those, at least 100,000.
pub fn averaged_step_budget(full_steps: u64) -> u64 {
    full_steps.saturating_mul(AVERAGED_STEP_BUDGET).max(100_000)
}

/// Fewest steps per dither period of the averaged system's fixed-step fallback.
pub const AVERAGED_FALLBACK_STEPS_PER_PERIOD: f64 = 8.0;

/// The step of the averaged system's fixed-step fallback: the full loop's RK4 step (T/64 for
/// an adaptive loop), at most [`DEFAULT_MAX_STEP`] and T/[`AVERAGED_FALLBACK_STEPS_PER_PERIOD`].
pub fn fallback_step(options: &RunOptions) -> f64 {
    options
        .rk4_step()
        .unwrap_or(options.period() / 64.0)
        .min(DEFAULT_MAX_STEP)
        .min(options.period() / AVERAGED_FALLBACK_STEPS_PER_PERIOD)
}

/// Simulate the full loop of `model` and its exact first-order average.
pub fn simulate(model: &Model, options: &RunOptions) -> std::result::Result<Run, Box<RunFailure>> {
    let mut avg = match QuadratureAverage::new(model, options.average_nodes) {
        Ok(a) => a,
        Err(e) => {
            return Err(Box::new(RunFailure {
                model: model.clone(),
                options: options.clone(),
                system: "averaged system",
                error: IntegrateError::Setup(std::sync::Arc::new(e)),
                partial: Trajectory::default(),
                full_loop: None,
            }))
        }
    };
    simulate_with(model, options, &mut avg)
}

/// The model with another dither frequency.
pub fn with_omega(model: &Model, omega: f64) -> Model {
    let mut m = model.clone();
    if m.gains.omega.value != omega {
        m.gains.omega = crate::model::Value {
            expr: crate::expr::Expr::Num(omega),
            value: omega,
        };
    }
    m
}

/// Simulate the full loop and the given averaged field (the hook for other averaged systems).
pub fn simulate_with(
    model: &Model,
    options: &RunOptions,
    averaged: &mut dyn AveragedField,
) -> std::result::Result<Run, Box<RunFailure>> {
    let model = with_omega(model, options.omega);
    let fail = |system, error, partial| {
        Box::new(RunFailure {
            model: model.clone(),
            options: options.clone(),
            system,
            error,
            partial,
            full_loop: None,
        })
    };
    if let Err(e) = options.validate() {
        return Err(fail(
            "closed loop",
            IntegrateError::Setup(std::sync::Arc::new(e)),
            Trajectory::default(),
        ));
    }
    let x0 = model.initial_state();
    let mut grid = RunGrid::new(options);
    if grid.fine_len().saturating_mul(model.n().max(1)) <= SERIAL_GRID_VALUES {
        // A short run reads its times by index (each is read twice per system).
        grid = grid.with_merged();
    }
    let mut sys = ClosedLoop::new(&model).map_err(|e| {
        fail(
            "closed loop",
            IntegrateError::Setup(std::sync::Arc::new(e)),
            Trajectory::default(),
        )
    })?;
    options.progress.set(0.0);
    let mut averaged_method = averaged.describe();
    let piecewise = averaged.piecewise_smooth();
    let fixed = |h: f64| {
        let mut o = Options::rk4(h);
        o.bound = options.bound;
        o
    };
    // The first attempt at the averaged system does not know the full loop's step count, on
    // which its budget depends; its floor is the budget then. An adaptive run that finishes
    // within the floor finishes within any budget, so this is the run as it always was; one that
    // exceeds it is run again, beside the full loop again, once the budget is known.
    let first = if piecewise {
        // The full loop's step (it resolves the dither, so it resolves the slow field too).
        let h = options
            .rk4_step()
            .unwrap_or(options.period() / 64.0)
            .min(DEFAULT_MAX_STEP);
        averaged_method = format!(
            "{averaged_method}; only piecewise smooth, so integrated with fixed-step RK4 \
             (h = {h:.4e} s)"
        );
        fixed(h)
    } else {
        averaged_options(options.bound, 0)
    };
    let mut pair = run_pair(&model, options, &grid, &mut sys, averaged, &x0, &first);
    if let (Err(PairFailure::Averaged(IntegrateError::TooManySteps { .. }, _)), Ok(full)) =
        (&pair.averaged, &pair.full)
    {
        let adaptive = averaged_options(options.bound, full.0.stats.steps);
        if !piecewise && adaptive.max_steps > first.max_steps {
            pair = run_pair(&model, options, &grid, &mut sys, averaged, &x0, &adaptive);
        }
        if let Err(PairFailure::Averaged(IntegrateError::TooManySteps { .. }, _)) = &pair.averaged {
            let h = fallback_step(options);
            averaged_method = format!(
                "{averaged_method}; integrated with fixed-step RK4 (h = {h:.4e} s, the full \
                 loop's step) after the adaptive method exceeded its budget of {} steps",
                adaptive.max_steps
            );
            pair = run_pair(&model, options, &grid, &mut sys, averaged, &x0, &fixed(h));
        }
    }
    let (full, mut stream) = match pair.full {
        Ok(f) => f,
        Err(PairFailure::Full(error, partial)) | Err(PairFailure::Averaged(error, partial)) => {
            return Err(fail("closed loop", error, partial))
        }
    };
    let (avg, averaged_stream) = match pair.averaged {
        Ok(a) => a,
        Err(PairFailure::Full(error, partial)) | Err(PairFailure::Averaged(error, partial)) => {
            let mut failure = fail("averaged system", error, partial);
            failure.full_loop = Some(full.output);
            return Err(failure);
        }
    };
    stream.take_averaged(averaged_stream);
    if let Some(note) = averaged.resolution_note() {
        averaged_method = format!("{averaged_method}; {note}");
    }
    let metrics = stream.finish(&model);
    options.progress.set(1.0);
    Ok(Run {
        model,
        options: options.clone(),
        full,
        averaged: avg,
        averaged_method,
        metrics,
    })
}

/// The output times and the metric grid of a run, merged in time order (an output time first
/// when the two are equal, as [`run_sampled`] merges them) and computed on demand: only the
/// output times are stored, with their places in the merged order.
///
/// The integrator reads the times in order (validation, then sampling), so [`RunGrid::locate`]
/// starts from where the last call ended (`hint`) and is O(1) per call then; a far jump falls
/// back to a binary search. The hint is per grid, so each thread of a run has its own grid
/// (a clone: only the output times are stored).
#[derive(Clone)]
struct RunGrid {
    output: Vec<f64>,
    /// `place[i]`: the index of output time i in the merged order.
    place: Vec<usize>,
    t_end: f64,
    dt: f64,
    /// The metric grid is t_end − (k_max − j)·dt, j = 0..=k_max ([`metric_times`]).
    k_max: usize,
    /// The number of output times placed before the merged index of the last call.
    hint: std::cell::Cell<usize>,
    /// The merged times themselves, for a short run ([`RunGrid::with_merged`]): then a time is
    /// read by index, not located.
    merged: Option<std::sync::Arc<[f64]>>,
}

impl RunGrid {
    fn new(options: &RunOptions) -> Self {
        let output = output_times(options.t_end, options.samples);
        let t_end = options.t_end;
        let dt = options.period() / METRIC_SAMPLES_PER_PERIOD as f64;
        let k_max = (t_end / dt).floor() as usize;
        let mut g = RunGrid {
            output,
            place: Vec::new(),
            t_end,
            dt,
            k_max,
            hint: std::cell::Cell::new(0),
            merged: None,
        };
        // Metric times strictly before each output time: the grid is non-decreasing in j and
        // the output times are sorted, so one walk counts them all.
        let mut before = 0;
        g.place = (0..g.output.len())
            .map(|i| {
                let s = g.output[i];
                while before <= g.k_max && g.fine(before) < s {
                    before += 1;
                }
                i + before
            })
            .collect();
        g
    }

    /// The grid with its merged times stored (`len()` values), as [`SampleTimes::at`] gives
    /// them; for a run short enough that they fit beside its other buffers.
    ///
    /// [`SampleTimes::at`]: crate::integrate::SampleTimes::at
    fn with_merged(mut self) -> Self {
        let len = self.output.len() + self.fine_len();
        let mut times = Vec::with_capacity(len);
        let mut i = 0;
        for m in 0..len {
            if self.place.get(i) == Some(&m) {
                times.push(self.output[i]);
                i += 1;
            } else {
                times.push(self.fine(m - i));
            }
        }
        self.merged = Some(times.into());
        self
    }

    fn fine(&self, j: usize) -> f64 {
        self.t_end - (self.k_max - j) as f64 * self.dt
    }

    fn fine_len(&self) -> usize {
        self.k_max + 1
    }

    /// Output index of merged sample `m`, or the metric-grid index.
    fn locate(&self, m: usize) -> Result<usize, usize> {
        // `before`: the number of output times whose place is below m (`place` is strictly
        // increasing): a few steps from the last call's, else a binary search.
        let len = self.place.len();
        let mut before = self.hint.get().min(len);
        // Most calls: m is the one after the last, and the hint is right as it is.
        let below = before == 0 || self.place[before - 1] < m;
        if below && (before == len || self.place[before] >= m) {
            return if self.place.get(before) == Some(&m) {
                Ok(before)
            } else {
                Err(m - before)
            };
        }
        let mut found = false;
        for _ in 0..4 {
            if before > 0 && self.place[before - 1] >= m {
                before -= 1;
            } else if before < len && self.place[before] < m {
                before += 1;
            } else {
                found = true;
                break;
            }
        }
        if !found {
            before = self.place.partition_point(|&p| p < m);
        }
        self.hint.set(before);
        if self.place.get(before) == Some(&m) {
            Ok(before)
        } else {
            Err(m - before)
        }
    }
}

impl crate::integrate::SampleTimes for RunGrid {
    fn len(&self) -> usize {
        self.output.len() + self.fine_len()
    }
    #[inline]
    fn at(&self, m: usize) -> f64 {
        if let Some(times) = &self.merged {
            return times[m];
        }
        match self.locate(m) {
            Ok(i) => self.output[i],
            Err(j) => self.fine(j),
        }
    }
}

/// The last `cap` samples of the metric grid, in a ring.
struct FineTail {
    cap: usize,
    traj: Trajectory,
    next: usize,
}

impl FineTail {
    fn new(dim: usize, cap: usize, total: usize) -> Self {
        let mut traj = Trajectory::new(dim);
        let keep = cap.min(total);
        traj.t.reserve_exact(keep);
        traj.x.reserve_exact(keep * dim);
        FineTail { cap, traj, next: 0 }
    }

    #[inline]
    fn push(&mut self, t: f64, x: &[f64]) {
        if self.cap == 0 {
            return;
        }
        if self.traj.len() < self.cap {
            self.traj.t.push(t);
            self.traj.x.extend_from_slice(x);
        } else {
            let d = self.traj.dim;
            self.traj.t[self.next] = t;
            self.traj.x[self.next * d..(self.next + 1) * d].copy_from_slice(x);
            self.next = (self.next + 1) % self.cap;
        }
    }

    fn into_trajectory(mut self) -> Trajectory {
        let d = self.traj.dim;
        self.traj.t.rotate_left(self.next);
        self.traj.x.rotate_left(self.next * d);
        self.traj
    }
}

/// How one side of a pair run failed: the error and its output samples so far (large, but
/// made at most twice a run).
enum PairFailure {
    Full(IntegrateError, Trajectory),
    Averaged(IntegrateError, Trajectory),
}

/// Both systems of a run, each with its share of the metrics.
struct Pair {
    full: Side,
    averaged: Side,
}

/// One side of a pair run.
type Side = std::result::Result<(Sampled, metrics::MetricStream), PairFailure>;

/// Metric-grid samples of q sent from the full loop to the averaged system per message.
const DEVIATION_CHUNK: usize = 1024;

/// Integrate the full loop (on a second thread) and the averaged system (on this one) at once
/// over `grid`, each sample consumed as it is produced: output samples kept, metric-grid samples
/// fed to the metrics and kept in a [`FineTail`]; the full loop's q at each grid time goes to
/// the averaged side through a bounded channel, for the deviation between the two.
#[allow(clippy::too_many_arguments, clippy::result_large_err)]
fn run_pair(
    model: &Model,
    options: &RunOptions,
    grid: &RunGrid,
    sys: &mut ClosedLoop,
    averaged: &mut dyn AveragedField,
    x0: &[f64],
    averaged_opts: &Options,
) -> Pair {
    let n = model.n();
    // A short run's full-loop q on the whole metric grid fits in a few MB: both systems then
    // run one after the other on this thread, the channel holding every chunk (no thread to
    // start, no handing over). A longer run uses a second thread and a bounded channel.
    let serial =
        n > 0 && grid.fine_len().saturating_mul(n) <= SERIAL_GRID_VALUES && !threads_forced();
    let capacity = if serial {
        // One chunk per DEVIATION_CHUNK grid samples: the full side never waits.
        grid.fine_len() / DEVIATION_CHUNK + 2
    } else {
        4
    };
    let (send, receive) = std::sync::mpsc::sync_channel::<Vec<f64>>(capacity);
    // The grid remembers where it was last read, so each thread reads its own.
    let full_grid = grid.clone();
    {
        let full_side = move || {
            let grid = &full_grid;
            let control = ClosedLoop::new(model).expect("built once already");
            let mut stream = metrics::MetricStream::new(model);
            let mut probed = Probed {
                inner: &mut *sys,
                progress: &options.progress,
                offset: 0.0,
                weight: FULL_LOOP_SHARE,
                t_end: options.t_end,
                calls: 0,
            };
            let mut sink = PairSink::new(grid, x0.len(), options.fine_kept);
            let mut chunk = Vec::with_capacity(DEVIATION_CHUNK * n);
            let mut connected = true;
            let start = Instant::now();
            let result = crate::integrate::integrate_into(
                &mut probed,
                0.0,
                x0,
                grid,
                &options.integrator_options(),
                &mut |t: f64, x: &[f64]| {
                    if sink.sample(t, x) {
                        stream.full(t, x, &mut |t, x, u| control.control(t, x, u));
                        if connected {
                            for &q in &x[..n] {
                                chunk.push(q);
                            }
                            if chunk.len() == DEVIATION_CHUNK * n {
                                let full_chunk = std::mem::replace(
                                    &mut chunk,
                                    Vec::with_capacity(DEVIATION_CHUNK * n),
                                );
                                // The averaged side stopped (it failed): keep integrating.
                                connected = send.send(full_chunk).is_ok();
                            }
                        }
                    }
                },
            );
            if connected && !chunk.is_empty() {
                let _ = send.send(chunk);
            }
            drop(send);
            let seconds = start.elapsed().as_secs_f64();
            match result {
                Ok(stats) => Ok((sink.into_sampled(stats, seconds), stream)),
                Err(e) => Err(PairFailure::Full(e, sink.output)),
            }
        };
        let averaged_side = || {
            let mut plant = ClosedLoop::new(model).expect("built once already");
            let mut stream = metrics::MetricStream::new(model);
            let mut auto = Autonomous(&mut *averaged);
            let mut sink = PairSink::new(grid, x0.len(), options.fine_kept);
            // The chunk of the full loop's q being read, and where.
            let (mut pending, mut read) = (Vec::<f64>::new(), 0);
            let start = Instant::now();
            let result = crate::integrate::integrate_into(
                &mut auto,
                0.0,
                x0,
                grid,
                averaged_opts,
                &mut |t: f64, x: &[f64]| {
                    let _ = t;
                    if sink.sample(t, x) {
                        stream.averaged(x, plant.plant_mut());
                        if read == pending.len() {
                            if let Ok(c) = receive.recv() {
                                (pending, read) = (c, 0);
                            }
                        }
                        // Chunks hold whole samples of n values.
                        if let Some(q) = pending.get(read..read + n) {
                            stream.deviation(q, x);
                            read += n;
                        }
                    }
                },
            );
            drop(receive);
            let seconds = start.elapsed().as_secs_f64();
            match result {
                Ok(stats) => Ok((sink.into_sampled(stats, seconds), stream)),
                Err(e) => Err(PairFailure::Averaged(e, sink.output)),
            }
        };
        let (full, averaged) = if serial {
            let full = full_side();
            (full, averaged_side())
        } else {
            std::thread::scope(|scope| {
                let full = scope.spawn(full_side);
                let averaged = averaged_side();
                (full.join().expect("the full loop's thread"), averaged)
            })
        };
        Pair { full, averaged }
    }
}

/// Most full-loop values (metric-grid samples × n) of a run whose two systems run one after
/// the other ([`run_pair`]): 2^20 (8 MB, a 25 s mass_spring run at ω = 50 needs 25,466).
const SERIAL_GRID_VALUES: usize = 1 << 20;

/// One system's samples in the merged order of a [`RunGrid`]: output samples kept, metric-grid
/// samples kept in a [`FineTail`].
struct PairSink<'a> {
    grid: &'a RunGrid,
    m: usize,
    next_output: usize,
    output: Trajectory,
    fine: FineTail,
}

impl<'a> PairSink<'a> {
    fn new(grid: &'a RunGrid, dim: usize, fine_kept: usize) -> Self {
        let mut output = Trajectory::new(dim);
        output.t.reserve_exact(grid.output.len());
        output.x.reserve_exact(grid.output.len() * dim);
        PairSink {
            grid,
            m: 0,
            next_output: 0,
            output,
            fine: FineTail::new(dim, fine_kept, grid.fine_len()),
        }
    }

    /// Take the next sample; true when it is on the metric grid.
    #[inline]
    fn sample(&mut self, t: f64, x: &[f64]) -> bool {
        let m = self.m;
        self.m += 1;
        if self.grid.place.get(self.next_output) == Some(&m) {
            self.next_output += 1;
            self.output.t.push(t);
            self.output.x.extend_from_slice(x);
            false
        } else {
            self.fine.push(t, x);
            true
        }
    }

    fn into_sampled(self, stats: crate::integrate::Stats, seconds: f64) -> Sampled {
        Sampled {
            output: self.output,
            fine: self.fine.into_trajectory(),
            stats,
            seconds,
        }
    }
}

/// Whether a test asks even a short run to use two threads (never outside tests).
#[cfg(not(test))]
fn threads_forced() -> bool {
    false
}

#[cfg(test)]
fn threads_forced() -> bool {
    tests::FORCE_THREADS.with(|f| f.get())
}

#[cfg(test)]
mod tests {
    use super::*;

    thread_local! {
        /// Set by a test to run even a short run's two systems on two threads.
        pub(super) static FORCE_THREADS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
    }

    /// The same run on one thread and on two gives the same numbers, bit for bit.
    #[test]
    fn a_short_run_is_the_same_on_one_thread_and_on_two() {
        let model = mass_spring();
        let mut options = RunOptions::from_model(&model);
        options.t_end = 3.0;
        let serial = simulate(&model, &options).unwrap();
        FORCE_THREADS.with(|f| f.set(true));
        let threaded = simulate(&model, &options);
        FORCE_THREADS.with(|f| f.set(false));
        let threaded = threaded.unwrap();
        assert_eq!(serial.full.output, threaded.full.output);
        assert_eq!(serial.full.fine, threaded.full.fine);
        assert_eq!(serial.averaged.output, threaded.averaged.output);
        assert_eq!(serial.averaged.fine, threaded.averaged.fine);
        assert_eq!(
            format!("{:?}", serial.metrics),
            format!("{:?}", threaded.metrics)
        );
    }

    /// A test field: ẏ = rate(y) on every state but û (û′ = 0).
    struct Field {
        dim: usize,
        rate: fn(f64) -> f64,
    }

    impl AveragedField for Field {
        fn describe(&self) -> String {
            "test field".into()
        }
        fn dim(&self) -> usize {
            self.dim
        }
        fn field(&mut self, x: &[f64], dx: &mut [f64]) {
            for (d, v) in dx.iter_mut().zip(x) {
                *d = (self.rate)(*v);
            }
            dx[self.dim - 1] = 0.0;
        }
    }

    /// Slides on a discontinuity: x' = −sign(x − 0.5). An adaptive method crawls there; the run
    /// must still finish, on the fixed-step fallback, and say so.
    fn sliding(model: &Model) -> Field {
        Field {
            dim: 2 * model.n() + 1,
            rate: |v| -crate::expr::Func::Sign.apply(v - 0.5),
        }
    }

    /// ẏ = y² from y(0) = 3: y = 3/(1 − 3t) blows up at t = 1/3 and passes the bound 1e8 at
    /// t = 1/3 − 1/1e8.
    fn blow_up(model: &Model) -> Field {
        Field {
            dim: 2 * model.n() + 1,
            rate: |v| v * v,
        }
    }

    #[test]
    fn a_failing_averaged_system_keeps_the_completed_full_loop() {
        let model = Model::parse(
            include_str!("../../tests/fixtures/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap();
        let mut options = RunOptions::from_model(&model);
        options.t_end = 1.0;
        options.samples = 101;
        let failure = simulate_with(&model, &options, &mut blow_up(&model)).unwrap_err();
        assert_eq!(failure.system, "averaged system");
        let IntegrateError::Diverged { t, .. } = failure.error else {
            panic!("{}", failure.error)
        };
        let t_blow = 1.0 / 3.0 - 1e-8;
        assert!(
            (t - t_blow).abs() < 1e-6,
            "diverged at {t}, expected {t_blow}"
        );
        // The averaged samples stop before 1/3 (every 0.01 s: 0 … 0.33); the loop's are all kept,
        // equal to a run of the loop with an averaged field that does not fail.
        assert_eq!(failure.partial.t.len(), 34);
        let full = failure.full_loop.expect("the full loop completed");
        assert_eq!(full.t.len(), 101);
        let fine = simulate_with(&model, &options, &mut sliding(&model)).unwrap();
        assert_eq!(full.t, fine.full.output.t);
        assert_eq!(full.x, fine.full.output.x);
    }

    /// `integrator = "dop853"` in a model file selects DOP853 for the full loop, with the
    /// file's rtol and atol; its output agrees with DP5 at a tighter tolerance, in fewer steps.
    #[test]
    fn a_model_file_selects_dop853_for_the_full_loop() {
        let text = include_str!("../../tests/fixtures/mass_spring.toml");
        let adaptive = |name: &str, tol: &str| {
            let t = text.replace(
                "[simulation]\n",
                &format!("[simulation]\nintegrator = \"{name}\"\nrtol = {tol}\natol = {tol}\n"),
            );
            assert_ne!(t, text, "the fixture has a [simulation] table");
            Model::parse(&t, "mass_spring.toml", "mass_spring").unwrap()
        };
        let model = adaptive("dop853", "1e-10");
        assert!(matches!(
            model.simulation.integrator,
            IntegratorChoice::Dop853 { rtol, atol } if rtol == 1e-10 && atol == 1e-10
        ));
        let mut options = RunOptions::from_model(&model);
        options.t_end = 2.0;
        assert_eq!(options.integrator_name(), "dop853");
        assert!(matches!(
            options.integrator_options().method,
            crate::integrate::Method::Dop853 { rtol, h_max, .. }
                if rtol == 1e-10 && h_max == options.period() / 8.0
        ));
        let dop = simulate(&model, &options).unwrap();
        let reference = adaptive("dp5", "1e-13");
        assert!(matches!(
            reference.simulation.integrator,
            IntegratorChoice::Dp5 { .. }
        ));
        let ref_options = RunOptions {
            integrator: reference.simulation.integrator,
            ..options.clone()
        };
        assert_eq!(ref_options.integrator_name(), "dp5");
        let dp5 = simulate(&reference, &ref_options).unwrap();
        let worst = dop
            .full
            .output
            .x
            .iter()
            .zip(&dp5.full.output.x)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "dop853 1e-10 vs dp5 1e-13: max difference {worst:.2e}; steps {} vs {}",
            dop.full.stats.steps, dp5.full.stats.steps
        );
        // Measured 5.3e-9 (DOP853's own error; DP5 at 1e-13 is far closer), pinned within a
        // factor 3 both ways; 218 steps against DP5's 4356.
        assert!((1.7e-9..=1.6e-8).contains(&worst), "{worst:e}");
        assert!(dop.full.stats.steps * 10 < dp5.full.stats.steps);
        // steps_per_period belongs to rk4.
        let bad = text.replace(
            "[simulation]\n",
            "[simulation]\nintegrator = \"dop853\"\nsteps_per_period = 100\n",
        );
        let err = Model::parse(&bad, "mass_spring.toml", "mass_spring").unwrap_err();
        assert!(
            err.to_string().contains(
                "steps_per_period applies to integrator = \"rk4\"; dop853 takes rtol and atol"
            ),
            "{err}"
        );
    }

    /// The progress counter is shared by clones of the options, moves while the run goes (read
    /// from another thread) and ends at 1.
    #[test]
    fn progress_is_reported_to_another_thread() {
        let model = Model::parse(
            include_str!("../../tests/fixtures/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap();
        let options = RunOptions::from_model(&model);
        let probe = options.progress.clone();
        let done = std::sync::atomic::AtomicBool::new(false);
        /// Sets `done` when dropped, so the watcher also stops when the run panics (the scope
        /// waits for the watcher before it passes the panic on).
        struct Stop<'a>(&'a std::sync::atomic::AtomicBool);
        impl Drop for Stop<'_> {
            fn drop(&mut self) {
                self.0.store(true, std::sync::atomic::Ordering::Relaxed);
            }
        }
        let (seen, ok) = std::thread::scope(|s| {
            let watcher = s.spawn(|| {
                let mut seen = Vec::new();
                // Until the run returns or panics: a failing run must not hang this.
                while !done.load(std::sync::atomic::Ordering::Relaxed) {
                    seen.push(probe.fraction());
                    std::thread::sleep(std::time::Duration::from_micros(200));
                }
                seen
            });
            let stop = Stop(&done);
            let ok = simulate(&model, &options).is_ok();
            drop(stop);
            (watcher.join().unwrap(), ok)
        });
        assert!(ok, "the run failed");
        assert_eq!(options.progress.fraction(), 1.0);
        assert!(
            seen.windows(2).all(|w| w[0] <= w[1]),
            "not monotone: {seen:?}"
        );
        assert!(
            seen.iter().any(|&f| f > 0.0 && f < FULL_LOOP_SHARE),
            "no intermediate value among {} readings",
            seen.len()
        );
    }

    fn mass_spring() -> Model {
        Model::parse(
            include_str!("../../tests/fixtures/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap()
    }

    /// The streamed run's samples equal [`run_sampled`]'s on the stored grids bit for bit (full
    /// loop with RK4 and DP5, averaged system), and a small `fine_kept` keeps exactly the tail
    /// of the whole grid without changing a metric.
    #[test]
    fn the_streamed_run_equals_the_stored_run_and_keeps_the_tail() {
        let model = mass_spring();
        for integrator in [
            model.simulation.integrator,
            IntegratorChoice::Dp5 {
                rtol: 1e-8,
                atol: 1e-10,
            },
        ] {
            let mut options = RunOptions::from_model(&model);
            options.t_end = 3.0;
            options.samples = 777;
            options.integrator = integrator;
            let run = simulate(&model, &options).unwrap();
            let out_t = output_times(options.t_end, options.samples);
            let fine_t = metric_times(options.t_end, options.period());
            let mut sys = ClosedLoop::new(&run.model).unwrap();
            let Outcome::Completed(full) = run_sampled(
                &mut sys,
                &model.initial_state(),
                &out_t,
                &fine_t,
                &options.integrator_options(),
            ) else {
                panic!("the stored run failed")
            };
            assert_eq!(run.full.output, full.output, "{integrator:?}");
            assert_eq!(run.full.fine, full.fine, "{integrator:?}");
            assert_eq!(run.full.stats, full.stats);
            let mut avg = QuadratureAverage::new(&run.model, options.average_nodes).unwrap();
            let Outcome::Completed(averaged) = run_sampled(
                &mut Autonomous(&mut avg),
                &model.initial_state(),
                &out_t,
                &fine_t,
                &averaged_options(options.bound, full.stats.steps),
            ) else {
                panic!("the stored averaged run failed")
            };
            assert_eq!(run.averaged.output, averaged.output);
            assert_eq!(run.averaged.fine, averaged.fine);

            let kept = 300;
            let tail = simulate(
                &model,
                &RunOptions {
                    fine_kept: kept,
                    ..options.clone()
                },
            )
            .unwrap();
            let k = full.fine.len();
            assert!(k > kept);
            assert_eq!(tail.full.fine.t, full.fine.t[k - kept..]);
            assert_eq!(tail.full.fine.x, full.fine.x[(k - kept) * 3..]);
            assert_eq!(tail.averaged.fine.t, averaged.fine.t[k - kept..]);
            assert_eq!(format!("{:?}", tail.metrics), format!("{:?}", run.metrics));
            assert_eq!(tail.full.output, run.full.output);
        }
    }

    /// A run of more than 31,250 dither periods (once refused) completes, with the output
    /// bounded by `samples` and the kept grid by `fine_kept`; compare, which stores the whole
    /// grid, still refuses it by name; an output that cannot fit is refused.
    #[test]
    fn a_run_of_more_periods_than_the_old_limit_completes() {
        let model = mass_spring();
        let mut options = RunOptions::from_model(&model);
        // ω = 50 rad/s: 32,000 periods at h = T/16 (RK4), which keeps the test short.
        options.t_end = 32_000.0 * options.period();
        options.integrator = IntegratorChoice::Rk4 {
            steps_per_period: Some(16),
        };
        options.samples = 1000;
        options.fine_kept = 10 * METRIC_SAMPLES_PER_PERIOD;
        let periods = options.t_end / options.period();
        assert!(periods > (MAX_SAMPLES / METRIC_SAMPLES_PER_PERIOD) as f64);
        assert!(matches!(
            options.validate_stored_grid(),
            Err(Error::TooManyPeriods { .. })
        ));
        let run = simulate(&model, &options).unwrap();
        assert_eq!(run.full.output.len(), 1000);
        assert_eq!(run.full.fine.len(), options.fine_kept);
        assert_eq!(run.full.fine.t.last(), Some(&options.t_end));
        assert_eq!(run.full.stats.steps, 32_000 * 16);
        // Settled long ago: the period mean sits at the target.
        assert!(run.metrics.final_error.unwrap() < 0.02, "{:?}", run.metrics);
        assert!(run.metrics.settling_time.is_some());
        let too_many = RunOptions {
            samples: MAX_SAMPLES + 1,
            ..options.clone()
        };
        assert!(matches!(
            too_many.validate(),
            Err(Error::TooManySamples { .. })
        ));
    }

    /// The grid's stepping from its last index gives what a binary search gives, read in order,
    /// backwards and by jumps; and its times are run_sampled's merge of the two lists.
    #[test]
    fn the_run_grid_reads_any_order_as_a_binary_search() {
        let model = mass_spring();
        let mut options = RunOptions::from_model(&model);
        options.t_end = 3.0;
        options.samples = 777;
        let grid = RunGrid::new(&options);
        let searched = |m: usize| match grid.place.binary_search(&m) {
            Ok(i) => Ok(i),
            Err(before) => Err(m - before),
        };
        let n = crate::integrate::SampleTimes::len(&grid);
        let mut order: Vec<usize> = (0..n).collect();
        order.extend((0..n).rev());
        let mut rng = crate::test_rng::Rng::new(11);
        order.extend((0..5000).map(|_| rng.below(n)));
        for m in order {
            assert_eq!(grid.locate(m), searched(m), "merged index {m}");
        }
        let mut merged = output_times(options.t_end, options.samples);
        merged.extend(metric_times(options.t_end, options.period()));
        merged.sort_by(f64::total_cmp);
        let read: Vec<f64> = (0..n)
            .map(|m| crate::integrate::SampleTimes::at(&grid, m))
            .collect();
        assert_eq!(read, merged);
        // The stored merge reads the same times, by index.
        let stored = grid.clone().with_merged();
        let read: Vec<f64> = (0..n)
            .map(|m| crate::integrate::SampleTimes::at(&stored, m))
            .collect();
        assert_eq!(read, merged);
    }

    #[test]
    fn a_crawling_averaged_system_falls_back_to_fixed_steps() {
        let model = Model::parse(
            include_str!("../../tests/fixtures/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap();
        let mut options = RunOptions::from_model(&model);
        options.t_end = 5.0;
        let mut field = sliding(&model);
        let run = simulate_with(&model, &options, &mut field).unwrap();
        assert!(
            run.averaged_method.contains("fixed-step RK4"),
            "{}",
            run.averaged_method
        );
        // The full loop's step: the file's h just under 1e-4 s, 1257 steps per period.
        let h = options.period() / 1257.0;
        assert_eq!(fallback_step(&options), h);
        let expected = (options.t_end / h).round();
        let got = run.averaged.stats.steps as f64;
        assert!(
            (got - expected).abs() <= 2.0,
            "{got} steps, expected {expected}"
        );
        // x(0) = 3 slides down to 0.5 at t = 2.5 and stays there (within one step's chatter).
        let last = run.averaged.output.row(run.averaged.output.t.len() - 1)[0];
        assert!((last - 0.5).abs() <= 2.0 * h, "x(t_end) = {last}");
    }
}
