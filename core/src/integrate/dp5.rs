//! Dormand–Prince 5(4): tableau, FSAL step, embedded error estimate, dense output,
//! and the adaptive driver.
//!
//! Coefficients are those of Dormand & Prince (1980) for the step and of the
//! fourth-order continuous extension given in Hairer, Nørsett & Wanner,
//! *Solving Ordinary Differential Equations I*, §II.6, written in Hermite form:
//! the cubic Hermite interpolant through both step ends plus a θ²(1−θ)² correction.

use super::adaptive::{self, Control, Embedded};
use super::{check_step_args, is_positive_finite, IntegrateError, OdeSystem, StateBuf, Tolerance};

// Nodes (c6 = c7 = 1, so stages 6 and 7 are evaluated at the step end).
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;

const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;

// Fifth-order weights; b2 = b7 = 0, and row 7 of A equals b (FSAL).
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;

// b − b̂ (b̂ the embedded fourth-order weights), so err = h·Σ e_j k_j directly.
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

// Weights of the θ²(1−θ)² correction of the continuous extension.
const D1: f64 = -12715105075.0 / 11282082432.0;
const D3: f64 = 87487479700.0 / 32700410799.0;
const D4: f64 = -10690763975.0 / 1880347072.0;
const D5: f64 = 701980252875.0 / 199316789632.0;
const D6: f64 = -1453857185.0 / 822651844.0;
const D7: f64 = 69997945.0 / 29380423.0;

// Step-size controller (PI, Gustafsson / Hairer's DOPRI5 defaults).
const SAFETY: f64 = 0.9;
const MIN_FACTOR: f64 = 0.2;
const MAX_FACTOR: f64 = 10.0;
const BETA: f64 = 0.04;
const ALPHA: f64 = 0.2 - 0.75 * BETA;
/// Floor on the previous error so one near-exact step does not blow up the PI term.
const ERR_FLOOR: f64 = 1e-4;

/// Which buffers currently hold meaningful data.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Phase {
    /// Nothing loaded.
    Empty,
    /// `x0` and `k[0] = f(t, x0)` are valid.
    Loaded,
    /// Additionally all stages, `x1` and `h`, `t_next` of the last attempt are valid.
    Attempted,
}

/// One Dormand–Prince 5(4) step with preallocated stages, error estimate and
/// dense output of the last attempted step.
///
/// [`Dp5Stepper::step`] reuses the last stage (FSAL) automatically when it is
/// called from the end of the previous step, and the first stage when it is
/// retried from the same start after a rejection; this assumes the same system
/// is passed each time (call [`Dp5Stepper::reset`] when switching).
#[derive(Clone, Debug)]
pub struct Dp5Stepper<B = Vec<f64>> {
    dim: usize,
    rtol: f64,
    atol: B,
    k: [B; 7],
    stage: B,
    x0: B,
    x1: B,
    t: f64,
    h: f64,
    t_next: f64,
    phase: Phase,
    /// The last attempt produced a non-finite state or error estimate.
    nonfinite: bool,
    evals: u64,
    /// The step's dense-output coefficients `[Δ, b, c, d]` of [`Dp5Stepper::dense_into`], one
    /// buffer per coefficient, set by [`Dp5Stepper::prepare_dense`] once per step that holds
    /// samples, so each sample costs only the polynomial.
    coef: [B; 4],
}

impl Dp5Stepper {
    /// Stepper for dimension `dim` with error weights from `rtol` and `atol`
    /// (length 1, broadcast, or `dim`).
    ///
    /// Returns [`IntegrateError::ZeroDimension`] for `dim == 0`,
    /// [`IntegrateError::AtolLength`] for a wrong `atol` length,
    /// [`IntegrateError::BadTolerance`] for negative or non-finite tolerances, or
    /// [`IntegrateError::NoTolerance`] for a component whose tolerance is zero both ways.
    pub fn new(dim: usize, rtol: f64, atol: &[f64]) -> Result<Self, IntegrateError> {
        Self::with_buffers(dim, rtol, atol)
    }
}

