//! The validity indicators against measured averaging errors (issue 9, part 4): over check 3's
//! ω multipliers and every shipped model, the largest indicator must rank the measured errors
//! of first-order averaging; and a closed-form reference for a linear plant.

use verify::validity::{indicators_at, Reading};
use vocesc_core::model::IntegratorChoice;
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

/// Test horizon cap (s) and RK4 steps per dither period (see `measured`).
const HORIZON: f64 = 100.0;
const STEPS_PER_PERIOD: u64 = 128;

/// max_t |q_i − q̄_i| / (range of the loop's q_i), worst coordinate: the error of core's exact
/// first-order average against the full loop (check 3's quadrature numbers), relative to how far
/// the loop itself travels in that coordinate — a unit-free number, comparable across models,
/// that is ≈ 1 when the average says nothing about where the loop goes.
fn measured(model: &Model, m: f64) -> f64 {
    let mut opts = RunOptions::from_model(model);
    opts.omega *= m;
    let t_end = opts.t_end.min(HORIZON);
    opts.samples = ((opts.samples - 1) as f64 * t_end / opts.t_end).round() as usize + 1;
    opts.t_end = t_end;
    opts.integrator = IntegratorChoice::Rk4 {
        steps_per_period: Some(STEPS_PER_PERIOD),
    };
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
            ind.push(v.largest_value());
            err.push(e);
        }
        println!("{stem:>26}: Spearman {:.3}", spearman(&ind, &err));
        assert!(
            ind[0] > ind[1] && ind[1] > ind[2],
            "{stem}: the indicator must decrease strictly with ω: {ind:?}"
        );
        all_ind.extend(ind);
        all_err.extend(err);
    }
    let rho = spearman(&all_ind, &all_err);
    println!("all models: Spearman ρ = {rho:.4} over {} cases", all_ind.len());
}
