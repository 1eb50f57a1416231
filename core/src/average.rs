//! Averaged systems of the closed loop, behind one interface ([`AveragedField`]).
//!
//! Core provides the exact first-order VOC average for any f ([`QuadratureAverage`]):
//!
//! q̄' = q̄̇,  q̄̇' = ⟨f(q̄, q̄̇ + A·sin θ)⟩_θ + C·ū,  ū' = −(k/2)·∇J(q̄)·A,
//!
//! where ⟨·⟩_θ is the mean over θ uniform on [0, 2π). Pulling Z back along the flow of the
//! dither field gives F = Σ_j sin(ωt)^j/j!·ad_Ŷ^j Z; its period mean is the field above. When f is
//! quadratic in q̇ this is exactly the paper's Z + ¼\[Ŷ,\[Ŷ,Z\]\] (eq. x̄-dot): the ¼·M22·A term is the
//! second-order Taylor term of ⟨f(q, q̇ + A s)⟩ because ⟨sin²θ⟩ = ½.
//!
//! # Quadrature
//! ⟨g(sin θ)⟩_θ = (1/π)∫₋₁¹ g(s)/√(1−s²) ds, computed with M-node Gauss–Chebyshev quadrature,
//! s_j = cos((2j−1)π/(2M)), equal weights 1/M. This is the midpoint rule in θ with 2M points
//! folded by the symmetry sin θ = sin(π−θ), so it costs M evaluations of f and is **exact for
//! polynomials in sin θ of degree ≤ 2M−1** (default M = 32: degree 63). For f with a kink along
//! the dither path (|·|, as in the flapper) the error falls as O(M⁻²); for analytic f it falls
//! geometrically.

use crate::error::Result;
use crate::esc::EscLaw;
use crate::integrate::OdeSystem;
use crate::model::Model;
use crate::plant::Plant;

/// Default number of Gauss–Chebyshev nodes M.
pub const DEFAULT_NODES: usize = crate::model::DEFAULT_AVERAGE_NODES;

/// The nodes s_j = sin θ of M-node Gauss–Chebyshev quadrature (all weights 1/M).
pub fn chebyshev_nodes(m: usize) -> Vec<f64> {
    (1..=m)
        .map(|j| ((2 * j - 1) as f64 * std::f64::consts::PI / (2 * m) as f64).cos())
        .collect()
}

/// ⟨g(sin θ)⟩ over θ uniform on [0, 2π), by M-node Gauss–Chebyshev quadrature.
pub fn phase_mean(m: usize, mut g: impl FnMut(f64) -> f64) -> f64 {
    let nodes = chebyshev_nodes(m.max(1));
    nodes.iter().map(|&s| g(s)).sum::<f64>() / nodes.len() as f64
}

/// A time-invariant averaged vector field x̄' = F̄(x̄) on the loop's state (q̄, q̄̇, ū).
///
/// Core implements the exact first-order average; the verify tool plugs in the paper's closed
/// form through the same trait.
pub trait AveragedField {
    /// A short description for reports ("Gauss–Chebyshev quadrature, M = 32").
    fn describe(&self) -> String;
    /// State dimension 2n + 1.
    fn dim(&self) -> usize;
    /// Evaluate F̄(x) into dx.
    fn field(&mut self, x: &[f64], dx: &mut [f64]);
}

/// Adapter: an averaged field as an (autonomous) ODE for the integrators.
pub struct Autonomous<'a, F: AveragedField + ?Sized>(pub &'a mut F);

impl<F: AveragedField + ?Sized> OdeSystem for Autonomous<'_, F> {
    fn dim(&self) -> usize {
        self.0.dim()
    }
    fn rhs(&mut self, _t: f64, x: &[f64], dx: &mut [f64]) {
        self.0.field(x, dx)
    }
}

/// The exact first-order average of the closed loop, by quadrature over one dither phase.
#[derive(Clone, Debug)]
pub struct QuadratureAverage {
    n: usize,
    plant: Plant,
    law: EscLaw,
    nodes: Vec<f64>,
    inputs: Vec<f64>,
    f_out: Vec<f64>,
    g_out: Vec<f64>,
}

impl QuadratureAverage {
    /// The average for `model` with `m` quadrature nodes.
    pub fn new(model: &Model, m: usize) -> Result<Self> {
        Ok(QuadratureAverage::from_parts(
            Plant::new(model)?,
            EscLaw::from_model(model)?,
            m,
        ))
    }

