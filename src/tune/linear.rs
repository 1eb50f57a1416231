//! The averaged system near its equilibrium: Newton for x̄* = (q*, 0, ū*), the Jacobian of
//! core's [`QuadratureAverage`] by central differences, and its eigenvalues. The slowest
//! eigenvalue (largest real part) sets how fast the averaged loop settles.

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
    /// Every eigenvalue of ∂F̄/∂x̄ at x̄*.
    pub eigenvalues: Vec<Complex<f64>>,
    /// The eigenvalue of largest real part.
    pub slowest: Complex<f64>,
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
/// the minimizer (initial value where the file names none) at rest with the initial û.
pub fn equilibrium(model: &Model, field: &mut dyn AveragedField) -> (Vec<f64>, f64) {
    let n = model.n();
    let mut x = vec![0.0; 2 * n + 1];
    for ((xi, target), q0) in x.iter_mut().zip(&model.minimizer).zip(&model.initial.q) {
        *xi = target.unwrap_or(*q0);
    }
    x[2 * n] = model.initial.u_hat;
    let d = x.len();
    let mut f = vec![0.0; d];
    let norm = |f: &[f64]| f.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    field.field(&x, &mut f);
    let mut r = norm(&f);
    for _ in 0..50 {
        if r < 1e-12 || !r.is_finite() {
            break;
        }
        let jac = jacobian(field, &x);
        let Ok(step) = jac
            .svd(true, true)
            .solve(&DVector::from_column_slice(&f), 1e-12)
        else {
            break;
        };
        // Backtrack until the residual falls.
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let y: Vec<f64> = x.iter().zip(step.iter()).map(|(a, s)| a - t * s).collect();
            field.field(&y, &mut f);
            let ry = norm(&f);
            if ry < r {
                x = y;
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
    let eigenvalues: Vec<Complex<f64>> = jac.complex_eigenvalues().iter().copied().collect();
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
    })
}
