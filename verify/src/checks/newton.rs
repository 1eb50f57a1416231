//! Newton's method for an equilibrium of an averaged field (check 4), on the free components
//! only: positions of cyclic coordinates are left out, and a non-cyclic velocity is held at 0
//! ([`newton_system`]). A root is told from an asymptote by the distance to the root of its
//! linearization ([`newton_distance`]), not by the residual alone.

use nalgebra::{DMatrix, DVector};
use vocesc_core::average::AveragedField;

/// A field or its row-major Jacobian, evaluated at x into the output.
pub(super) type Eval<'a> = &'a mut dyn FnMut(&[f64], &mut [f64]);

/// max |F_m(x)| over the free equations.
fn residual(field: Eval, free: &[usize], x: &[f64], fx: &mut [f64]) -> f64 {
    field(x, fx);
    free.iter().map(|&m| fx[m].abs()).fold(0.0, f64::max)
}

/// The unknowns and equations of Newton's method among the free components: an equilibrium of
/// a non-cyclic coordinate has q̄̇ = 0 exactly (its row q̄' = q̄̇ says so), so that velocity is
/// held at the start's 0 and its row, then identically 0, is left out. Only a cyclic
/// coordinate's velocity is an unknown (a relative equilibrium may need one), with its q̄̇' row.
/// Without this, rounding left q̄̇ a hair off 0 where f has a kink in q̄̇ (sign(x_dot)), and
/// whether Newton then found the equilibrium at q̄̇ = 0 turned on the last bits of the start.
pub(super) fn newton_system(n: usize, cyclic: &[bool], free: &[usize]) -> (Vec<usize>, Vec<usize>) {
    let held = |m: usize| m >= n && m < 2 * n && !cyclic[m - n];
    let identically_zero = |m: usize| m < n && !cyclic[m];
    let unknowns = free.iter().copied().filter(|&m| !held(m)).collect();
    let equations = free
        .iter()
        .copied()
        .filter(|&m| !identically_zero(m))
        .collect();
    (unknowns, equations)
}

