//! The closed loop of paper eq. (3) for any n, with one dither ω·cos ωt:
//!
//! q̇' = f(q, q̇) + C·û + A·ω·cos ωt,  dû/dt = k·J(q)·ω·cos ωt,  state x = (q, q̇, û).

use crate::expr::Tape;
use crate::integrate::OdeSystem;
use crate::model::Model;

/// The ESC closed loop as an ODE, with compiled f and J.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    n: usize,
    f: Tape,
    j: Tape,
    c: Vec<f64>,
    a: Vec<f64>,
    k: f64,
    omega: f64,
    f_out: Vec<f64>,
    j_out: [f64; 1],
}

impl ClosedLoop {
    /// Build the loop from a model, with its gains.
    pub fn new(model: &Model) -> Self {
        let n = model.n();
        ClosedLoop {
            n,
            f: model.compile_f(),
            j: model.compile_j(),
            c: model.gains.c_values(),
            a: model.gains.a_values(),
            k: model.gains.k.value,
            omega: model.gains.omega.value,
            f_out: vec![0.0; n],
            j_out: [0.0],
        }
    }

    /// Number of coordinates.
    pub fn n(&self) -> usize {
        self.n
    }

    /// The control force u = C·û + A·ω·cos ωt at time t for state x (written into `u`, len n).
    pub fn control(&self, t: f64, x: &[f64], u: &mut [f64]) {
        let d = self.omega * (self.omega * t).cos();
        let u_hat = x[2 * self.n];
        for ((u, c), a) in u.iter_mut().zip(&self.c).zip(&self.a) {
            *u = c * u_hat + a * d;
        }
    }

    /// The objective J(q) for state x.
    pub fn objective(&mut self, x: &[f64]) -> f64 {
        self.j.eval(&x[..self.n], &mut self.j_out);
        self.j_out[0]
    }
}

impl OdeSystem for ClosedLoop {
    fn dim(&self) -> usize {
        2 * self.n + 1
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let d = self.omega * (self.omega * t).cos();
        let u_hat = x[2 * n];
        self.f.eval(&x[..2 * n], &mut self.f_out);
        self.j.eval(&x[..n], &mut self.j_out);
        dx[..n].copy_from_slice(&x[n..2 * n]);
        for i in 0..n {
            dx[n + i] = self.f_out[i] + self.c[i] * u_hat + self.a[i] * d;
        }
        dx[2 * n] = self.k * self.j_out[0] * d;
    }
}
