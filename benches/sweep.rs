//! Benchmark: issue 11's sweep target, "1,000 mass_spring cases of `vocesc sweep` at scipy
//! DOP853 rtol 1e-10 accuracy in ≤ 3 s wall on 2 cores".
//!
//! The model is models/mass_spring.toml with `integrator = "dop853"`, rtol 1e-10, atol 1e-12
//! (the accuracy `bench/scipy_compare.py` matches scipy's DOP853 at); the sweep varies k
//! (2…10, log, 40 values) and the dither amplitude a (0.2…0.4, 25 values) at the model's ω = 50,
//! 25 s each. Printed, all measured in this run:
//!
//! - the baseline: each of the 1,000 cases' closed loops integrated by DOP853 straight to t_end
//!   (no sampling, no metrics, no averaged system, no files) on a 2-thread pool;
//! - `vocesc sweep --jobs 2` of the same 1,000 cases (the release binary, as a user runs it):
//!   wall and CPU time, the ratio to the 3 s target and to the baseline;
//! - where a case's time goes, one thread, best of a few: the case's model file edited and
//!   parsed, the full loop bare and sampled on the output + metric grid, the averaged system
//!   sampled, `simulate` (both at once, metrics) and the whole case (its CSV row).
//!
//! CPU time is read from /proc/self/stat (utime + stime of this process, cutime + cstime of
//! waited-for children, in USER_HZ = 100 ticks/s), so it is exact to 10 ms and Linux only.
//! The machine may be loaded by other work: the CPU time says what the sweep itself costs.
//! Run with `cargo bench --bench sweep` (scripts/bench).

use std::path::Path;
use std::time::Instant;

#[path = "common/mod.rs"]
mod common;
use common::{best, cpu_seconds};

use rayon::prelude::*;
use vocesc::sweep::Sweep;
use vocesc_core::average::{Autonomous, QuadratureAverage};
use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, Options};
use vocesc_core::simulate::{metric_times, output_times, run_sampled};

