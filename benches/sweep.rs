//! Benchmark: issue 31's sweep target, "1,000 mass_spring cases of `vocesc sweep` in ≤ 3 s wall
//! on 2 vCPUs at the accuracy of the file's RK4 or better".
//!
//! The sweep varies k (2…10, log, 40 values) and the dither amplitude a (0.2…0.4, 25 values) of
//! models/mass_spring.toml at its ω = 50, 25 s each. Printed, all measured in this run:
//!
//! - accuracy, on 5 cases (the grid's corners and its middle): the largest |x − x_ref| over the
//!   2,501 output samples of the closed loop as `simulate` computes it (x alone, as issue 31's
//!   table, and the whole state x, ẋ, û), against RK4 at T/8192 (about 1.5e-5 s, 6,200 steps
//!   per second; its own error estimated by comparing it with RK4 at T/4096), for the model
//!   file's RK4 (h ≤ 1e-4 s) and DOP853 at the tolerances in [`TOLERANCES`]. The loosest
//!   tolerance whose error in x is at most the file's RK4's on all 5 cases is the one the sweep
//!   runs with (the file's RK4, 250,073 steps, is 1.5e-12 … 7.4e-12 from the reference in x);
//! - the baseline: each of the 1,000 cases' closed loops integrated by DOP853 at that tolerance
//!   straight to t_end (no sampling, no metrics, no averaged system, no files) on a 2-thread
//!   pool;
//! - `vocesc sweep --jobs 2 --integrator dop853 --rtol R --atol A` (the release binary, as a user
//!   runs it): wall and CPU time, the ratio to the 3 s target and to the baseline, and the same
//!   sweep with the model file's own RK4 (what a user got before sweep took the flags);
//! - where a case's time goes, one thread, best of a few: the case's model file edited and
//!   parsed, the full loop bare and sampled on the output + metric grid, the averaged system
//!   sampled, `simulate` (both at once, metrics) and the whole case (its CSV row).
//!
//! CPU time is read from /proc/self/stat (utime + stime of this process, cutime + cstime of
//! waited-for children, in USER_HZ = 100 ticks/s), so it is exact to 10 ms and Linux only.
//! The machine may be loaded by other work: the CPU time says what the sweep itself costs, and
//! CPU/2 is the wall time on 2 otherwise idle cores. `VOCESC_BENCH_SKIP_RK4=1` skips the sweep
//! with the file's RK4 (about 20 CPU-s). Run with `cargo bench --bench sweep` (scripts/bench).

use std::path::Path;
use std::time::Instant;

#[path = "common/mod.rs"]
mod common;
use common::{best, cpu_seconds};

use rayon::prelude::*;
use vocesc::sweep::Sweep;
use vocesc_core::average::{Autonomous, QuadratureAverage};
use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, Options, Trajectory};
use vocesc_core::model::IntegratorChoice;
use vocesc_core::simulate::{metric_times, output_times, run_sampled};
use vocesc_core::{Model, RunOptions};

