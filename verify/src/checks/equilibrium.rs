//! Check 4: equilibrium x̄* = (q*, 0, û*) of the closed-form averaged system, its linearization
//! (eigenvalues), the predicted slowest decay rate, and the decay rate measured from the full
//! loop's period means. Beside them, the ripple predicted by the lifted trajectory at the
//! quadrature average's equilibrium against the full loop's measured ripple.
//!
//! A coordinate on which the averaged field does not depend (cyclic, such as the flapper's wing
//! angle φ) is left out of the linearization together with its equation q_i' = q̇_i, so its
//! velocity may settle at a non-zero value (a relative equilibrium).

use nalgebra::{DMatrix, DVector};
use vocesc_core::average::{AveragedField, QuadratureAverage};
use vocesc_core::expr::Expr;
use vocesc_core::metrics::period_means;

use super::lifted;
use super::{compared, g, CheckResult, Context};
use crate::average::unknown_name;

/// Accepted ratio between measured and predicted decay rates.
/// Fraction of the largest eigenvalue's size by which the slowest real part must be below 0
/// for the linearization to count as stable.
/// Time constants of the predicted slowest mode a horizon must span for the decay rate to be
/// measurable (a fit needs the period means to fall by e, after the transient).
pub const DECAY_SPAN: f64 = 3.0;

pub const STABLE_MARGIN: f64 = 1e-6;

pub const RATE_RATIO: (f64, f64) = (0.5, 2.0);
/// Accepted ratio between the full loop's and the closed-form trajectory's measured rates.
pub const SAME_METHOD_RATIO: (f64, f64) = (0.67, 1.5);

/// Least-squares fit of the decay rate of the envelope of `d(t)` (suffix maximum), over the part
/// between 30% of its start (near the equilibrium, where the linearization holds) and 3× its
/// final level.
pub fn measured_decay_rate(series: &[(f64, f64)]) -> Option<(f64, f64, f64)> {
    if series.len() < 8 {
        return None;
    }
    let mut env: Vec<f64> = series.iter().map(|p| p.1).collect();
    for k in (0..env.len() - 1).rev() {
        env[k] = env[k].max(env[k + 1]);
    }
    // The fit stops at 3× the final level: the noise floor if the means have flattened, or
    // the signal itself if it is still decaying at the end of the horizon.
    let floor = *env.last()?;
    let top = 0.3 * env[0];
    let lo = (3.0 * floor).max(1e-12 * env[0]);
    if top.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let pts: Vec<(f64, f64)> = series
        .iter()
        .zip(&env)
        .filter(|(_, &e)| e <= top && e >= lo && e > 0.0)
        .map(|(p, &e)| (p.0, e.ln()))
        .collect();
    if pts.len() < 32 || pts[0].1 - pts[pts.len() - 1].1 < 0.5 {
        return None;
    }
    let (t_first, t_last) = (pts[0].0, pts[pts.len() - 1].0);
    let m = pts.len() as f64;
    let (st, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mt, my) = (st / m, sy / m);
    let (sxy, sxx) = pts.iter().fold((0.0, 0.0), |a, p| {
        (a.0 + (p.0 - mt) * (p.1 - my), a.1 + (p.0 - mt).powi(2))
    });
    if sxx <= 0.0 {
        return None;
    }
    Some((-sxy / sxx, t_first, t_last))
}

