//! ODE integrators for the closed-loop simulations.
//!
//! Three methods are provided behind one driver, [`integrate`]:
//!
//! * [`Method::Rk4`]: classical fourth-order Runge–Kutta on the fixed grid
//!   `t0 + i·h`, the method the reference results were produced with;
//! * [`Method::Dp5`]: adaptive Dormand–Prince 5(4) with FSAL, a PI step-size
//!   controller and the fourth-order continuous extension for output;
//! * [`Method::Dop853`]: adaptive Dormand–Prince 8(5,3) with FSAL, the combined
//!   fifth/third-order error estimate and the seventh-order continuous extension.
//!
//! The two adaptive methods share one stepping loop (`adaptive.rs`).
//! The single-step building blocks ([`Rk4Stepper`], [`Dp5Stepper`], [`Dop853Stepper`]) are public
//! so that tests and tools can drive them directly. All buffers are allocated
//! when a stepper or the driver is set up; the stepping loops allocate nothing
//! and are monomorphised over the system type.

mod adaptive;
pub mod dop853;
pub mod dp5;
pub mod rk4;

#[cfg(test)]
mod tests;

pub use dop853::Dop853Stepper;
pub use dp5::Dp5Stepper;
pub use rk4::Rk4Stepper;

/// A first-order system `dx/dt = f(t, x)`.
pub trait OdeSystem {
    /// Number of state components.
    fn dim(&self) -> usize;
    /// dx/dt at (t, x), written into dx (len dim). &mut self so systems can keep scratch buffers.
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]);
    /// The times of the next [`OdeSystem::rhs`] calls, in order (at most [`UPCOMING`]), told
    /// by a stepper before its stages: a system whose terms depend on t alone can compute them
    /// together, which pipelines where one at a time waits on each. A hint; calls at other
    /// times must still be answered.
    #[inline(always)]
    fn upcoming(&mut self, _times: &[f64]) {}
}

/// Most times one [`OdeSystem::upcoming`] call passes.
pub const UPCOMING: usize = 16;

impl<S: OdeSystem + ?Sized> OdeSystem for &mut S {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        (**self).rhs(t, x, dx)
    }
    #[inline(always)]
    fn upcoming(&mut self, times: &[f64]) {
        (**self).upcoming(times)
    }
}

impl<S: OdeSystem + ?Sized> OdeSystem for Box<S> {
    fn dim(&self) -> usize {
        (**self).dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        (**self).rhs(t, x, dx)
    }
    #[inline(always)]
    fn upcoming(&mut self, times: &[f64]) {
        (**self).upcoming(times)
    }
}

/// Adapter turning a closure `f(t, x, dx)` into an [`OdeSystem`] of fixed dimension.
#[derive(Clone, Debug)]
pub struct FnSystem<F> {
    dim: usize,
    f: F,
}

impl<F: FnMut(f64, &[f64], &mut [f64])> FnSystem<F> {
    /// Wraps `f`, which must write `dim` derivative components.
    pub fn new(dim: usize, f: F) -> Self {
        Self { dim, f }
    }
}

impl<F: FnMut(f64, &[f64], &mut [f64])> OdeSystem for FnSystem<F> {
    fn dim(&self) -> usize {
        self.dim
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        (self.f)(t, x, dx)
    }
}

/// Integration method and its parameters.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// Classical RK4, fixed step h, on the grid t0 + i·h (compute t as t0 + i as f64 * h, never by accumulation).
    Rk4 {
        /// Step size, finite and > 0.
        h: f64,
    },
    /// Adaptive Dormand–Prince 5(4) (FSAL), error per component: |err_i| / (atol_i + rtol·max(|x_i|,|x_new_i|)), RMS norm; PI (or standard) step-size controller with safety factor, min/max growth; atol has length 1 (broadcast) or dim.
    Dp5 {
        /// Relative tolerance, finite and >= 0.
        rtol: f64,
        /// Absolute tolerance: one value for all components, or one per component (each finite, >= 0).
        atol: Vec<f64>,
        /// First trial step; `None` picks one from the problem (Hairer–Nørsett–Wanner heuristic).
        h_init: Option<f64>,
        /// Largest step allowed, > 0 (may be infinite).
        h_max: f64,
    },
    /// Adaptive Dormand–Prince 8(5,3) (FSAL): the same tolerance semantics, validation, errors
    /// and `max_steps`/`bound` rules as [`Method::Dp5`]; the error norm is Hairer's combination
    /// of the fifth- and third-order estimates (RMS over components), with the standard
    /// controller at exponent 1/8; samples inside a step come from the seventh-order dense
    /// output (three extra evaluations for each step that holds a sample).
    Dop853 {
        /// Relative tolerance, finite and >= 0.
        rtol: f64,
        /// Absolute tolerance: one value for all components, or one per component (each finite, >= 0).
        atol: Vec<f64>,
        /// First trial step; `None` picks one from the problem (Hairer–Nørsett–Wanner heuristic).
        h_init: Option<f64>,
        /// Largest step allowed, > 0 (may be infinite).
        h_max: f64,
    },
}

