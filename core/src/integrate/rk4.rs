//! Classical fourth-order Runge–Kutta on a fixed grid.

use super::{
    check_step_args, describe_violation, first_violation, is_positive_finite, IntegrateError,
    OdeSystem, Options, SampleTimes, Sink, Stats, Trajectory,
};

/// Samples this close to a grid point (relative to h) are taken as that grid point,
/// so times like `k as f64 * 0.1` are not hit by a near-zero partial step.
const SNAP: f64 = 1e-9;

/// Largest grid index the driver accepts: beyond 2^52 `i as f64` stops being exact.
const MAX_GRID_INDEX: f64 = 4_503_599_627_370_496.0;

/// One classical RK4 step with preallocated stage buffers.
#[derive(Clone, Debug)]
pub struct Rk4Stepper {
    dim: usize,
    k1: Vec<f64>,
    k2: Vec<f64>,
    k3: Vec<f64>,
    k4: Vec<f64>,
    tmp: Vec<f64>,
}

impl Rk4Stepper {
    /// Stepper for systems of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            k1: vec![0.0; dim],
            k2: vec![0.0; dim],
            k3: vec![0.0; dim],
            k4: vec![0.0; dim],
            tmp: vec![0.0; dim],
        }
    }

    /// State dimension this stepper was built for.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Advances `x` at time `t` by one step of size `h`, writing the result into `out`.
    ///
    /// Returns [`IntegrateError::StepDimensions`] if the lengths of `x`, `out` or the
    /// system differ from [`Rk4Stepper::dim`], or [`IntegrateError::NonFiniteStep`] if
    /// `t`/`h` are not finite.
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<(), IntegrateError> {
        check_step_args(self.dim, sys.dim(), t, h, x.len(), out.len())?;
        self.step_to(sys, t, h, t + h, x, out);
        Ok(())
    }

    /// The step itself; `t_next` is passed separately so grid callers can use the
    /// exact grid time `t0 + (i+1)·h` for the last stage instead of `t + h`.
    /// Lengths must already be checked.
    #[inline]
    pub(crate) fn step_to<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_next: f64,
        x: &[f64],
        out: &mut [f64],
    ) {
        let n = self.dim;
        let x = &x[..n];
        let out = &mut out[..n];
        let hh = 0.5 * h;
        let t_mid = t + hh;

        sys.rhs(t, x, &mut self.k1);
        for ((s, &xi), &k) in self.tmp.iter_mut().zip(x).zip(&self.k1) {
            *s = xi + hh * k;
        }
        sys.rhs(t_mid, &self.tmp, &mut self.k2);
        for ((s, &xi), &k) in self.tmp.iter_mut().zip(x).zip(&self.k2) {
            *s = xi + hh * k;
        }
        sys.rhs(t_mid, &self.tmp, &mut self.k3);
        for ((s, &xi), &k) in self.tmp.iter_mut().zip(x).zip(&self.k3) {
            *s = xi + h * k;
        }
        sys.rhs(t_next, &self.tmp, &mut self.k4);

        let (k1, k2, k3, k4) = (&self.k1[..n], &self.k2[..n], &self.k3[..n], &self.k4[..n]);
        let h6 = h / 6.0;
        for (i, o) in out.iter_mut().enumerate() {
            *o = x[i] + h6 * ((k1[i] + k4[i]) + 2.0 * (k2[i] + k3[i]));
        }
    }
}

/// The step used by the grid driver: [`Rk4Stepper`] for any dimension, [`FixedRk4`] for small
/// ones, where stage vectors are arrays the compiler can keep in registers.
pub(crate) trait Rk4Kernel {
    fn step_to<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_next: f64,
        x: &[f64],
        out: &mut [f64],
    );
}

impl Rk4Kernel for Rk4Stepper {
    #[inline]
    fn step_to<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_next: f64,
        x: &[f64],
        out: &mut [f64],
    ) {
        Rk4Stepper::step_to(self, sys, t, h, t_next, x, out)
    }
}

