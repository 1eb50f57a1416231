//! One `simulate` run of a model (the full loop with its output and metric samples, the
//! averaged system beside it, and the metrics), repeated; prints the best wall times of the
//! whole run, of the full loop and of the averaged system, as one JSON line. For issue 31's
//! averaged-run target (averaged ≤ 0.3× the full loop) and for profiling.
//!
//! Usage: `cargo run --release --example single_run -- MODEL.toml [rk4 N | dp5 RTOL ATOL |
//! dop853 RTOL ATOL] [REPEATS]`

use std::time::Instant;

use vocesc_core::model::IntegratorChoice;
use vocesc_core::{simulate, Model, RunOptions};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: single_run MODEL.toml [rk4 N | dp5 RTOL ATOL | dop853 RTOL ATOL] [REPEATS]";
    let model = Model::load(args.first().ok_or_else(|| anyhow::anyhow!(usage))?)?;
    let mut run = RunOptions::from_model(&model);
    let arg = |i: usize| -> anyhow::Result<f64> {
        Ok(args.get(i).ok_or_else(|| anyhow::anyhow!(usage))?.parse()?)
    };
    let rest = match args.get(1).map(String::as_str) {
        Some("rk4") => {
            run.integrator = IntegratorChoice::Rk4 {
                steps_per_period: Some(arg(2)? as u64),
            };
            3
        }
        Some("dp5") => {
            run.integrator = IntegratorChoice::Dp5 {
                rtol: arg(2)?,
                atol: arg(3)?,
            };
            4
        }
        Some("dop853") => {
            run.integrator = IntegratorChoice::Dop853 {
                rtol: arg(2)?,
                atol: arg(3)?,
            };
            4
        }
        _ => 1,
    };
    let repeats = args.get(rest).map_or(Ok(10), |s| s.parse::<usize>())?;
    let (mut whole, mut full, mut averaged) = (f64::INFINITY, f64::INFINITY, f64::INFINITY);
    let mut steps = (0, 0);
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        let r = simulate(&model, &run).map_err(|e| anyhow::anyhow!("{e}"))?;
        whole = whole.min(start.elapsed().as_secs_f64());
        full = full.min(r.full.seconds);
        averaged = averaged.min(r.averaged.seconds);
        steps = (r.full.stats.steps, r.averaged.stats.steps);
    }
    println!(
        "{}",
        serde_json::json!({"seconds": whole, "full_seconds": full, "averaged_seconds": averaged,
                           "averaged_over_full": averaged / full, "full_steps": steps.0,
                           "averaged_steps": steps.1})
    );
    Ok(())
}