/// Default divergence bound on |x_i|.
pub const DEFAULT_BOUND: f64 = 1e12;

/// What to integrate with and when to give up.
#[derive(Clone, Debug)]
pub struct Options {
    /// Method and its parameters.
    pub method: Method,
    /// divergence bound: stop when any |x_i| > bound or non-finite
    /// (must be > 0; `f64::INFINITY` leaves only the non-finite check).
    pub bound: f64,
    /// Most steps the driver may take (for DP5 and DOP853 this counts rejected attempts too).
    pub max_steps: u64,
}

impl Options {
    /// Fixed-step RK4 with step `h`, bound 1e12 and at most 1e9 steps.
    pub fn rk4(h: f64) -> Self {
        Self {
            method: Method::Rk4 { h },
            bound: DEFAULT_BOUND,
            max_steps: 1_000_000_000,
        }
    }

    /// Adaptive DP5 with scalar tolerances, automatic first step, no step limit,
    /// bound 1e12 and at most 1e8 step attempts.
    pub fn dp5(rtol: f64, atol: f64) -> Self {
        Self {
            method: Method::Dp5 {
                rtol,
                atol: vec![atol],
                h_init: None,
                h_max: f64::INFINITY,
            },
            bound: DEFAULT_BOUND,
            max_steps: 100_000_000,
        }
    }

    /// Adaptive DOP853 with scalar tolerances, automatic first step, no step limit,
    /// bound 1e12 and at most 1e8 step attempts.
    pub fn dop853(rtol: f64, atol: f64) -> Self {
        Self {
            method: Method::Dop853 {
                rtol,
                atol: vec![atol],
                h_init: None,
                h_max: f64::INFINITY,
            },
            bound: DEFAULT_BOUND,
            max_steps: 100_000_000,
        }
    }

    /// Same options with another divergence bound.
    pub fn with_bound(mut self, bound: f64) -> Self {
        self.bound = bound;
        self
    }

    /// Same options with another step limit.
    pub fn with_max_steps(mut self, max_steps: u64) -> Self {
        self.max_steps = max_steps;
        self
    }
}

/// Sampled solution: `t[i]` and the state row `x[i*dim .. (i+1)*dim]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    /// Number of state components per row.
    pub dim: usize,
    /// Sample times.
    pub t: Vec<f64>,
    /// States, row-major, `len = t.len() * dim`.
    pub x: Vec<f64>,
}

impl Trajectory {
    /// Empty trajectory for states of dimension `dim`.
    pub fn new(dim: usize) -> Self {
        Self {
            dim,
            t: Vec::new(),
            x: Vec::new(),
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.t.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.t.is_empty()
    }

    /// State at sample `i`.
    ///
    /// # Panics
    /// If `i >= self.len()`, like slice indexing; see [`Trajectory::get_row`].
    pub fn row(&self, i: usize) -> &[f64] {
        match self.get_row(i) {
            Some(r) => r,
            None => panic!(
                "row {i} out of range for trajectory of {} samples",
                self.len()
            ),
        }
    }

    /// State at sample `i`, or `None` when out of range.
    pub fn get_row(&self, i: usize) -> Option<&[f64]> {
        if i >= self.t.len() {
            return None;
        }
        let start = i.checked_mul(self.dim)?;
        self.x.get(start..start.checked_add(self.dim)?)
    }

    /// Component `j` over all samples (empty when `j >= dim`).
    pub fn column(&self, j: usize) -> impl Iterator<Item = f64> + '_ {
        // An out-of-range column starts past the end, so it is empty rather than a panic.
        let (start, stride) = if j < self.dim {
            (j, self.dim)
        } else {
            (self.x.len(), 1)
        };
        // `get` also keeps a hand-built, inconsistent trajectory from panicking.
        self.x
            .get(start..)
            .unwrap_or(&[])
            .iter()
            .step_by(stride)
            .copied()
    }

