//! Print core's phase mean ⟨f(q, q̇ + A sin θ)⟩ of a model file at given states, with its error
//! estimate, one JSON line per state. Used by `tests/oracles/test_zoo_averages.py`, which computes
//! the same means with mpmath's error-controlled quadrature.
//!
//! Usage: `cargo run --release -p vocesc-core --example phase_mean -- MODEL.toml` with one state
//! per line on stdin, `q_1 … q_n q̇_1 … q̇_n`; prints
//! `{"mean": [...], "error": e, "resolved": true, "rule": "adaptive" | "kinks" | "chebyshev"}`.

use std::io::BufRead;

use vocesc_core::average::{QuadratureAverage, DEFAULT_NODES};
use vocesc_core::Model;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: phase_mean MODEL.toml < states")?;
    let src = std::fs::read_to_string(&path)?;
    let model = Model::parse(&src, &path, "phase_mean")?;
    let n = model.n();
    let mut avg = QuadratureAverage::new(&model, DEFAULT_NODES)?;
    let rule = if avg.is_adaptive() {
        "adaptive"
    } else if avg.splits_at_kinks() {
        "kinks"
    } else {
        "chebyshev"
    };
    for line in std::io::stdin().lock().lines() {
        let line = line?;
        let x: Vec<f64> = line
            .split_whitespace()
            .map(str::parse)
            .collect::<Result<_, _>>()?;
        if x.len() != 2 * n {
            return Err(format!("expected {} numbers per line, got {}", 2 * n, x.len()).into());
        }
        let mut mean = vec![0.0; n];
        let est = avg.mean_f_with_error(&x[..n], &x[n..], &mut mean);
        let list = mean
            .iter()
            .map(|v| format!("{v:e}"))
            .collect::<Vec<_>>()
            .join(", ");
        let error = if est.error.is_finite() {
            format!("{:e}", est.error)
        } else {
            "null".into()
        };
        println!(
            "{{\"mean\": [{list}], \"error\": {error}, \"resolved\": {}, \"rule\": \"{rule}\"}}",
            est.resolved
        );
    }
    Ok(())
}
