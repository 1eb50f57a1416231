//! Check 3 (paper Corollary 1): the full loop and the closed-form averaged system from the same
//! state at ω, 2ω and 4ω; max ‖q − q̄‖ for each and the observed order in 1/ω (≈ 1 expected).
//! Beside it, the lifted trajectory (`lifted.rs`): order ≈ 2 expected, required on smooth f.

use vocesc_core::integrate::Trajectory;
use vocesc_core::Run;

use super::{compared, g, CheckResult, Context, RunError};

use super::lifted;

/// Lowest acceptable observed order (Corollary 1 predicts 1).
pub const MIN_ORDER: f64 = 0.7;

/// max over common output samples of max_{i ∈ coords} |q_i − q̄_i|.
pub(super) fn max_q_error(coords: &[usize], full: &Trajectory, avg: &Trajectory) -> f64 {
    let mut worst = 0.0f64;
    for k in 0..full.len().min(avg.len()) {
        let (a, b) = (full.row(k), avg.row(k));
        for &i in coords {
            let d = (a[i] - b[i]).abs();
            worst = worst.max(if d.is_nan() { f64::INFINITY } else { d });
        }
    }
    if avg.len() < full.len() {
        f64::INFINITY
    } else {
        worst
    }
}

pub(super) fn order(a: f64, b: f64) -> f64 {
    let o = (a / b).log2();
    if o.is_nan() {
        0.0
    } else {
        o
    }
}

/// Whether errors `a` and `b`, at ω and 2ω, fall at least at order `min`: `None` when either is
/// not finite (a run or an average failed; the order of a ratio with ∞ in it, ±∞, says
/// nothing), else whether [`order`]`(a, b) ≥ min`.
pub(super) fn order_reached(a: f64, b: f64, min: f64) -> Option<bool> {
    (a.is_finite() && b.is_finite()).then(|| order(a, b) >= min)
}