/// RK4 with stage vectors of a dimension known at compile time; same arithmetic, in the same
/// order, as [`Rk4Stepper`], so both give bit-equal results.
pub(crate) struct FixedRk4<const N: usize> {
    k: [[f64; N]; 4],
    tmp: [f64; N],
}

impl<const N: usize> FixedRk4<N> {
    pub(crate) fn new() -> Self {
        FixedRk4 {
            k: [[0.0; N]; 4],
            tmp: [0.0; N],
        }
    }
}

impl<const N: usize> Rk4Kernel for FixedRk4<N> {
    #[inline]
    fn step_to<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        t_next: f64,
        x: &[f64],
        out: &mut [f64],
    ) {
        let (Some(x), Some(out)) = (x.get(..N), out.get_mut(..N)) else {
            return;
        };
        let hh = 0.5 * h;
        let t_mid = t + hh;
        let [k1, k2, k3, k4] = &mut self.k;
        let tmp = &mut self.tmp;
        sys.rhs(t, x, k1);
        for i in 0..N {
            tmp[i] = x[i] + hh * k1[i];
        }
        sys.rhs(t_mid, tmp, k2);
        for i in 0..N {
            tmp[i] = x[i] + hh * k2[i];
        }
        sys.rhs(t_mid, tmp, k3);
        for i in 0..N {
            tmp[i] = x[i] + h * k3[i];
        }
        sys.rhs(t_next, tmp, k4);
        let h6 = h / 6.0;
        for i in 0..N {
            out[i] = x[i] + h6 * ((k1[i] + k4[i]) + 2.0 * (k2[i] + k3[i]));
        }
    }
}

/// Where a sample time sits on the grid.
enum Slot {
    /// Exactly (within `SNAP·h`) grid point `i`.
    Grid(u64),
    /// Strictly between grid points `i` and `i+1`.
    After(u64),
}

/// The grid `t0 + i·h`; times are always recomputed from the index so that
/// millions of steps do not accumulate rounding in t.
#[derive(Clone, Copy)]
struct Grid {
    t0: f64,
    h: f64,
}

impl Grid {
    #[inline]
    fn at(self, i: u64) -> f64 {
        self.t0 + i as f64 * self.h
    }

    /// Locates `s >= t0`; the division only gives a first guess, which is then
    /// corrected against `at()` itself so rounding cannot misplace a sample.
    fn locate(self, s: f64) -> Slot {
        let guess = ((s - self.t0) / self.h).floor();
        let mut m = if guess > 0.0 { guess as u64 } else { 0 };
        // A few iterations suffice: validation keeps h far above the rounding of t.
        for _ in 0..4 {
            if self.at(m + 1) <= s {
                m += 1;
            } else {
                break;
            }
        }
        for _ in 0..4 {
            if m > 0 && self.at(m) > s {
                m -= 1;
            } else {
                break;
            }
        }
        let tol = SNAP * self.h;
        if (s - self.at(m)).abs() <= tol {
            Slot::Grid(m)
        } else if (self.at(m + 1) - s).abs() <= tol {
            Slot::Grid(m + 1)
        } else {
            Slot::After(m)
        }
    }
}