/// max |F_m(x)| over the free equations.
type Eval<'a> = &'a mut dyn FnMut(&[f64], &mut [f64]);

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
fn newton_system(n: usize, cyclic: &[bool], free: &[usize]) -> (Vec<usize>, Vec<usize>) {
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
fn newton(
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
fn newton_distance(fx: &[f64], jx: &[f64], equations: &[usize]) -> f64 {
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
fn distance_tolerance(x: &[f64]) -> f64 {
    1e-3 * (1.0 + x.iter().fold(0.0, |a: f64, v| a.max(v.abs())))
}

/// Row-major Jacobian of an averaged field by central differences.
fn difference_jacobian(field: &mut dyn AveragedField, x: &[f64], out: &mut [f64]) {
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
fn central_jacobian(f: &mut dyn AveragedField, x: &[f64], out: &mut [f64]) {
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

/// Run check 4.
pub fn check_equilibrium(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(
        4,
        "equilibrium",
        "equilibrium and local stability of the averaged system",
    );
    let model = cx.model;
    let n = model.n();
    let dim = 2 * n + 1;
    let names = model.state_names();
    // The Taylor form where it is the averaged system (its Jacobian structural); otherwise the
    // exact average, evaluated numerically (Jacobian by central differences), so a divergent
    // series is never taken for the averaged system.
    let exact = match (&cx.averaged, cx.derivation.exact.as_ref()) {
        (Ok(crate::average::Averaged::Exact(e)), Ok(avg)) => {
            Some(((**e).clone(), &avg.transformed))
        }
        _ => None,
    };
    let avg = match &exact {
        Some((_, transformed)) => *transformed,
        None => &cx.derivation.averaged,
    };
    let cyclic: Vec<bool> = model
        .coordinates
        .iter()
        .map(|c| avg.iter().all(|e| !e.depends_on(c)))
        .collect();
    // Unknowns and equations: everything but the positions of cyclic coordinates.
    let free: Vec<usize> = (0..dim).filter(|&m| !(m < n && cyclic[m])).collect();
    let (unknowns, equations) = newton_system(n, &cyclic, &free);
    let system = (free.as_slice(), unknowns.as_slice(), equations.as_slice());
    type Eval = Box<dyn FnMut(&[f64], &mut [f64])>;
    let (mut field, mut jac): (Eval, Eval) = match exact {
        Some((e, _)) => {
            r.details.push(format!(
                "the equilibrium of the exact average (the Taylor form is not the averaged \
                 system: {}); Jacobian by central differences",
                cx.derivation.series.problem().unwrap_or_default()
            ));
            let mut f = e.clone();
            let mut g = e;
            (
                Box::new(move |x, o| f.field(x, o)),
                Box::new(move |x, o| central_jacobian(&mut g, x, o)),
            )
        }
        None => {
            let jac_exprs: Vec<Expr> = avg
                .iter()
                .flat_map(|e| names.iter().map(move |v| e.diff(v)))
                .collect();
            let mut f = match cx.compile_state(avg, "the averaged field") {
                Ok(t) => t,
                Err(e) => {
                    return r.failed(format!(
                        "averaged field does not compile: {}",
                        unknown_name(&e)
                    ))
                }
            };
            let mut j = match cx.compile_state(&jac_exprs, "the Jacobian of the averaged field") {
                Ok(t) => t,
                Err(e) => {
                    return r.failed(format!("Jacobian does not compile: {}", unknown_name(&e)))
                }
            };
            (
                Box::new(move |x, o| f.eval(x, o)),
                Box::new(move |x, o| j.eval(x, o)),
            )
        }
    };

    // Initial guess: the minimizer (or the full loop's final period mean), q̇ = 0, and the full
    // loop's final period mean of û.
    let mut x = model.initial_state();
    if let Ok(run) = &cx.base {
        for (xi, (m, mean)) in x
            .iter_mut()
            .zip(model.minimizer.iter().zip(&run.metrics.final_mean_q))
        {
            *xi = m.unwrap_or(*mean);
        }
        if let Some(&(_, u)) = period_means(&run.full.fine, 2 * n).last() {
            x[2 * n] = u;
        }
    } else {
        for (xi, m) in x.iter_mut().zip(&model.minimizer) {
            if let Some(v) = m {
                *xi = *v;
            }
        }
    }
    for v in &mut x[n..2 * n] {
        *v = 0.0;
    }
    let mut fx = vec![0.0; dim];
    let mut jx = vec![0.0; dim * dim];
    // Several starts for the velocities of cyclic coordinates (a relative equilibrium may need a
    // non-zero one, and a kink at zero can stall Newton there).
    let starts: &[f64] = if cyclic.iter().any(|c| *c) {
        &[0.0, 1.0, -1.0, 10.0, -10.0, 100.0, -100.0]
    } else {
        &[0.0]
    };
    let x_start = x.clone();
    let mut best: Option<(Vec<f64>, f64, f64)> = None;
    for &v0 in starts {
        let mut x0 = x.clone();
        for i in 0..n {
            if cyclic[i] {
                x0[n + i] = v0;
            }
        }
        let (xs, res, r0) = newton(
            &mut |x, o| field(x, o),
            &mut |x, o| jac(x, o),
            x0,
            system,
            &mut fx,
            &mut jx,
        );
        if best.as_ref().map_or(true, |b| res < b.1) {
            best = Some((xs, res, r0));
        }
    }
    let Some((x_best, res, r0)) = best else {
        return r.failed("no start for Newton's method".into());
    };
    let x = x_best;
    let tol = 1e-8 * (1.0 + r0);
    // F and its Jacobian at the iterate: for the distance and for the eigenvalues below.
    field(&x, &mut fx);
    jac(&x, &mut jx);
    let dist = newton_distance(&fx, &jx, &equations);
    let dist_tol = distance_tolerance(&x);
    let found = res <= tol && dist <= dist_tol;
    r.num("residual", res);
    r.num("newton_distance", dist);
    r.details.push(format!(
        "equilibrium {}: x̄* = [{}] ({}), residual {}, its linearization's root {} away",
        if found { "found" } else { "NOT found" },
        x.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", "),
        names.join(", "),
        g(res),
        g(dist)
    ));
    if cyclic.iter().any(|c| *c) {
        r.details.push(format!(
            "cyclic coordinates (the averaged field does not depend on them; left out of the \
             linearization): {}",
            (0..n)
                .filter(|&i| cyclic[i])
                .map(|i| model.coordinates[i].as_str())
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let offset = (0..n)
        .filter_map(|i| model.minimizer[i].map(|q| (x[i] - q).abs()))
        .fold(0.0, f64::max);
    r.num("q_offset_from_minimizer", offset);

    let a = DMatrix::from_fn(free.len(), free.len(), |i, j| jx[free[i] * dim + free[j]]);
    let eig = crate::linalg::eigenvalues(&a);
    let max_re = crate::linalg::max_real_part(&a);
    // A real part within STABLE_MARGIN of the largest eigenvalue's size of 0 is a mode that
    // neither grows nor decays to the linearization's accuracy (a J flat at its minimum leaves
    // Newton 1e-5 from q*, and a slowest eigenvalue of −2e-9 there), not a stable one.
    let margin = STABLE_MARGIN
        * eig
            .as_ref()
            .map_or(0.0, |e| e.iter().fold(0.0f64, |m, l| m.max(l.norm())));
    let decays = max_re < -margin;
    let stable = found && decays;
    // A decay rate is predicted only by a linearization that decays (NaN otherwise: a neutral
    // or growing mode, or unknown eigenvalues, predicts none, and no ratio is formed with it).
    let predicted = if decays { -max_re } else { f64::NAN };
    r.criterion(
        "equilibrium_found",
        found,
        format!(
            "closed form: Newton residual {}, its linearization's root away by {}",
            compared(res, "≤", tol, res <= tol),
            compared(dist, "≤", dist_tol, dist <= dist_tol)
        ),
    );
    r.criterion(
        "eigenvalues_stable",
        decays,
        format!(
            "largest real part of the eigenvalues {}{}",
            compared(max_re, "<", -margin, decays),
            if found { "" } else { " (at the last iterate)" }
        ),
    );
    r.num("max_real_eigenvalue", max_re);
    r.num("predicted_decay_rate", predicted);
    r.details.push(format!(
        "eigenvalues: {}; {}",
        match &eig {
            Some(eig) => eig
                .iter()
                .map(|z| if z.im.abs() < 1e-12 * z.re.abs().max(1.0) {
                    g(z.re)
                } else {
                    format!(
                        "{}{}{}i",
                        g(z.re),
                        if z.im < 0.0 { "-" } else { "+" },
                        g(z.im.abs())
                    )
                })
                .collect::<Vec<_>>()
                .join(", "),
            None => "none (the Jacobian has a non-finite entry, or the eigenvalue iteration \
                     did not converge)"
                .to_string(),
        },
        if stable {
            format!(
                "locally asymptotically stable, slowest decay rate {} 1/s",
                g(predicted)
            )
        } else if found {
            "NOT asymptotically stable".into()
        } else {
            "(linearized at the last iterate)".into()
        }
    ));

    // For reference: the same analysis of core's exact first-order average (quadrature), with a
    // difference Jacobian, so a failure can be told apart from a fault of the closed form.
    let mut quad_equilibrium = None;
    let mut quadrature = None;
    match QuadratureAverage::new(model, cx.options.average_nodes) {
        Err(e) => r.details.push(format!("quadrature average: {e}")),
        Ok(mut quad) => {
            let mut quad_j = quad.clone();
            let mut best: Option<(Vec<f64>, f64)> = None;
            for &v0 in starts {
                let mut x0 = x_start.clone();
                for i in 0..n {
                    if cyclic[i] {
                        x0[n + i] = v0;
                    }
                }
                let (xs, res_q, _) = newton(
                    &mut |p, o| quad.field(p, o),
                    &mut |p, o| difference_jacobian(&mut quad_j, p, o),
                    x0,
                    system,
                    &mut fx,
                    &mut jx,
                );
                if best.as_ref().map_or(true, |b| res_q < b.1) {
                    best = Some((xs, res_q));
                }
            }
            if let Some((xq, res_q)) = best {
                quad.field(&xq, &mut fx);
                difference_jacobian(&mut quad, &xq, &mut jx);
                let dist_q = newton_distance(&fx, &jx, &equations);
                let found_q = res_q <= tol && dist_q <= distance_tolerance(&xq);
                let a =
                    DMatrix::from_fn(free.len(), free.len(), |i, j| jx[free[i] * dim + free[j]]);
                let max_re_q = crate::linalg::max_real_part(&a);
                if found_q {
                    quad_equilibrium = Some(xq.clone());
                }
                quadrature = Some((found_q, max_re_q));
                r.num("quadrature_residual", res_q);
                r.num("quadrature_newton_distance", dist_q);
                r.num("quadrature_max_real_eigenvalue", max_re_q);
                r.details.push(format!(
                "exact first-order average (quadrature, for reference): equilibrium {} at [{}], \
                 residual {}, largest real part of the eigenvalues {}",
                if found_q { "found" } else { "NOT found" },
                xq.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", "),
                g(res_q),
                g(max_re_q)
            ));
            }
        }
    }

    // Measured: decay of the full loop's period means toward q* over the non-cyclic coordinates.
    let mut measured = None;
    if let Ok(run) = &cx.base {
        let means: Vec<Vec<(f64, f64)>> = (0..n)
            .filter(|&i| !cyclic[i])
            .map(|i| period_means(&run.full.fine, i))
            .collect();
        let targets: Vec<f64> = (0..n).filter(|&i| !cyclic[i]).map(|i| x[i]).collect();
        if let Some(first) = means.first() {
            let series: Vec<(f64, f64)> = (0..first.len())
                .map(|k| {
                    let d = means
                        .iter()
                        .zip(&targets)
                        .map(|(m, q)| (m[k].1 - q).abs())
                        .fold(0.0, f64::max);
                    (first[k].0, d)
                })
                .collect();
            measured = measured_decay_rate(&series);
        }
    }
    // The same fit on the closed-form averaged trajectory: the linear rate holds only near x̄*,
    // so a short horizon can end before the linear regime; this compares like with like.
    let averaged_measured = cx.closed_run.as_ref().ok().and_then(|traj| {
        let series: Vec<(f64, f64)> = traj
            .iter()
            .map(|(t, row)| {
                let d = (0..n)
                    .filter(|&i| !cyclic[i])
                    .map(|i| (row[i] - x[i]).abs())
                    .fold(0.0, f64::max);
                (t, d)
            })
            .collect();
        measured_decay_rate(&series)
    });
    let same_method_ratio = match (measured, averaged_measured) {
        (Some((m, _, _)), Some((a, _, _))) => m / a,
        _ => f64::NAN,
    };
    r.num(
        "averaged_measured_decay_rate",
        averaged_measured.map_or(f64::NAN, |a| a.0),
    );
    r.num("same_method_ratio", same_method_ratio);
    if let Some((a, t0, t1)) = averaged_measured {
        r.details.push(format!(
            "the same fit on the closed-form averaged trajectory: {} 1/s (t = {}..{} s); \
             full/averaged = {}",
            g(a),
            g(t0),
            g(t1),
            g(same_method_ratio)
        ));
    }
    // measured/predicted, once: for the number, the detail, the sub-criterion and the
    // statement.
    let rate_ratio = measured
        .filter(|_| predicted > 0.0)
        .map(|(m, _, _)| m / predicted);
    match measured {
        Some((rate, t0, t1)) => {
            r.num("measured_decay_rate", rate);
            r.num("rate_ratio", rate_ratio.unwrap_or(f64::NAN));
            r.details.push(format!(
                "measured decay rate of the full loop's period means toward q*: {} 1/s \
                 (fit over t = {}..{} s); measured/predicted = {}",
                g(rate),
                g(t0),
                g(t1),
                rate_ratio.map_or("none (no decay predicted)".to_string(), g)
            ));
        }
        None => {
            r.num("measured_decay_rate", f64::NAN);
            r.num("rate_ratio", f64::NAN);
            r.details.push(
                "decay rate not measurable: the full loop's period means do not decay by a \
                 factor e toward q* within the horizon"
                    .into(),
            );
        }
    }
    let rate_ok = rate_ratio.is_some_and(|q| (RATE_RATIO.0..=RATE_RATIO.1).contains(&q));
    let same_ok = (SAME_METHOD_RATIO.0..=SAME_METHOD_RATIO.1).contains(&same_method_ratio);
    // A loop that cannot decay by e within the horizon (shorter than DECAY_SPAN time constants
    // of the predicted slowest mode) leaves the rate undetermined, not wrong: the run to decide
    // it is named instead.
    let horizon = cx.options.t_end;
    let needed = (rate_ratio.is_none() && !same_ok && predicted > 0.0)
        .then(|| DECAY_SPAN / predicted)
        .filter(|&t| horizon < t);
    // The sub-criterion and the statement: one verdict on the decay rate.
    let decay_ok = rate_ok || same_ok || needed.is_some();
    if let Some(t) = needed {
        r.criterion(
            "decay_rate",
            true,
            format!(
                "does not apply: undetermined, the horizon t_end = {} s is shorter than \
                 {DECAY_SPAN} time constants of the predicted slowest mode ({} s), so the decay \
                 is not measurable; a run to t_end ≥ {} s would decide",
                g(horizon),
                g(1.0 / predicted),
                g(t)
            ),
        );
    } else {
        r.criterion(
            "decay_rate",
            decay_ok,
            format!(
            "measured/predicted decay rate {} {} [{}, {}], full/averaged measured {} {} [{}, {}] \
             (either suffices)",
            rate_ratio.map_or(
                if predicted > 0.0 {
                    "not measurable"
                } else {
                    "not predicted"
                }
                .to_string(),
                g
            ),
            if rate_ok { "within" } else { "not within" },
            RATE_RATIO.0,
            RATE_RATIO.1,
            g(same_method_ratio),
            if same_ok { "within" } else { "not within" },
            SAME_METHOD_RATIO.0,
            SAME_METHOD_RATIO.1,
        ),
        );
    }
    let _ = cx.averaged_equilibrium.set(super::AveragedEquilibrium {
        closed: found.then(|| x.clone()),
        quadrature: quad_equilibrium.clone(),
        decay_rate: predicted,
        max_real: max_re,
        quadrature_max_real: match quadrature {
            Some((true, re)) => re,
            _ => f64::NAN,
        },
    });
    let ripple = lifted::report_ripple(
        &mut r,
        model,
        cx.trajectories_verdict.get().copied(),
        cx.base.as_ref().ok(),
        quad_equilibrium.as_deref(),
    );
    r.note = Some(statement(&Facts {
        found,
        residual: res,
        asymptote: (res <= tol && !found).then_some(dist),
        max_re,
        quadrature,
        margin,
        rate_ratio,
        rate_ok: decay_ok,
        run_to: needed,
        same_ratio: same_method_ratio,
        ripple,
    }));
    r.criterion = format!(
        "equilibrium found, all eigenvalues Re < 0, and the full loop's measured decay rate \
         within [{}, {}] of the linear prediction or within [{}, {}] of the same fit on the \
         closed-form trajectory; where check 3 passes, predicted ripple within {} of the \
         measured one",
        RATE_RATIO.0,
        RATE_RATIO.1,
        SAME_METHOD_RATIO.0,
        SAME_METHOD_RATIO.1,
        lifted::RIPPLE_TOLERANCE
    );
    r
}

/// What check 4's statement is made from: the same numbers and sub-criteria as its verdict.
pub(crate) struct Facts {
    /// Closed form: equilibrium found (Newton residual within tolerance).
    pub found: bool,
    /// Its Newton residual.
    pub residual: f64,
    /// Where that residual is within tolerance but the point is no root (the field only tends
    /// to 0 there): the distance to its linearization's root.
    pub asymptote: Option<f64>,
    /// Largest real part of the eigenvalues of its linearization.
    pub max_re: f64,
    /// The exact first-order average (quadrature): equilibrium found, largest real part.
    pub quadrature: Option<(bool, f64)>,
    /// |Re λ| up to which a mode counts as neither growing nor decaying ([`STABLE_MARGIN`] of
    /// the largest eigenvalue's size).
    pub margin: f64,
    /// Measured/predicted decay rate of the full loop, when measurable.
    pub rate_ratio: Option<f64>,
    /// The decay-rate sub-criterion.
    pub rate_ok: bool,
    /// The horizon that would measure the decay rate, when the run's is too short for it.
    pub run_to: Option<f64>,
    /// The full loop's measured rate over the same fit on the closed-form trajectory.
    pub same_ratio: f64,
    /// Predicted vs measured ripple: relative difference per coordinate (empty: not predicted).
    pub ripple: Vec<(String, f64)>,
}

/// A real part as the statement prints it: an exact 0 as "0".
fn zero_or_g(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else {
        g(v)
    }
}

/// Check 4 in words: the closed form's equilibrium and its stability, the exact average beside
/// it, the decay rate, and the ripple per coordinate.
pub(crate) fn statement(f: &Facts) -> String {
    let quad = |has: &str| match f.quadrature {
        Some((true, re)) if re < -f.margin => format!(
            "; the exact first-order average has a stable one (largest Re λ = {}), so the fault is \
             in the closed form",
            g(re)
        ),
        Some((true, re)) if re.is_nan() => "; the exact first-order average has one, but the \
            eigenvalues of its linearization could not be computed"
            .to_string(),
        Some((true, re)) if re.abs() <= f.margin => format!(
            "; the exact first-order average has one, not asymptotically stable (largest Re λ \
             = {})",
            zero_or_g(re)
        ),
        Some((true, re)) => format!(
            "; the exact first-order average has one, but it is unstable (largest Re λ = {})",
            g(re)
        ),
        Some((false, _)) => format!("; {has} the exact first-order average"),
        None => String::new(),
    };
    let mut s = if let (false, Some(d)) = (f.found, f.asymptote) {
        format!(
            "The closed-form averaged system has no equilibrium here: Newton's residual {} is \
             small only because the field tends to 0 along its path (its linearization's root \
             is {} away){}.",
            g(f.residual),
            g(d),
            quad("nor has")
        )
    } else if !f.found {
        format!(
            "The closed-form averaged system has no equilibrium here (Newton residual {}){}.",
            g(f.residual),
            quad("nor has")
        )
    } else if f.max_re.is_nan() {
        format!(
            "The closed-form averaged system has an equilibrium, but the eigenvalues of its \
             linearization could not be computed{}.",
            quad("nor has")
        )
    } else if f.max_re.abs() <= f.margin {
        format!(
            "The closed-form averaged system's equilibrium is not asymptotically stable \
             (largest Re λ = {}: a mode that neither grows nor decays){}.",
            zero_or_g(f.max_re),
            quad("nor has")
        )
    } else if f.max_re > 0.0 {
        format!(
            "The closed-form averaged system's equilibrium is unstable (largest Re λ = {}){}.",
            g(f.max_re),
            quad("nor has")
        )
    } else {
        let linear = |q: f64| (RATE_RATIO.0..=RATE_RATIO.1).contains(&q);
        // (joiner, clause): "and" when the rate agrees one way or the other, "but" when not.
        let (joiner, rate) = match f.rate_ratio {
            Some(q) if linear(q) => (
                "and",
                format!(
                    "the loop decays toward it at {} times the predicted rate",
                    g(q)
                ),
            ),
            Some(q) if f.rate_ok => (
                "and",
                format!(
                    "the loop decays toward it at {} times the linear prediction but at {} times \
                     the rate of the averaged trajectory itself (the horizon ends before the \
                     linear regime)",
                    g(q),
                    g(f.same_ratio)
                ),
            ),
            Some(q) => (
                "but",
                format!(
                    "the loop decays toward it at {} times the predicted rate, outside [{}, {}]",
                    g(q),
                    RATE_RATIO.0,
                    RATE_RATIO.1
                ),
            ),
            None if f.run_to.is_some() => (
                "but",
                format!(
                    "the loop's decay toward it cannot be measured within the horizon \
                     (undetermined: a run to t_end ≥ {} s would decide)",
                    g(f.run_to.unwrap_or(f64::NAN))
                ),
            ),
            None if f.rate_ok => (
                "and",
                format!(
                    "the loop decays at {} times the rate of the averaged trajectory",
                    g(f.same_ratio)
                ),
            ),
            None => ("but", "the loop's decay toward it is not measurable".into()),
        };
        format!(
            "The closed-form averaged system has a stable equilibrium (largest Re λ = {}), \
             {joiner} {rate}.",
            g(f.max_re)
        )
    };
    if !f.ripple.is_empty() {
        let tol = lifted::RIPPLE_TOLERANCE;
        let list = |v: &[&(String, f64)]| {
            v.iter()
                .map(|(n, rel)| format!("{n} ({})", g(*rel)))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let (good, bad): (Vec<_>, Vec<_>) = f.ripple.iter().partition(|(_, rel)| *rel <= tol);
        s.push(' ');
        s.push_str(&if bad.is_empty() {
            format!(
                "The predicted ripple matches the loop's within {tol} in every coordinate ({}).",
                list(&good)
            )
        } else if good.is_empty() {
            format!(
                "The predicted ripple matches the loop's within {tol} in no coordinate ({}).",
                list(&bad)
            )
        } else {
            format!(
                "The predicted ripple matches the loop's within {tol} in {} but not in {}.",
                list(&good),
                list(&bad)
            )
        });
    }
    s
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

    fn facts() -> Facts {
        Facts {
            found: true,
            residual: 1e-14,
            asymptote: None,
            max_re: -0.4,
            quadrature: Some((true, -0.4)),
            margin: 0.0,
            rate_ratio: Some(1.02),
            rate_ok: true,
            run_to: None,
            same_ratio: 1.1,
            ripple: vec![("x".into(), 0.011)],
        }
    }

    /// One test per statement kind; every number in the text is one of the facts.
    #[test]
    fn stable_and_matching() {
        let s = statement(&facts());
        assert!(s.starts_with("The closed-form averaged system has a stable equilibrium (largest Re λ = -0.4000), and the loop decays toward it at 1.0200 times"), "{s}");
        // Within [0.5, 2] of the linear prediction: said so, without the averaged trajectory's
        // fallback comparison. cargo-mutants: the guard `linear(q)` → `false` took that branch.
        assert!(s.contains("at 1.0200 times the predicted rate."), "{s}");
        assert!(!s.contains("linear prediction but"), "{s}");
        assert!(
            s.contains("within 0.1 in every coordinate (x (0.0110))"),
            "{s}"
        );
    }

    #[test]
    fn stable_but_rate_differs() {
        let s = statement(&Facts {
            rate_ratio: Some(3.5),
            rate_ok: false,
            ..facts()
        });
        assert!(s.contains("but the loop decays toward it at 3.5000 times the predicted rate, outside [0.5, 2]"), "{s}");
        // One conjunction: "…(largest Re λ = -0.4000), but the loop…", not "and but".
        assert!(
            s.contains("(largest Re λ = -0.4000), but the loop decays"),
            "{s}"
        );
        // inverted_pendulum_cubic: 0.45 of the linear rate, 1.1 of the averaged trajectory's.
        let s = statement(&Facts {
            rate_ratio: Some(0.4493),
            ..facts()
        });
        assert!(s.contains("at 0.4493 times the linear prediction but at 1.1000 times the rate of the averaged trajectory itself"), "{s}");
        let s = statement(&Facts {
            rate_ratio: None,
            rate_ok: false,
            ..facts()
        });
        assert!(s.contains("not measurable"), "{s}");
        assert!(
            s.contains("-0.4000), but the loop's decay toward it is not measurable"),
            "{s}"
        );
        // No linear prediction to compare with, but the loop decays as the averaged trajectory
        // does (the same fit, ratio 1.1). cargo-mutants: the guard `f.rate_ok` → `false` called
        // that not measurable.
        let s = statement(&Facts {
            rate_ratio: None,
            rate_ok: true,
            ..facts()
        });
        assert!(
            s.contains("-0.4000), and the loop decays at 1.1000 times the rate of the averaged trajectory."),
            "{s}"
        );
    }

    #[test]
    fn no_equilibrium() {
        // flapper_authors: residual 1.04, the quadrature average has one, unstable (0.039).
        let s = statement(&Facts {
            found: false,
            residual: 1.042,
            max_re: 0.19,
            quadrature: Some((true, 0.0391)),
            ..facts()
        });
        assert!(s.starts_with("The closed-form averaged system has no equilibrium here (Newton residual 1.0420); the exact first-order average has one, but it is unstable (largest Re λ = 0.0391)."), "{s}");
        let s = statement(&Facts {
            found: false,
            quadrature: Some((false, 1.0)),
            ..facts()
        });
        assert!(s.contains("nor has the exact first-order average."), "{s}");
    }

    #[test]
    fn no_equilibrium_only_an_asymptote() {
        // J = e^(x−2): Newton runs down to x̄ = −24, where û' = −(a1 k/2)·e^(x̄−2) is 2.6e-12.
        let s = statement(&Facts {
            found: false,
            residual: 2.622e-12,
            asymptote: Some(1.0),
            max_re: -3.9e-13,
            quadrature: Some((false, -5.5e-11)),
            ..facts()
        });
        assert!(s.starts_with("The closed-form averaged system has no equilibrium here: Newton's residual 2.622e-12 is small only because the field tends to 0 along its path (its linearization's root is 1.0000 away); nor has the exact first-order average."), "{s}");
        assert!(!s.contains("stable"), "{s}");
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

    /// A linearization whose eigenvalues are unknown (NaN: a non-finite Jacobian entry) or whose
    /// largest real part is exactly 0 (a zero row, as for a constant J) is not called stable,
    /// nor unstable. Before, NaN fell through every comparison to "has a stable equilibrium
    /// (largest Re λ = NaN)", and 0 read "unstable".
    #[test]
    fn neither_stable_nor_unstable() {
        let s = statement(&Facts {
            max_re: f64::NAN,
            quadrature: Some((true, f64::NAN)),
            ..facts()
        });
        assert_eq!(s, "The closed-form averaged system has an equilibrium, but the eigenvalues of its linearization could not be computed; the exact first-order average has one, but the eigenvalues of its linearization could not be computed. The predicted ripple matches the loop's within 0.1 in every coordinate (x (0.0110)).");
        assert!(!s.contains("has a stable"), "{s}");
        let s = statement(&Facts {
            max_re: 0.0,
            quadrature: Some((true, 0.0)),
            ..facts()
        });
        assert!(s.starts_with("The closed-form averaged system's equilibrium is not asymptotically stable (largest Re λ = 0: a mode that neither grows nor decays); the exact first-order average has one, not asymptotically stable (largest Re λ = 0)."), "{s}");
        assert!(!s.contains("decays toward it"), "{s}");
    }

    #[test]
    fn unstable_closed_form_stable_quadrature() {
        let s = statement(&Facts {
            max_re: 0.19,
            quadrature: Some((true, -0.2)),
            ..facts()
        });
        assert!(s.starts_with("The closed-form averaged system's equilibrium is unstable (largest Re λ = 0.1900); the exact first-order average has a stable one (largest Re λ = -0.2000), so the fault is in the closed form."), "{s}");
    }

    #[test]
    fn ripple_per_coordinate() {
        let two = vec![("z".to_string(), 0.9999), ("phi".to_string(), 0.0489)];
        let s = statement(&Facts {
            ripple: two,
            ..facts()
        });
        assert!(
            s.ends_with("within 0.1 in phi (0.0489) but not in z (0.9999)."),
            "{s}"
        );
        let s = statement(&Facts {
            ripple: vec![("z".into(), 0.5)],
            ..facts()
        });
        assert!(
            s.ends_with("within 0.1 in no coordinate (z (0.5000))."),
            "{s}"
        );
        let s = statement(&Facts {
            ripple: vec![],
            ..facts()
        });
        assert!(!s.contains("ripple"), "{s}");
    }

    #[test]
    fn fits_an_exponential_envelope() {
        // d(t) = e^{-0.8 t}|cos 3t| + 1e-9: oscillating decay with rate 0.8.
        let series: Vec<(f64, f64)> = (0..4000)
            .map(|k| {
                let t = k as f64 * 0.005;
                (t, (-0.8 * t).exp() * (3.0 * t).cos().abs() + 1e-9)
            })
            .collect();
        let (rate, _, _) = measured_decay_rate(&series).unwrap();
        assert!((rate - 0.8).abs() < 0.05, "{rate}");
    }

    #[test]
    fn no_decay_is_not_measurable() {
        let series: Vec<(f64, f64)> = (0..1000).map(|k| (k as f64 * 0.01, 1.0)).collect();
        assert!(measured_decay_rate(&series).is_none());
    }

    /// The fit needs at least 32 points between 30% of the start and 3× the floor, and half a
    /// unit of ln d across them. d = e^{−t} over 10 s (floor e^{−10}) puts the window at
    /// t ∈ [ln(10/3), 10 − ln 3] = [1.20, 8.90]: 7.7 units of ln d. With 20 samples (dt = 0.526)
    /// 15 fall in it: too few, whatever the span. With 200 they suffice, and the envelope of a
    /// decreasing exponential is itself, so the fit is exact: rate 1 (to rounding).
    /// cargo-mutants: `pts.len() < 32 || span < 0.5` → `&&` fitted the 15.
    #[test]
    fn a_decay_fit_needs_32_points() {
        let series = |n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|k| {
                    let t = 10.0 * k as f64 / (n - 1) as f64;
                    (t, (-t).exp())
                })
                .collect()
        };
        assert_eq!(measured_decay_rate(&series(20)), None);
        // No series, or one of a single sample, is no fit (not a panic on an empty envelope).
        // cargo-mutants: `len < 8` → `len == 8` went on with the empty series.
        assert_eq!(measured_decay_rate(&[]), None);
        assert_eq!(measured_decay_rate(&[(0.0, 1.0)]), None);
        let (rate, first, last) = measured_decay_rate(&series(200)).unwrap();
        assert!((rate - 1.0).abs() <= 1e-12, "{rate}");
        assert!(
            (1.20..=1.30).contains(&first) && (8.80..=8.90).contains(&last),
            "fit over [{first}, {last}]"
        );
        // At the bound, with h = 0.25: over [0, 10] the window [1.204, 8.901] holds samples 5
        // to 35, 31 of them (too few); over [0, 10.25] it reaches 9.151, sample 36: 32.
        // cargo-mutants: `< 32` → `<= 32`.
        let sampled = |n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|k| (0.25 * k as f64, (-0.25 * k as f64).exp()))
                .collect()
        };
        assert_eq!(measured_decay_rate(&sampled(41)), None);
        let (rate, first, last) = measured_decay_rate(&sampled(42)).unwrap();
        assert!((rate - 1.0).abs() <= 1e-12, "{rate}");
        assert_eq!((first, last), (1.25, 9.0));
    }

    /// Half a unit of ln d across the window, however many points: d = b + (1 − b)e^{−t} over
    /// 10 s in steps of 5 ms flattens at b, so the window runs from 0.3 down to 3b (3× the
    /// floor). For b = 0.08 that is ln(0.3/0.24) = 0.22 units over t ∈ [1.43, 1.75], 64
    /// samples: too little decay to fit. For b = 0.03, ln(0.3/0.09) = 1.2 units: fitted.
    /// cargo-mutants: `span < 0.5` → `span == 0.5` fitted the first.
    #[test]
    fn a_decay_fit_needs_half_a_unit_of_log_decay() {
        let series = |b: f64| -> Vec<(f64, f64)> {
            (0..=2000)
                .map(|k| {
                    let t = 0.005 * k as f64;
                    (t, b + (1.0 - b) * (-t).exp())
                })
                .collect()
        };
        assert_eq!(measured_decay_rate(&series(0.08)), None);
        let (_, first, last) = measured_decay_rate(&series(0.03)).unwrap();
        // e^{−t} from (0.3 − b)/(1 − b) down to (3·d(10) − b)/(1 − b): t from 1.279 to 2.781.
        assert!(
            (1.27..=1.29).contains(&first) && (2.77..=2.79).contains(&last),
            "fit over [{first}, {last}]"
        );
    }

    /// Values below 10⁻¹² of the first are rounding, not decay, and are left out of the fit. A
    /// series falling from 10³ at rate 1 to 10⁻¹⁰ (t = 30), then at rate 0.3 down to an exact 0
    /// at the end (floor 0), is fitted only down to 10⁻⁹ (t = 27.6): rate 1. Fitting the slow
    /// tail as well gives about 0.6. cargo-mutants: `1e-12 * env[0]` → `/`.
    #[test]
    fn a_decay_fit_stops_at_a_relative_rounding_floor() {
        let d = |t: f64| {
            if t <= 30.0 {
                1e3 * (-t).exp()
            } else {
                1e3 * (-30.0f64).exp() * (-0.3 * (t - 30.0)).exp()
            }
        };
        let mut series: Vec<(f64, f64)> = (0..1000)
            .map(|k| (0.1 * k as f64, d(0.1 * k as f64)))
            .collect();
        series.push((100.0, 0.0));
        let (rate, first, last) = measured_decay_rate(&series).unwrap();
        assert!(
            (rate - 1.0).abs() <= 1e-9,
            "rate {rate} over [{first}, {last}]"
        );
        // 300 (0.3 of the first) at t = ln(1e3/300) = 1.20; 1e-9 at t = ln(1e12) = 27.63.
        assert!(
            (1.2..=1.3).contains(&first) && (27.5..=27.7).contains(&last),
            "fit over [{first}, {last}]"
        );
    }
}