/// Run check 3.
pub fn check_trajectories(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(
        3,
        "trajectories",
        "full loop vs closed-form average at ω, 2ω, 4ω (Corollary 1)",
    );
    let n = cx.model.n();
    let omega = cx.options.omega;
    if let Some(problem) = cx.derivation.series.problem() {
        r.details.push(format!(
            "{problem}: the averaged system compared here (\"closed form\") is the exact \
             average ⟨F⟩, not the Taylor form"
        ));
    }
    let closed = match &cx.closed_run {
        Ok(t) => Some(t),
        Err(e) => {
            r.details.push(e.to_string());
            None
        }
    };
    // Errors of the closed form and of core's exact first-order average (quadrature).
    let all: Vec<usize> = (0..n).collect();
    let mut closed_err = Vec::new();
    let mut quad_err = Vec::new();
    // Per coordinate (only reported when n > 1): [coordinate][ω index] for closed, quadrature.
    let mut per_coord = vec![(Vec::new(), Vec::new()); n];
    let mut lifted_err = [f64::INFINITY; 3];
    for (w, factor) in [1.0, 2.0, 4.0].into_iter().enumerate() {
        let run: Result<Run, RunError> = cx.run_at(factor);
        match run {
            Ok(run) => {
                let (full, quad) = (&run.full.output, &run.averaged.output);
                closed_err.push(closed.map_or(f64::INFINITY, |c| max_q_error(&all, full, c)));
                quad_err.push(max_q_error(&all, full, quad));
                match lifted::lifted_error(&run) {
                    Ok((e, fallback)) => {
                        lifted_err[w] = e;
                        r.details.extend(fallback);
                    }
                    Err(e) => r.details.push(e),
                }
                for (i, pc) in per_coord.iter_mut().enumerate() {
                    pc.0.push(closed.map_or(f64::INFINITY, |c| max_q_error(&[i], full, c)));
                    pc.1.push(max_q_error(&[i], full, quad));
                }
            }
            Err(e) => {
                r.details.push(format!("at ω = {}: {e}", g(factor * omega)));
                closed_err.push(f64::INFINITY);
                quad_err.push(f64::INFINITY);
                for pc in per_coord.iter_mut() {
                    pc.0.push(f64::INFINITY);
                    pc.1.push(f64::INFINITY);
                }
            }
        }
    }
    for (name, e) in ["max_q_error_1w", "max_q_error_2w", "max_q_error_4w"]
        .iter()
        .zip(&closed_err)
    {
        r.num(name, *e);
    }
    let p1 = order(closed_err[0], closed_err[1]);
    let p2 = order(closed_err[1], closed_err[2]);
    r.num("order_1w_2w", p1);
    r.num("order_2w_4w", p2);
    for (name, e) in [
        "quadrature_max_q_error_1w",
        "quadrature_max_q_error_2w",
        "quadrature_max_q_error_4w",
    ]
    .iter()
    .zip(&quad_err)
    {
        r.num(name, *e);
    }
    let q1 = order(quad_err[0], quad_err[1]);
    let q2 = order(quad_err[1], quad_err[2]);
    r.num("quadrature_order_1w_2w", q1);
    r.num("quadrature_order_2w_4w", q2);
    r.details.push(format!(
        "closed form: max ‖q − q̄‖∞ over [0, {}] s: {} (ω = {}), {} (2ω), {} (4ω); observed \
         orders {} and {}",
        g(cx.options.t_end),
        g(closed_err[0]),
        g(omega),
        g(closed_err[1]),
        g(closed_err[2]),
        g(p1),
        g(p2)
    ));
    r.details.push(format!(
        "exact first-order average (quadrature, for reference): {} (ω), {} (2ω), {} (4ω); \
         observed orders {} and {}",
        g(quad_err[0]),
        g(quad_err[1]),
        g(quad_err[2]),
        g(q1),
        g(q2)
    ));
    // Core's average says when its phase mean ran out of its budget (dense kinks of f).
    if let Ok(run) = &cx.base {
        if let Some((_, note)) = run
            .averaged_method
            .split_once("; its phase mean was not resolved")
        {
            r.details.push(format!(
                "exact first-order average (quadrature) at ω: its phase mean was not resolved{note}"
            ));
        }
    }
    if n > 1 {
        for (i, (c, q)) in per_coord.iter().enumerate() {
            let name = &cx.model.coordinates[i];
            for (k, w) in ["1w", "2w", "4w"].iter().enumerate() {
                r.num(&format!("max_error_{name}_{w}"), c[k]);
            }
            for (k, w) in ["1w", "2w", "4w"].iter().enumerate() {
                r.num(&format!("quadrature_max_error_{name}_{w}"), q[k]);
            }
            r.details.push(format!(
                "coordinate {name}: closed form {} / {} / {} (orders {}, {}); quadrature {} / {} \
                 / {} (orders {}, {})",
                g(c[0]),
                g(c[1]),
                g(c[2]),
                g(order(c[0], c[1])),
                g(order(c[1], c[2])),
                g(q[0]),
                g(q[1]),
                g(q[2]),
                g(order(q[0], q[1])),
                g(order(q[1], q[2]))
            ));
        }
    }
    // Each doubling of ω is a sub-criterion: both errors finite and the observed order high
    // enough.
    let mut closed_ok = true;
    for (id, (a, b), p) in [
        ("order_1w_2w", (closed_err[0], closed_err[1]), p1),
        ("order_2w_4w", (closed_err[1], closed_err[2]), p2),
    ] {
        let reached = order_reached(a, b, MIN_ORDER);
        let holds = reached == Some(true);
        closed_ok &= holds;
        r.criterion(
            id,
            holds,
            match reached {
                Some(_) => format!(
                    "closed form: observed order {}",
                    compared(p, "≥", MIN_ORDER, holds)
                ),
                None => {
                    "closed form: an error is not finite (the run or the closed form failed)".into()
                }
            },
        );
    }
    let lifted_ok = lifted::report_lifted(&mut r, cx.model, &lifted_err);
    r.criterion = format!(
        "closed form: observed order ≥ {MIN_ORDER} for both doublings of ω; lifted trajectory \
         (smooth f only): observed order ≥ {}",
        lifted::MIN_LIFTED_ORDER
    );
    if closed_ok && !lifted_ok {
        r.note = Some(
            "The closed form converges at first order, but the lifted trajectory does not reach \
             second order on this smooth model: at these gains the terms of order 1/ω³ that the \
             first near-identity correction leaves out are not yet small against its 1/ω² error."
                .into(),
        );
    }
    if !closed_ok {
        // Per coordinate, from the same errors the numbers report (one coordinate: the whole q).
        let per: Vec<(String, [f64; 3])> = if n > 1 {
            cx.model
                .coordinates
                .iter()
                .zip(&per_coord)
                .map(|(name, (_, q))| (name.clone(), [q[0], q[1], q[2]]))
                .collect()
        } else {
            vec![(
                cx.model.coordinates[0].clone(),
                [quad_err[0], quad_err[1], quad_err[2]],
            )]
        };
        r.note = Some(format!(
            "The closed-form averaged trajectory does not approach the full loop as O(1/ω), so \
             the closed form does not describe this loop at these gains. {}",
            quadrature_statement(&per)
        ));
    }
    r
}

