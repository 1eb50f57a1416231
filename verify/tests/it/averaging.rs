//! The averaging theory of issue 9 against its predictions: the exact average of a Coulomb
//! friction + drag plant against its arcs written out by hand, and higher-order averaging's
//! convergence orders (first-order lift O(1/ω²), second-order lift O(1/ω³)) against the loop.

use verify::{verify, Settings};

use crate::model_path;

fn numbers(stem: &str, check: &str) -> Vec<(String, f64)> {
    let v = verify(&model_path(stem), &Settings::default()).unwrap();
    let (r, _) = v
        .results
        .iter()
        .find(|(r, _)| r.id == check)
        .unwrap_or_else(|| panic!("{stem}: no check {check}"));
    r.numbers.clone()
}

fn get(numbers: &[(String, f64)], name: &str) -> f64 {
    numbers
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, v)| *v)
        .unwrap_or_else(|| panic!("no number {name} in {numbers:?}"))
}

/// Near-identity averaging predicts that lifting the first-order average through u₁ leaves an
/// O(1/ω²) error and that adding u₂ and the O(1/ω²) field g₃ leaves O(1/ω³): observed orders
/// 2 and 3 over ω, 2ω, 4ω on the smooth models (within the pre-asymptotic spread measured:
/// 1.98–2.03 and 2.94–3.41).
#[test]
fn higher_order_lifts_converge_at_orders_two_and_three() {
    for stem in ["mass_spring", "inverted_pendulum", "compare_pendulum"] {
        let n = numbers(stem, "higher_order");
        assert_eq!(get(&n, "g2_vanishes"), 1.0, "{stem}: g2 must vanish");
        for key in ["lift1_order_1w_2w", "lift1_order_2w_4w"] {
            let o = get(&n, key);
            assert!((o - 2.0).abs() <= 0.15, "{stem} {key} = {o}, predicted 2");
        }
        for key in ["lift2_order_1w_2w", "lift2_order_2w_4w"] {
            let o = get(&n, key);
            assert!((o - 3.1).abs() <= 0.4, "{stem} {key} = {o}, predicted 3");
        }
    }
}

/// Check 2 on the friction + drag plant: verify's exact average and core's kink-split quadrature
/// agree to rounding, while the paper's Taylor form (derived with d sign = 0) is off by O(1).
#[test]
fn friction_and_drag_exact_average_passes_check_2() {
    let n = numbers("friction_drag", "closed_form");
    let exact = get(&n, "max_rel_diff");
    assert!(exact <= 1e-12, "exact vs quadrature: {exact}");
    let taylor = get(&n, "taylor_max_rel_diff");
    // Measured 30.45 (at x_dot: -0.494 vs 0.0168); pinned to ±10%.
    assert!(
        (27.4..33.5).contains(&taylor),
        "Taylor vs quadrature: {taylor}"
    );
    for stem in ["flapper", "flapper_authors"] {
        let n = numbers(stem, "closed_form");
        let exact = get(&n, "max_rel_diff");
        assert!(exact <= 1e-11, "{stem}: exact vs quadrature: {exact}");
    }
}