impl<B: StateBuf> Dp5Stepper<B> {
    /// [`Dp5Stepper::new`] with buffers of type `B` (an array's length must be `dim`).
    pub(crate) fn with_buffers(
        dim: usize,
        rtol: f64,
        atol: &[f64],
    ) -> Result<Self, IntegrateError> {
        let atol = B::from_slice(&tolerances(dim, rtol, atol)?);
        Ok(Self {
            dim,
            rtol,
            atol,
            k: std::array::from_fn(|_| B::zeroed(dim)),
            stage: B::zeroed(dim),
            x0: B::zeroed(dim),
            x1: B::zeroed(dim),
            t: 0.0,
            h: 0.0,
            t_next: 0.0,
            phase: Phase::Empty,
            nonfinite: false,
            evals: 0,
            // Made on the first step with samples inside it (a run that samples only step ends, such
            // as a plant FMU's step, never needs them).
            coef: std::array::from_fn(|_| B::unallocated()),
        })
    }

    /// The dimension, a constant when `B` is an array.
    #[inline(always)]
    fn n(&self) -> usize {
        self.x0.as_ref().len()
    }

    /// State dimension this stepper was built for.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Right-hand side evaluations made by this stepper so far.
    pub fn rhs_evals(&self) -> u64 {
        self.evals
    }

    /// Start time and size `(t, h)` of the last attempted step, if any.
    pub fn last_step(&self) -> Option<(f64, f64)> {
        (self.phase == Phase::Attempted).then_some((self.t, self.h))
    }

    /// Forgets cached stages, so the next step evaluates its first stage afresh.
    pub fn reset(&mut self) {
        self.phase = Phase::Empty;
    }

