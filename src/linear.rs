//! The averaged system near its equilibrium: Newton for x̄* = (q*, 0, ū*), the Jacobian of
//! core's [`QuadratureAverage`] by central differences, and its eigenvalues; the slowest
//! (largest real part) sets how fast the averaged loop settles. A cyclic coordinate (neither f
//! nor J depends on it, such as the flapper's wing angle φ) has no equilibrium position, so its
//! position and its q̇ᵢ = dqᵢ/dt equation are left out (a relative equilibrium), as verify's
//! check 4 does.

use nalgebra::{Complex, DMatrix, DVector};
use vocesc_core::average::{AveragedField, QuadratureAverage};
use vocesc_core::Model;

/// The linearization of the averaged system at its equilibrium.
#[derive(Clone, Debug)]
pub struct Linearization {
    /// The equilibrium x̄* = (q̄, q̄̇, ū).
    pub equilibrium: Vec<f64>,
    /// max |F̄(x̄*)|.
    pub residual: f64,
    /// Every eigenvalue of ∂F̄/∂x̄ at x̄* (over the free indices: cyclic positions left out).
    pub eigenvalues: Vec<Complex<f64>>,
    /// The eigenvalue of largest real part.
    pub slowest: Complex<f64>,
    /// The cyclic coordinates' names (left out of the equations and the linearization).
    pub cyclic: Vec<String>,
}

/// Whether coordinate `i` of `model` is cyclic: neither f nor J depends on its position.
pub fn cyclic(model: &Model) -> Vec<bool> {
    vocesc_core::orbit::cyclic_coordinates(model)
}

/// The state indices that are unknowns and equations: all but the positions of cyclic
/// coordinates.
fn free_indices(model: &Model) -> Vec<usize> {
    let n = model.n();
    let cyclic = cyclic(model);
    (0..2 * n + 1).filter(|&m| !(m < n && cyclic[m])).collect()
}

/// Row-major Jacobian of `field` at `x` by central differences.
pub fn jacobian(field: &mut dyn AveragedField, x: &[f64]) -> DMatrix<f64> {
    let d = x.len();
    let mut jac = DMatrix::zeros(d, d);
    let (mut fp, mut fm) = (vec![0.0; d], vec![0.0; d]);
    let mut y = x.to_vec();
    for j in 0..d {
        let h = 1e-6 * (1.0 + x[j].abs());
        y[j] = x[j] + h;
        field.field(&y, &mut fp);
        y[j] = x[j] - h;
        field.field(&y, &mut fm);
        y[j] = x[j];
        for i in 0..d {
            jac[(i, j)] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

/// Newton's method (least-squares steps by SVD, so a singular Jacobian does not stop it) from
/// the minimizer (initial value where the file names none) at rest with the initial û, on the
/// free unknowns and equations (see the module doc); with a cyclic coordinate, from several
/// velocities of it, keeping the smallest residual.
pub fn equilibrium(model: &Model, field: &mut dyn AveragedField) -> (Vec<f64>, f64) {
    let n = model.n();
    let mut x = vec![0.0; 2 * n + 1];
    for ((xi, target), q0) in x.iter_mut().zip(&model.minimizer).zip(&model.initial.q) {
        *xi = target.unwrap_or(*q0);
    }
    x[2 * n] = model.initial.u_hat;
    let cyclic = cyclic(model);
    let free = free_indices(model);
    let starts: &[f64] = if cyclic.iter().any(|c| *c) {
        &[0.0, 1.0, -1.0, 10.0, -10.0, 100.0, -100.0]
    } else {
        &[0.0]
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    for &v0 in starts {
        let mut x0 = x.clone();
        for i in (0..n).filter(|&i| cyclic[i]) {
            x0[n + i] = v0;
        }
        let (xs, r) = newton(field, x0, &free);
        if best.as_ref().is_none_or(|b| r < b.1 || b.1.is_nan()) {
            best = Some((xs, r));
        }
    }
    best.unwrap_or((x, f64::NAN))
}

/// Newton from `x` on the unknowns and equations `free`; returns the point and max |F̄| over
/// `free`.
fn newton(field: &mut dyn AveragedField, mut x: Vec<f64>, free: &[usize]) -> (Vec<f64>, f64) {
    let d = x.len();
    let mut full = vec![0.0; d];
    let mut residual = |field: &mut dyn AveragedField, x: &[f64]| {
        field.field(x, &mut full);
        let f: Vec<f64> = free.iter().map(|&m| full[m]).collect();
        let r = f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        (f, r)
    };
    let (mut f, mut r) = residual(field, &x);
    for _ in 0..50 {
        if r < 1e-12 || !r.is_finite() {
            break;
        }
        let jac = jacobian(field, &x);
        let reduced = DMatrix::from_fn(free.len(), free.len(), |i, j| jac[(free[i], free[j])]);
        let Some(step) = verify::linalg::solve(&reduced, &DVector::from_column_slice(&f), 1e-12)
        else {
            break;
        };
        // Backtrack until the residual falls.
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let mut y = x.clone();
            for (k, &m) in free.iter().enumerate() {
                y[m] -= t * step[k];
            }
            let (fy, ry) = residual(field, &y);
            if ry < r {
                x = y;
                f = fy;
                r = ry;
                improved = true;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (x, r)
}

/// Linearize `model`'s exact first-order average (`nodes` quadrature nodes) at its equilibrium.
pub fn linearize(model: &Model, nodes: usize) -> vocesc_core::Result<Linearization> {
    let mut avg = QuadratureAverage::new(model, nodes)?;
    let (x, residual) = equilibrium(model, &mut avg);
    let jac = jacobian(&mut avg, &x);
    let free = free_indices(model);
    let reduced = DMatrix::from_fn(free.len(), free.len(), |i, j| jac[(free[i], free[j])]);
    // None (a non-finite Jacobian, no convergence): no eigenvalues, a NaN slowest one.
    let eigenvalues: Vec<Complex<f64>> = verify::linalg::eigenvalues(&reduced).unwrap_or_default();
    let slowest = eigenvalues
        .iter()
        .copied()
        .max_by(|a, b| a.re.total_cmp(&b.re))
        .unwrap_or(Complex::new(f64::NAN, 0.0));
    Ok(Linearization {
        equilibrium: x,
        residual,
        eigenvalues,
        slowest,
        cyclic: model
            .coordinates
            .iter()
            .zip(cyclic(model))
            .filter(|(_, c)| *c)
            .map(|(q, _)| q.clone())
            .collect(),
    })
}