    /// Last sample time and state.
    pub fn last(&self) -> Option<(f64, &[f64])> {
        let i = self.t.len().checked_sub(1)?;
        Some((self.t[i], self.get_row(i)?))
    }

    /// All samples as `(t, state)` pairs.
    pub fn iter(&self) -> impl Iterator<Item = (f64, &[f64])> + '_ {
        // max(1) keeps chunks_exact from panicking on a (degenerate) zero dimension.
        self.t
            .iter()
            .copied()
            .zip(self.x.chunks_exact(self.dim.max(1)))
    }

    /// Appends a sample; the caller guarantees `x.len() == dim` and that capacity was reserved.
    pub(crate) fn push(&mut self, t: f64, x: &[f64]) {
        self.t.push(t);
        self.x.extend_from_slice(x);
    }

    /// Trajectory with room for `n` samples, reserved up front so the loops never reallocate.
    pub(crate) fn with_capacity(dim: usize, n: usize) -> Result<Self, IntegrateError> {
        let mut tr = Self::new(dim);
        let total = n
            .checked_mul(dim)
            .ok_or(IntegrateError::OutputOverflow { samples: n, dim })?;
        tr.t.try_reserve_exact(n)
            .and_then(|_| tr.x.try_reserve_exact(total))
            .map_err(|error| IntegrateError::Allocation { samples: n, error })?;
        Ok(tr)
    }
}

/// Work counters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Stats {
    /// Accepted steps (for RK4: grid steps, not counting the partial steps to off-grid samples).
    pub steps: u64,
    /// Rejected step attempts (always 0 for RK4).
    pub rejected: u64,
    /// Right-hand side evaluations.
    pub rhs_evals: u64,
}