    /// Attempts one step of size `h` from `x` at time `t`, writing the fifth-order
    /// result into `out` and returning the RMS-weighted error norm (accept when
    /// `<= 1`; `+inf` when the result or the estimate is not finite).
    ///
    /// Returns [`IntegrateError::StepDimensions`] on length mismatches or
    /// [`IntegrateError::NonFiniteStep`] for non-finite `t`, `h`.
    pub fn step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        t: f64,
        h: f64,
        x: &[f64],
        out: &mut [f64],
    ) -> Result<f64, IntegrateError> {
        check_step_args(self.dim, sys.dim(), t, h, x.len(), out.len())?;
        // Reuse a stage only when it was computed for exactly this (t, x).
        let retry =
            self.phase != Phase::Empty && adaptive::same_point(t, x, self.t, self.x0.as_ref());
        if !retry {
            let continued = self.phase == Phase::Attempted
                && adaptive::same_point(t, x, self.t_next, self.x1.as_ref());
            if continued {
                self.accept();
            } else {
                self.load(sys, t, x);
            }
        }
        let err = self.attempt(sys, h, t + h);
        out.copy_from_slice(self.x1.as_ref());
        Ok(err)
    }

    /// Interpolates the last attempted step at `t + θ·h` (θ ∈ [0, 1]; the
    /// polynomial is also evaluated outside, as an extrapolation), into `out`.
    ///
    /// Returns [`IntegrateError::DenseBeforeStep`] before any step,
    /// [`IntegrateError::DenseBufferLength`] on a length mismatch, or
    /// [`IntegrateError::NonFinite`] for non-finite θ.
    pub fn dense(&self, theta: f64, out: &mut [f64]) -> Result<(), IntegrateError> {
        if self.phase != Phase::Attempted {
            return Err(IntegrateError::DenseBeforeStep);
        }
        if out.len() != self.dim {
            return Err(IntegrateError::DenseBufferLength {
                len: out.len(),
                dim: self.dim,
            });
        }
        if !theta.is_finite() {
            return Err(IntegrateError::NonFinite {
                what: "theta",
                value: theta,
            });
        }
        self.dense_into(theta, out);
        Ok(())
    }

    /// Sets the step start and evaluates the first stage there.
    pub(crate) fn load<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, t: f64, x: &[f64]) {
        let n = self.n();
        self.x0.as_mut().copy_from_slice(&x[..n]);
        self.t = t;
        sys.rhs(t, self.x0.as_ref(), self.k[0].as_mut());
        self.evals += 1;
        self.phase = Phase::Loaded;
    }

    /// Moves the start to the end of the last attempt; its last stage becomes the
    /// new first stage (FSAL), saving one evaluation per step.
    pub(crate) fn accept(&mut self) {
        debug_assert_eq!(self.phase, Phase::Attempted);
        std::mem::swap(&mut self.x0, &mut self.x1);
        self.k.swap(0, 6);
        self.t = self.t_next;
        self.phase = Phase::Loaded;
    }

    /// End state `x1` of the last attempt.
    pub(crate) fn end_state(&self) -> &[f64] {
        self.x1.as_ref()
    }

    /// Whether the last attempt failed by producing non-finite numbers.
    pub(crate) fn last_nonfinite(&self) -> bool {
        self.nonfinite
    }

    /// Computes stages 2..7, the fifth-order `x1` and the error norm for a step of
    /// size `h` ending at `t_next` (passed in so a clipped final step ends exactly
    /// on the requested time). Requires a loaded start.
    pub(crate) fn attempt<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        h: f64,
        t_next: f64,
    ) -> f64 {
        debug_assert_ne!(self.phase, Phase::Empty);
        let n = self.n();
        let t = self.t;
        let x0 = &self.x0.as_ref()[..n];
        let st = &mut self.stage.as_mut()[..n];
        let [k1, k2, k3, k4, k5, k6, k7] = self.k.each_mut().map(|b| b.as_mut());

        let k1 = &k1[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h * (A21 * k1[i]);
        }
        sys.rhs(t + C2 * h, st, k2);

        let k2 = &k2[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h * (A31 * k1[i] + A32 * k2[i]);
        }
        sys.rhs(t + C3 * h, st, k3);

        let k3 = &k3[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h * (A41 * k1[i] + A42 * k2[i] + A43 * k3[i]);
        }
        sys.rhs(t + C4 * h, st, k4);

        let k4 = &k4[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h * (A51 * k1[i] + A52 * k2[i] + A53 * k3[i] + A54 * k4[i]);
        }
        sys.rhs(t + C5 * h, st, k5);

        let k5 = &k5[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h * (A61 * k1[i] + A62 * k2[i] + A63 * k3[i] + A64 * k4[i] + A65 * k5[i]);
        }
        sys.rhs(t_next, st, k6);

        let k6 = &k6[..n];
        let x1 = &mut self.x1.as_mut()[..n];
        for (i, s) in x1.iter_mut().enumerate() {
            *s = x0[i] + h * (B1 * k1[i] + B3 * k3[i] + B4 * k4[i] + B5 * k5[i] + B6 * k6[i]);
        }
        sys.rhs(t_next, x1, k7);
        self.evals += 6;

        let k7 = &k7[..n];
        let atol = &self.atol.as_ref()[..n];
        let rtol = self.rtol;
        let mut acc = 0.0;
        let mut finite = true;
        for (i, &xn) in x1.iter().enumerate() {
            let e =
                h * (E1 * k1[i] + E3 * k3[i] + E4 * k4[i] + E5 * k5[i] + E6 * k6[i] + E7 * k7[i]);
            let sc = atol[i] + rtol * x0[i].abs().max(xn.abs());
            finite &= xn.is_finite();
            let r = scaled(e, sc);
            acc += r * r;
        }
        let norm = (acc / n as f64).sqrt();

        self.h = h;
        self.t_next = t_next;
        self.phase = Phase::Attempted;
        // NaN must not slip through a `norm <= 1` test as "not rejected" elsewhere; map it to +inf.
        self.nonfinite = !finite || norm.is_nan();
        if self.nonfinite {
            f64::INFINITY
        } else {
            norm
        }
    }

    /// Continuous extension at θ; buffers already validated.
    #[inline]
    pub(crate) fn dense_into(&self, theta: f64, out: &mut [f64]) {
        let n = self.n();
        let h = self.h;
        let (x0, x1) = (&self.x0.as_ref()[..n], &self.x1.as_ref()[..n]);
        let [k1, _, k3, k4, k5, k6, k7] = self.k.each_ref().map(|b| b.as_ref());
        let (k1, k3, k4, k5, k6, k7) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n], &k7[..n]);
        let s = 1.0 - theta;
        for (i, o) in out[..n].iter_mut().enumerate() {
            let dy = x1[i] - x0[i];
            // Hermite pieces: slope mismatch at the start, then the cubic term.
            let b = h * k1[i] - dy;
            let c = dy - h * k7[i] - b;
            let d =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            *o = x0[i] + theta * (dy + s * (b + theta * (c + s * d)));
        }
    }

    /// The per-component coefficients of [`Dp5Stepper::dense_into`] for the last attempt, the
    /// same expressions, so [`Dp5Stepper::dense_prepared`] gives its bits.
    pub(crate) fn prepare_dense(&mut self) {
        let n = self.n();
        if self.coef[0].as_ref().len() != n {
            self.coef = std::array::from_fn(|_| B::zeroed(n));
        }
        let h = self.h;
        let (x0, x1) = (&self.x0.as_ref()[..n], &self.x1.as_ref()[..n]);
        let [k1, _, k3, k4, k5, k6, k7] = self.k.each_ref().map(|b| b.as_ref());
        let (k1, k3, k4, k5, k6, k7) = (&k1[..n], &k3[..n], &k4[..n], &k5[..n], &k6[..n], &k7[..n]);
        let [cd, cb, cc, cdd] = self.coef.each_mut().map(|b| &mut b.as_mut()[..n]);
        for i in 0..n {
            let dy = x1[i] - x0[i];
            let b = h * k1[i] - dy;
            let c = dy - h * k7[i] - b;
            let d =
                h * (D1 * k1[i] + D3 * k3[i] + D4 * k4[i] + D5 * k5[i] + D6 * k6[i] + D7 * k7[i]);
            (cd[i], cb[i], cc[i], cdd[i]) = (dy, b, c, d);
        }
    }

    /// [`Dp5Stepper::dense_into`] from the coefficients of [`Dp5Stepper::prepare_dense`].
    #[inline]
    pub(crate) fn dense_prepared(&self, theta: f64, out: &mut [f64]) {
        let n = self.n();
        let s = 1.0 - theta;
        let x0 = &self.x0.as_ref()[..n];
        let [cd, cb, cc, cdd] = self.coef.each_ref().map(|b| &b.as_ref()[..n]);
        for (i, o) in out[..n].iter_mut().enumerate() {
            let (dy, b, c, d) = (cd[i], cb[i], cc[i], cdd[i]);
            *o = x0[i] + theta * (dy + s * (b + theta * (c + s * d)));
        }
    }

    /// Starting step (Hairer, Nørsett & Wanner, II.4): match the step to the size
    /// of x and f, then refine with a second-derivative estimate from one Euler
    /// step. Requires a loaded start; costs one evaluation.
    pub(crate) fn initial_step<S: OdeSystem + ?Sized>(
        &mut self,
        sys: &mut S,
        h_max: f64,
        span: f64,
    ) -> f64 {
        let n = self.n();
        let nf = n as f64;
        let x0 = &self.x0.as_ref()[..n];
        let atol = &self.atol.as_ref()[..n];
        let [k1, k2, ..] = &mut self.k;
        let (k1, k2) = (&k1.as_ref()[..n], k2.as_mut());

        let (mut d0, mut d1) = (0.0, 0.0);
        for i in 0..n {
            let sc = atol[i] + self.rtol * x0[i].abs();
            d0 += scaled(x0[i], sc).powi(2);
            d1 += scaled(k1[i], sc).powi(2);
        }
        let (d0, d1) = ((d0 / nf).sqrt(), (d1 / nf).sqrt());
        let mut h0 = if d0 < 1e-5 || d1 < 1e-5 {
            1e-6
        } else {
            0.01 * d0 / d1
        };
        if !is_positive_finite(h0) {
            h0 = 1e-6;
        }
        h0 = h0.min(h_max).min(span);

        let st = &mut self.stage.as_mut()[..n];
        for (i, s) in st.iter_mut().enumerate() {
            *s = x0[i] + h0 * k1[i];
        }
        sys.rhs(self.t + h0, st, k2);
        self.evals += 1;

        let k2 = &k2[..n];
        let mut d2 = 0.0;
        for i in 0..n {
            let sc = atol[i] + self.rtol * x0[i].abs();
            d2 += scaled(k2[i] - k1[i], sc).powi(2);
        }
        let d2 = (d2 / nf).sqrt() / h0;
        let dm = d1.max(d2);
        let h1 = if dm <= 1e-15 {
            (h0 * 1e-3).max(1e-6)
        } else {
            (0.01 / dm).powf(0.2)
        };
        let h = (100.0 * h0).min(h1).min(h_max).min(span);
        if is_positive_finite(h) {
            h
        } else {
            h0
        }
    }
}

