//! One run: the full closed loop and its averaged system from the same initial state, sampled
//! for output and on a fine grid for the metrics.

use crate::average::{AveragedField, QuadratureAverage};
use crate::error::{Error, Result};
use crate::esc::ClosedLoop;
use crate::integrate::{IntegrateError, Options, Stats, Trajectory};
use crate::lifted::{lift_within, LiftedRun};
use crate::metrics::Metrics;
use crate::model::{IntegratorChoice, Model, DEFAULT_MAX_STEP};

pub use crate::metrics::METRIC_SAMPLES_PER_PERIOD;

mod grid;
mod pair;
mod progress;
mod sampled;

use grid::RunGrid;
use pair::{run_pair, PairFailure, SERIAL_GRID_VALUES};
pub use progress::Progress;
pub use sampled::{metric_times, output_times, run_sampled, Outcome};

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

/// Options of the averaged system's integrator: it is usually smooth and slow, so an adaptive
/// method with a tight tolerance is both faster and more accurate than the loop's fixed step.
/// Its step budget is a small multiple of the full loop's ([`AVERAGED_STEP_BUDGET`]).
pub fn averaged_options(bound: f64, full_steps: u64) -> Options {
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

#[cfg(test)]
mod tests {
    use super::progress::FULL_LOOP_SHARE;
    use super::*;
    use crate::average::Autonomous;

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
            include_str!("../../../tests/fixtures/mass_spring.toml"),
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
        let text = include_str!("../../../tests/fixtures/mass_spring.toml");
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
            include_str!("../../../tests/fixtures/mass_spring.toml"),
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
            include_str!("../../../tests/fixtures/mass_spring.toml"),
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
            include_str!("../../../tests/fixtures/mass_spring.toml"),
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
