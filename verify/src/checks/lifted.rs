//! The lifted trajectory (core's [`vocesc_core::lifted`]) held against the full loop, for
//! check 3, and the ripple it predicts at the averaged equilibrium, for check 4.
//!
//! Check 3 integrates the averaged system once more per ω from the shifted start
//! z(0) = x(0) − w(0, x(0))/ω (the one state that lifts to x(0)); on smooth f and J the lifted
//! error must fall at least as (1/ω)^[`MIN_LIFTED_ORDER`]. Check 4's ripple comparison is a
//! criterion only when check 3 passed on the same model: check 4 is handed check 3's verdict as an
//! argument ([`super::run_all`]).

use vocesc_core::lifted::{Lift, DEFAULT_PHASES};
use vocesc_core::{Model, Run};

use super::trajectories::{max_q_error, order, order_reached};
use super::{compared, g, CheckResult, Verdict};
use crate::fields::nonsmooth_in;

/// Lowest acceptable observed order of the lifted trajectory on smooth models (theory: 2).
pub const MIN_LIFTED_ORDER: f64 = 1.8;

/// Largest accepted relative difference between predicted and measured ripple.
pub const RIPPLE_TOLERANCE: f64 = 0.1;

/// Whether f and J are smooth: no abs or sign of any state variable.
pub fn smooth(model: &Model) -> bool {
    let names = model.state_names();
    !model
        .f
        .iter()
        .chain(std::iter::once(&model.j))
        .any(|e| names.iter().any(|v| nonsmooth_in(e, v)))
}

/// max ‖q − q_lift‖∞ over the run's output samples, with q_lift lifted from the quadrature
/// average at the run's ω, and, when the lift's adaptive integration exceeded its budget, how
/// it was integrated instead ([`Run::lift`]).
pub fn lifted_error(run: &Run) -> Result<(f64, Option<String>), String> {
    let n = run.model.n();
    let all: Vec<usize> = (0..n).collect();
    let full = &run.full.output;
    let lift = run
        .lift(&full.t)
        .map_err(|e| format!("lifted trajectory at ω = {}: {e}", g(run.options.omega)))?;
    let fallback = lift
        .fallback
        .map(|how| format!("at ω = {}: {how}", g(run.options.omega)));
    Ok((max_q_error(&all, full, &lift.lifted), fallback))
}

/// Add the lifted errors at ω, 2ω, 4ω and their orders to check 3; returns whether the
/// sub-criterion holds (always true on nonsmooth models, where the orders are only reported).
pub fn report_lifted(r: &mut CheckResult, model: &Model, errors: &[f64; 3]) -> bool {
    for (name, e) in [
        "lifted_max_q_error_1w",
        "lifted_max_q_error_2w",
        "lifted_max_q_error_4w",
    ]
    .iter()
    .zip(errors)
    {
        r.num(name, *e);
    }
    let (p1, p2) = (order(errors[0], errors[1]), order(errors[1], errors[2]));
    r.num("lifted_order_1w_2w", p1);
    r.num("lifted_order_2w_4w", p2);
    let smooth = smooth(model);
    let mut ok = true;
    for (id, (a, b), p) in [
        ("lifted_order_1w_2w", (errors[0], errors[1]), p1),
        ("lifted_order_2w_4w", (errors[1], errors[2]), p2),
    ] {
        let reached = order_reached(a, b, MIN_LIFTED_ORDER);
        ok &= reached == Some(true);
        // On nonsmooth f the order is only reported: the sub-criterion holds.
        r.criterion(
            id,
            !smooth || reached == Some(true),
            match (smooth, reached) {
                (_, None) => "lifted trajectory: an error is not finite".to_string(),
                (true, Some(holds)) => format!(
                    "lifted trajectory: observed order {} (smooth f)",
                    compared(p, "≥", MIN_LIFTED_ORDER, holds)
                ),
                (false, Some(_)) => format!(
                    "lifted trajectory: observed order {} (f has abs/sign: reported as measured)",
                    g(p)
                ),
            },
        );
    }
    r.details.push(format!(
        "lifted trajectory (average from the shifted start, lifted through the dither flow and \
         the first near-identity correction): max ‖q − q_lift‖∞ {} (ω), {} (2ω), {} (4ω); \
         observed orders {} and {}; {}",
        g(errors[0]),
        g(errors[1]),
        g(errors[2]),
        g(p1),
        g(p2),
        match (smooth, ok) {
            (true, true) => format!("≥ {MIN_LIFTED_ORDER} as required for smooth f"),
            (true, false) => format!("BELOW {MIN_LIFTED_ORDER}, required for smooth f"),
            (false, _) => "f has abs/sign: reported as measured".into(),
        }
    ));
    !smooth || ok
}

