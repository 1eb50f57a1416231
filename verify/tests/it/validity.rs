//! The validity indicators against measured averaging errors (issue 9, part 4): over check 3's
//! ω multipliers and every shipped model, the largest indicator must rank the measured errors
//! of first-order averaging; and a closed-form reference for a linear plant.

use verify::validity::{indicators_at, Reading};
use vocesc_core::{simulate, Model, RunOptions};

use crate::model_path;

/// Every shipped model.
const MODELS: [&str; 9] = [
    "compare_mass_spring",
    "compare_mass_spring_cubic",
    "compare_pendulum",
    "flapper",
    "flapper_authors",
    "friction_drag",
    "inverted_pendulum",
    "inverted_pendulum_cubic",
    "mass_spring",
];

/// Check 3's ω multipliers.
const MULTIPLIERS: [f64; 3] = [1.0, 2.0, 4.0];

/// Spearman's ρ over all 27 cases, as measured (value, tolerance). A change of the indicators,
/// of core's runs or of the error measure that reorders the cases moves it.
const OVERALL_RHO: (f64, f64) = (0.83, 0.05);

/// The same over the 21 cases of the seven models other than the flappers, whose errors do not
/// fall with ω (below), as measured.
const WITHOUT_FLAPPERS_RHO: (f64, f64) = (0.90, 0.05);

/// Per model, Spearman's ρ over its three ω (three points: ±1 or ±0.5), as measured. The six
/// models whose averaging error falls as 1/ω are ranked exactly. compare_mass_spring's error
/// is not monotone in ω (0.21, 0.33, 0.12: resonance at ω = 3.2 ≈ √10), and both flappers'
/// errors grow with ω (4.5, 6.5, 7.7 and 2.8, 3.6, 4.0 ranges: their z error of ~10 m does not
/// shrink with ω, check 3's declared failure) while every indicator falls as 1/ω, as the test
/// requires — no such number can rank those three cases.
const PER_MODEL_RHO: [(&str, f64); 9] = [
    ("compare_mass_spring", 0.5),
    ("compare_mass_spring_cubic", 1.0),
    ("compare_pendulum", 1.0),
    ("flapper", -1.0),
    ("flapper_authors", -1.0),
    ("friction_drag", 1.0),
    ("inverted_pendulum", 1.0),
    ("inverted_pendulum_cubic", 1.0),
    ("mass_spring", 1.0),
];

/// max_t |q_i − q̄_i| / (range of the loop's q_i), worst coordinate: the error of core's exact
/// first-order average against the full loop — the run check 3 makes at ω·m (the model's own
/// horizon and integrator, core's `simulate`; its `quadrature_max_error_*` numbers are the
/// numerators) — relative to how far the loop itself travels in that coordinate. That makes it
/// unit free and comparable across models (the flapper's z in m and φ in rad), and ≈ 1 when
/// the average says nothing about where the loop goes.
fn measured(model: &Model, m: f64) -> f64 {
    let mut opts = RunOptions::from_model(model);
    opts.omega *= m;
    let run = simulate(model, &opts).unwrap_or_else(|e| panic!("{}: {e}", model.name));
    let (full, avg) = (&run.full.output, &run.averaged.output);
    (0..model.n())
        .map(|i| {
            let (mut lo, mut hi, mut err) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
            for k in 0..full.len() {
                let (a, b) = (full.row(k)[i], avg.row(k)[i]);
                lo = lo.min(a);
                hi = hi.max(a);
                err = err.max((a - b).abs());
            }
            err / (hi - lo)
        })
        .fold(0.0, f64::max)
}

/// Ranks 1..n, ties given their mean rank.
fn ranks(x: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..x.len()).collect();
    idx.sort_by(|&a, &b| x[a].total_cmp(&x[b]));
    let mut r = vec![0.0; x.len()];
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && x[idx[j + 1]] == x[idx[i]] {
            j += 1;
        }
        for &k in &idx[i..=j] {
            r[k] = (i + j) as f64 / 2.0 + 1.0;
        }
        i = j + 1;
    }
    r
}

/// Spearman's rank correlation (Pearson's on the ranks).
fn spearman(x: &[f64], y: &[f64]) -> f64 {
    let (rx, ry) = (ranks(x), ranks(y));
    let n = rx.len() as f64;
    let (mx, my) = (rx.iter().sum::<f64>() / n, ry.iter().sum::<f64>() / n);
    let cov: f64 = rx.iter().zip(&ry).map(|(a, b)| (a - mx) * (b - my)).sum();
    let vx: f64 = rx.iter().map(|a| (a - mx).powi(2)).sum();
    let vy: f64 = ry.iter().map(|b| (b - my).powi(2)).sum();
    cov / (vx * vy).sqrt()
}

