//! The closed loop of paper eq. (3) for any n, with one dither ω·cos ωt:
//!
//! q̈ = f(q, q̇) + C·û + A·ω·cos ωt,  dû/dt = k·J(q)·ω·cos ωt,  state x = (q, q̇, û).

use crate::expr::Tape;
use crate::integrate::OdeSystem;
use crate::model::Model;

/// The ESC closed loop as an ODE, with compiled f and J.
#[derive(Clone, Debug)]
pub struct ClosedLoop {
    n: usize,
    /// f_1..f_n and J in one tape over (q, q̇): one pass per right-hand side, shared subexpressions.
    fj: Tape,
    c: Vec<f64>,
    a: Vec<f64>,
    k: f64,
    omega: f64,
    fj_out: Vec<f64>,
    /// The last two (t, ω·cos ωt): RK4's midpoint stages share t, and a step's end is the next
    /// step's start, so half of the cos evaluations are saved.
    dither_cache: [(f64, f64); 2],
}

impl ClosedLoop {
    /// Build the loop from a model, with its gains.
    pub fn new(model: &Model) -> Self {
        let n = model.n();
        let mut exprs = model.f.clone();
        exprs.push(model.j.clone());
        ClosedLoop {
            n,
            fj: model.compile_over_state(&exprs),
            c: model.gains.c_values(),
            a: model.gains.a_values(),
            k: model.gains.k.value,
            omega: model.gains.omega.value,
            fj_out: vec![0.0; n + 1],
            dither_cache: [(f64::NAN, f64::NAN); 2],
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

    /// ω·cos ωt, from the two-entry cache when t repeats.
    #[inline(always)]
    fn dither(&mut self, t: f64) -> f64 {
        let [a, b] = self.dither_cache;
        if t == a.0 {
            return a.1;
        }
        if t == b.0 {
            return b.1;
        }
        let d = self.omega * (self.omega * t).cos();
        self.dither_cache = [b, (t, d)];
        d
    }
}

impl OdeSystem for ClosedLoop {
    fn dim(&self) -> usize {
        2 * self.n + 1
    }

    #[inline(always)]
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let d = self.dither(t);
        let u_hat = x[2 * n];
        self.fj.eval(&x[..2 * n], &mut self.fj_out);
        let (pos, rest) = dx.split_at_mut(n);
        // One loop for both halves: a lone copy loop would become a memcpy call, which costs
        // more than the handful of values it moves.
        for i in 0..n.min(pos.len()).min(rest.len()) {
            pos[i] = x[n + i];
            rest[i] = self.fj_out[i] + self.c[i] * u_hat + self.a[i] * d;
        }
        rest[n] = self.k * self.fj_out[n] * d;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The right-hand side against the mass-spring loop written out by hand (paper eq. mass).
    #[test]
    fn rhs_is_paper_eq_3() {
        let m = Model::parse(
            include_str!("../../models/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap();
        let mut sys = ClosedLoop::new(&m);
        let mut dx = [0.0; 3];
        for (t, x) in [
            (0.0, [3.0, 0.0, 0.0]),
            (0.37, [0.4, -1.2, 2.5]),
            (0.37, [1.0, 2.0, 3.0]),
        ] {
            sys.rhs(t, &x, &mut dx);
            let d = 50.0 * (50.0 * t).cos();
            let want = [
                x[1],
                -20.0 * x[0] - 2.0 * x[1] + 3.0 * x[2] + 0.3 * d,
                5.0 * (x[0] - 1.0) * (x[0] - 1.0) * d,
            ];
            for (g, w) in dx.iter().zip(want) {
                assert!(
                    (g - w).abs() <= 1e-12 * w.abs().max(1.0),
                    "{dx:?} vs {want:?}"
                );
            }
        }
        let mut u = [0.0];
        sys.control(0.1, &[0.0, 0.0, 2.0], &mut u);
        assert!((u[0] - (6.0 + 0.3 * 50.0 * 5f64.cos())).abs() < 1e-12);
    }
}
