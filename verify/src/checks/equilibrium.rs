//! Check 4: equilibrium x̄* = (q*, 0, û*) of the closed-form averaged system, its linearization
//! (eigenvalues), the predicted slowest decay rate, and the decay rate measured from the full
//! loop's period means. Beside them, the ripple predicted by the lifted trajectory at the
//! quadrature average's equilibrium against the full loop's measured ripple.
//!
//! A coordinate on which the averaged field does not depend (cyclic, such as the flapper's wing
//! angle φ) is left out of the linearization together with its equation q_i' = q̇_i, so its
//! velocity may settle at a non-zero value (a relative equilibrium).

use nalgebra::DMatrix;
use vocesc_core::average::{AveragedField, QuadratureAverage};
use vocesc_core::expr::Expr;
use vocesc_core::metrics::period_means;

use super::decay::{decay_criterion, measured_decay, report_rates, RATE_RATIO, SAME_METHOD_RATIO};
use super::lifted;
use super::newton::{
    central_jacobian, difference_jacobian, distance_tolerance, newton, newton_distance,
    newton_system, Eval,
};
use super::{compared, g, AveragedEquilibrium, CheckResult, Context, Verdict};
use crate::average::unknown_name;

/// Fraction of the largest eigenvalue's size by which the slowest real part must be below 0
/// for the linearization to count as stable.
pub const STABLE_MARGIN: f64 = 1e-6;

/// Run check 4. `trajectories` is check 3's verdict on the same model (`None`: check 3 did not
/// run): the ripple criterion applies only where check 3 passes, since only there does the
/// averaged system describe the loop.
pub fn check_equilibrium(cx: &Context, trajectories: Option<Verdict>) -> CheckResult {
    check_and_equilibrium(cx, trajectories).0
}

