//! Benchmark: issue 31's map targets, "the flapper map over ×1/4…×256, 5 s, ≤ 60 s wall;
//! mass_spring's default map ≤ 5 s" (2 cores; issue 11 had asked for 120 s and 15 s).
//!
//! Printed, all measured in this run:
//!
//! - where one case's time goes (one thread, best of a few), for a mass_spring and a flapper
//!   case at ω ×64, k ×1, with the map's integrator: the closed loop as a hand-written RK4 loop
//!   (the map's step, no sampling), the same through `integrate` to t_end only, the loop sampled
//!   on the output + metric grid, the averaged system sampled, `simulate` (both at once, with
//!   the metric streams), the closed form and the lifted trajectory, and the whole case (its
//!   CSV row);
//! - the baseline: every case of the map's full loop as the hand-written RK4 loop at 128 steps
//!   per period (what the old default integrated), no sampling, on a 2-thread pool;
//! - the map itself, `vocesc map … --jobs 2` (the release binary, as a user runs it): wall and
//!   CPU time, the ratio to the target and to the baseline's CPU. mass_spring is mapped twice:
//!   as its model file's `[map]` section lays it out (ω ×1/4 … ×16, 16 × 17: the default
//!   command) and over the tool's own default ω ×1/4 … ×256 (16 × 16), for the record.
//!
//! `cargo bench --bench map` runs all of it; `cargo bench --bench map -- cases` only the
//! per-case breakdown; `-- mass_spring` or `-- flapper` one map and its baseline.
//! CPU time is read from /proc/self/stat (Linux only, 10 ms ticks); the machine may be loaded
//! by other work, so the CPU time says what the map itself costs.

use std::path::{Path, PathBuf};
use std::time::Instant;

#[path = "common/mod.rs"]
mod common;
use common::{best, cpu_seconds};

use rayon::prelude::*;
use vocesc::map::{case, Map, Settings};
use vocesc_core::average::{Autonomous, QuadratureAverage};
use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, OdeSystem, Options};
use vocesc_core::model::IntegratorChoice;
use vocesc_core::simulate::{metric_times, output_times, run_sampled};

/// Cores of the targets.
const CORES: usize = 2;

/// A map of the bench: its model, horizon, CLI flags and target (s wall).
struct Target {
    model: &'static str,
    t_end: Option<f64>,
    flags: &'static [&'static str],
    seconds: f64,
}

const TARGETS: [Target; 3] = [
    // The model file's own range (its `[map]`: ω ×1/4 … ×16, 16 × 17).
    Target {
        model: "mass_spring",
        t_end: None,
        flags: &[],
        seconds: 5.0,
    },
    // The tool's default range, which mass_spring's file narrows (for the record: the columns
    // ω ×16 … ×256 are nine tenths of the cost).
    Target {
        model: "mass_spring",
        t_end: None,
        flags: &["--omega-range", "0.25:256", "--points", "16x16"],
        seconds: 15.0,
    },
    Target {
        model: "flapper",
        t_end: Some(5.0),
        flags: &["--omega-range", "0.25:256", "--t-end", "5"],
        seconds: 60.0,
    },
];

/// Classical RK4 written out, `steps` steps of `h` from t = 0 (the baseline: no sampling, no
/// metrics, no divergence check).
fn hand_rk4(sys: &mut ClosedLoop, x0: &[f64], h: f64, steps: u64) -> f64 {
    let n = x0.len();
    let mut x = x0.to_vec();
    let (mut k1, mut k2, mut k3, mut k4, mut tmp) = (
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
        vec![0.0; n],
    );
    for i in 0..steps {
        let t = i as f64 * h;
        sys.rhs(t, &x, &mut k1);
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k1[j];
        }
        sys.rhs(t + 0.5 * h, &tmp, &mut k2);
        for j in 0..n {
            tmp[j] = x[j] + 0.5 * h * k2[j];
        }
        sys.rhs(t + 0.5 * h, &tmp, &mut k3);
        for j in 0..n {
            tmp[j] = x[j] + h * k3[j];
        }
        sys.rhs(t + h, &tmp, &mut k4);
        for j in 0..n {
            x[j] += h / 6.0 * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
        }
    }
    x[0]
}

