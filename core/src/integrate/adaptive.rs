//! The adaptive stepping loop shared by the embedded Dormand–Prince pairs (DP5 and DOP853):
//! step-size control, the final step clipped onto the last sample time, dense output for samples
//! inside a step, divergence and step-count limits.

use super::{
    describe_violation, first_violation, is_positive, is_positive_finite, IntegrateError,
    OdeSystem, Options, SampleTimes, Sink, StateBuf, Stats, Trajectory, Violation,
};

/// Whether (t, x) is bit for bit the point (t0, x0) a stage was computed at: the steppers
/// reuse stages (a retried step, FSAL) only then.
pub(crate) fn same_point(t: f64, x: &[f64], t0: f64, x0: &[f64]) -> bool {
    t.to_bits() == t0.to_bits() && x.iter().zip(x0).all(|(a, b)| a.to_bits() == b.to_bits())
}

/// Step-size controller constants of one pair: accepted steps grow by
/// `safety · err^(−alpha) · err_prev^beta`, clamped to `[min_factor, max_factor]` (and to 1 right
/// after a rejection); rejected steps shrink by `safety · err^(−reject_exponent)`, at most to
/// `min_factor`.
pub(crate) struct Control {
    pub safety: f64,
    pub min_factor: f64,
    pub max_factor: f64,
    pub alpha: f64,
    pub beta: f64,
    pub reject_exponent: f64,
    /// Floor on the previous error so one near-exact step does not blow up the PI term.
    pub err_floor: f64,
}

/// What the loop needs from a stepper of an embedded pair. Stages live in the stepper; the loop
/// only sees the start, the end state and the error norm of each attempt.
pub(crate) trait Embedded {
    /// The pair's controller.
    const CONTROL: Control;
    /// Sets the step start and evaluates the first stage there.
    fn load<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, t: f64, x: &[f64]);
    /// A starting step from the problem (requires a loaded start).
    fn initial_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h_max: f64, span: f64) -> f64;
    /// One attempt of size `h` ending at `t_next`; the error norm (accept when `<= 1`, `+inf`
    /// when non-finite).
    fn attempt<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h: f64, t_next: f64) -> f64;
    /// Called once on an accepted step, before dense output and [`Embedded::accept`]: stages
    /// needed only by accepted steps (DOP853's f at the step end).
    fn finish<S: OdeSystem + ?Sized>(&mut self, sys: &mut S);
    /// Called before the first dense sample inside an accepted step: DOP853's extra stages, and
    /// for both pairs the step's interpolation coefficients, so each sample of the step costs
    /// only its polynomial.
    fn prepare_dense<S: OdeSystem + ?Sized>(&mut self, sys: &mut S);
    /// The continuous extension of the last step at θ (prepared).
    fn dense_into(&self, theta: f64, out: &mut [f64]);
    /// Moves the start to the end of the last step (FSAL).
    fn accept(&mut self);
    /// End state of the last attempt.
    fn end_state(&self) -> &[f64];
    /// Whether the last attempt produced non-finite numbers.
    fn last_nonfinite(&self) -> bool;
    /// Right-hand side evaluations so far.
    fn rhs_evals(&self) -> u64;
}

/// An embedded pair whose stepper can keep its vectors in any [`StateBuf`].
pub(crate) trait Pair {
    /// The pair's stepper over buffers `B`.
    type Stepper<B: StateBuf>: Embedded;
    /// A stepper for `dim` components (an array's length must be `dim`), with the checks and
    /// errors of [`super::Dp5Stepper::new`].
    fn build<B: StateBuf>(
        dim: usize,
        rtol: f64,
        atol: &[f64],
    ) -> Result<Self::Stepper<B>, IntegrateError>;
}

/// Method parameters borrowed from [`super::Method::Dp5`] or [`super::Method::Dop853`].
pub(crate) struct Params<'a> {
    pub rtol: f64,
    pub atol: &'a [f64],
    pub h_init: Option<f64>,
    pub h_max: f64,
}

/// [`drive`] with pair `P`'s stepper, its vectors in arrays for 3, 5 and 7 components (the
/// closed loops and averaged systems of one, two and three coordinates: 2n + 1 states) and in
/// `Vec`s otherwise; input already passed `validate_common`.
pub(crate) fn drive_pair<
    P: Pair,
    S: OdeSystem + ?Sized,
    T: SampleTimes + ?Sized,
    K: Sink + ?Sized,
>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &T,
    p: &Params<'_>,
    opts: &Options,
    sink: &mut K,
) -> Result<Stats, IntegrateError> {
    macro_rules! fixed {
        ($($n:literal)*) => {
            match x0.len() {
                $($n => {
                    let mut st = P::build::<[f64; $n]>($n, p.rtol, p.atol)?;
                    drive(&mut st, sys, t0, x0, times, p.h_init, p.h_max, opts, sink)
                })*
                n => {
                    let mut st = P::build::<Vec<f64>>(n, p.rtol, p.atol)?;
                    drive(&mut st, sys, t0, x0, times, p.h_init, p.h_max, opts, sink)
                }
            }
        };
    }
    fixed!(3 5 7)
}