#[test]
fn spearman_of_known_orders() {
    assert_eq!(spearman(&[1.0, 2.0, 3.0], &[10.0, 20.0, 30.0]), 1.0);
    assert_eq!(spearman(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]), -1.0);
    assert_eq!(ranks(&[5.0, 1.0, 5.0]), vec![2.5, 1.0, 2.5]);
}

#[test]
fn largest_indicator_ranks_the_measured_errors() {
    let mut all_ind = Vec::new();
    let mut all_err = Vec::new();
    let mut smooth = (Vec::new(), Vec::new());
    for stem in MODELS {
        let model = Model::load(model_path(stem)).unwrap();
        let omega = model.gains.omega.value;
        let mut ind = Vec::new();
        let mut err = Vec::new();
        for m in MULTIPLIERS {
            let v = indicators_at(&model, m * omega).unwrap();
            let e = measured(&model, m);
            println!(
                "{stem:>26} {m}ω: largest {:.4} ({}), error {e:.4}; {}",
                v.largest_value(),
                v.terms[v.largest].id,
                v.terms
                    .iter()
                    .map(|t| format!("{} {:.3}", t.id, t.value))
                    .collect::<Vec<_>>()
                    .join(", ")
            );
            // The reading against the error: a relative error of 10% or more is never read as
            // "holds" or "marginal", and "holds" means below 1%.
            if e >= 0.1 {
                assert!(
                    matches!(v.reading, Reading::DoesNotHold { .. }),
                    "{stem} {m}ω: {e}"
                );
            }
            if v.reading == Reading::Holds {
                assert!(e < 0.01, "{stem} {m}ω: reads 'holds' at error {e}");
            }
            ind.push(v.largest_value());
            err.push(e);
        }
        let rho = spearman(&ind, &err);
        println!("{stem:>26}: Spearman {rho:.3}");
        let want = PER_MODEL_RHO.iter().find(|(s, _)| *s == stem).unwrap().1;
        assert!(
            (rho - want).abs() < 1e-9,
            "{stem}: Spearman {rho}, measured {want}"
        );
        assert!(
            ind[0] > ind[1] && ind[1] > ind[2],
            "{stem}: the indicator must decrease strictly with ω: {ind:?}"
        );
        if !stem.starts_with("flapper") {
            smooth.0.extend(&ind);
            smooth.1.extend(&err);
        }
        all_ind.extend(ind);
        all_err.extend(err);
    }
    let rho = spearman(&all_ind, &all_err);
    println!(
        "all models: Spearman ρ = {rho:.4} over {} cases",
        all_ind.len()
    );
    let rho_rest = spearman(&smooth.0, &smooth.1);
    println!(
        "without the flappers: Spearman ρ = {rho_rest:.4} over {} cases",
        smooth.0.len()
    );
    let (want, tol) = WITHOUT_FLAPPERS_RHO;
    assert!(
        (rho_rest - want).abs() <= tol,
        "Spearman ρ without the flappers = {rho_rest}, measured {want} ± {tol}"
    );
    let (want, tol) = OVERALL_RHO;
    assert!(
        (rho - want).abs() <= tol,
        "Spearman ρ = {rho}, measured {want} ± {tol}"
    );
}

/// The indicators appear in the text report between the derivation and the checks, and in the
/// JSON report as `"validity"`.
#[test]
fn reports_show_the_indicators() {
    let v = verify::verify(&model_path("mass_spring"), &verify::Settings::default()).unwrap();
    let text = verify::report::text(&v);
    let block = text
        .find("validity of first-order averaging")
        .expect("validity block");
    let derivation = text.find("averaged system,").unwrap();
    let checks = text.find("  checks:").unwrap();
    assert!(derivation < block && block < checks, "{text}");
    assert!(
        text.contains("reading: marginal (largest: learning loop gain"),
        "{text}"
    );
    let json = verify::report::json(&v);
    assert_eq!(json["validity"]["largest"], "loop_gain");
    assert_eq!(json["validity"]["reading"], "marginal");
    assert_eq!(json["validity"]["terms"].as_array().unwrap().len(), 6);
    let lg = json["validity"]["largest_value"].as_f64().unwrap();
    // T·√(k·|c·∇J(q0)|) = (2π/50)·√(5·3·4).
    let want = std::f64::consts::TAU / 50.0 * 60f64.sqrt();
    assert!((lg - want).abs() < 1e-6 * want, "{lg} vs {want}");
}
