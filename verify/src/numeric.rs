//! Lie brackets computed numerically from core's closed loop (no symbolic algebra): the drift Z
//! and the dither field Ŷ are core's own [`ClosedLoop::drift`] and [`ClosedLoop::dither_field`]
//! (the physics the simulator integrates), and every Jacobian–vector product is assembled from
//! central differences with one Richardson step (error O(h⁴)).

use vocesc_core::{ClosedLoop, Model};

/// Relative step of the directional differences.
pub const STEP: f64 = 1e-2;

/// Z and Ŷ of paper eq. (3), evaluated numerically by core.
#[derive(Clone, Debug)]
pub struct NumericFields {
    closed_loop: ClosedLoop,
    /// Relative step of the differences ([`STEP`] unless set).
    step: f64,
}

impl NumericFields {
    /// From the model's closed loop (its compiled plant and ESC law).
    pub fn new(model: &Model) -> Result<Self, Box<vocesc_core::Error>> {
        Ok(NumericFields {
            closed_loop: ClosedLoop::new(model)?,
            step: STEP,
        })
    }

    /// The same fields differenced with relative step `step` instead of [`STEP`].
    pub fn with_step(mut self, step: f64) -> Self {
        self.step = step;
        self
    }

    /// State dimension 2n + 1.
    pub fn dim(&self) -> usize {
        2 * self.closed_loop.n() + 1
    }

    /// Z(x) = (q̇, f(q, q̇) + C û, 0).
    pub fn z(&mut self, x: &[f64], out: &mut [f64]) {
        self.closed_loop.drift(x, out);
    }

    /// Ŷ(x) = (0, A, k J(q)).
    pub fn y(&mut self, x: &[f64], out: &mut [f64]) {
        self.closed_loop.dither_field(x, out);
    }

    /// ad_Ŷ^order Z at x, by nested differences: ad^j = D(ad^{j−1})·Ŷ − DŶ·ad^{j−1}.
    pub fn ad(&mut self, order: usize, x: &[f64], out: &mut [f64]) {
        if order == 0 {
            self.z(x, out);
            return;
        }
        let d = self.dim();
        let mut y = vec![0.0; d];
        let mut v = vec![0.0; d];
        self.y(x, &mut y);
        self.ad(order - 1, x, &mut v);
        let mut dv_y = vec![0.0; d];
        let mut dy_v = vec![0.0; d];
        let step = self.step;
        directional_with_step(&mut |p, o| self.ad(order - 1, p, o), x, &y, &mut dv_y, step);
        directional_with_step(&mut |p, o| self.y(p, o), x, &v, &mut dy_v, step);
        for i in 0..d {
            out[i] = dv_y[i] - dy_v[i];
        }
    }
}

/// D g(x)·v = Σ_m ∂g/∂x_m · v_m, each partial derivative by central differences with one
/// Richardson extrapolation and its own step `STEP·(1 + |x_m|)`. Coordinate-wise steps keep the
/// differences accurate when v mixes very different scales (the flapper's Ŷ has 4e-6 and 7e3),
/// and a kink is crossed only by points within that step of it.
pub fn directional(g: &mut dyn FnMut(&[f64], &mut [f64]), x: &[f64], v: &[f64], out: &mut [f64]) {
    directional_with_step(g, x, v, out, STEP);
}

/// [`directional`] with relative step `step` instead of [`STEP`].
pub fn directional_with_step(
    g: &mut dyn FnMut(&[f64], &mut [f64]),
    x: &[f64],
    v: &[f64],
    out: &mut [f64],
    step: f64,
) {
    let d = out.len();
    out.iter_mut().for_each(|o| *o = 0.0);
    let mut plus = vec![0.0; d];
    let mut minus = vec![0.0; d];
    let mut coarse = vec![0.0; d];
    let mut fine = vec![0.0; d];
    let mut p = x.to_vec();
    for (m, &vm) in v.iter().enumerate() {
        if vm == 0.0 {
            continue;
        }
        let h = step * (1.0 + x[m].abs());
        for (h, res) in [(h, &mut coarse), (h / 2.0, &mut fine)] {
            p[m] = x[m] + h;
            g(&p, &mut plus);
            p[m] = x[m] - h;
            g(&p, &mut minus);
            p[m] = x[m];
            for i in 0..d {
                res[i] = (plus[i] - minus[i]) / (2.0 * h);
            }
        }
        for i in 0..d {
            out[i] += vm * (4.0 * fine[i] - coarse[i]) / 3.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directional_derivative_of_a_cubic_is_exact_to_rounding() {
        let mut g = |x: &[f64], o: &mut [f64]| o[0] = x[0].powi(3) + 2.0 * x[0] * x[1];
        let mut out = [0.0];
        directional(&mut g, &[1.5, -2.0], &[1.0, 0.5], &mut out);
        // d/ds at s=0 of (1.5+s)^3 + 2(1.5+s)(-2+0.5s) = 3·2.25 + 2(-2) + 2·1.5·0.5
        let want = 6.75 - 4.0 + 1.5;
        assert!((out[0] - want).abs() < 1e-10, "{}", out[0]);
    }
}