/// Adaptive driver; input already passed `validate_common`, and `st` was built for `x0.len()`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn drive<
    P: Embedded,
    S: OdeSystem + ?Sized,
    T: SampleTimes + ?Sized,
    K: Sink + ?Sized,
>(
    st: &mut P,
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &T,
    h_init: Option<f64>,
    h_max: f64,
    opts: &Options,
    sink: &mut K,
) -> Result<Stats, IntegrateError> {
    let ctl = &P::CONTROL;
    let n = x0.len();
    if let Some(h) = h_init {
        if !is_positive_finite(h) {
            return Err(IntegrateError::NotPositiveFinite {
                what: "h_init",
                value: h,
            });
        }
    }
    if !is_positive(h_max) {
        return Err(IntegrateError::NotPositive {
            what: "h_max",
            value: h_max,
        });
    }

    let bound = opts.bound;
    sink.reserve(n, times.len())?;
    let mut stats = Stats::default();
    let mut idx = 0;
    while idx < times.len() && times.at(idx) <= t0 {
        sink.sample(times.at(idx), x0);
        idx += 1;
    }
    let Some(t_end) = times.last() else {
        return Ok(stats);
    };
    if idx == times.len() {
        return Ok(stats);
    }

    let mut sample = vec![0.0; n];
    st.load(sys, t0, x0);
    let span = t_end - t0;
    let mut h = match h_init {
        Some(h) => h,
        None => st.initial_step(sys, h_max, span),
    }
    .min(h_max);
    let mut t = t0;
    let mut err_prev = ctl.err_floor;
    let mut rejected_last = false;

    loop {
        stats.rhs_evals = st.rhs_evals();
        if stats.steps + stats.rejected >= opts.max_steps {
            return Err(IntegrateError::TooManySteps {
                t,
                max_steps: opts.max_steps,
                partial: Trajectory::default(),
                stats,
            });
        }
        let remaining = t_end - t;
        // Stretch by up to 1% rather than leave a sliver of a final step.
        let last = remaining <= 1.01 * h && remaining <= h_max;
        // Below this, t + h rounds back to (nearly) t and no progress is possible; a
        // final step lands exactly on t_end, so it may be as short as it needs to be.
        let h_min = (16.0 * f64::EPSILON * t.abs()).max(f64::MIN_POSITIVE);
        if !last && h < h_min {
            if st.last_nonfinite() {
                let x1 = st.end_state();
                let what = match first_violation(x1, f64::INFINITY) {
                    Some(j) => Violation::EveryAttemptNonFinite {
                        component: Some(j),
                        value: x1[j],
                    },
                    None => Violation::EveryAttemptNonFinite {
                        component: None,
                        value: f64::NAN,
                    },
                };
                return Err(IntegrateError::Diverged {
                    t,
                    what,
                    partial: Trajectory::default(),
                    stats,
                });
            }
            return Err(IntegrateError::StepSizeTooSmall {
                t,
                h,
                partial: Trajectory::default(),
                stats,
            });
        }
        let (h_step, t_new) = if last { (remaining, t_end) } else { (h, t + h) };
        let err = st.attempt(sys, h_step, t_new);

        if err <= 1.0 {
            stats.steps += 1;
            stats.rhs_evals = st.rhs_evals();
            if let Some(j) = first_violation(st.end_state(), bound) {
                return Err(IntegrateError::Diverged {
                    t: t_new,
                    what: describe_violation(j, st.end_state()[j], bound),
                    partial: Trajectory::default(),
                    stats,
                });
            }
            st.finish(sys);
            let mut prepared = false;
            // One read of each time (a computed grid is not free to read).
            while idx < times.len() {
                let s = times.at(idx);
                if s > t_new {
                    break;
                }
                if s == t_new {
                    sink.sample(s, st.end_state());
                } else {
                    if !prepared {
                        st.prepare_dense(sys);
                        prepared = true;
                    }
                    st.dense_into((s - t) / h_step, &mut sample);
                    if let Some(j) = first_violation(&sample, bound) {
                        stats.rhs_evals = st.rhs_evals();
                        return Err(IntegrateError::Diverged {
                            t: s,
                            what: describe_violation(j, sample[j], bound),
                            partial: Trajectory::default(),
                            stats,
                        });
                    }
                    sink.sample(s, &sample);
                }
                idx += 1;
            }
            st.accept();
            t = t_new;
            if last || idx == times.len() {
                break;
            }
            let mut fac = if err > 0.0 {
                ctl.safety * err.powf(-ctl.alpha) * err_prev.powf(ctl.beta)
            } else {
                ctl.max_factor
            };
            fac = fac.clamp(ctl.min_factor, ctl.max_factor);
            if rejected_last {
                // Growing right after a rejection tends to cause another one.
                fac = fac.min(1.0);
            }
            err_prev = err.max(ctl.err_floor);
            h = (h_step * fac).min(h_max);
            rejected_last = false;
        } else {
            stats.rejected += 1;
            // err = +inf (non-finite trial) gives safety·0, i.e. the strongest cut.
            let fac = (ctl.safety * err.powf(-ctl.reject_exponent)).clamp(ctl.min_factor, 1.0);
            h = h_step * fac;
            rejected_last = true;
        }
    }
    stats.rhs_evals = st.rhs_evals();
    Ok(stats)
}