/// The per-component absolute tolerances (`atol` broadcast from length 1), after checking
/// `dim`, `rtol` and `atol` as [`Dp5Stepper::new`] documents.
pub(crate) fn tolerances(dim: usize, rtol: f64, atol: &[f64]) -> Result<Vec<f64>, IntegrateError> {
    if dim == 0 {
        return Err(IntegrateError::ZeroDimension);
    }
    if !(rtol.is_finite() && rtol >= 0.0) {
        return Err(IntegrateError::BadTolerance {
            tolerance: Tolerance::Rtol,
            value: rtol,
        });
    }
    let atol: Vec<f64> = match atol.len() {
        1 => vec![atol[0]; dim],
        len if len == dim => atol.to_vec(),
        len => return Err(IntegrateError::AtolLength { len, dim }),
    };
    if let Some(i) = atol.iter().position(|a| !(a.is_finite() && *a >= 0.0)) {
        return Err(IntegrateError::BadTolerance {
            tolerance: Tolerance::Atol(i),
            value: atol[i],
        });
    }
    if rtol == 0.0 {
        if let Some(i) = atol.iter().position(|&a| a == 0.0) {
            return Err(IntegrateError::NoTolerance { component: i });
        }
    }
    Ok(atol)
}

/// `a / sc`, treating a zero scale as "any nonzero value is infinitely too big".
#[inline]
pub(crate) fn scaled(a: f64, sc: f64) -> f64 {
    if sc > 0.0 {
        a / sc
    } else if a == 0.0 {
        0.0
    } else {
        f64::INFINITY
    }
}