/// The target of issue 31: seconds of wall time for the 1,000 cases on 2 cores.
const TARGET_SECONDS: f64 = 3.0;
/// DOP853 tolerances (rtol, atol) tried against the file's RK4, loosest first.
const TOLERANCES: [(f64, f64); 5] = [
    (1e-10, 1e-12),
    (1e-11, 1e-13),
    (3e-12, 3e-14),
    (1e-12, 1e-14),
    (3e-13, 3e-15),
];
/// Steps per dither period of the RK4 reference (and half of them for its own error).
const REFERENCE_STEPS: u64 = 8192;
/// Cores of the target.
const CORES: usize = 2;
const VARY: [&str; 2] = ["k=2:10:log:40", "a=0.2:0.4:lin:25"];

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = std::env::temp_dir().join(format!("vocesc-bench-sweep-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch folder");
    let model_file = root.join("models/mass_spring.toml");
    let vary: Vec<String> = VARY.iter().map(|s| s.to_string()).collect();
    let file_sweep = Sweep::new(&model_file, &vary, None, None).unwrap_or_else(|e| panic!("{e}"));
    let cases = file_sweep.cases();
    println!(
        "sweep of mass_spring (25 s): --vary {} --vary {}: {cases} cases",
        VARY[0], VARY[1]
    );

    // Accuracy on 5 cases: corners and middle of the k × a grid.
    let checked = [0, 24, cases / 2 + 12, cases - 25, cases - 1];
    let mut rk4_errors = Vec::new();
    let mut dop_errors = vec![Vec::new(); TOLERANCES.len()];
    println!(
        "  accuracy: largest |x - x_ref| (and over the whole state) on the 2501 output samples, \
         against RK4 at T/{REFERENCE_STEPS}:"
    );
    for &c in &checked {
        let (m, o) = file_sweep
            .case_setup(c)
            .unwrap_or_else(|e| panic!("case {c}: {e}"));
        let out_t = output_times(o.t_end, o.samples);
        let reference = |steps: u64| {
            let mut sys = ClosedLoop::new(&m).expect("the case compiles");
            let mut opts = Options::rk4(o.period() / steps as f64);
            opts.bound = o.bound;
            integrate(&mut sys, 0.0, &m.initial_state(), &out_t, &opts)
                .expect("the reference integrates")
                .0
        };
        let fine = reference(REFERENCE_STEPS);
        let own = max_error(&reference(REFERENCE_STEPS / 2), &fine);
        let error_of = |integrator: IntegratorChoice| {
            let mut o = o.clone();
            o.integrator = integrator;
            let run = vocesc_core::simulate(&m, &o).unwrap_or_else(|e| panic!("case {c}: {e}"));
            (max_error(&run.full.output, &fine), run.full.stats.steps)
        };
        let (rk4, rk4_steps) = error_of(o.integrator);
        let v = file_sweep.values(c);
        print!(
            "    case {c:4} (k = {:.3}, a = {:.3}; reference's own error about {:.1e}): file's RK4 {:.1e} ({:.1e}, {rk4_steps} steps)",
            v[0], v[1], own.1 / 15.0, rk4.0, rk4.1
        );
        rk4_errors.push(rk4);
        for (i, &(rtol, atol)) in TOLERANCES.iter().enumerate() {
            let (e, steps) = error_of(IntegratorChoice::Dop853 { rtol, atol });
            print!("; DOP853 {rtol:.0e} {:.1e} ({:.1e}, {steps})", e.0, e.1);
            dop_errors[i].push(e);
        }
        println!();
    }
    // The loosest tolerance at most as far from the reference in x as the file's RK4 on every
    // case (issue 31's measure; the whole state's error is printed beside it).
    let matching = (0..TOLERANCES.len()).find(|&i| {
        dop_errors[i]
            .iter()
            .zip(&rk4_errors)
            .all(|(d, r)| d.0 <= r.0)
    });
    let chosen = matching.unwrap_or(TOLERANCES.len() - 1);
    let (rtol, atol) = TOLERANCES[chosen];
    let worst = |e: &[(f64, f64)]| {
        e.iter()
            .fold((0.0f64, 0.0f64), |m, v| (m.0.max(v.0), m.1.max(v.1)))
    };
    let (wr, wd) = (worst(&rk4_errors), worst(&dop_errors[chosen]));
    println!(
        "  the sweep runs DOP853 at rtol {rtol:e}, atol {atol:e} ({}): largest error over the 5 cases {:.1e} in x ({:.1e} in the state), the file's RK4 {:.1e} ({:.1e})",
        if matching.is_some() {
            "the loosest tried that is as accurate in x as the file's RK4 on all 5"
        } else {
            "NONE tried is as accurate in x as the file's RK4 on all 5: the tightest"
        },
        wd.0,
        wd.1,
        wr.0,
        wr.1
    );
    let dop = IntegratorChoice::Dop853 { rtol, atol };
    let sweep = Sweep::new(&model_file, &vary, None, None)
        .unwrap_or_else(|e| panic!("{e}"))
        .with_integrator(dop);
    let flags = vec![
        "--integrator".to_string(),
        "dop853".into(),
        "--rtol".into(),
        format!("{rtol:e}"),
        "--atol".into(),
        format!("{atol:e}"),
    ];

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
    let bare = |m: &Model, o: &RunOptions| {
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
        "  baseline, {cases} x DOP853 (the sweep's tolerance) to t_end only ({CORES} threads): {base_wall:6.2} s wall, {base_cpu:6.2} s CPU ({:.0} steps per case)",
        steps as f64 / cases as f64
    );

    // The sweep, as a user runs it.
    let (wall, cpu) = user_sweep(&model_file, &flags, &scratch.join("sweep"), cases);
    println!(
        "  vocesc sweep --jobs {CORES} {}: {wall:6.2} s wall, {cpu:6.2} s CPU; target {TARGET_SECONDS} s wall: {:.2}x of it (CPU/{CORES}: {:.2}x); {:.1}x the baseline's CPU",
        flags.join(" "),
        wall / TARGET_SECONDS,
        cpu / CORES as f64 / TARGET_SECONDS,
        cpu / base_cpu
    );
    if std::env::var_os("VOCESC_BENCH_SKIP_RK4").is_none() {
        let (rk_wall, rk_cpu) = user_sweep(&model_file, &[], &scratch.join("sweep_rk4"), cases);
        println!(
            "  vocesc sweep --jobs {CORES} with the file's RK4: {rk_wall:6.2} s wall, {rk_cpu:6.2} s CPU: {:.1}x the CPU of the DOP853 sweep",
            rk_cpu / cpu
        );
    }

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
    // simulate's, with the floor of its step budget.
    let averaged_opts = vocesc_core::simulate::averaged_options(o.bound, 0);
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

/// Largest |a − b| over every sample, in x (the first component) and over the whole state.
fn max_error(a: &Trajectory, b: &Trajectory) -> (f64, f64) {
    assert_eq!(a.len(), b.len(), "the same samples");
    let (mut x, mut all) = (0.0f64, 0.0f64);
    for r in 0..a.len() {
        for (i, (p, q)) in a.row(r).iter().zip(b.row(r)).enumerate() {
            let d = (p - q).abs();
            all = all.max(d);
            if i == 0 {
                x = x.max(d);
            }
        }
    }
    (x, all)
}

/// `vocesc sweep` of the bench's cases with `flags` into `out`: (wall, CPU) seconds.
fn user_sweep(model_file: &Path, flags: &[String], out: &Path, cases: usize) -> (f64, f64) {
    let (_, child0) = cpu_seconds();
    let start = Instant::now();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .arg("sweep")
        .arg(model_file)
        .args([
            "--vary", VARY[0], "--vary", VARY[1], "--jobs", "2", "--quiet", "--out",
        ])
        .arg(out)
        .args(flags)
        .status()
        .expect("vocesc runs");
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds().1 - child0;
    assert!(status.success(), "vocesc sweep failed: {status}");
    let rows = std::fs::read_to_string(out.join("sweep.csv"))
        .map(|t| t.lines().count() - 1)
        .unwrap_or(0);
    assert_eq!(rows, cases, "rows of sweep.csv");
    (wall, cpu)
}