/// Why an integration stopped early or did not start.
#[derive(Clone, Debug, thiserror::Error)]
pub enum IntegrateError {
    /// A state component became non-finite or exceeded the bound.
    #[error("solution diverged at t = {t}: {what}")]
    Diverged {
        /// Time of the step where it failed.
        t: f64,
        /// Which component and how; prints as e.g. `x[2] = NaN` or
        /// `|x[0]| = 3.2e12 exceeds bound 1e12`.
        what: Violation,
        /// Every sample computed before the failure.
        partial: Trajectory,
        /// Work done up to the failure.
        stats: Stats,
    },
    /// The adaptive controller needed a step too small to advance time.
    #[error("step size underflow at t = {t} (h = {h})")]
    StepSizeTooSmall {
        /// Time reached.
        t: f64,
        /// The step size that was too small.
        h: f64,
        /// Every sample computed before the failure.
        partial: Trajectory,
        /// Work done up to the failure.
        stats: Stats,
    },
    /// The step limit was reached before the last sample time.
    #[error("more than {max_steps} steps before t = {t}")]
    TooManySteps {
        /// Time reached.
        t: f64,
        /// The limit from [`Options::max_steps`].
        max_steps: u64,
        /// Every sample computed before the failure.
        partial: Trajectory,
        /// Work done up to the failure.
        stats: Stats,
    },
    // Bad arguments below: nothing was integrated, so there is no partial trajectory.
    /// The system has no state components.
    #[error("invalid input: system dimension is 0")]
    ZeroDimension,
    /// `x0` does not have the system's dimension.
    #[error("invalid input: x0 has length {len} but the system dimension is {dim}")]
    InitialStateLength {
        /// Length of `x0`.
        len: usize,
        /// The system's dimension.
        dim: usize,
    },
    /// A scalar input (`t0`, θ of dense output) is NaN or infinite.
    #[error("invalid input: {what} = {value} is not finite")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A component of `x0` is NaN or infinite.
    #[error("invalid input: x0[{component}] = {value} is not finite")]
    NonFiniteInitialState {
        /// Index in `x0`.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// A component of `x0` is already beyond the divergence bound.
    #[error("invalid input: |x0[{component}]| = {:e} exceeds bound {bound:e}", .value.abs())]
    InitialStateOutOfBound {
        /// Index in `x0`.
        component: usize,
        /// Its value.
        value: f64,
        /// The bound.
        bound: f64,
    },
    /// A sample time is NaN or infinite.
    #[error("invalid input: times[{index}] = {value} is not finite")]
    NonFiniteTime {
        /// Index in `times`.
        index: usize,
        /// Its value.
        value: f64,
    },
    /// A sample time lies before `t0`.
    #[error("invalid input: times[{index}] = {time} is before t0 = {t0}")]
    TimeBeforeStart {
        /// Index in `times`.
        index: usize,
        /// The sample time.
        time: f64,
        /// The start time.
        t0: f64,
    },
    /// `times[index] < times[index - 1]`.
    #[error(
        "invalid input: times not sorted: times[{index}] = {time} < times[{}] = {previous}",
        .index - 1
    )]
    TimesNotSorted {
        /// Index of the first sample out of order (>= 1).
        index: usize,
        /// Its time.
        time: f64,
        /// The time of the sample before it.
        previous: f64,
    },
    /// A setting that must be > 0 (infinity allowed) is not: the bound, DP5's `h_max`.
    #[error("invalid input: {what} = {value} must be > 0")]
    NotPositive {
        /// Which setting.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// A step size that must be finite and > 0 is not: RK4's h, DP5's `h_init`.
    #[error("invalid input: {what} = {value} must be finite and > 0")]
    NotPositiveFinite {
        /// Which step size.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The RK4 step cannot be resolved against the magnitude of the times.
    #[error(
        "invalid input: RK4 step h = {h} is too small to resolve times of magnitude {t_scale:e}"
    )]
    StepUnresolvable {
        /// The step.
        h: f64,
        /// Largest |t| of the integration.
        t_scale: f64,
    },
    /// The RK4 grid to the last sample would exceed 2^52 steps.
    #[error(
        "invalid input: RK4 with h = {h} would need more than 2^52 steps to reach t = {t_last}"
    )]
    GridTooLong {
        /// The step.
        h: f64,
        /// The last sample time.
        t_last: f64,
    },
    /// A DP5 tolerance is negative or not finite.
    #[error("invalid input: {tolerance} = {value} must be finite and >= 0")]
    BadTolerance {
        /// Which tolerance.
        tolerance: Tolerance,
        /// Its value.
        value: f64,
    },
    /// `atol` has neither length 1 nor the system's dimension.
    #[error("invalid input: atol has length {len}; expected 1 or the dimension {dim}")]
    AtolLength {
        /// Length of `atol`.
        len: usize,
        /// The system's dimension.
        dim: usize,
    },
    /// rtol = 0 and atol\[component\] = 0: that component has no error tolerance at all.
    #[error("invalid input: rtol = 0 and atol[{component}] = 0: no error tolerance")]
    NoTolerance {
        /// The component.
        component: usize,
    },
    /// A single-step call got buffers or a system of another dimension than the stepper's.
    #[error(
        "invalid input: dimension mismatch: stepper {stepper}, system {system}, x {x}, out {out}"
    )]
    StepDimensions {
        /// The stepper's dimension.
        stepper: usize,
        /// The system's dimension.
        system: usize,
        /// Length of `x`.
        x: usize,
        /// Length of `out`.
        out: usize,
    },
    /// A single-step call got a non-finite t or h.
    #[error("invalid input: t = {t} and h = {h} must be finite")]
    NonFiniteStep {
        /// The time.
        t: f64,
        /// The step.
        h: f64,
    },
    /// [`Dp5Stepper::dense`] before any step was attempted.
    #[error("invalid input: dense output requested before any step")]
    DenseBeforeStep,
    /// [`Dp5Stepper::dense`] with an output buffer of the wrong length.
    #[error("invalid input: dense output buffer has length {len}, expected {dim}")]
    DenseBufferLength {
        /// Length of the buffer.
        len: usize,
        /// The stepper's dimension.
        dim: usize,
    },
    /// `samples × dim` output values overflow `usize`.
    #[error("invalid input: {samples} samples of dimension {dim} overflow")]
    OutputOverflow {
        /// Samples requested.
        samples: usize,
        /// State dimension.
        dim: usize,
    },
    /// The output buffers could not be allocated.
    // The inner errors below are printed in the message and deliberately not exposed as
    // `source()`, so an error chain (`{:#}` in the binaries) prints each message once.
    #[error("invalid input: cannot allocate output for {samples} samples: {error}")]
    Allocation {
        /// Samples requested.
        samples: usize,
        /// The allocator's error.
        error: std::collections::TryReserveError,
    },
    /// The system to integrate could not be set up (bad run settings, a closed loop or an
    /// averaged system that does not build). It holds a [`crate::Error`] (downcast to match
    /// on it), as a trait object because the crate's error type already contains this one
    /// (a direct reference would be an import cycle); shared so the error stays `Clone`.
    #[error("invalid input: {0}")]
    Setup(std::sync::Arc<dyn std::error::Error + Send + Sync + 'static>),
}