/// Whether errors at ω, 2ω, 4ω fall at first order: both observed orders ≥ [`MIN_ORDER`].
fn converges(e: &[f64; 3]) -> bool {
    order_reached(e[0], e[1], MIN_ORDER) == Some(true)
        && order_reached(e[1], e[2], MIN_ORDER) == Some(true)
}

/// The sentence about the exact first-order average, per coordinate, from its errors at ω, 2ω,
/// 4ω: it says "converges" only for the coordinates whose observed orders both reach
/// [`MIN_ORDER`], and names the others with their orders.
pub(crate) fn quadrature_statement(per: &[(String, [f64; 3])]) -> String {
    let fmt_orders = |e: &[f64; 3]| format!("{}, {}", g(order(e[0], e[1])), g(order(e[1], e[2])));
    let (good, bad): (Vec<_>, Vec<_>) = per.iter().partition(|(_, e)| converges(e));
    let list = |v: &[&(String, [f64; 3])]| {
        v.iter()
            .map(|(name, e)| format!("{name} (orders {})", fmt_orders(e)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if bad.is_empty() {
        format!(
            "The exact first-order average (quadrature) does converge at first order in every \
             coordinate ({}): the fault is the closed form, not averaging.",
            list(&good)
        )
    } else if good.is_empty() {
        format!(
            "Neither does the exact first-order average (quadrature) in any coordinate ({}): \
             first-order averaging itself does not describe this loop at these gains and this \
             horizon.",
            list(&bad)
        )
    } else {
        format!(
            "The exact first-order average (quadrature) converges at first order in {} but not \
             in {}: first-order averaging describes part of the loop only, and the closed form \
             fails besides.",
            list(&good),
            list(&bad)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The error is the largest |q_i − q̄_i| over the samples both have, and ∞ when the
    /// averaged trajectory stopped short of the loop's (it did not reach t_end).
    /// cargo-mutants: `avg.len() < full.len()` → `>` compared the short one on its samples.
    #[test]
    fn an_averaged_trajectory_that_stops_short_has_an_infinite_error() {
        let traj = |rows: &[[f64; 2]]| {
            let mut t = Trajectory::new(2);
            for (k, r) in rows.iter().enumerate() {
                t.t.push(k as f64);
                t.x.extend_from_slice(r);
            }
            t
        };
        let full = traj(&[[0.0, 5.0], [1.0, 5.0], [2.0, 5.0]]);
        let same = traj(&[[0.0, 0.0], [1.5, 9.0], [2.0, 9.0]]);
        assert_eq!(max_q_error(&[0], &full, &same), 0.5);
        assert_eq!(max_q_error(&[0, 1], &full, &same), 5.0);
        let short = traj(&[[0.0, 5.0], [1.0, 5.0]]);
        assert_eq!(max_q_error(&[0], &full, &short), f64::INFINITY);
    }

    /// An order is judged only between finite errors: a run that failed at ω (error ∞) and
    /// succeeded at 2ω has the order log₂(∞/b) = ∞, which must not pass. Between finite errors
    /// the order is log₂(a/b): 0.4 → 0.1 is 2, 0.4 → 0.2 is 1, and 0.25 → 0.2 is 0.32 (by hand).
    /// cargo-mutants: `a.is_finite() && b.is_finite()` → `||` passed check 3's closed-form
    /// order for an error that was ∞ at ω.
    #[test]
    fn an_order_is_reached_only_between_finite_errors() {
        let inf = f64::INFINITY;
        for (a, b) in [
            (inf, 0.1),
            (0.1, inf),
            (inf, inf),
            (f64::NAN, 0.1),
            (0.1, f64::NAN),
        ] {
            assert_eq!(order_reached(a, b, MIN_ORDER), None, "{a} → {b}");
        }
        assert_eq!(order_reached(0.4, 0.1, 1.8), Some(true));
        assert_eq!(order_reached(0.4, 0.2, 1.8), Some(false));
        assert_eq!(order_reached(0.4, 0.2, MIN_ORDER), Some(true));
        assert_eq!(order_reached(0.25, 0.2, MIN_ORDER), Some(false));
        // A first-order fall stays first order whatever the scale of the errors.
        assert_eq!(order_reached(4e6, 2e6, MIN_ORDER), Some(true));
        // Equal errors: order 0.
        assert_eq!(order_reached(0.3, 0.3, MIN_ORDER), Some(false));
        // Not converging in one doubling is not converging: only the first falls here.
        assert!(!converges(&[0.4, 0.2, 0.2]));
        assert!(!converges(&[inf, 0.2, 0.1]));
        assert!(converges(&[0.4, 0.2, 0.1]));
    }

    fn coord(name: &str, e: [f64; 3]) -> (String, [f64; 3]) {
        (name.to_string(), e)
    }

    /// One test per statement kind; the orders in the text are the ones the numbers give.
    #[test]
    fn every_coordinate_converges() {
        let s = quadrature_statement(&[coord("x", [0.4, 0.2, 0.1])]);
        assert!(
            s.contains("does converge at first order in every coordinate"),
            "{s}"
        );
        assert!(s.contains("x (orders 1.0000, 1.0000)"), "{s}");
    }

    #[test]
    fn no_coordinate_converges() {
        // flapper_authors' z: 8.68 / 8.59 / 8.56 m.
        let s = quadrature_statement(&[coord("z", [8.68, 8.59, 8.56])]);
        assert!(s.starts_with("Neither does"), "{s}");
        assert!(s.contains("z (orders 0.0150, 0.0050)"), "{s}");
        assert!(!s.contains("does converge"), "{s}");
    }

    #[test]
    fn some_coordinates_converge() {
        let s = quadrature_statement(&[
            coord("z", [8.68, 8.59, 8.56]),
            coord("phi", [358.0, 26.0, 9.5]),
        ]);
        assert!(s.contains("converges at first order in phi"), "{s}");
        assert!(s.contains("but not in z (orders 0.0150, 0.0050)"), "{s}");
    }

    #[test]
    fn a_failed_run_does_not_converge() {
        let s = quadrature_statement(&[coord("x", [0.4, f64::INFINITY, 0.1])]);
        assert!(s.starts_with("Neither does"), "{s}");
    }
}