/// Fixed-step driver; input already passed `validate_common`. Small systems get a stepper
/// specialised to their dimension.
pub(crate) fn integrate_rk4<S: OdeSystem + ?Sized, T: SampleTimes + ?Sized, K: Sink + ?Sized>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &T,
    h: f64,
    opts: &Options,
    sink: &mut K,
) -> Result<Stats, IntegrateError> {
    macro_rules! fixed {
        ($($n:literal)*) => {
            match x0.len() {
                $($n => drive(FixedRk4::<$n>::new(), sys, t0, x0, times, h, opts, sink),)*
                n => drive(Rk4Stepper::new(n), sys, t0, x0, times, h, opts, sink),
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8 9)
}

#[allow(clippy::too_many_arguments)]
fn drive<R: Rk4Kernel, S: OdeSystem + ?Sized, T: SampleTimes + ?Sized, K: Sink + ?Sized>(
    mut stepper: R,
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &T,
    h: f64,
    opts: &Options,
    sink: &mut K,
) -> Result<Stats, IntegrateError> {
    if !is_positive_finite(h) {
        return Err(IntegrateError::NotPositiveFinite {
            what: "RK4 step h",
            value: h,
        });
    }
    let n = x0.len();
    let t_last = times.last().unwrap_or(t0);
    // h must stay resolvable against |t|, or consecutive grid times would coincide.
    let t_scale = t0.abs().max(t_last.abs());
    if h <= 8.0 * f64::EPSILON * t_scale {
        return Err(IntegrateError::StepUnresolvable { h, t_scale });
    }
    if (t_last - t0) / h >= MAX_GRID_INDEX {
        return Err(IntegrateError::GridTooLong { h, t_last });
    }

    // The grid is laid back from the last sample time, so that time is a grid point: a run's
    // metric grid (T/128 back from t_end) then falls on the steps whenever h divides T/128, and
    // costs no side steps. When t_last − t0 is not a whole number of steps, the first step is
    // the short one, from t0 to the first grid point after it.
    let steps = ((t_last - t0) / h - SNAP).ceil().max(0.0);
    let anchor = t_last - steps * h;
    let anchor = if (anchor - t0).abs() <= SNAP * h {
        t0
    } else {
        anchor
    };
    let grid = Grid { t0: anchor, h };
    // The time of the state with grid index i: t0 itself for i = 0 (it may lie after the
    // grid's first point), the grid point otherwise.
    let time_of = |i: u64| if i == 0 { t0 } else { grid.at(i) };
    let bound = opts.bound;
    sink.reserve(n, times.len())?;
    let mut x = x0.to_vec();
    let mut x_next = vec![0.0; n];
    let mut x_sample = vec![0.0; n];
    // `i` is both the grid index of `x` and the number of grid steps taken.
    let mut i: u64 = 0;
    let mut partial_steps: u64 = 0;
    let stats = |i: u64, partial_steps: u64| Stats {
        steps: i,
        rejected: 0,
        rhs_evals: 4 * (i + partial_steps),
    };

    for idx in 0..times.len() {
        let s = times.at(idx);
        let (target, on_grid) = match grid.locate(s) {
            Slot::Grid(k) => (k, true),
            // t0 itself (or within the snap of it), when t0 is not a grid point.
            Slot::After(0) if (s - t0).abs() <= SNAP * h => (0, true),
            Slot::After(k) => (k, false),
        };
        if target > i {
            // Cap the run by the step budget once, keeping the inner loop free of that check.
            let budget = opts.max_steps.saturating_sub(i);
            let end = if target - i > budget {
                i + budget
            } else {
                target
            };
            while i < end {
                let t_next = grid.at(i + 1);
                if i == 0 {
                    let t = time_of(0);
                    stepper.step_to(sys, t, t_next - t, t_next, &x, &mut x_next);
                } else {
                    stepper.step_to(sys, grid.at(i), h, t_next, &x, &mut x_next);
                }
                i += 1;
                if let Some(j) = first_violation(&x_next, bound) {
                    return Err(IntegrateError::Diverged {
                        t: t_next,
                        what: describe_violation(j, x_next[j], bound),
                        partial: Trajectory::default(),
                        stats: stats(i, partial_steps),
                    });
                }
                std::mem::swap(&mut x, &mut x_next);
            }
            if i < target {
                return Err(IntegrateError::TooManySteps {
                    t: time_of(i),
                    max_steps: opts.max_steps,
                    partial: Trajectory::default(),
                    stats: stats(i, partial_steps),
                });
            }
        }
        if on_grid {
            sink.sample(s, &x);
        } else {
            // Side step into a scratch buffer: the grid state `x` is left untouched.
            let ti = time_of(i);
            stepper.step_to(sys, ti, s - ti, s, &x, &mut x_sample);
            partial_steps += 1;
            if let Some(j) = first_violation(&x_sample, bound) {
                return Err(IntegrateError::Diverged {
                    t: s,
                    what: describe_violation(j, x_sample[j], bound),
                    partial: Trajectory::default(),
                    stats: stats(i, partial_steps),
                });
            }
            sink.sample(s, &x_sample);
        }
    }
    Ok(stats(i, partial_steps))
}