/// A DP5 tolerance, as named in [`IntegrateError::BadTolerance`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tolerance {
    /// The relative tolerance.
    Rtol,
    /// The absolute tolerance of one component (after broadcasting).
    Atol(usize),
}

impl std::fmt::Display for Tolerance {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Tolerance::Rtol => write!(f, "rtol"),
            Tolerance::Atol(i) => write!(f, "atol[{i}]"),
        }
    }
}

impl IntegrateError {
    /// The error with `traj` as its partial trajectory (for the errors that carry one).
    pub(crate) fn with_partial(mut self, traj: Trajectory) -> Self {
        if let Self::Diverged { partial, .. }
        | Self::StepSizeTooSmall { partial, .. }
        | Self::TooManySteps { partial, .. } = &mut self
        {
            *partial = traj;
        }
        self
    }

    /// Samples computed before the failure (`None` for bad input, where nothing was
    /// integrated).
    pub fn partial(&self) -> Option<&Trajectory> {
        match self {
            Self::Diverged { partial, .. }
            | Self::StepSizeTooSmall { partial, .. }
            | Self::TooManySteps { partial, .. } => Some(partial),
            _ => None,
        }
    }

    /// Work done before the failure (`None` for bad input, where nothing was integrated).
    pub fn stats(&self) -> Option<Stats> {
        match self {
            Self::Diverged { stats, .. }
            | Self::StepSizeTooSmall { stats, .. }
            | Self::TooManySteps { stats, .. } => Some(*stats),
            _ => None,
        }
    }
}

/// Sample times by index, sorted non-decreasing: a slice, or a grid computed on demand.
pub trait SampleTimes {
    /// Number of times.
    fn len(&self) -> usize;
    /// Time `i` (`i < len()`).
    fn at(&self, i: usize) -> f64;
    /// True when there are no times.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The last time.
    fn last(&self) -> Option<f64> {
        self.len().checked_sub(1).map(|i| self.at(i))
    }
}

impl SampleTimes for [f64] {
    fn len(&self) -> usize {
        <[f64]>::len(self)
    }
    fn at(&self, i: usize) -> f64 {
        self[i]
    }
}

/// Storage of one state-sized vector inside a stepper: a `Vec` for any dimension, or an array
/// when the dimension is known when compiled, so that the stage loops unroll and lose their
/// bounds checks. Both run the same arithmetic in the same order.
pub trait StateBuf: Clone + std::fmt::Debug + AsRef<[f64]> + AsMut<[f64]> {
    /// Zeros of length `dim` (an array's own length; `dim` must equal it).
    fn zeroed(dim: usize) -> Self;
    /// A copy of `v` (an array's own length).
    fn from_slice(v: &[f64]) -> Self;
    /// Storage not needed yet: an empty `Vec` (no allocation), or the array itself. A buffer
    /// whose length is not the dimension is made with [`StateBuf::zeroed`] on first use.
    fn unallocated() -> Self;
}

impl StateBuf for Vec<f64> {
    fn zeroed(dim: usize) -> Self {
        vec![0.0; dim]
    }
    fn from_slice(v: &[f64]) -> Self {
        v.to_vec()
    }
    fn unallocated() -> Self {
        Vec::new()
    }
}

