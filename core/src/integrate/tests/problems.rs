//! Test problems with closed-form solutions, and small helpers.

use crate::integrate::OdeSystem;

/// Damped driven oscillator x'' = −x − 0.1·x' + cos(3t), state (x, x').
pub struct Oscillator;

impl OdeSystem for Oscillator {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = -x[0] - 0.1 * x[1] + (3.0 * t).cos();
    }
}

pub const OSC_X0: [f64; 2] = [1.0, 0.0];

/// Exact solution of [`Oscillator`] from `OSC_X0` at t = 0: steady response
/// a·cos 3t + b·sin 3t plus the decaying homogeneous part fitted to x(0), x'(0).
pub fn oscillator_exact(t: f64) -> [f64; 2] {
    // −9a = −a − 0.3b + 1 and −9b = −b + 0.3a.
    let a = -1.0 / (8.0 + 0.09 / 8.0);
    let b = -0.3 * a / 8.0;
    let wd = (1.0f64 - 0.0025).sqrt();
    let c1 = OSC_X0[0] - a;
    let c2 = (OSC_X0[1] + 0.05 * c1 - 3.0 * b) / wd;
    let (e, cw, sw) = ((-0.05 * t).exp(), (wd * t).cos(), (wd * t).sin());
    let (c3, s3) = ((3.0 * t).cos(), (3.0 * t).sin());
    let x = e * (c1 * cw + c2 * sw) + a * c3 + b * s3;
    let v = e * ((-0.05 * c1 + wd * c2) * cw + (-0.05 * c2 - wd * c1) * sw) - 3.0 * a * s3
        + 3.0 * b * c3;
    [x, v]
}

/// Planar Kepler problem q'' = −q/|q|³, state (qx, qy, vx, vy); a = 1, μ = 1, period 2π.
pub struct Kepler;

impl OdeSystem for Kepler {
    fn dim(&self) -> usize {
        4
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        let r2 = x[0] * x[0] + x[1] * x[1];
        let r3 = r2 * r2.sqrt();
        dx[0] = x[2];
        dx[1] = x[3];
        dx[2] = -x[0] / r3;
        dx[3] = -x[1] / r3;
    }
}

pub const ECC: f64 = 0.5;

/// Exact Kepler orbit starting at pericentre at t = 0, via Kepler's equation.
pub fn kepler_exact(t: f64) -> [f64; 4] {
    let e = ECC;
    let m = t;
    let mut ea = m + e * m.sin();
    for _ in 0..100 {
        let d = (ea - e * ea.sin() - m) / (1.0 - e * ea.cos());
        ea -= d;
        if d.abs() < 1e-16 {
            break;
        }
    }
    let (s, c) = ea.sin_cos();
    let w = (1.0 - e * e).sqrt();
    let den = 1.0 - e * c;
    [c - e, w * s, -s / den, w * c / den]
}

/// Logistic equation y' = y(1 − y).
pub struct Logistic;

impl OdeSystem for Logistic {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = x[0] * (1.0 - x[0]);
    }
}

pub fn logistic_exact(y0: f64, t: f64) -> f64 {
    1.0 / (1.0 + (1.0 / y0 - 1.0) * (-t).exp())
}

/// x' = x², blowing up at t = 1 from x(0) = 1.
pub struct Blowup;

impl OdeSystem for Blowup {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = x[0] * x[0];
    }
}

/// x' = −x that starts returning NaN for t > 0.5.
pub struct NanAfterHalf;

impl OdeSystem for NanAfterHalf {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = if t > 0.5 { f64::NAN } else { -x[0] };
    }
}

/// Wraps a system and counts its right-hand side evaluations.
pub struct Counting<S> {
    pub inner: S,
    pub evals: u64,
}

impl<S: OdeSystem> OdeSystem for Counting<S> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        self.evals += 1;
        self.inner.rhs(t, x, dx)
    }
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max)
}

/// Observed order from errors at h and h/2.
pub fn order(err_h: f64, err_half: f64) -> f64 {
    (err_h / err_half).log2()
}

/// y' = λy with λ = −0.7, exact y0·e^{λt}.
pub struct Decay;

pub const DECAY_LAMBDA: f64 = -0.7;

impl OdeSystem for Decay {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = DECAY_LAMBDA * x[0];
    }
}

/// Harmonic oscillator x'' = −x, state (x, x'), exact (cos t, −sin t) from (1, 0).
pub struct Harmonic;

impl OdeSystem for Harmonic {
    fn dim(&self) -> usize {
        2
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        dx[0] = x[1];
        dx[1] = -x[0];
    }
}
