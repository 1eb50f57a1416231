//! Eigenvalues and least-squares solves with a bound: nalgebra's `complex_eigenvalues` and
//! `svd` iterate without a limit, and a Jacobian with a NaN entry (a plant that divides by zero)
//! made the eigenvalue iteration loop forever.

use nalgebra::{Complex, DMatrix, DVector};

/// Most QR sweeps of the Schur iteration (a 5 × 5 Jacobian converges in a few dozen).
pub const MAX_SCHUR_ITERATIONS: usize = 10_000;

/// The eigenvalues of the square matrix `a`, or `None` when an entry of `a` is not finite or the
/// Schur iteration does not converge within [`MAX_SCHUR_ITERATIONS`].
pub fn eigenvalues(a: &DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    if a.iter().any(|v| !v.is_finite()) {
        return None;
    }
    if a.is_empty() {
        return Some(Vec::new());
    }
    let schur = a.clone().try_schur(f64::EPSILON, MAX_SCHUR_ITERATIONS)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// Most sweeps of the SVD iteration.
pub const MAX_SVD_ITERATIONS: usize = 10_000;

/// The least-squares solution of `a·x = b` by SVD, singular values ≤ `eps` treated as zero; `None`
/// when an entry of `a` or `b` is not finite or the SVD does not converge within
/// [`MAX_SVD_ITERATIONS`].
pub fn solve(a: &DMatrix<f64>, b: &DVector<f64>, eps: f64) -> Option<DVector<f64>> {
    if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
        return None;
    }
    a.clone()
        .try_svd(true, true, f64::EPSILON, MAX_SVD_ITERATIONS)?
        .solve(b, eps)
        .ok()
}

/// The largest real part of the eigenvalues of `a`; NaN when [`eigenvalues`] gives none, so that
/// `< 0` (stable) is false.
pub fn max_real_part(a: &DMatrix<f64>) -> f64 {
    match eigenvalues(a) {
        Some(e) => e.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max),
        None => f64::NAN,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_companion_matrix_are_its_roots() {
        // λ² + 3λ + 2 = (λ + 1)(λ + 2); λ² + 2λ + 5: −1 ± 2i.
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        let mut e = eigenvalues(&a).unwrap();
        e.sort_by(|x, y| x.re.total_cmp(&y.re));
        assert!(
            (e[0].re + 2.0).abs() < 1e-14 && (e[1].re + 1.0).abs() < 1e-14,
            "{e:?}"
        );
        assert_eq!(max_real_part(&a), e[1].re);
        let b = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -5.0, -2.0]);
        for z in eigenvalues(&b).unwrap() {
            assert!(
                (z.re + 1.0).abs() < 1e-14 && (z.im.abs() - 2.0).abs() < 1e-14,
                "{z}"
            );
        }
    }

    #[test]
    fn a_matrix_with_a_nan_or_an_infinity_has_none() {
        for bad in [f64::NAN, f64::INFINITY] {
            let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, bad, -3.0]);
            assert_eq!(eigenvalues(&a), None);
            assert!(max_real_part(&a).is_nan());
            assert_eq!(max_real_part(&a).partial_cmp(&0.0), None);
            assert_eq!(solve(&a, &DVector::from_element(2, 1.0), 1e-12), None);
        }
        assert_eq!(eigenvalues(&DMatrix::zeros(0, 0)), Some(Vec::new()));
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -2.0, -3.0]);
        assert_eq!(solve(&a, &DVector::from_element(2, f64::NAN), 1e-12), None);
    }

    #[test]
    fn solve_gives_the_solution_of_a_regular_system() {
        // [[2, 1], [1, 3]]·x = [3, 5]: x = [4/5, 7/5] by Cramer's rule.
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        let x = solve(&a, &DVector::from_column_slice(&[3.0, 5.0]), 1e-12).unwrap();
        assert!(
            (x[0] - 0.8).abs() < 1e-15 && (x[1] - 1.4).abs() < 1e-15,
            "{x}"
        );
    }
}
