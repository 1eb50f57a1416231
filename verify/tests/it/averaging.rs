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
        // Period means of q against z: the bare average from x(0) misses the O(1/ω) shift of
        // the start, so its error falls at first order (from 2ω on: compare_pendulum is
        // pre-asymptotic before, 1.65); from the transformed start the error is O(1/ω²), and
        // the O(1/ω²) correction shrinks it further. Measured: bare 0.93–1.05, first-order
        // 1.96–2.04, corrected 4.7–12× smaller than first-order. cargo-mutants: `mean − z` →
        // `mean / z` in the period-mean errors made them O(1) ratios.
        let means = |kind: &str| -> Vec<f64> {
            ["1w", "2w", "4w"]
                .iter()
                .map(|w| get(&n, &format!("mean_error_{kind}_{w}")))
                .collect()
        };
        let order = |e: &[f64], i: usize| (e[i] / e[i + 1]).log2();
        let (bare, first, corrected) = (means("bare"), means("first"), means("corrected"));
        let p = order(&bare, 1);
        assert!(
            (p - 1.0).abs() <= 0.15,
            "{stem}: bare means {bare:?}, order {p}"
        );
        for i in 0..2 {
            let p = order(&first, i);
            assert!(
                (p - 2.0).abs() <= 0.1,
                "{stem}: first-order means {first:?}, order {p}"
            );
        }
        for (c, f) in corrected.iter().zip(&first) {
            assert!(
                *c < 0.5 * f,
                "{stem}: corrected means {corrected:?} vs {first:?}"
            );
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
