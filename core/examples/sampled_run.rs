//! One model's closed loop sampled as `simulate` samples it (the output times and the
//! 128-per-period metric grid, through `run_sampled`), repeated; prints the best wall time and
//! the mean CPU time per run of this thread (from /proc/thread-self/schedstat, where there is
//! one: on a shared machine wall time measures the neighbours), the integrator's statistics and
//! the output samples as one JSON line. Used by
//! `bench/scipy_compare.py` (the error over every output sample) and for profiling
//! (`valgrind --tool=callgrind`).
//!
//! Usage: `cargo run --release --example sampled_run -- MODEL.toml (rk4 N | dp5 RTOL ATOL |
//! dop853 RTOL ATOL | hand-dop853 RTOL ATOL | averaged) [REPEATS]`. `averaged` runs the averaged
//! system as `simulate` does (DP5 at rtol 1e-10, atol 1e-12, the file's quadrature nodes);
//! `hand-dop853` runs mass_spring's closed loop with its right-hand side written out in Rust
//! instead of the model file's (no tape, no ESC glue): the floor that work on the model's side
//! can reach, for `bench/scipy_compare.py`.

use std::time::Instant;

use vocesc_core::average::{Autonomous, QuadratureAverage};
use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::OdeSystem;
use vocesc_core::model::IntegratorChoice;
use vocesc_core::simulate::{
    averaged_options, metric_times, output_times, run_sampled, RunOptions,
};
use vocesc_core::Model;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage =
        "usage: sampled_run MODEL.toml (rk4 N | dp5 RTOL ATOL | dop853 RTOL ATOL | hand-dop853 RTOL ATOL | averaged) [REPEATS]";
    let model = Model::load(args.first().ok_or_else(|| anyhow::anyhow!(usage))?)?;
    let mut run = RunOptions::from_model(&model);
    let arg = |i: usize| -> anyhow::Result<f64> {
        Ok(args.get(i).ok_or_else(|| anyhow::anyhow!(usage))?.parse()?)
    };
    let averaged = args.get(1).map(String::as_str) == Some("averaged");
    let hand = args.get(1).map(String::as_str) == Some("hand-dop853");
    if hand && model.name != "mass_spring" {
        anyhow::bail!(
            "hand-dop853 is mass_spring's right-hand side, not {}'s",
            model.name
        );
    }
    let rest = match args.get(1).map(String::as_str) {
        Some("averaged") => 2,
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
        Some("dop853" | "hand-dop853") => {
            run.integrator = IntegratorChoice::Dop853 {
                rtol: arg(2)?,
                atol: arg(3)?,
            };
            4
        }
        _ => anyhow::bail!(usage),
    };
    let repeats = args.get(rest).map_or(Ok(20), |s| s.parse::<usize>())?;
    let opts = if averaged {
        // simulate's, with the floor of its step budget.
        averaged_options(run.bound, 0)
    } else {
        run.integrator_options()
    };
    let out_t = output_times(run.t_end, run.samples);
    let fine_t = metric_times(run.t_end, run.period());
    let x0 = model.initial_state();
    let mut best = f64::INFINITY;
    let mut last = None;
    let repeats = repeats.max(1);
    let cpu0 = thread_cpu_seconds();
    for _ in 0..repeats {
        let start;
        let outcome = if hand {
            start = Instant::now();
            run_sampled(&mut HandLoop, &x0, &out_t, &fine_t, &opts)
        } else if averaged {
            let mut avg = QuadratureAverage::new(&model, run.average_nodes)?;
            start = Instant::now();
            run_sampled(&mut Autonomous(&mut avg), &x0, &out_t, &fine_t, &opts)
        } else {
            let mut sys = ClosedLoop::new(&model)?;
            start = Instant::now();
            run_sampled(&mut sys, &x0, &out_t, &fine_t, &opts)
        };
        best = best.min(start.elapsed().as_secs_f64());
        last = Some(outcome);
    }
    // The kernel updates this counter at ticks and switches, so only a total over many runs is
    // exact enough: the mean CPU time per run.
    let cpu = match (cpu0, thread_cpu_seconds()) {
        (Some(a), Some(b)) if b > a => Some((b - a) / repeats as f64),
        _ => None,
    };
    let outcome = last.ok_or_else(|| anyhow::anyhow!("no run"))?;
    if let Some(e) = outcome.error() {
        anyhow::bail!("{e}");
    }
    let s = outcome.sampled();
    let rows: Vec<&[f64]> = (0..s.output.len()).map(|i| s.output.row(i)).collect();
    println!(
        "{}",
        serde_json::json!({"seconds": best, "cpu_seconds": cpu,
                           "steps": s.stats.steps, "rhs_evals": s.stats.rhs_evals,
                           "t": s.output.t, "x": rows})
    );
    Ok(())
}

/// The mass_spring closed loop (paper eq. mass: m = 1, α = 20, β = 2, c = 3, a = 0.3, k = 5,
/// ω = 50, x_d = 1) written out by hand, with the dither as the model's law computes it.
struct HandLoop;

impl OdeSystem for HandLoop {
    fn dim(&self) -> usize {
        3
    }
    #[inline(always)]
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        let d = 50.0 * vocesc_core::trig::cos(50.0 * t);
        let e = x[0] - 1.0;
        dx[0] = x[1];
        dx[1] = -20.0 * x[0] - 2.0 * x[1] + 3.0 * x[2] + 0.3 * d;
        dx[2] = 5.0 * (e * e) * d;
    }
}

/// CPU time of this thread so far (s): the first field of /proc/thread-self/schedstat (ns).
fn thread_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}
