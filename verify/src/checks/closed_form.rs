//! Check 2: verify's exact average ⟨F⟩ in closed form ([`crate::exact`]) against core's
//! first-order average (quadrature over the dither phase of the pulled-back field, split at the
//! kinks of f) at states along the simulated trajectory; the paper's Taylor form Z + ¼ad²Z is
//! compared with the same reference and its difference reported beside it.

use vocesc_core::average::{AveragedField, QuadratureAverage};

use super::{compared, g, CheckResult, Context, Verdict};
use crate::exact::{ExactField, Method};

/// States sampled along the trajectory.
pub const POINTS: usize = 200;
/// Agreement required when the closed form is exact.
pub const TOL: f64 = 1e-9;

/// The worst relative (and absolute) difference between two fields over the sampled states.
struct Worst {
    rel: f64,
    abs: f64,
    point: usize,
    component: usize,
}

/// Worst difference relative to the reference field's size at each point (floored at 1e-9 of
/// its largest size along the trajectory, for points near an equilibrium); NaN counts as ∞.
fn worst_difference(vals: &[&[f64]], reference: &[&[f64]]) -> Worst {
    let scale = largest_size(reference);
    let mut w = Worst {
        rel: 0.0,
        abs: 0.0,
        point: 0,
        component: 0,
    };
    for (p, (a, b)) in vals.iter().zip(reference).enumerate() {
        let denom = point_scale(b, scale);
        for i in 0..a.len() {
            let d = (a[i] - b[i]).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            w.abs = w.abs.max(d);
            if d / denom > w.rel {
                w.rel = d / denom;
                w.point = p;
                w.component = i;
            }
        }
    }
    w
}

/// The largest |value| of any component at any point.
fn largest_size(reference: &[&[f64]]) -> f64 {
    reference
        .iter()
        .flat_map(|b| b.iter().map(|v| v.abs()))
        .fold(0.0, f64::max)
}

/// What a difference at one point is measured against: the reference's size there, at least
/// 1e-9 of its largest size anywhere (`scale`), and never 0.
fn point_scale(b: &[f64], scale: f64) -> f64 {
    let norm = b.iter().map(|v| v.abs()).fold(0.0, f64::max);
    norm.max(1e-9 * scale).max(f64::MIN_POSITIVE)
}

/// The worst relative difference per component, with the same per-point scale as
/// [`worst_difference`].
fn per_component(vals: &[&[f64]], reference: &[&[f64]]) -> Vec<f64> {
    let scale = largest_size(reference);
    let dim = reference.first().map_or(0, |b| b.len());
    let mut out = vec![0.0f64; dim];
    for (a, b) in vals.iter().zip(reference) {
        let denom = point_scale(b, scale);
        for i in 0..dim {
            let d = (a[i] - b[i]).abs();
            let d = if d.is_nan() { f64::INFINITY } else { d };
            out[i] = out[i].max(d / denom);
        }
    }
    out
}

/// The comparison of two averages within their stated errors (absolute error estimates per
/// state, the largest over the components), on the per-point scale of [`worst_difference`].
#[derive(Debug, Default)]
struct Judged {
    /// The largest stated error of the exact average, relative to the point's scale.
    exact: f64,
    /// The same for core's quadrature average.
    quadrature: f64,
    /// A state where the two differ by more than TOL and more than their stated errors allow.
    unexplained: bool,
    /// Among the states that differ by more than TOL within the stated errors: the largest
    /// stated error of each side beyond the tolerance, relative to the point's scale.
    unresolved_exact: f64,
    unresolved_quadrature: f64,
}

impl Judged {
    /// Which side is not resolved and by how much, when a difference beyond TOL is explained by
    /// the stated errors.
    fn unresolved_statement(&self) -> Option<String> {
        let side = |name: &str, e: f64| {
            (e > TOL).then(|| {
                format!(
                    "{name} is not resolved: its error estimate is {} relative, {} times the \
                     tolerance {}",
                    g(e),
                    g(e / TOL),
                    g(TOL)
                )
            })
        };
        let sides: Vec<String> = [
            side(
                "the exact average's quadrature of its terms without a closed form",
                self.unresolved_exact,
            ),
            side("core's quadrature average", self.unresolved_quadrature),
        ]
        .into_iter()
        .flatten()
        .collect();
        (!sides.is_empty()).then(|| sides.join(" and "))
    }
}