/// Fraction of the largest ripple of any coordinate below which a coordinate's ripple counts as
/// none (its relative difference is taken against this).
pub const RIPPLE_FLOOR: f64 = 1e-4;

/// Add the predicted ripple at the quadrature equilibrium `z_star` and the measured ripple of
/// the base run to check 4, with its sub-criterion `ripple` (which holds when it does not apply:
/// check 3 did not pass, or no equilibrium or run to compare). Returns the relative difference
/// per coordinate (empty when not predicted), for check 4's statement.
pub fn report_ripple(
    r: &mut CheckResult,
    model: &Model,
    trajectories: Option<Verdict>,
    run: Option<&Run>,
    z_star: Option<&[f64]>,
) -> Vec<(String, f64)> {
    let not_predicted = |r: &mut CheckResult, why: String| {
        r.details.push(format!("ripple: not predicted ({why})"));
        r.criterion(
            "ripple",
            true,
            format!("does not apply: not predicted ({why})"),
        );
        Vec::new()
    };
    let (Some(run), Some(z)) = (run, z_star) else {
        return not_predicted(
            r,
            "no quadrature equilibrium or no base run to compare with".into(),
        );
    };
    let predicted = match Lift::from_model(&run.model, DEFAULT_PHASES) {
        Ok(mut lift) => lift.predicted_ripple(z),
        Err(e) => return not_predicted(r, e.to_string()),
    };
    let measured = &run.metrics.ripple;
    let mut worst = 0.0f64;
    let mut parts = Vec::new();
    let mut per = Vec::new();
    // A coordinate the dither barely moves (a cyclic one driven by a constant torque: its
    // ripple is rounding) is measured against the largest ripple of any coordinate.
    let largest = predicted
        .iter()
        .chain(measured)
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    for (i, name) in model.coordinates.iter().enumerate() {
        let (p, m) = (predicted[i], measured[i]);
        let scale = p.abs().max(m.abs()).max(RIPPLE_FLOOR * largest);
        let rel = if scale > 0.0 {
            (p - m).abs() / scale
        } else {
            0.0
        };
        worst = worst.max(if rel.is_nan() { f64::INFINITY } else { rel });
        per.push((name.clone(), rel));
        r.num(&format!("predicted_ripple_{name}"), p);
        r.num(&format!("measured_ripple_{name}"), m);
        parts.push(format!(
            "{name}: predicted {}, measured {} (relative difference {})",
            g(p),
            g(m),
            g(rel)
        ));
    }
    r.num("ripple_rel_diff", worst);
    let applies = trajectories.map(|v| v == Verdict::Pass);
    let ok = worst <= RIPPLE_TOLERANCE;
    r.details.push(format!(
        "ripple over one period at the quadrature equilibrium (lifted: max − min of w_q/ω), \
         against the full loop's last period: {}; {}",
        parts.join("; "),
        match applies {
            Some(true) if ok => format!("within {RIPPLE_TOLERANCE} as required (check 3 passes)"),
            Some(true) => format!("NOT within {RIPPLE_TOLERANCE}, required since check 3 passes"),
            Some(false) => "check 3 fails on this model: reported as measured".into(),
            None => "check 3 did not run: reported as measured".into(),
        }
    ));
    r.criterion(
        "ripple",
        applies != Some(true) || ok,
        match applies {
            Some(true) => format!(
                "predicted vs measured ripple: relative difference {} (check 3 passes)",
                compared(worst, "≤", RIPPLE_TOLERANCE, ok)
            ),
            _ => format!(
                "does not apply (check 3 does not pass): relative difference {} reported as \
                 measured",
                g(worst)
            ),
        },
    );
    per
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;
    use crate::{verify, Settings};

    fn run(stem: &str) -> Vec<CheckResult> {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../models/{stem}.toml"));
        let v = verify(&path, &Settings::default()).unwrap();
        v.results.into_iter().map(|(r, _)| r).collect()
    }

    fn number(results: &[CheckResult], id: &str, name: &str) -> f64 {
        let r = results.iter().find(|r| r.id == id).unwrap();
        r.number(name).unwrap_or_else(|| panic!("{id}: no {name}"))
    }

    /// mass_spring: second order for the lift, the ripple within 10%, both checks pass.
    #[test]
    fn mass_spring_lifts_at_second_order_and_predicts_its_ripple() {
        let r = run("mass_spring");
        for name in ["lifted_order_1w_2w", "lifted_order_2w_4w"] {
            let p = number(&r, "trajectories", name);
            assert!((1.8..=2.6).contains(&p), "{name} = {p}");
        }
        let d = number(&r, "equilibrium", "ripple_rel_diff");
        assert!(d <= RIPPLE_TOLERANCE, "{d}");
        // Predicted 2|A|/ω = 0.012; measured 0.0121 (relative 1.1%). The relative difference
        // is |predicted − measured| over the larger, from the two numbers as reported.
        // cargo-mutants: `scale > 0` → `<` in report_ripple reported 0.
        let p = number(&r, "equilibrium", "predicted_ripple_x");
        let m = number(&r, "equilibrium", "measured_ripple_x");
        assert!((p - 0.012).abs() < 1e-9, "{p}");
        assert!((m - 0.0121).abs() <= 0.0002, "{m}");
        assert!(
            (d - (p - m).abs() / p.max(m)).abs() <= 1e-12,
            "{d} from {p}, {m}"
        );
        assert!(r.iter().all(|c| c.verdict == Verdict::Pass));
        // Both orders pass, so check 3 adds no note (its notes explain a failure).
        // cargo-mutants: `closed_ok && !lifted_ok` → `||` said the lift fell short.
        let t = r.iter().find(|c| c.id == "trajectories").unwrap();
        assert_eq!(t.note, None);
    }

    /// An infinite error (a run or lift that failed) makes the order at that doubling fail on a
    /// smooth model, though log₂(∞/e) = ∞ would clear any bound, and says why.
    /// cargo-mutants: `a.is_finite() && b.is_finite()` → `||` passed it.
    #[test]
    fn an_infinite_lifted_error_fails_its_order() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/mass_spring.toml");
        let model = Model::load(path).unwrap();
        let mut r = CheckResult::new(3, "trajectories", "lifted");
        let ok = report_lifted(&mut r, &model, &[f64::INFINITY, 1e-3, 2.5e-4]);
        assert!(!ok);
        let first = r.criterion_named("lifted_order_1w_2w").unwrap();
        assert!(!first.holds, "{}", first.text);
        assert!(
            first.text.contains("an error is not finite"),
            "{}",
            first.text
        );
        let second = r.criterion_named("lifted_order_2w_4w").unwrap();
        assert!(second.holds, "{}", second.text);
    }

    /// The cubic pendulum is pre-asymptotic from ω to 2ω (pinned both sides) and so fails
    /// check 3; check 4 then reports its ripple without judging it.
    #[test]
    fn cubic_pendulum_is_pre_asymptotic_from_omega_to_2_omega() {
        let r = run("inverted_pendulum_cubic");
        let p = number(&r, "trajectories", "lifted_order_1w_2w");
        assert!((1.4..=1.75).contains(&p), "{p}");
        let t = r.iter().find(|c| c.id == "trajectories").unwrap();
        assert_eq!(t.verdict, Verdict::Fail);
        // The closed form converges (orders 0.99, 1.02) and the lift does not: the note says so.
        let note = t.note.as_deref().unwrap_or_default();
        assert!(
            note.starts_with("The closed form converges at first order, but the lifted"),
            "{note}"
        );
        let e = r.iter().find(|c| c.id == "equilibrium").unwrap();
        assert!(e.details.iter().any(|d| d.contains("reported as measured")));
    }

    #[test]
    fn smoothness_is_read_from_f_and_j() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
        let load = |stem: &str| Model::load(path.join(format!("../models/{stem}.toml"))).unwrap();
        assert!(smooth(&load("mass_spring")));
        assert!(smooth(&load("compare_pendulum")));
        assert!(!smooth(&load("flapper")));
    }
}