/// The target of issue 11: seconds of wall time for the 1,000 cases on 2 cores.
const TARGET_SECONDS: f64 = 3.0;
/// Cores of the target.
const CORES: usize = 2;
const VARY: [&str; 2] = ["k=2:10:log:40", "a=0.2:0.4:lin:25"];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = std::env::temp_dir().join(format!("vocesc-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch folder");
    let text = std::fs::read_to_string(root.join("models/mass_spring.toml"))
        .expect("models/mass_spring.toml");
    let edited = text.replace(
        "integrator = \"rk4\"",
        "integrator = \"dop853\"\nrtol = 1e-10\natol = 1e-12",
    );
    assert_ne!(edited, text, "mass_spring.toml names its integrator");
    let model_file = scratch.join("mass_spring.toml");
    std::fs::write(&model_file, &edited).expect("the bench's model file");
    let vary: Vec<String> = VARY.iter().map(|s| s.to_string()).collect();
    let sweep = Sweep::new(&model_file, &vary, None, None).unwrap_or_else(|e| panic!("{e}"));
    let cases = sweep.cases();
    println!(
        "sweep of mass_spring (DOP853 rtol 1e-10, atol 1e-12, 25 s): --vary {} --vary {}: {cases} cases",
        VARY[0], VARY[1]
    );

    // Baseline: every case's closed loop straight to t_end, on CORES threads.
    let setups: Vec<_> = (0..cases)
        .map(|c| {
            sweep
                .case_setup(c)
                .unwrap_or_else(|e| panic!("case {c}: {e}"))
        })
        .collect();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(CORES)
        .build()
        .expect("a thread pool");
    let bare = |m: &vocesc_core::Model, o: &vocesc_core::RunOptions| {
        let mut sys = ClosedLoop::new(m).expect("the case compiles");
        integrate(
            &mut sys,
            0.0,
            &m.initial_state(),
            &[o.t_end],
            &o.integrator_options(),
        )
        .expect("the case integrates")
        .1
        .steps
    };
    let (cpu0, _) = cpu_seconds();
    let start = Instant::now();
    let steps: u64 = pool.install(|| setups.par_iter().map(|(m, o)| bare(m, o)).sum());
    let base_wall = start.elapsed().as_secs_f64();
    let base_cpu = cpu_seconds().0 - cpu0;
    println!(
        "  baseline, {cases} x DOP853 to t_end only ({CORES} threads): {base_wall:6.2} s wall, {base_cpu:6.2} s CPU ({:.0} steps per case)",
        steps as f64 / cases as f64
    );

    // The sweep, as a user runs it.
    let out = scratch.join("sweep");
    let (_, child0) = cpu_seconds();
    let start = Instant::now();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .arg("sweep")
        .arg(&model_file)
        .args([
            "--vary", VARY[0], "--vary", VARY[1], "--jobs", "2", "--quiet", "--out",
        ])
        .arg(&out)
        .status()
        .expect("vocesc runs");
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds().1 - child0;
    assert!(status.success(), "vocesc sweep failed: {status}");
    let rows = std::fs::read_to_string(out.join("sweep.csv"))
        .map(|t| t.lines().count() - 1)
        .unwrap_or(0);
    assert_eq!(rows, cases, "rows of sweep.csv");
    println!(
        "  vocesc sweep --jobs {CORES}: {wall:6.2} s wall, {cpu:6.2} s CPU; target {TARGET_SECONDS} s wall: {:.2}x of it (CPU/{CORES}: {:.2}x); {:.1}x the baseline's CPU",
        wall / TARGET_SECONDS,
        cpu / CORES as f64 / TARGET_SECONDS,
        cpu / base_cpu
    );

    // Where one case's time goes (case 0 … on one thread).
    let (m, o) = &setups[cases / 2];
    let x0 = m.initial_state();
    let out_t = output_times(o.t_end, o.samples);
    let fine_t = metric_times(o.t_end, o.period());
    let repeats = 10;
    let t_setup = best(repeats, || sweep.case_setup(cases / 2).is_ok());
    let t_bare = best(repeats, || bare(m, o));
    let t_full = best(repeats, || {
        let mut sys = ClosedLoop::new(m).expect("compiles");
        run_sampled(&mut sys, &x0, &out_t, &fine_t, &o.integrator_options())
            .sampled()
            .stats
    });
    let averaged_opts = {
        // As simulate's averaged_options (floor budget).
        let mut a = Options::dp5(1e-10, 1e-12).with_max_steps(100_000);
        a.bound = o.bound;
        a
    };
    let t_avg = best(repeats, || {
        let mut avg = QuadratureAverage::new(m, o.average_nodes).expect("averages");
        run_sampled(
            &mut Autonomous(&mut avg),
            &x0,
            &out_t,
            &fine_t,
            &averaged_opts,
        )
        .sampled()
        .stats
    });
    let t_sim = best(repeats, || vocesc_core::simulate(m, o).is_ok());
    let t_case = best(repeats, || sweep.run_case(cases / 2).line.len());
    let ms = |t: f64| t * 1e3;
    println!(
        "  one case (case {}, one thread, best of {repeats}; {} output + {} metric samples):",
        cases / 2,
        out_t.len(),
        fine_t.len()
    );
    for (what, t) in [
        ("model file edited and parsed", t_setup),
        ("closed loop, DOP853 to t_end only", t_bare),
        ("closed loop, sampled on both grids", t_full),
        ("averaged system (DP5), sampled", t_avg),
        ("simulate (both at once, metrics)", t_sim),
        ("the whole case (its CSV row)", t_case),
    ] {
        println!("    {what:38}: {:8.3} ms", ms(t));
    }
    println!(
        "    {cases} cases at that rate on {CORES} cores: {:.2} s",
        t_case * cases as f64 / CORES as f64
    );
    std::fs::remove_dir_all(&scratch).ok();
}
