//! Peak memory of one long `simulate` run (mass_spring, RK4 at T/16), from /proc/self/status
//! VmHWM: `cargo run --release -p vocesc-core --example long_run_memory -- PERIODS [FINE_KEPT]`.
//! Memory should not grow with PERIODS once FINE_KEPT samples are kept.

use vocesc_core::model::{IntegratorChoice, Model};
use vocesc_core::simulate::{simulate, RunOptions};

fn peak_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1)?.parse().ok())
        })
        .unwrap_or(0)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let periods: f64 = args
        .next()
        .map_or(40_000.0, |a| a.parse().expect("PERIODS"));
    let model = Model::parse(
        include_str!("../../tests/fixtures/mass_spring.toml"),
        "mass_spring.toml",
        "mass_spring",
    )
    .expect("fixture");
    let mut options = RunOptions::from_model(&model);
    if let Some(k) = args.next() {
        options.fine_kept = k.parse().expect("FINE_KEPT");
    }
    options.t_end = periods * options.period();
    options.integrator = IntegratorChoice::Rk4 {
        steps_per_period: Some(16),
    };
    let start = std::time::Instant::now();
    let run = simulate(&model, &options).expect("run");
    println!(
        "periods {periods} t_end {:.1} s fine_kept {} kept {} final_error {:?} seconds {:.1} peak {} KiB",
        options.t_end,
        options.fine_kept,
        run.full.fine.len(),
        run.metrics.final_error,
        start.elapsed().as_secs_f64(),
        peak_kib()
    );
}