/// Judge each state: agree within TOL; or differ within the stated errors `errors[p]` = (exact,
/// quadrature) with at least one of them beyond TOL (that side is not resolved); or differ
/// beyond both (unexplained).
fn within_errors(vals: &[&[f64]], reference: &[&[f64]], errors: &[(f64, f64)]) -> Judged {
    let scale = largest_size(reference);
    let mut j = Judged::default();
    for ((a, b), &(ee, eq)) in vals.iter().zip(reference).zip(errors) {
        let denom = point_scale(b, scale);
        let (ee, eq) = (ee / denom, eq / denom);
        j.exact = j.exact.max(ee);
        j.quadrature = j.quadrature.max(eq);
        let d = a
            .iter()
            .zip(b.iter())
            .map(|(x, y)| {
                let d = (x - y).abs();
                if d.is_nan() {
                    f64::INFINITY
                } else {
                    d
                }
            })
            .fold(0.0, f64::max)
            / denom;
        if d <= TOL {
            continue;
        }
        if (ee > TOL || eq > TOL) && d <= ee + eq + TOL {
            j.unresolved_exact = j.unresolved_exact.max(ee);
            j.unresolved_quadrature = j.unresolved_quadrature.max(eq);
        } else {
            j.unexplained = true;
        }
    }
    j
}

/// Why the paper's Taylor form can differ from the first-order average.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Cause {
    /// f has kinks (abs/sign of a velocity): the brackets hold almost everywhere only.
    Kinks,
    /// The bracket series did not vanish within the maximum order.
    Truncated,
    /// Neither: a defect.
    Unexplained,
}

