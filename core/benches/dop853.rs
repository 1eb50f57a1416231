//! Benchmark: the mass_spring closed loop (25 s, ω = 50) with DOP853 at rtol 1e-10, atol 1e-12
//! (scipy DOP853's accuracy in `bench/scipy_compare.py`) against RK4 at the model's step, both
//! through the model file: once to the final state only, and once sampled as `simulate` samples
//! a run (2501 output samples and the 128-per-period metric grid, through `run_sampled`), which
//! is what a sweep case costs. Prints best-of wall times and the ratios.
//! Run with `cargo bench -p vocesc-core --bench dop853`.

use std::time::Instant;

use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, Options};
use vocesc_core::simulate::{metric_times, output_times, run_sampled, RunOptions};
use vocesc_core::Model;

const REPEATS: usize = 15;

fn best<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = f();
    let mut best = f64::INFINITY;
    for _ in 0..REPEATS {
        let start = Instant::now();
        out = std::hint::black_box(f());
        best = best.min(start.elapsed().as_secs_f64());
    }
    (best, out)
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/mass_spring.toml");
    let model = Model::load(path).unwrap_or_else(|e| panic!("{e}"));
    let run = RunOptions::from_model(&model);
    let t_end = run.t_end;
    let x0 = model.initial_state();
    let rk4 = run.integrator_options();
    let mut dop = Options::dop853(1e-10, 1e-12);
    if let vocesc_core::integrate::Method::Dop853 { h_max, .. } = &mut dop.method {
        // As `RunOptions::integrator_options` caps adaptive steps.
        *h_max = run.period() / 8.0;
    }
    let out_t = output_times(t_end, run.samples);
    let fine_t = metric_times(t_end, run.period());

    let final_state = |opts: &Options| {
        let mut sys = ClosedLoop::new(&model).expect("the shipped model compiles");
        integrate(&mut sys, 0.0, &x0, &[t_end], opts)
            .expect("mass_spring integrates")
            .1
    };
    let sampled = |opts: &Options| {
        let mut sys = ClosedLoop::new(&model).expect("the shipped model compiles");
        run_sampled(&mut sys, &x0, &out_t, &fine_t, opts)
            .sampled()
            .stats
    };
    let (t_dop_end, s_dop_end) = best(|| final_state(&dop));
    let (t_rk4_end, s_rk4_end) = best(|| final_state(&rk4));
    let (t_dop_s, s_dop_s) = best(|| sampled(&dop));
    let (t_rk4_s, s_rk4_s) = best(|| sampled(&rk4));
    println!(
        "mass_spring closed loop to t = {t_end} s (best of {REPEATS}); sampled = {} output + {} metric samples",
        out_t.len(),
        fine_t.len()
    );
    let line = |what: &str, t: f64, s: vocesc_core::integrate::Stats| {
        println!(
            "  {what:38}: {:8.3} ms  ({} steps, {} RHS)",
            t * 1e3,
            s.steps,
            s.rhs_evals
        )
    };
    line("DOP853 rtol 1e-10, final state only", t_dop_end, s_dop_end);
    line(
        "RK4 at the model's h, final state only",
        t_rk4_end,
        s_rk4_end,
    );
    line("DOP853 rtol 1e-10, sampled", t_dop_s, s_dop_s);
    line("RK4 at the model's h, sampled", t_rk4_s, s_rk4_s);
    println!(
        "  ratio RK4/DOP853: final state {:.1}x, sampled {:.1}x; sampling costs DOP853 {:.1}x its bare run",
        t_rk4_end / t_dop_end,
        t_rk4_s / t_dop_s,
        t_dop_s / t_dop_end
    );
}