    /// The average of a plant under a law, with `m` quadrature nodes.
    pub fn from_parts(plant: Plant, law: EscLaw, m: usize) -> Self {
        let n = plant.n();
        QuadratureAverage {
            n,
            plant,
            law,
            nodes: chebyshev_nodes(m.max(1)),
            inputs: vec![0.0; 2 * n],
            f_out: vec![0.0; n],
            g_out: vec![0.0; n],
        }
    }

    /// ⟨f(q, q̇ + A sin θ)⟩_θ at (q, q̇), written into `out` (len n).
    pub fn mean_f(&mut self, q: &[f64], q_dot: &[f64], out: &mut [f64]) {
        let n = self.n;
        out.iter_mut().for_each(|o| *o = 0.0);
        self.inputs[..n].copy_from_slice(q);
        for &s in &self.nodes {
            for ((v, qd), a) in self.inputs[n..].iter_mut().zip(q_dot).zip(self.law.a()) {
                *v = qd + a * s;
            }
            self.plant.f(&self.inputs, &mut self.f_out);
            for (o, v) in out.iter_mut().zip(&self.f_out) {
                *o += v;
            }
        }
        let w = 1.0 / self.nodes.len() as f64;
        out.iter_mut().for_each(|o| *o *= w);
    }

    /// ∇J(q), written into `out` (len n).
    pub fn grad_j(&mut self, q: &[f64], out: &mut [f64]) {
        self.plant.grad_j(q, out);
    }
}

impl AveragedField for QuadratureAverage {
    fn describe(&self) -> String {
        format!(
            "exact first-order average, Gauss–Chebyshev quadrature over the dither phase (M = {})",
            self.nodes.len()
        )
    }

    fn dim(&self) -> usize {
        2 * self.n + 1
    }

    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        let n = self.n;
        let u = x[2 * n];
        let mut mean = std::mem::take(&mut self.g_out);
        self.mean_f(&x[..n], &x[n..2 * n], &mut mean);
        dx[..n].copy_from_slice(&x[n..2 * n]);
        for i in 0..n {
            dx[n + i] = mean[i] + self.law.c()[i] * u;
        }
        self.plant.grad_j(&x[..n], &mut mean);
        let g_dot_a: f64 = mean.iter().zip(self.law.a()).map(|(g, a)| g * a).sum();
        dx[2 * n] = -0.5 * self.law.k() * g_dot_a;
        self.g_out = mean;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ⟨sin^j θ⟩ = (j−1)!!/j!! for even j, 0 for odd j.
    fn sin_moment(j: u32) -> f64 {
        if j % 2 == 1 {
            return 0.0;
        }
        (1..=j / 2)
            .map(|i| (2 * i - 1) as f64 / (2 * i) as f64)
            .product()
    }

    #[test]
    fn exact_for_polynomials_up_to_degree_2m_minus_1() {
        let m = 8;
        for j in 0..=15 {
            let got = phase_mean(m, |s| s.powi(j as i32));
            assert!(
                (got - sin_moment(j)).abs() < 1e-14,
                "degree {j}: {got} vs {}",
                sin_moment(j)
            );
        }
        // Degree 2M is where exactness ends.
        let got = phase_mean(m, |s| s.powi(16));
        assert!((got - sin_moment(16)).abs() > 1e-6);
    }

    /// ⟨|r + sin θ|⟩ = (2/π)(√(1−r²) + r·asin r) for |r| ≤ 1: the kink converges as O(M⁻²).
    #[test]
    fn kink_converges_second_order() {
        let r: f64 = 0.3;
        let exact = 2.0 / std::f64::consts::PI * ((1.0 - r * r).sqrt() + r * r.asin());
        let err = |m| (phase_mean(m, |s| (r + s).abs()) - exact).abs();
        let mut orders = Vec::new();
        // Average the order over a few doublings: the error oscillates with the kink's position
        // relative to the nodes.
        for m in [40usize, 80, 160, 320] {
            orders.push((err(m) / err(2 * m)).log2());
        }
        let mean_order = orders.iter().sum::<f64>() / orders.len() as f64;
        assert!(
            (1.6..=2.6).contains(&mean_order),
            "orders {orders:?}, errors {} {}",
            err(40),
            err(640)
        );
        assert!(err(640) < 1e-5);
    }
}