impl<const N: usize> StateBuf for [f64; N] {
    fn zeroed(dim: usize) -> Self {
        debug_assert_eq!(dim, N);
        [0.0; N]
    }
    fn from_slice(v: &[f64]) -> Self {
        let mut a = [0.0; N];
        a.copy_from_slice(v);
        a
    }
    fn unallocated() -> Self {
        [0.0; N]
    }
}

/// Where [`integrate_into`] puts each sample, in time order.
pub trait Sink {
    /// Called once before the first sample with the state dimension and the number of samples.
    fn reserve(&mut self, _dim: usize, _samples: usize) -> Result<(), IntegrateError> {
        Ok(())
    }
    /// The state at the next sample time.
    fn sample(&mut self, t: f64, x: &[f64]);
}

impl Sink for Trajectory {
    fn reserve(&mut self, dim: usize, samples: usize) -> Result<(), IntegrateError> {
        *self = Trajectory::with_capacity(dim, samples)?;
        Ok(())
    }
    fn sample(&mut self, t: f64, x: &[f64]) {
        self.push(t, x);
    }
}

impl<F: FnMut(f64, &[f64])> Sink for F {
    fn sample(&mut self, t: f64, x: &[f64]) {
        self(t, x)
    }
}

/// Integrate from (t0, x0) and return the state exactly at each of `times` (sorted non-decreasing, >= t0; t0 itself allowed and gives x0).
///
/// Rk4: steps on the grid; a sample time strictly between grid points t_i < s < t_{i+1} is obtained by one RK4 step of size s − t_i from the grid state at t_i (the main trajectory is not altered, so output sampling never changes the computed grid solution); a sample within 1e-9·h of a grid point is that grid point. Dp5: dense output (the 4th-order continuous extension of Dormand–Prince) for samples inside an accepted step; the last step is clipped to end exactly at the last sample time. Dop853: the same, with its 7th-order continuous extension.
///
/// Divergence is checked after every step; on error, `partial` holds every sample computed before the failure, and `t` is the time of the step where it failed.
///
/// The returned trajectory's `t` is `times` itself. An empty `times` integrates nothing.
pub fn integrate<S: OdeSystem + ?Sized>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &[f64],
    opts: &Options,
) -> Result<(Trajectory, Stats), IntegrateError> {
    let mut traj = Trajectory::new(sys.dim());
    match integrate_into(sys, t0, x0, times, opts, &mut traj) {
        Ok(stats) => Ok((traj, stats)),
        Err(e) => Err(e.with_partial(traj)),
    }
}

/// [`integrate`] handing each sample to `sink` as it is computed instead of keeping them, with
/// the times given by index ([`SampleTimes`]: a slice, or a grid computed on demand), so a run
/// of any length needs no memory for its samples. The same steps and the same numbers, bit for
/// bit; an error's `partial` is empty (the sink has what was computed).
pub fn integrate_into<S, T, K>(
    sys: &mut S,
    t0: f64,
    x0: &[f64],
    times: &T,
    opts: &Options,
    sink: &mut K,
) -> Result<Stats, IntegrateError>
where
    S: OdeSystem + ?Sized,
    T: SampleTimes + ?Sized,
    K: Sink + ?Sized,
{
    validate_common(sys.dim(), t0, x0, times, opts.bound)?;
    match &opts.method {
        Method::Rk4 { h } => rk4::integrate_rk4(sys, t0, x0, times, *h, opts, sink),
        Method::Dp5 {
            rtol,
            atol,
            h_init,
            h_max,
        }
        | Method::Dop853 {
            rtol,
            atol,
            h_init,
            h_max,
        } => {
            let p = adaptive::Params {
                rtol: *rtol,
                atol,
                h_init: *h_init,
                h_max: *h_max,
            };
            if matches!(opts.method, Method::Dp5 { .. }) {
                adaptive::drive_pair::<dp5::Dp5, _, _, _>(sys, t0, x0, times, &p, opts, sink)
            } else {
                adaptive::drive_pair::<dop853::Dop853, _, _, _>(sys, t0, x0, times, &p, opts, sink)
            }
        }
    }
}

