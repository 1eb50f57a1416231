//! Integrate a model's closed loop to t_end with no intermediate output and print the final
//! state and the wall time as one JSON line. Used by `bench/scipy_compare.py`.
//!
//! Usage: `cargo run --release --example final_state -- MODEL.toml rk4 STEPS_PER_PERIOD`
//!    or: `cargo run --release --example final_state -- MODEL.toml (dp5 | dop853) RTOL ATOL`

use std::time::Instant;

use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, Options};
use vocesc_core::Model;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: final_state MODEL.toml (rk4 N | dp5 RTOL ATOL | dop853 RTOL ATOL)";
    let model = Model::load(args.first().ok_or_else(|| anyhow::anyhow!(usage))?)?;
    let period = model.period();
    let opts = match args.get(1).map(String::as_str) {
        Some("rk4") => {
            let n: f64 = args.get(2).ok_or_else(|| anyhow::anyhow!(usage))?.parse()?;
            Options::rk4(period / n)
        }
        Some(kind @ ("dp5" | "dop853")) => {
            let rtol: f64 = args.get(2).ok_or_else(|| anyhow::anyhow!(usage))?.parse()?;
            let atol: f64 = args.get(3).ok_or_else(|| anyhow::anyhow!(usage))?.parse()?;
            if kind == "dp5" {
                Options::dp5(rtol, atol)
            } else {
                Options::dop853(rtol, atol)
            }
        }
        _ => anyhow::bail!(usage),
    };
    let t_end = model.simulation.t_end;
    let mut best = f64::INFINITY;
    let mut last = (Vec::new(), 0, 0);
    // Best of 20: a run takes milliseconds, so single timings are dominated by noise.
    for _ in 0..20 {
        let mut sys = ClosedLoop::new(&model)?;
        let start = Instant::now();
        let (traj, stats) = integrate(&mut sys, 0.0, &model.initial_state(), &[t_end], &opts)?;
        best = best.min(start.elapsed().as_secs_f64());
        last = (traj.row(0).to_vec(), stats.rhs_evals, stats.steps);
    }
    println!(
        "{}",
        serde_json::json!({"t_end": t_end, "state": last.0, "seconds": best, "rhs_evals": last.1,
                           "steps": last.2})
    );
    Ok(())
}