/// Newton's method with backtracking on the given unknowns and equations (as many of each, see
/// [`newton_system`]); the step solves the linearization in the least-squares sense (SVD), so a
/// singular Jacobian does not stop it. The residual is max |F_m| over the free components.
/// Returns the last iterate, its residual and the starting residual.
pub(super) fn newton(
    field: Eval,
    jac: Eval,
    mut x: Vec<f64>,
    (free, unknowns, equations): (&[usize], &[usize], &[usize]),
    fx: &mut [f64],
    jx: &mut [f64],
) -> (Vec<f64>, f64, f64) {
    let dim = x.len();
    let r0 = residual(field, free, &x, fx);
    let mut res = r0;
    for _ in 0..100 {
        if res.is_nan() || res <= 1e-13 * (1.0 + r0) {
            break;
        }
        field(&x, fx);
        jac(&x, jx);
        let a = DMatrix::from_fn(equations.len(), unknowns.len(), |i, j| {
            jx[equations[i] * dim + unknowns[j]]
        });
        let b = DVector::from_iterator(equations.len(), equations.iter().map(|&m| -fx[m]));
        let Some(step) = crate::linalg::solve(&a, &b, 1e-12) else {
            break;
        };
        let mut t = 1.0;
        let mut improved = false;
        for _ in 0..30 {
            let mut trial = x.clone();
            for (k, &m) in unknowns.iter().enumerate() {
                trial[m] += t * step[k];
            }
            let rt = residual(field, free, &trial, fx);
            if rt < res {
                x = trial;
                res = rt;
                improved = true;
                break;
            }
            t *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (x, res, r0)
}

/// How far the root of each equation's linearization lies from x, given `fx` = F(x) and `jx`,
/// its row-major Jacobian there: the largest |F_m(x)| / max_j |∂F_m/∂x_j(x)| over the equations (∞ where F_m ≠ 0 and its row of the
/// Jacobian vanishes). A root has it of the size of the residual over the slope; a point where
/// F only tends to 0 (an asymptote, F = e^x as x → −∞) has it of order 1 or more, however
/// small the residual.
pub(super) fn newton_distance(fx: &[f64], jx: &[f64], equations: &[usize]) -> f64 {
    let dim = fx.len();
    equations
        .iter()
        .map(|&m| {
            let slope = jx[m * dim..(m + 1) * dim]
                .iter()
                .fold(0.0, |a: f64, v| a.max(v.abs()));
            match (fx[m] == 0.0, slope > 0.0) {
                (true, _) => 0.0,
                (false, true) => fx[m].abs() / slope,
                (false, false) => f64::INFINITY,
            }
        })
        .fold(0.0, f64::max)
}

/// The largest [`newton_distance`] of a root at `x`: 1e-3·(1 + max |x_m|). Measured on the
/// shipped models: ≤ 4e-15 at every equilibrium (closed form and quadrature), 6.9 and 7.8
/// where the flappers' closed forms have none, and 1.0 at the asymptote of J = e^(x−2)
/// (x̄ = −24, residual 2.6e-12). A root where F vanishes to higher order (F = x³, Newton's
/// residual 1e-13 at x = 5e-5) lies within, at a third of x.
pub(super) fn distance_tolerance(x: &[f64]) -> f64 {
    1e-3 * (1.0 + x.iter().fold(0.0, |a: f64, v| a.max(v.abs())))
}

/// Row-major Jacobian of an averaged field by central differences.
pub(super) fn difference_jacobian(field: &mut dyn AveragedField, x: &[f64], out: &mut [f64]) {
    let dim = x.len();
    let mut p = x.to_vec();
    let (mut plus, mut minus) = (vec![0.0; dim], vec![0.0; dim]);
    for m in 0..dim {
        let h = 1e-6 * (1.0 + x[m].abs());
        p[m] = x[m] + h;
        field.field(&p, &mut plus);
        p[m] = x[m] - h;
        field.field(&p, &mut minus);
        p[m] = x[m];
        for i in 0..dim {
            out[i * dim + m] = (plus[i] - minus[i]) / (2.0 * h);
        }
    }
}

/// The Jacobian of `f` at `x` by central differences (row-major, dim × dim), steps
/// 1e-6·(1 + |x_j|).
pub(super) fn central_jacobian(f: &mut dyn AveragedField, x: &[f64], out: &mut [f64]) {
    let dim = x.len();
    let (mut xp, mut fp, mut fm) = (x.to_vec(), vec![0.0; dim], vec![0.0; dim]);
    for j in 0..dim {
        let h = 1e-6 * (1.0 + x[j].abs());
        xp[j] = x[j] + h;
        f.field(&xp, &mut fp);
        xp[j] = x[j] - h;
        f.field(&xp, &mut fm);
        xp[j] = x[j];
        for i in 0..dim {
            out[i * dim + j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Backtracking takes a step only where it lowers the residual max |F_m|. F = (5, y − 3) has
    /// its residual held at 5 by a component no step can move (its row of the Jacobian is 0):
    /// the Newton step to y = 3 leaves it at 5, so Newton stops at its start (0, 0), by hand,
    /// rather than wander at a residual that does not fall. cargo-mutants: `rt < res` → `<=`
    /// accepted that step.
    #[test]
    fn newton_takes_no_step_that_does_not_lower_the_residual() {
        let mut field = |x: &[f64], o: &mut [f64]| {
            o[0] = 5.0;
            o[1] = x[1] - 3.0;
        };
        let mut jac = |_: &[f64], o: &mut [f64]| o.copy_from_slice(&[0.0, 0.0, 0.0, 1.0]);
        let all = [0, 1];
        let (mut fx, mut jx) = (vec![0.0; 2], vec![0.0; 4]);
        let (x, res, r0) = newton(
            &mut field,
            &mut jac,
            vec![0.0, 0.0],
            (&all, &all, &all),
            &mut fx,
            &mut jx,
        );
        assert_eq!((x, res, r0), (vec![0.0, 0.0], 5.0, 5.0));
    }

    /// Backtracking halves a step that overshoots. On F = atan(x) from x = 2 the full Newton step
    /// lands at 2 − 5·atan 2 = −3.54, where |F| = 1.30 exceeds |F(2)| = 1.11; half of it lands
    /// at −0.77, |F| = 0.66, and Newton goes on to the root 0 (by hand). cargo-mutants: `t *= 0.5`
    /// → `t += 0.5` only lengthened the step and stopped at the start.
    #[test]
    fn newton_shortens_a_step_that_overshoots() {
        let mut field = |x: &[f64], o: &mut [f64]| o[0] = x[0].atan();
        let mut jac = |x: &[f64], o: &mut [f64]| o[0] = 1.0 / (1.0 + x[0] * x[0]);
        let (mut fx, mut jx) = (vec![0.0], vec![0.0]);
        let (x, res, r0) = newton(
            &mut field,
            &mut jac,
            vec![2.0],
            (&[0], &[0], &[0]),
            &mut fx,
            &mut jx,
        );
        assert_eq!(r0, 2f64.atan());
        assert!(
            x[0].abs() <= 1e-13 && res <= 1e-13,
            "x = {}, residual {res}",
            x[0]
        );
    }

    /// A field with a Coulomb kink in the velocity, as the Taylor form of friction_drag has:
    /// x' = v, v' = −x − 0.5·sign(v) + u, u' = 1 − x. Its equilibrium (1, 0, 1) sits on the kink
    /// (sign 0 = 0). Newton from starts whose û differs in the last bits finds it every time:
    /// the velocity is held at 0 and its identically-zero row left out. With v an unknown
    /// (rounding leaves it a hair off 0, where sign(v) = ±1) it was found from some of these
    /// starts and not from others.
    #[test]
    fn newton_finds_an_equilibrium_on_a_velocity_kink_from_any_start() {
        let sign = |v: f64| {
            if v > 0.0 {
                1.0
            } else if v < 0.0 {
                -1.0
            } else {
                0.0
            }
        };
        let mut field = |x: &[f64], o: &mut [f64]| {
            o[0] = x[1];
            o[1] = -x[0] - 0.5 * sign(x[1]) + x[2];
            o[2] = 1.0 - x[0];
        };
        // The Jacobian of the tape: d sign = 0.
        let mut jac = |_: &[f64], o: &mut [f64]| {
            o.copy_from_slice(&[0.0, 1.0, 0.0, -1.0, 0.0, 1.0, -1.0, 0.0, 0.0]);
        };
        let free = [0, 1, 2];
        let (unknowns, equations) = newton_system(1, &[false], &free);
        assert_eq!(unknowns, [0, 2], "x and û; x_dot is held");
        assert_eq!(
            equations,
            [1, 2],
            "x_dot' and û'; x' = x_dot is identically 0"
        );
        let (mut fx, mut jx) = ([0.0; 3], [0.0; 9]);
        for k in 0..64 {
            let u0 = 0.9 * (1.0 + k as f64 * f64::EPSILON);
            let (x, res, _) = newton(
                &mut field,
                &mut jac,
                vec![1.3, 0.0, u0],
                (&free, &unknowns, &equations),
                &mut fx,
                &mut jx,
            );
            assert!(res <= 1e-12, "start û = {u0:e}: residual {res:e} at {x:?}");
            assert!((x[0] - 1.0).abs() < 1e-12 && x[1] == 0.0 && (x[2] - 1.0).abs() < 1e-12);
        }
    }

    /// A cyclic coordinate's velocity stays an unknown (a relative equilibrium may need one);
    /// its position is not among the free components.
    #[test]
    fn a_cyclic_velocity_is_an_unknown() {
        // n = 2: z (not cyclic), φ (cyclic); free = all but φ's position (index 1).
        let free = [0, 2, 3, 4];
        let (unknowns, equations) = newton_system(2, &[false, true], &free);
        assert_eq!(unknowns, [0, 3, 4]);
        assert_eq!(equations, [2, 3, 4]);
    }

    /// The distance to the linearization's root tells a root from an asymptote, whatever the
    /// residual: F = (e^x, x_dot) is 1e-12 at x = ln 1e-12 but its root is a unit away
    /// (F/F' = 1); F = (x − 1, x_dot) at x = 1 + 1e-9 has its root 1e-9 away; a row with
    /// F ≠ 0 and no slope has none (∞), and F = 0 is a root whatever its slope.
    #[test]
    fn newton_distance_is_residual_over_slope() {
        // At (x, 0): F = (f(x), 0) and its Jacobian [[f'(x), 0], [0, 1]].
        let d = |f: fn(f64) -> f64, df: fn(f64) -> f64, x: f64| {
            newton_distance(&[f(x), 0.0], &[df(x), 0.0, 0.0, 1.0], &[0, 1])
        };
        let x = 1e-12f64.ln();
        assert!((d(f64::exp, f64::exp, x) - 1.0).abs() < 1e-12);
        let near = d(|x| x - 1.0, |_| 1.0, 1.0 + 1e-9);
        assert!((near - 1e-9).abs() < 1e-15, "{near:e}");
        assert_eq!(d(|_| 1e-20, |_| 0.0, 0.0), f64::INFINITY);
        assert_eq!(d(|_| 0.0, |_| 0.0, 0.0), 0.0);
        // Three times the slope (as the largest entry of the row), a third of the distance.
        let steep = d(|x| 3.0 * (x - 1.0), |_| 3.0, 1.0 + 3e-9);
        assert!((steep - 3e-9).abs() < 1e-15, "{steep:e}");
        // The tolerance: 1e-3·(1 + max |x_m|).
        assert_eq!(distance_tolerance(&[-24.0, 0.0, 162.0]), 1e-3 * 163.0);
    }
}
