//! Grushkovskaya & Ebenbauer 2021, Eq. 6, as the paper applies it to the mass-spring
//! (Section III.C):
//!
//! u' = (2√π/(η√ε))·(g1(J) cos(ω_b t) + g2(J) sin(ω_b t)),  g1 = √γ·J,  g2 = √γ,
//! q̈ = f(q, q̇) + s·b·u,
//!
//! with b the input direction (default all ones). The paper's text sets ω_b = 2π/(ηε) "= ω = 3.2"
//! and lets u enter as in eq. (mass), s = +1 ([`Variant::Paper`]: ω_b is the model's esc.omega);
//! the authors' model uses ω_b = 2π/(ηε) = 3.0913 rad/s for γ = 100, ε = 1/12.3, η = 25 and
//! feeds the plant ẍ = −10x − 5ẋ − u, s = −1 ([`Variant::Authors`]).

use crate::error::Result;
use crate::esc::Controlled;
use crate::integrate::OdeSystem;
use crate::model::{Ge2021, Model};
use crate::plant::Plant;

/// The GE2021 closed loop, state (q, q̇, u).
#[derive(Clone, Debug)]
pub struct Ge2021Loop {
    n: usize,
    plant: Plant,
    f_out: Vec<f64>,
    j_out: [f64; 1],
    b: Vec<f64>,
    amp_sqrt_gamma: f64,
    omega: f64,
}

impl Ge2021Loop {
    /// The loop on `model`'s plant.
    pub fn new(model: &Model, p: &Ge2021) -> Result<Self> {
        let n = model.n();
        Ok(Ge2021Loop {
            n,
            plant: Plant::new(model)?,
            f_out: vec![0.0; n],
            j_out: [0.0],
            b: p.input.iter().map(|b| b * p.sign()).collect(),
            amp_sqrt_gamma: p.amplitude() * p.gamma.sqrt(),
            omega: p.omega(),
        })
    }
}

impl OdeSystem for Ge2021Loop {
    fn dim(&self) -> usize {
        2 * self.n + 1
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let u = x[2 * n];
        self.plant.f(&x[..2 * n], &mut self.f_out);
        self.j_out[0] = self.plant.j(&x[..n]);
        for i in 0..n {
            dx[i] = x[n + i];
            dx[n + i] = self.f_out[i] + self.b[i] * u;
        }
        let (s, c) = (self.omega * t).sin_cos();
        dx[2 * n] = self.amp_sqrt_gamma * (self.j_out[0] * c + s);
    }
}

impl Controlled for Ge2021Loop {
    fn coordinates(&self) -> usize {
        self.n
    }
    fn force(&mut self, _t: f64, x: &[f64], u: &mut [f64]) {
        for (u, b) in u.iter_mut().zip(&self.b) {
            *u = b * x[2 * self.n];
        }
    }
}