/// Checks shared by both methods, so the method loops can assume sane input.
fn validate_common<T: SampleTimes + ?Sized>(
    dim: usize,
    t0: f64,
    x0: &[f64],
    times: &T,
    bound: f64,
) -> Result<(), IntegrateError> {
    if dim == 0 {
        return Err(IntegrateError::ZeroDimension);
    }
    if x0.len() != dim {
        return Err(IntegrateError::InitialStateLength { len: x0.len(), dim });
    }
    if !t0.is_finite() {
        return Err(IntegrateError::NonFinite {
            what: "t0",
            value: t0,
        });
    }
    if !is_positive(bound) {
        return Err(IntegrateError::NotPositive {
            what: "bound",
            value: bound,
        });
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(IntegrateError::NonFiniteInitialState {
            component: i,
            value: x0[i],
        });
    }
    if let Some(i) = first_violation(x0, bound) {
        return Err(IntegrateError::InitialStateOutOfBound {
            component: i,
            value: x0[i],
            bound,
        });
    }
    let mut prev = t0;
    for k in 0..times.len() {
        let s = times.at(k);
        if !s.is_finite() {
            return Err(IntegrateError::NonFiniteTime { index: k, value: s });
        }
        if s < t0 {
            return Err(IntegrateError::TimeBeforeStart {
                index: k,
                time: s,
                t0,
            });
        }
        if s < prev {
            return Err(IntegrateError::TimesNotSorted {
                index: k,
                time: s,
                previous: prev,
            });
        }
        prev = s;
    }
    Ok(())
}

/// `v > 0` and not NaN (infinity allowed).
pub(crate) fn is_positive(v: f64) -> bool {
    v > 0.0
}

/// `v` finite and > 0.
pub(crate) fn is_positive_finite(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// Index of the first component that is non-finite or beyond `bound`.
#[inline]
pub(crate) fn first_violation(x: &[f64], bound: f64) -> Option<usize> {
    // Clamping an infinite bound to MAX makes the single comparison also reject ±inf.
    let b = bound.min(f64::MAX);
    x.iter().position(|v| v.is_nan() || v.abs() > b)
}

/// Human-readable reason for `first_violation`.
/// How a state left the allowed region, as data.
#[derive(Clone, Debug, PartialEq)]
pub enum Violation {
    /// Component `component` became NaN or infinite.
    NonFinite {
        /// Index in the state vector.
        component: usize,
        /// Its value.
        value: f64,
    },
    /// |x\[component\]| exceeded the divergence bound.
    ExceedsBound {
        /// Index in the state vector.
        component: usize,
        /// Its value.
        value: f64,
        /// The bound.
        bound: f64,
    },
    /// Every step the adaptive controller tried, down to the smallest, gave a non-finite state
    /// (at `component`, if a state component was to blame) or derivative.
    EveryAttemptNonFinite {
        /// The component, when a state component was non-finite.
        component: Option<usize>,
        /// Its value.
        value: f64,
    },
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Violation::NonFinite { component, value } => write!(f, "x[{component}] = {value}"),
            Violation::ExceedsBound {
                component,
                value,
                bound,
            } => write!(
                f,
                "|x[{component}]| = {:e} exceeds bound {bound:e}",
                value.abs()
            ),
            Violation::EveryAttemptNonFinite {
                component: Some(j),
                value,
            } => write!(f, "x[{j}] = {value} in every step attempted"),
            Violation::EveryAttemptNonFinite {
                component: None, ..
            } => write!(f, "non-finite derivative in every step attempted"),
        }
    }
}

/// The violation of component j with value v against the bound.
pub(crate) fn describe_violation(j: usize, v: f64, bound: f64) -> Violation {
    if v.is_finite() {
        Violation::ExceedsBound {
            component: j,
            value: v,
            bound,
        }
    } else {
        Violation::NonFinite {
            component: j,
            value: v,
        }
    }
}

/// Length checks shared by the public single-step entry points.
pub(crate) fn check_step_args(
    stepper_dim: usize,
    sys_dim: usize,
    t: f64,
    h: f64,
    x_len: usize,
    out_len: usize,
) -> Result<(), IntegrateError> {
    if sys_dim != stepper_dim || x_len != stepper_dim || out_len != stepper_dim {
        return Err(IntegrateError::StepDimensions {
            stepper: stepper_dim,
            system: sys_dim,
            x: x_len,
            out: out_len,
        });
    }
    if !t.is_finite() || !h.is_finite() {
        return Err(IntegrateError::NonFiniteStep { t, h });
    }
    Ok(())
}
