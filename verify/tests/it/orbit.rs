//! Check 7 (periodic orbit): the exact orbit against averaging's predictions, on plants whose
//! answer is known by hand.

use verify::checks::{CheckResult, Verdict};
use verify::{verify, Settings};

use crate::model_path;

/// Check 7's result on a shipped model.
fn check_7(stem: &str) -> CheckResult {
    let v = verify(&model_path(stem), &Settings::default()).unwrap();
    v.results
        .into_iter()
        .map(|(r, _)| r)
        .find(|r| r.id == "periodic_orbit")
        .expect("check 7 ran")
}

fn number(r: &CheckResult, name: &str) -> f64 {
    r.number(name)
        .unwrap_or_else(|| panic!("check 7 reports no {name}: {:?}", r.numbers))
}

/// mass_spring, ẍ = −αx − βẋ + c₁û + a₁ω cos ωt, J = (x − 1)², α = 20, β = 2, a₁ = 0.3, ω = 50.
/// By hand: at the orbit x − 1 is the forced response a₁ω cos ωt/(α − ω² + iβω) (û's own ripple,
/// k·J·sin ωt of size k a₁²/ω², forces x in quadrature with it and changes its amplitude only at
/// O(1/ω⁶)), so its ripple is 2a₁ω/|α − ω² + iβω| and the relative error of 2a₁/ω is
/// ω²/√((α − ω²)² + β²ω²) − 1 = (α − β²/2)/ω² + O(1/ω⁴): 7.246e-3, 1.803e-3, 4.502e-4 at ω, 2ω,
/// 4ω, observed orders 2.0069 and 2.0017 (not 1: the 1/ω² correction of the amplitude is all
/// there is), and the ripple itself falls at order 1.0078, 1.0019. The mean: the linear plant
/// with J quadratic about x* = 1 has x − 1 odd in the half-period shift, so mean x = 1 and mean
/// û = α/c₁ = 20/3 exactly: the mean offset is at the orbit's accuracy and has no order. The
/// averaged linearization has the characteristic polynomial λ³ + βλ² + αλ + c₁k a₁ = 0, whose
/// slowest root is the predicted decay rate.
#[test]
fn mass_spring_orbit_converges_to_averaging_at_the_orders_derived_by_hand() {
    let r = check_7("mass_spring");
    assert_eq!(r.verdict, Verdict::Pass, "{:?}", r.criteria);
    let (alpha, beta, a) = (20.0f64, 2.0f64, 0.3f64);
    let rel = |w: f64| w * w / ((alpha - w * w).powi(2) + beta * beta * w * w).sqrt() - 1.0;
    for (s, f) in [("1w", 1.0), ("2w", 2.0), ("4w", 4.0)] {
        let w = 50.0 * f;
        let want = rel(w);
        let got = number(&r, &format!("ripple_error_{s}"));
        assert!((got - want).abs() <= 1e-3 * want, "{s}: {got} vs {want}");
        let ripple = number(&r, &format!("ripple_x_{s}"));
        let want = 2.0 * a / w * (1.0 + rel(w));
        assert!(
            (ripple - want).abs() <= 1e-6 * want,
            "{s}: {ripple} vs {want}"
        );
        assert!((number(&r, &format!("mean_x_{s}")) - 1.0).abs() <= 1e-8);
        assert!((number(&r, &format!("mean_u_hat_{s}")) - 20.0 / 3.0).abs() <= 1e-7);
    }
    let o1 = (rel(50.0) / rel(100.0)).log2();
    let o2 = (rel(100.0) / rel(200.0)).log2();
    assert!((o1 - 2.0069).abs() < 1e-3 && (o2 - 2.0017).abs() < 1e-3);
    assert!((number(&r, "ripple_order_1w_2w") - o1).abs() <= 0.01);
    assert!((number(&r, "ripple_order_2w_4w") - o2).abs() <= 0.01);
    assert!((number(&r, "ripple_scaling_x_1w_2w") - 1.0078).abs() <= 0.001);
    assert!((number(&r, "ripple_scaling_x_2w_4w") - 1.0019).abs() <= 0.001);
    // The mean offset is at the orbit's accuracy: no order, said so.
    for id in ["mean_order_1w_2w", "mean_order_2w_4w"] {
        let c = r.criterion_named(id).unwrap();
        assert!(c.holds && c.text.contains("orbit's accuracy"), "{}", c.text);
        assert!(number(&r, id).is_nan(), "{id} is reported as measured");
    }
    let lambda = -number(&r, "predicted_decay_rate");
    let p = lambda.powi(3) + beta * lambda.powi(2) + alpha * lambda + 3.0 * 5.0 * a;
    assert!(p.abs() <= 1e-9, "{lambda}: {p}");
    // The Floquet rate tends to it: −ln max|μ|/T within 1% at ω, closer as ω grows.
    let e: Vec<f64> = ["1w", "2w", "4w"]
        .iter()
        .map(|s| number(&r, &format!("decay_error_{s}")))
        .collect();
    assert!(
        e[0] < 0.01 && e[1] < e[0] / 3.0 && e[2] < e[1] / 3.0,
        "{e:?}"
    );
    assert!(number(&r, "seconds") < 1.0);
}

/// friction_drag (Coulomb friction and quadratic drag): the paper's Taylor form linearizes to
/// an unstable equilibrium at x = 2 (check 4), but the loop's orbit there is stable, with the
/// Floquet rate of the exact average's linearization (0.2328 1/s) at every ω: check 7 fails on
/// stability and the decay rate, and says which average was right.
#[test]
fn friction_drag_orbit_is_stable_where_the_taylor_form_is_not() {
    let r = check_7("friction_drag");
    assert_eq!(r.verdict, Verdict::Fail);
    assert!(!r.undetermined);
    let failing: Vec<&str> = r
        .criteria
        .iter()
        .filter(|c| !c.holds)
        .map(|c| c.id)
        .collect();
    assert_eq!(
        failing,
        ["stability_agrees", "decay_order_1w_2w", "decay_order_2w_4w"]
    );
    let q = number(&r, "quadrature_decay_rate");
    for s in ["1w", "2w", "4w"] {
        let rate = number(&r, &format!("floquet_decay_rate_{s}"));
        assert!((rate - q).abs() <= 1e-3 * q, "{s}: {rate} vs {q}");
        assert!((number(&r, &format!("mean_x_{s}")) - 2.0).abs() <= 1e-6);
    }
}

/// The flapper: the closed form has no equilibrium, yet the loop has a stable relative periodic
/// orbit near z = 1 with the wing angle drifting: check 7 fails as averaging does.
#[test]
fn flapper_has_a_stable_relative_orbit_averaging_does_not_predict() {
    let r = check_7("flapper");
    assert_eq!(r.verdict, Verdict::Fail);
    assert!(!r.criterion_named("equilibrium_predicted").unwrap().holds);
    assert!(number(&r, "max_multiplier_1w") < 1.0);
    assert!((number(&r, "mean_z_1w") - 1.0).abs() < 0.05);
    assert!(number(&r, "drift_phi_1w") > 0.0);
}