/// The baseline of one case: its loop by [`hand_rk4`] at T/128 to t_end.
fn baseline_case(map: &Map, c: usize) -> f64 {
    let (m, o) = map
        .case_setup(c)
        .unwrap_or_else(|e| panic!("case {c}: {e}"));
    let mut sys = ClosedLoop::new(&m).expect("the case compiles");
    let h = o.period() / 128.0;
    let steps = (o.t_end / h).ceil() as u64;
    hand_rk4(&mut sys, &m.initial_state(), h, steps)
}

fn map_of(root: &Path, t: &Target, settings: Settings) -> Map {
    let settings = Settings {
        t_end: t.t_end,
        ..settings
    };
    Map::new(&root.join(format!("models/{}.toml", t.model)), settings)
        .unwrap_or_else(|e| panic!("{}: {e}", t.model))
}

/// Where one case's time goes.
fn breakdown(root: &Path, t: &Target, integrator: Option<IntegratorChoice>) {
    let map = map_of(
        root,
        t,
        Settings {
            integrator,
            ..Settings::default()
        },
    );
    // The case nearest ω ×64, k ×1 (in log) in the default 16 × 16 layout.
    let (nw, nk) = map.settings.points;
    let far = |c: usize| {
        let (w, k) = map.factors(c);
        (w / 64.0).log2().abs() + k.log2().abs()
    };
    let c = (0..nw * nk)
        .min_by(|&a, &b| far(a).total_cmp(&far(b)))
        .unwrap_or(0);
    let (m, o) = map.case_setup(c).expect("the case's setup");
    let x0 = m.initial_state();
    let out_t = output_times(o.t_end, o.samples);
    let fine_t = metric_times(o.t_end, o.period());
    let derived = case::derive(&map.sweep.model);
    let repeats = 3;
    let h = o.period() / 128.0;
    let steps = (o.t_end / h).ceil() as u64;
    let t_hand = best(repeats, || {
        let mut sys = ClosedLoop::new(&m).expect("compiles");
        hand_rk4(&mut sys, &x0, h, steps)
    });
    let t_bare = best(repeats, || {
        let mut sys = ClosedLoop::new(&m).expect("compiles");
        integrate(&mut sys, 0.0, &x0, &[o.t_end], &o.integrator_options())
            .map(|r| r.1.steps)
            .unwrap_or(0)
    });
    let t_full = best(repeats, || {
        let mut sys = ClosedLoop::new(&m).expect("compiles");
        run_sampled(&mut sys, &x0, &out_t, &fine_t, &o.integrator_options())
            .sampled()
            .stats
    });
    let averaged_opts = Options::dp5(1e-10, 1e-12).with_bound(o.bound);
    let t_avg = best(repeats, || {
        let mut avg = QuadratureAverage::new(&m, o.average_nodes).expect("averages");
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
    let run = vocesc_core::simulate(&m, &o).expect("the case runs");
    let t_sim = best(repeats, || vocesc_core::simulate(&m, &o).is_ok());
    let t_lifted = best(repeats, || {
        vocesc_core::lifted::lifted_trajectory(
            &run.model,
            o.average_nodes,
            &out_t,
            &vocesc_core::lifted::averaged_options(o.bound),
        )
        .is_ok()
    });
    let t_closed = best(repeats, || {
        vocesc::map::closed_form::integrate_on(&run.model, &derived, &out_t, o.bound).is_ok()
    });
    let t_case = best(repeats, || map.run_case(c, &derived).1.len());
    let (wx, kx) = map.factors(c);
    println!(
        "  one {} case (ω ×{wx}, k ×{kx}, {} s, {}; one thread, best of {repeats}; {} output + {} metric samples, {} loop steps):",
        t.model,
        o.t_end,
        map.integrator_flags().join(" "),
        out_t.len(),
        fine_t.len(),
        run.full.stats.steps,
    );
    let per = |s: f64| s / fine_t.len() as f64 * 1e9;
    for (what, s) in [
        ("hand-written RK4 at T/128, no sampling", t_hand),
        ("closed loop, integrate to t_end only", t_bare),
        ("closed loop, sampled on both grids", t_full),
        ("averaged system (DP5), sampled", t_avg),
        ("simulate (both at once, metrics)", t_sim),
        ("closed form (once per k)", t_closed),
        ("lifted trajectory", t_lifted),
        (
            "the whole case (its CSV row), k's closed form cached",
            t_case,
        ),
    ] {
        println!(
            "    {what:52}: {:9.2} ms ({:6.1} ns per metric sample)",
            s * 1e3,
            per(s)
        );
    }
}

/// The baseline over every case of a map, and the map through the binary.
fn whole(root: &Path, scratch: &Path, t: &Target, index: usize) {
    // What the binary maps: the model file's `[map]` defaults, then the target's flags.
    let model = vocesc_core::Model::load(root.join(format!("models/{}.toml", t.model)))
        .unwrap_or_else(|e| panic!("{}: {e}", t.model));
    let mut settings = Settings::for_model(&model);
    for pair in t.flags.chunks(2) {
        match pair {
            ["--omega-range", r] => {
                settings.omega_range = vocesc::map::parse_range("--omega-range", r).unwrap()
            }
            ["--points", p] => settings.points = vocesc::map::parse_points(p).unwrap(),
            _ => {}
        }
    }
    let map = map_of(root, t, settings);
    let cases = map.sweep.cases();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(CORES)
        .build()
        .expect("a thread pool");
    let (cpu0, _) = cpu_seconds();
    let start = Instant::now();
    let sum: f64 = pool.install(|| {
        (0..cases)
            .into_par_iter()
            .rev()
            .map(|c| baseline_case(&map, c))
            .sum()
    });
    std::hint::black_box(sum);
    let base_wall = start.elapsed().as_secs_f64();
    let base_cpu = cpu_seconds().0 - cpu0;
    println!(
        "  baseline, {cases} cases' loops as hand-written RK4 at T/128 to t_end ({CORES} threads): {base_wall:6.2} s wall, {base_cpu:6.2} s CPU"
    );
    let out: PathBuf = scratch.join(format!("{}-{index}", t.model));
    let (_, child0) = cpu_seconds();
    let start = Instant::now();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_vocesc"))
        .arg("map")
        .arg(root.join(format!("models/{}.toml", t.model)))
        .args(t.flags)
        .args(["--jobs", "2", "--quiet", "--out"])
        .arg(&out)
        .status()
        .expect("vocesc runs");
    let wall = start.elapsed().as_secs_f64();
    let cpu = cpu_seconds().1 - child0;
    assert!(status.success(), "vocesc map failed: {status}");
    let rows = std::fs::read_to_string(out.join("map.csv"))
        .map(|t| t.lines().count() - 1)
        .unwrap_or(0);
    assert_eq!(rows, cases, "rows of map.csv");
    println!(
        "  vocesc map {} {} --jobs {CORES} ({}): {wall:6.2} s wall, {cpu:6.2} s CPU; target {} s wall: {:.2}x of it (CPU/{CORES}: {:.2}x); {:.2}x the baseline's CPU",
        t.model,
        t.flags.join(" "),
        map.integrator_flags().join(" "),
        t.seconds,
        wall / t.seconds,
        cpu / CORES as f64 / t.seconds,
        cpu / base_cpu
    );
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scratch = std::env::temp_dir().join(format!("vocesc-bench-map-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("a scratch folder");
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    let want = |w: &str| args.is_empty() || args.iter().any(|a| a == w);
    if let Ok(l) = std::fs::read_to_string("/proc/loadavg") {
        println!("map bench (load average {})", l.trim());
    }
    if want("cases") {
        let dop853 = IntegratorChoice::Dop853 {
            rtol: 1e-8,
            atol: 1e-10,
        };
        let mut seen = Vec::new();
        for t in &TARGETS {
            // One breakdown per model (its case at ω ×64 in the tool's default layout).
            if seen.contains(&t.model) {
                continue;
            }
            seen.push(t.model);
            breakdown(root, t, None);
            breakdown(root, t, Some(dop853));
        }
    }
    for (i, t) in TARGETS.iter().enumerate() {
        if want(t.model) {
            whole(root, &scratch, t, i);
        }
    }
    std::fs::remove_dir_all(&scratch).ok();
}