/// [`check_equilibrium`], and the averaged equilibrium it found, for check 7 (all unknown when
/// the check could not be carried out).
pub(crate) fn check_and_equilibrium(
    cx: &Context,
    trajectories: Option<Verdict>,
) -> (CheckResult, AveragedEquilibrium) {
    let mut r = CheckResult::new(
        4,
        "equilibrium",
        "equilibrium and local stability of the averaged system",
    );
    let mut system = match AveragedSystem::of(cx, &mut r) {
        Ok(s) => s,
        Err(why) => return (r.failed(why), AveragedEquilibrium::unknown()),
    };
    let x_start = initial_guess(cx);
    let (mut fx, mut jx) = (vec![0.0; x_start.len()], vec![0.0; x_start.len().pow(2)]);
    let AveragedSystem { field, jac, shape } = &mut system;
    let Some((x, res, r0)) = best_newton(field, jac, shape, &x_start, &mut fx, &mut jx) else {
        let r = r.failed("no start for Newton's method".into());
        return (r, AveragedEquilibrium::unknown());
    };
    let tol = 1e-8 * (1.0 + r0);
    let eq = closed_equilibrium(&mut r, cx, &mut system, x, res, tol, (&mut fx, &mut jx));
    let lin = linearization(&mut r, &system.shape, &eq, &jx);
    let (quad_equilibrium, quadrature) =
        quadrature_reference(&mut r, cx, &system.shape, &x_start, tol, (&mut fx, &mut jx));
    let (measured, averaged_measured) = measured_decay(cx, &system.shape.cyclic, &eq.x);
    let rates = report_rates(&mut r, measured, averaged_measured, lin.predicted);
    let decay = decay_criterion(&mut r, cx.options.t_end, &rates, lin.predicted);
    let averaged = AveragedEquilibrium {
        closed: eq.found.then(|| eq.x.clone()),
        quadrature: quad_equilibrium.clone(),
        decay_rate: lin.predicted,
        max_real: lin.max_re,
        quadrature_max_real: match quadrature {
            Some((true, re)) => re,
            _ => f64::NAN,
        },
    };
    let ripple = lifted::report_ripple(
        &mut r,
        cx.model,
        trajectories,
        cx.base.as_ref().ok(),
        quad_equilibrium.as_deref(),
    );
    r.note = Some(statement(&Facts {
        found: eq.found,
        residual: eq.res,
        asymptote: (eq.res <= tol && !eq.found).then_some(eq.dist),
        max_re: lin.max_re,
        quadrature,
        margin: lin.margin,
        rate_ratio: rates.rate_ratio,
        rate_ok: decay.ok,
        run_to: decay.needed,
        same_ratio: rates.same_method_ratio,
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
    (r, averaged)
}

/// A field or its Jacobian, owned (a compiled tape or the exact average).
type Owned = Box<dyn FnMut(&[f64], &mut [f64])>;

/// Which components Newton's method works on, and from which starts.
struct Shape {
    /// n, the number of coordinates.
    n: usize,
    /// Whether each coordinate is cyclic (the averaged field does not depend on it).
    cyclic: Vec<bool>,
    /// Every component but the positions of cyclic coordinates.
    free: Vec<usize>,
    /// Newton's unknowns and equations among them ([`newton_system`]).
    unknowns: Vec<usize>,
    /// See [`Self::unknowns`].
    equations: Vec<usize>,
}

impl Shape {
    fn system(&self) -> (&[usize], &[usize], &[usize]) {
        (&self.free, &self.unknowns, &self.equations)
    }

    /// The starting velocities tried for cyclic coordinates (a relative equilibrium may need a
    /// non-zero one, and a kink at zero can stall Newton there).
    fn starts(&self) -> &'static [f64] {
        if self.cyclic.iter().any(|c| *c) {
            &[0.0, 1.0, -1.0, 10.0, -10.0, 100.0, -100.0]
        } else {
            &[0.0]
        }
    }
}

/// The averaged system whose equilibrium check 4 seeks, with its Jacobian.
struct AveragedSystem {
    field: Owned,
    jac: Owned,
    shape: Shape,
}

impl AveragedSystem {
    /// The Taylor form where it is the averaged system (its Jacobian structural); otherwise the
    /// exact average, evaluated numerically (Jacobian by central differences), so a divergent
    /// series is never taken for the averaged system. Err: why it does not compile.
    fn of(cx: &Context, r: &mut CheckResult) -> Result<Self, String> {
        let model = cx.model;
        let n = model.n();
        let names = model.state_names();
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
        let free: Vec<usize> = (0..2 * n + 1).filter(|&m| !(m < n && cyclic[m])).collect();
        let (unknowns, equations) = newton_system(n, &cyclic, &free);
        let shape = Shape {
            n,
            cyclic,
            free,
            unknowns,
            equations,
        };
        let (field, jac): (Owned, Owned) = match exact {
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
                let mut f = cx.compile_state(avg, "the averaged field").map_err(|e| {
                    format!("averaged field does not compile: {}", unknown_name(&e))
                })?;
                let mut j = cx
                    .compile_state(&jac_exprs, "the Jacobian of the averaged field")
                    .map_err(|e| format!("Jacobian does not compile: {}", unknown_name(&e)))?;
                (
                    Box::new(move |x, o| f.eval(x, o)),
                    Box::new(move |x, o| j.eval(x, o)),
                )
            }
        };
        Ok(AveragedSystem { field, jac, shape })
    }
}

/// Newton's initial guess: the minimizer (or the full loop's final period mean), q̇ = 0, and the
/// full loop's final period mean of û.
fn initial_guess(cx: &Context) -> Vec<f64> {
    let model = cx.model;
    let n = model.n();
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
    x
}

/// Newton from `x_start` with each of the shape's starting velocities of cyclic coordinates:
/// the iterate with the least residual, that residual and its start's.
fn best_newton(
    field: Eval,
    jac: Eval,
    shape: &Shape,
    x_start: &[f64],
    fx: &mut [f64],
    jx: &mut [f64],
) -> Option<(Vec<f64>, f64, f64)> {
    let mut best: Option<(Vec<f64>, f64, f64)> = None;
    for &v0 in shape.starts() {
        let mut x0 = x_start.to_vec();
        for i in 0..shape.n {
            if shape.cyclic[i] {
                x0[shape.n + i] = v0;
            }
        }
        let (xs, res, r0) = newton(field, jac, x0, shape.system(), fx, jx);
        if best.as_ref().is_none_or(|b| res < b.1) {
            best = Some((xs, res, r0));
        }
    }
    best
}

/// The closed form's equilibrium as Newton left it.
struct Found {
    /// The last iterate.
    x: Vec<f64>,
    /// Its residual.
    res: f64,
    /// The distance to its linearization's root.
    dist: f64,
    /// Whether it is an equilibrium: both within their tolerances.
    found: bool,
}

/// Judge Newton's last iterate `x` (residual `res`, tolerance `tol`): its distance to its
/// linearization's root, the numbers, details and the sub-criterion `equilibrium_found`. Leaves
/// F and its Jacobian at `x` in `fx`, `jx` (for the eigenvalues).
fn closed_equilibrium(
    r: &mut CheckResult,
    cx: &Context,
    system: &mut AveragedSystem,
    x: Vec<f64>,
    res: f64,
    tol: f64,
    (fx, jx): (&mut [f64], &mut [f64]),
) -> Found {
    let model = cx.model;
    let n = model.n();
    let cyclic = &system.shape.cyclic;
    (system.field)(&x, fx);
    (system.jac)(&x, jx);
    let dist = newton_distance(fx, jx, &system.shape.equations);
    let dist_tol = distance_tolerance(&x);
    let found = res <= tol && dist <= dist_tol;
    r.num("residual", res);
    r.num("newton_distance", dist);
    r.details.push(format!(
        "equilibrium {}: x̄* = [{}] ({}), residual {}, its linearization's root {} away",
        if found { "found" } else { "NOT found" },
        x.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", "),
        model.state_names().join(", "),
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
    r.criterion(
        "equilibrium_found",
        found,
        format!(
            "closed form: Newton residual {}, its linearization's root away by {}",
            compared(res, "≤", tol, res <= tol),
            compared(dist, "≤", dist_tol, dist <= dist_tol)
        ),
    );
    Found {
        x,
        res,
        dist,
        found,
    }
}

/// The linearization at the closed form's equilibrium.
struct Linearization {
    /// Largest real part of its eigenvalues (NaN when unknown).
    max_re: f64,
    /// [`STABLE_MARGIN`] of the largest eigenvalue's size.
    margin: f64,
    /// The slowest decay rate it predicts (NaN unless it decays).
    predicted: f64,
}

/// The eigenvalues of the Jacobian `jx` at the equilibrium over the free components, the
/// sub-criterion `eigenvalues_stable`, and the predicted decay rate.
fn linearization(r: &mut CheckResult, shape: &Shape, eq: &Found, jx: &[f64]) -> Linearization {
    let (free, dim) = (&shape.free, 2 * shape.n + 1);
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
    let stable = eq.found && decays;
    // A decay rate is predicted only by a linearization that decays (NaN otherwise: a neutral
    // or growing mode, or unknown eigenvalues, predicts none, and no ratio is formed with it).
    let predicted = if decays { -max_re } else { f64::NAN };
    r.criterion(
        "eigenvalues_stable",
        decays,
        format!(
            "largest real part of the eigenvalues {}{}",
            compared(max_re, "<", -margin, decays),
            if eq.found {
                ""
            } else {
                " (at the last iterate)"
            }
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
        } else if eq.found {
            "NOT asymptotically stable".into()
        } else {
            "(linearized at the last iterate)".into()
        }
    ));
    Linearization {
        max_re,
        margin,
        predicted,
    }
}

/// For reference: the same analysis of core's exact first-order average (quadrature), with a
/// difference Jacobian, so a failure can be told apart from a fault of the closed form. Its
/// equilibrium when found, and (found, largest real part) when Newton ran.
fn quadrature_reference(
    r: &mut CheckResult,
    cx: &Context,
    shape: &Shape,
    x_start: &[f64],
    tol: f64,
    (fx, jx): (&mut [f64], &mut [f64]),
) -> (Option<Vec<f64>>, Option<(bool, f64)>) {
    let mut quad = match QuadratureAverage::new(cx.model, cx.options.average_nodes) {
        Err(e) => {
            r.details.push(format!("quadrature average: {e}"));
            return (None, None);
        }
        Ok(quad) => quad,
    };
    let mut quad_j = quad.clone();
    let best = best_newton(
        &mut |p, o| quad.field(p, o),
        &mut |p, o| difference_jacobian(&mut quad_j, p, o),
        shape,
        x_start,
        fx,
        jx,
    );
    let Some((xq, res_q, _)) = best else {
        return (None, None);
    };
    quad.field(&xq, fx);
    difference_jacobian(&mut quad, &xq, jx);
    let dist_q = newton_distance(fx, jx, &shape.equations);
    let found_q = res_q <= tol && dist_q <= distance_tolerance(&xq);
    let (free, dim) = (&shape.free, 2 * shape.n + 1);
    let a = DMatrix::from_fn(free.len(), free.len(), |i, j| jx[free[i] * dim + free[j]]);
    let max_re_q = crate::linalg::max_real_part(&a);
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
    (found_q.then_some(xq), Some((found_q, max_re_q)))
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
        let (joiner, rate) = rate_clause(f);
        format!(
            "The closed-form averaged system has a stable equilibrium (largest Re λ = {}), \
             {joiner} {rate}.",
            g(f.max_re)
        )
    };
    if !f.ripple.is_empty() {
        s.push(' ');
        s.push_str(&ripple_sentence(&f.ripple));
    }
    s
}

/// The decay-rate clause of a stable equilibrium's statement, with the word joining it:
/// "and" when the rate agrees one way or the other, "but" when not.
fn rate_clause(f: &Facts) -> (&'static str, String) {
    let linear = |q: f64| (RATE_RATIO.0..=RATE_RATIO.1).contains(&q);
    match f.rate_ratio {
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
    }
}

/// The ripple sentence of the statement: the coordinates whose predicted ripple matches the
/// loop's within [`lifted::RIPPLE_TOLERANCE`] and those whose does not.
fn ripple_sentence(ripple: &[(String, f64)]) -> String {
    let tol = lifted::RIPPLE_TOLERANCE;
    let list = |v: &[&(String, f64)]| {
        v.iter()
            .map(|(n, rel)| format!("{n} ({})", g(*rel)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let (good, bad): (Vec<_>, Vec<_>) = ripple.iter().partition(|(_, rel)| *rel <= tol);
    if bad.is_empty() {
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
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