/// DP5 for the adaptive driver ([`adaptive::drive_pair`]).
pub(crate) struct Dp5;

impl adaptive::Pair for Dp5 {
    type Stepper<B: StateBuf> = Dp5Stepper<B>;
    fn build<B: StateBuf>(
        dim: usize,
        rtol: f64,
        atol: &[f64],
    ) -> Result<Dp5Stepper<B>, IntegrateError> {
        Dp5Stepper::with_buffers(dim, rtol, atol)
    }
}

impl<B: StateBuf> Embedded for Dp5Stepper<B> {
    const CONTROL: Control = Control {
        safety: SAFETY,
        min_factor: MIN_FACTOR,
        max_factor: MAX_FACTOR,
        alpha: ALPHA,
        beta: BETA,
        reject_exponent: 0.2,
        err_floor: ERR_FLOOR,
    };
    fn load<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, t: f64, x: &[f64]) {
        Dp5Stepper::load(self, sys, t, x)
    }
    fn initial_step<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h_max: f64, span: f64) -> f64 {
        Dp5Stepper::initial_step(self, sys, h_max, span)
    }
    fn attempt<S: OdeSystem + ?Sized>(&mut self, sys: &mut S, h: f64, t_next: f64) -> f64 {
        Dp5Stepper::attempt(self, sys, h, t_next)
    }
    // Stage 7 is evaluated by every attempt (the error estimate needs it), and the
    // interpolant uses only the step's own stages: nothing to add.
    fn finish<S: OdeSystem + ?Sized>(&mut self, _sys: &mut S) {}
    fn prepare_dense<S: OdeSystem + ?Sized>(&mut self, _sys: &mut S) {
        Dp5Stepper::prepare_dense(self)
    }
    fn dense_into(&self, theta: f64, out: &mut [f64]) {
        Dp5Stepper::dense_prepared(self, theta, out)
    }
    fn accept(&mut self) {
        Dp5Stepper::accept(self)
    }
    fn end_state(&self) -> &[f64] {
        Dp5Stepper::end_state(self)
    }
    fn last_nonfinite(&self) -> bool {
        Dp5Stepper::last_nonfinite(self)
    }
    fn rhs_evals(&self) -> u64 {
        Dp5Stepper::rhs_evals(self)
    }
}

#[cfg(test)]
mod tableau_tests {
    //! Checks the coefficients against the Runge–Kutta order conditions directly,
    //! so a mistyped constant fails here even if the convergence tests are lenient.

    use super::*;

    const C: [f64; 7] = [0.0, C2, C3, C4, C5, 1.0, 1.0];
    const B: [f64; 7] = [B1, 0.0, B3, B4, B5, B6, 0.0];
    const E: [f64; 7] = [E1, 0.0, E3, E4, E5, E6, E7];
    const D: [f64; 7] = [D1, 0.0, D3, D4, D5, D6, D7];

    fn a() -> [[f64; 7]; 7] {
        let mut a = [[0.0; 7]; 7];
        a[1][0] = A21;
        a[2][..2].copy_from_slice(&[A31, A32]);
        a[3][..3].copy_from_slice(&[A41, A42, A43]);
        a[4][..4].copy_from_slice(&[A51, A52, A53, A54]);
        a[5][..5].copy_from_slice(&[A61, A62, A63, A64, A65]);
        a[6][..6].copy_from_slice(&B[..6]);
        a
    }

    fn mul(a: &[[f64; 7]; 7], v: &[f64; 7]) -> [f64; 7] {
        std::array::from_fn(|i| (0..7).map(|j| a[i][j] * v[j]).sum())
    }

