//! Integrate one of a few test problems with one of vocesc's adaptive methods and print the
//! samples, the work and the wall time as one JSON line. Used by `tests/oracles/test_dop853.py`,
//! which solves the same problems with scipy's DOP853 (the right-hand sides are restated there).
//!
//! Usage: `cargo run --release --example ode_problems -- PROBLEM (dop853 | dp5) RTOL ATOL SAMPLES`
//! with PROBLEM one of `decay` (y' = −0.7y, y(0) = 1, 10 s), `oscillator` (x'' = −x − 0.1x' +
//! cos 3t from (1, 0), 20 s), `kepler` (eccentricity 0.5 from pericentre, one orbit 2π) or
//! `vdp` (van der Pol, μ = 2, from (2, 0), 20 s). SAMPLES evenly spaced times on [0, t_end],
//! the last exactly t_end.

use std::time::Instant;

use vocesc_core::integrate::{integrate, FnSystem, OdeSystem, Options};

fn problem(name: &str) -> Option<(Box<dyn OdeSystem>, Vec<f64>, f64)> {
    let sys: Box<dyn OdeSystem> = match name {
        "decay" => Box::new(FnSystem::new(1, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = -0.7 * x[0];
        })),
        "oscillator" => Box::new(FnSystem::new(2, |t: f64, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = -x[0] - 0.1 * x[1] + (3.0 * t).cos();
        })),
        "kepler" => Box::new(FnSystem::new(4, |_t, x: &[f64], dx: &mut [f64]| {
            let r2 = x[0] * x[0] + x[1] * x[1];
            let r3 = r2 * r2.sqrt();
            dx[0] = x[2];
            dx[1] = x[3];
            dx[2] = -x[0] / r3;
            dx[3] = -x[1] / r3;
        })),
        "vdp" => Box::new(FnSystem::new(2, |_t, x: &[f64], dx: &mut [f64]| {
            dx[0] = x[1];
            dx[1] = 2.0 * (1.0 - x[0] * x[0]) * x[1] - x[0];
        })),
        _ => return None,
    };
    let e: f64 = 0.5;
    let (x0, t_end) = match name {
        "decay" => (vec![1.0], 10.0),
        "oscillator" => (vec![1.0, 0.0], 20.0),
        "kepler" => (
            vec![1.0 - e, 0.0, 0.0, ((1.0 + e) / (1.0 - e)).sqrt()],
            std::f64::consts::TAU,
        ),
        _ => (vec![2.0, 0.0], 20.0),
    };
    Some((sys, x0, t_end))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: ode_problems PROBLEM (dop853 | dp5) RTOL ATOL SAMPLES";
    let arg = |i: usize| args.get(i).ok_or_else(|| anyhow::anyhow!(usage));
    let (mut sys, x0, t_end) =
        problem(arg(0)?).ok_or_else(|| anyhow::anyhow!("unknown problem; {usage}"))?;
    let rtol: f64 = arg(2)?.parse()?;
    let atol: f64 = arg(3)?.parse()?;
    let samples: usize = arg(4)?.parse()?;
    let opts = match arg(1)?.as_str() {
        "dop853" => Options::dop853(rtol, atol),
        "dp5" => Options::dp5(rtol, atol),
        _ => anyhow::bail!(usage),
    };
    anyhow::ensure!(samples >= 2, "SAMPLES must be at least 2");
    let last = (samples - 1) as f64;
    let times: Vec<f64> = (0..samples)
        .map(|i| {
            if i + 1 == samples {
                t_end
            } else {
                t_end * i as f64 / last
            }
        })
        .collect();
    let start = Instant::now();
    let (traj, stats) = integrate(&mut sys, 0.0, &x0, &times, &opts)?;
    let seconds = start.elapsed().as_secs_f64();
    let rows: Vec<&[f64]> = traj.iter().map(|(_, x)| x).collect();
    println!(
        "{}",
        serde_json::json!({
            "t": traj.t, "x": rows, "steps": stats.steps, "rejected": stats.rejected,
            "rhs_evals": stats.rhs_evals, "seconds": seconds,
        })
    );
    Ok(())
}
