//! Suttner 2022, Eq. 9, as the paper applies it to the inverted pendulum (Section III.C):
//!
//! q̈ = f(q, q̇) + u1·Y1 + u2·Y2,
//! u1 = ω sin(ωt)·λ1·J + μ1·α(J)²,  u2 = ω cos(ωt)·λ2·α(J) + μ2·α(J)²,
//! α(J) = √(J + log(2 cosh J))   ([`Variant::Paper`]).
//!
//! The authors' model instead applies u = 2μα² + √2·λ·ω·α·(sin ωt + cos ωt); here that is
//! u1 = μ1α² + √2·λ1·ω·α·sin ωt, u2 = μ2α² + √2·λ2·ω·α·cos ωt, whose sum is the authors' u
//! when λ1 = λ2 and μ1 = μ2 ([`Variant::Authors`]).

use crate::error::Result;
use crate::esc::Controlled;
use crate::integrate::OdeSystem;
use crate::model::Variant;
use crate::model::{Model, Suttner2022};
use crate::plant::Plant;

/// log(2 cosh J) without overflow: |J| + ln(1 + e^(−2|J|)).
pub fn log_2cosh(j: f64) -> f64 {
    let a = j.abs();
    a + (-2.0 * a).exp().ln_1p()
}

/// α(J) = √(J + log(2 cosh J)); finite for every finite J (J + log 2cosh J ≥ 0 always).
pub fn alpha(j: f64) -> f64 {
    (j + log_2cosh(j)).max(0.0).sqrt()
}

/// The Suttner 2022 closed loop, state (q, q̇).
#[derive(Clone, Debug)]
pub struct Suttner2022Loop {
    n: usize,
    plant: Plant,
    f_out: Vec<f64>,
    j_out: [f64; 1],
    p: Suttner2022,
}

impl Suttner2022Loop {
    /// The loop on `model`'s plant.
    pub fn new(model: &Model, p: &Suttner2022) -> Result<Self> {
        let n = model.n();
        Ok(Suttner2022Loop {
            n,
            plant: Plant::new(model)?,
            f_out: vec![0.0; n],
            j_out: [0.0],
            p: p.clone(),
        })
    }

    /// The two inputs (u1, u2) at time t for objective value J.
    pub fn inputs(&self, t: f64, j: f64) -> (f64, f64) {
        let p = &self.p;
        let w = p.omega;
        let a = alpha(j);
        let a2 = a * a;
        let (s, c) = (w * t).sin_cos();
        match p.variant {
            Variant::Paper => (
                w * s * p.lambda[0] * j + p.mu[0] * a2,
                w * c * p.lambda[1] * a + p.mu[1] * a2,
            ),
            Variant::Authors => {
                let r2 = std::f64::consts::SQRT_2;
                (
                    p.mu[0] * a2 + r2 * p.lambda[0] * w * a * s,
                    p.mu[1] * a2 + r2 * p.lambda[1] * w * a * c,
                )
            }
        }
    }
}

impl OdeSystem for Suttner2022Loop {
    fn dim(&self) -> usize {
        2 * self.n
    }

    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        self.plant.f(&x[..2 * n], &mut self.f_out);
        self.j_out[0] = self.plant.j(&x[..n]);
        let (u1, u2) = self.inputs(t, self.j_out[0]);
        for i in 0..n {
            dx[i] = x[n + i];
            dx[n + i] = self.f_out[i] + u1 * self.p.y1[i] + u2 * self.p.y2[i];
        }
    }
}

impl Controlled for Suttner2022Loop {
    fn coordinates(&self) -> usize {
        self.n
    }
    fn force(&mut self, t: f64, x: &[f64], u: &mut [f64]) {
        self.j_out[0] = self.plant.j(&x[..self.n]);
        let (u1, u2) = self.inputs(t, self.j_out[0]);
        for ((u, y1), y2) in u.iter_mut().zip(&self.p.y1).zip(&self.p.y2) {
            *u = u1 * y1 + u2 * y2;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alpha_is_finite_and_right_for_huge_objectives() {
        // Naively, cosh overflows past J ≈ 710.
        assert!((2.0f64 * 1e3f64.cosh()).ln().is_infinite());
        for j in [0.0, 1e-3, 1.0, 30.0, 700.0, 1e3, 1e6, 1e300, -5.0, -1e6] {
            let a = alpha(j);
            assert!(a.is_finite(), "α({j}) = {a}");
            // Direct formula where it is representable.
            if j.abs() < 300.0 {
                let direct = (j + (2.0 * j.cosh()).ln()).sqrt();
                assert!(
                    (a - direct).abs() <= 1e-12 * direct.max(1.0),
                    "{j}: {a} vs {direct}"
                );
            }
        }
        assert!((alpha(0.0) - 2f64.ln().sqrt()).abs() < 1e-15);
        // J + log 2cosh J → 2J for large J.
        assert!((alpha(1e6) - 2e6f64.sqrt()).abs() < 1e-9 * 2e6f64.sqrt());
        assert!((log_2cosh(-1e6) - 1e6).abs() < 1e-9);
    }
}