/// Check 2 in words when the Taylor form differs from the first-order average: in which
/// components, by how much, and why.
pub(crate) fn taylor_statement(per: &[(String, f64)], cause: Cause) -> String {
    let (off, on): (Vec<_>, Vec<_>) = per.iter().partition(|(_, d)| *d > TOL);
    let list = |v: &[&(String, f64)]| {
        v.iter()
            .map(|(n, d)| format!("{n} (up to {})", g(*d)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let agrees = if on.is_empty() {
        String::new()
    } else {
        format!(
            " and agrees within {} in {}",
            g(TOL),
            on.iter()
                .map(|(n, _)| n.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    let why = match cause {
        Cause::Kinks => {
            "It was derived with d|u| = sign(u)·u' and d sign = 0, which holds only away from the \
             kinks; the dither moves the state across a kink, so the Taylor series does not \
             converge to the phase average there. The exact average is the first-order average."
        }
        Cause::Truncated => {
            "The bracket series did not vanish within the maximum order, so the Taylor form is a \
             truncation of the phase average."
        }
        Cause::Unexplained => {
            "The bracket series vanished, so the two should agree; this points to a defect."
        }
    };
    format!(
        "The paper's Taylor form differs from the first-order average, relatively, in {}{agrees}. \
         {why}",
        list(&off)
    )
}

/// Run check 2.
pub fn check_closed_form(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(
        2,
        "closed_form",
        "exact average (closed form) vs numerical (quadrature) average",
    );
    let model = cx.model;
    let run = match &cx.base {
        Ok(run) => run,
        Err(e) => return r.failed(format!("no trajectory to sample: {e}")),
    };
    let traj = &run.full.output;
    let dim = traj.dim;
    let names = model.state_names();
    let mut quad = match QuadratureAverage::new(model, cx.options.average_nodes) {
        Ok(q) => q,
        Err(e) => return r.failed(format!("no quadrature average: {e}")),
    };
    let exact = match &cx.derivation.exact {
        Ok(e) => e,
        Err(e) => return r.failed(format!("no exact average: {e}")),
    };
    let mut exact_field = match ExactField::new(model, exact) {
        Ok(f) => f,
        Err(e) => return r.failed(format!("the exact average does not compile: {e}")),
    };
    let mut taylor = cx.closed.clone();
    let step = (traj.len() / POINTS).max(1);
    let rows: Vec<usize> = (0..traj.len()).step_by(step).collect();
    let mut samples = Vec::with_capacity(rows.len());
    let mut errors = Vec::with_capacity(rows.len());
    for &k in &rows {
        let x = traj.row(k);
        let mut e = vec![0.0; dim];
        let mut t = vec![0.0; dim];
        let mut q = vec![0.0; dim];
        let exact_error = exact_field.field_with_error(x, &mut e);
        taylor.field(x, &mut t);
        let quad_error = quad.field_with_error(x, &mut q);
        samples.push((e, t, q));
        errors.push((exact_error.error, quad_error.error));
    }
    let reference: Vec<&[f64]> = samples.iter().map(|(_, _, q)| q.as_slice()).collect();
    let exact_vals: Vec<&[f64]> = samples.iter().map(|(e, _, _)| e.as_slice()).collect();
    let taylor_vals: Vec<&[f64]> = samples.iter().map(|(_, t, _)| t.as_slice()).collect();
    let ex = worst_difference(&exact_vals, &reference);
    let ty = worst_difference(&taylor_vals, &reference);
    let judged = within_errors(&exact_vals, &reference, &errors);
    r.num("max_rel_diff", ex.rel);
    r.num("max_abs_diff", ex.abs);
    r.num("taylor_max_rel_diff", ty.rel);
    r.num("exact_rel_error_estimate", judged.exact);
    r.num("quadrature_rel_error_estimate", judged.quadrature);
    let (moments, kinks, bessel, numeric) = exact.counts();
    r.details.push(format!(
        "exact average ⟨F⟩: {} terms of F by the moments of sin θ, {kinks} split at a kink, \
         {bessel} by Bessel functions, {numeric} by quadrature",
        moments
    ));
    for t in &exact.terms {
        if let Method::Quadrature { reason } = &t.method {
            r.details.push(format!(
                "  averaged numerically ({}): {} — {reason}",
                names[t.component], t.term
            ));
        }
    }
    r.details.push(format!(
        "{} states of the full loop (every {step}th output sample); reference: {}",
        rows.len(),
        quad.describe()
    ));
    let describe = |w: &Worst, what: &str, vals: &[&[f64]]| {
        let k = rows[w.point];
        format!(
            "{what}: largest difference at t = {} s, component {}: {} vs quadrature {} \
             (relative {}); state [{}]",
            g(traj.t[k]),
            names[w.component],
            g(vals[w.point][w.component]),
            g(reference[w.point][w.component]),
            g(w.rel),
            traj.row(k)
                .iter()
                .map(|v| g(*v))
                .collect::<Vec<_>>()
                .join(", ")
        )
    };
    r.details.push(describe(&ex, "exact average", &exact_vals));
    r.details.push(describe(
        &ty,
        "paper's Taylor form Z + Σ w_j ad^j Z",
        &taylor_vals,
    ));
    r.criterion = format!(
        "exact average vs quadrature: relative difference ≤ {}",
        g(TOL)
    );
    let holds = ex.rel <= TOL;
    let unresolved = (!holds && !judged.unexplained)
        .then(|| judged.unresolved_statement())
        .flatten();
    r.details.push(format!(
        "stated errors, relative, largest over the states: exact average {}, quadrature {}",
        g(judged.exact),
        g(judged.quadrature)
    ));
    r.criterion(
        "exact_agrees",
        holds,
        match &unresolved {
            Some(why) => format!(
                "exact average vs quadrature: undetermined, max relative difference {} \
                 lies within the stated errors ({why})",
                compared(ex.rel, "≤", TOL, holds)
            ),
            None => format!(
                "exact average vs quadrature: max relative difference {}",
                compared(ex.rel, "≤", TOL, holds)
            ),
        },
    );
    if let Some(why) = unresolved {
        r.undetermined = true;
        r.note = Some(format!(
            "Undetermined, not a defect: {why}, so the difference of the two averages is within \
             what that side can vouch for. Check 2 holds them against each other only to their \
             stated errors."
        ));
    } else if r.verdict == Verdict::Fail {
        r.note = Some(
            "The exact average and core's quadrature average are two independent statements of \
             the same first-order average and disagree; this points to a defect."
                .into(),
        );
    } else if ty.rel > TOL {
        let per: Vec<(String, f64)> = names
            .iter()
            .zip(per_component(&taylor_vals, &reference))
            .map(|(n, d)| (n.clone(), d))
            .collect();
        let cause = if cx.derivation.almost_everywhere {
            Cause::Kinks
        } else if cx.derivation.truncated() {
            Cause::Truncated
        } else {
            Cause::Unexplained
        };
        r.note = Some(taylor_statement(&per, cause));
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(n: &str, d: f64) -> (String, f64) {
        (n.to_string(), d)
    }

    /// One test per statement kind (cause), with the components split by the same tolerance
    /// as the verdict.
    #[test]
    fn kinks() {
        let s = taylor_statement(
            &[
                c("z", 0.0),
                c("z_dot", 0.8),
                c("phi_dot", 11.1),
                c("u_hat", 1e-12),
            ],
            Cause::Kinks,
        );
        assert!(s.starts_with("The paper's Taylor form differs from the first-order average, relatively, in z_dot (up to 0.8000), phi_dot (up to 11.1000) and agrees within 1.000e-9 in z, u_hat."), "{s}");
        assert!(s.contains("away from the kinks"), "{s}");
    }

    #[test]
    fn truncated_and_unexplained() {
        let s = taylor_statement(&[c("x", 0.01)], Cause::Truncated);
        assert!(
            s.contains("in x (up to 0.0100). The bracket series did not vanish"),
            "{s}"
        );
        assert!(!s.contains("agrees within"), "{s}");
        let s = taylor_statement(&[c("x", f64::INFINITY)], Cause::Unexplained);
        assert!(
            s.contains("x (up to inf)") && s.contains("points to a defect"),
            "{s}"
        );
    }

    /// By hand: at a point where the reference is 0 (norm 0) a difference is measured against
    /// 1e-9 of the reference's largest size over all points (1000 here): 1e-3 / 1e-6 = 1000, in
    /// both the worst difference and the per-component one; an all-zero reference divides by the
    /// smallest normal number. cargo-mutants: `1e-9 * scale` → `/` gave 1e9 (twice).
    #[test]
    fn a_difference_at_a_zero_of_the_reference_is_measured_against_its_size_elsewhere() {
        let a: [&[f64]; 2] = [&[1000.0, 0.0], &[1e-3, 0.0]];
        let b: [&[f64]; 2] = [&[1000.0, 0.0], &[0.0, 0.0]];
        let w = worst_difference(&a, &b);
        assert!((w.rel - 1000.0).abs() < 1e-9, "{}", w.rel);
        assert_eq!((w.point, w.component, w.abs), (1, 0, 1e-3));
        let per = per_component(&a, &b);
        assert!((per[0] - 1000.0).abs() < 1e-9 && per[1] == 0.0, "{per:?}");
        let z: [&[f64]; 1] = [&[0.0]];
        let d: [&[f64]; 1] = [&[1e-300]];
        assert_eq!(worst_difference(&d, &z).rel, 1e-300 / f64::MIN_POSITIVE);
        assert_eq!(per_component(&d, &z), [1e-300 / f64::MIN_POSITIVE]);
    }

    /// By hand, at one state of size 1 (so relative = absolute): a difference of 1e-6 beyond
    /// TOL = 1e-9 with core's stated error 1e-5 is core's side not resolved, 1e4 times the
    /// tolerance; with the exact side's error 1e-5 instead it is that side; with both errors at
    /// rounding level it is unexplained (a defect), and so is a difference (1e-4) beyond both
    /// stated errors (1e-5 + 1e-5 + TOL). Agreement within TOL is neither.
    #[test]
    fn a_difference_within_the_stated_errors_names_the_unresolved_side() {
        let a: [&[f64]; 1] = [&[1.0 + 1e-6]];
        let b: [&[f64]; 1] = [&[1.0]];
        let j = within_errors(&a, &b, &[(1e-16, 1e-5)]);
        assert!(
            !j.unexplained && j.quadrature == 1e-5 && j.exact == 1e-16,
            "{j:?}"
        );
        let s = j.unresolved_statement().unwrap();
        assert!(
            s.starts_with("core's quadrature average is not resolved: its error estimate is 1.000e-5 relative, 10000")
                && !s.contains("exact average's"),
            "{s}"
        );
        let s = within_errors(&a, &b, &[(1e-5, 0.0)])
            .unresolved_statement()
            .unwrap();
        assert!(
            s.starts_with(
                "the exact average's quadrature of its terms without a closed form is not resolved"
            ),
            "{s}"
        );
        let j = within_errors(&a, &b, &[(1e-16, 1e-16)]);
        assert!(j.unexplained && j.unresolved_statement().is_none(), "{j:?}");
        let far: [&[f64]; 1] = [&[1.0 + 1e-4]];
        assert!(within_errors(&far, &b, &[(1e-5, 1e-5)]).unexplained);
        let near: [&[f64]; 1] = [&[1.0 + 1e-10]];
        let j = within_errors(&near, &b, &[(1e-5, 1e-5)]);
        assert!(
            !j.unexplained && j.unresolved_statement().is_none(),
            "{j:?}"
        );
    }

    #[test]
    fn per_component_uses_the_point_scale() {
        let a: [&[f64]; 2] = [&[1.0, 2.5], &[0.0, 0.0]];
        let b: [&[f64]; 2] = [&[1.0, 2.0], &[0.0, 1.0]];
        assert_eq!(per_component(&a, &b), vec![0.0, 1.0]);
    }

    /// By hand: at the first point (reference norm 2) the differences 0.5, 0.5 are 0.25 of it;
    /// at the second (norm 4) the difference 4 is 1 of it; the worst per component is 0.25, 1.
    /// cargo-mutants: `d / denom` → `d * denom` gave 1, 16.
    #[test]
    fn per_component_divides_by_each_points_norm() {
        let a: [&[f64]; 2] = [&[1.5, 2.5], &[0.0, 0.0]];
        let b: [&[f64]; 2] = [&[1.0, 2.0], &[0.0, 4.0]];
        assert_eq!(per_component(&a, &b), vec![0.25, 1.0]);
    }
}