    fn pw(v: &[f64; 7], p: i32) -> [f64; 7] {
        std::array::from_fn(|i| v[i].powi(p))
    }

    fn had(u: &[f64; 7], v: &[f64; 7]) -> [f64; 7] {
        std::array::from_fn(|i| u[i] * v[i])
    }

    fn dot(u: &[f64; 7], v: &[f64; 7]) -> f64 {
        u.iter().zip(v).map(|(p, q)| p * q).sum()
    }

    /// (Φ(tree) per stage, order ρ, density γ) for all trees up to order `max`.
    fn trees(max: usize) -> Vec<([f64; 7], i32, f64)> {
        let a = a();
        let one = [1.0; 7];
        let c = C;
        let ac = mul(&a, &c);
        let ac2 = mul(&a, &pw(&c, 2));
        let aac = mul(&a, &ac);
        let mut t = vec![
            (one, 1, 1.0),
            (c, 2, 2.0),
            (pw(&c, 2), 3, 3.0),
            (ac, 3, 6.0),
        ];
        t.extend([
            (pw(&c, 3), 4, 4.0),
            (had(&c, &ac), 4, 8.0),
            (ac2, 4, 12.0),
            (aac, 4, 24.0),
        ]);
        if max >= 5 {
            t.extend([
                (pw(&c, 4), 5, 5.0),
                (had(&pw(&c, 2), &ac), 5, 10.0),
                (had(&c, &ac2), 5, 15.0),
                (had(&c, &aac), 5, 30.0),
                (had(&ac, &ac), 5, 20.0),
                (mul(&a, &pw(&c, 3)), 5, 20.0),
                (mul(&a, &had(&c, &ac)), 5, 40.0),
                (mul(&a, &ac2), 5, 60.0),
                (mul(&a, &aac), 5, 120.0),
            ]);
        }
        t.retain(|(_, rho, _)| *rho as usize <= max);
        t
    }

    #[test]
    fn rows_sum_to_nodes() {
        let a = a();
        for (i, row) in a.iter().enumerate() {
            let s: f64 = row.iter().sum();
            assert!((s - C[i]).abs() < 1e-14, "row {i}: {s} vs {}", C[i]);
        }
    }

    #[test]
    fn fifth_order_weights_satisfy_order_five() {
        for (phi, rho, gamma) in trees(5) {
            let lhs = dot(&B, &phi);
            assert!(
                (lhs - 1.0 / gamma).abs() < 1e-14,
                "order {rho}, γ {gamma}: {lhs}"
            );
        }
    }

    #[test]
    fn embedded_weights_satisfy_order_four_only() {
        let bhat: [f64; 7] = std::array::from_fn(|i| B[i] - E[i]);
        for (phi, rho, gamma) in trees(4) {
            let lhs = dot(&bhat, &phi);
            assert!(
                (lhs - 1.0 / gamma).abs() < 1e-14,
                "order {rho}, γ {gamma}: {lhs}"
            );
        }
        // If b̂ were fifth order too, the estimate would not measure anything.
        let worst = trees(5)
            .iter()
            .map(|(phi, _, gamma)| (dot(&bhat, phi) - 1.0 / gamma).abs())
            .fold(0.0, f64::max);
        assert!(worst > 1e-4, "{worst}");
    }

    /// Weights b_i(θ) of the continuous extension, read off `dense_into`.
    fn dense_weights(theta: f64) -> [f64; 7] {
        let s = 1.0 - theta;
        std::array::from_fn(|i| {
            let d1 = if i == 0 { 1.0 } else { 0.0 };
            let d7 = if i == 6 { 1.0 } else { 0.0 };
            theta * B[i]
                + theta * s * (d1 - B[i])
                + theta * theta * s * (2.0 * B[i] - d1 - d7)
                + theta * theta * s * s * D[i]
        })
    }

    #[test]
    fn continuous_extension_is_fourth_order_for_every_theta() {
        for &theta in &[0.1, 0.3, 0.5, 0.77, 0.95] {
            let w = dense_weights(theta);
            for (phi, rho, gamma) in trees(4) {
                let lhs = dot(&w, &phi);
                let rhs = theta.powi(rho) / gamma;
                assert!(
                    (lhs - rhs).abs() < 1e-14,
                    "θ {theta}, order {rho}, γ {gamma}"
                );
            }
        }
        let w1 = dense_weights(1.0);
        assert!(w1.iter().zip(&B).all(|(p, q)| (p - q).abs() < 1e-15));
    }
}
