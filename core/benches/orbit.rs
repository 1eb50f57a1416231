//! Benchmark: issue 30's speed targets for the orbit module, each against a baseline measured in
//! the same run.
//!
//! - one orbit on mass_spring (100-period warm-up + Newton, target ≤ 0.2 s), against a
//!   hand-written Rust shooting of the same loop (RK4 at 1257 steps a period, the right-hand side
//!   inlined, Newton with a central-difference Jacobian), which also checks the answer;
//! - a 64-point continuation on mass_spring from ω = 50 down to 12.5 (target ≤ 5 s), against
//!   one plain simulation of the model's horizon (25 s) at the orbit's DOP853 tolerance;
//! - the flapper's orbit (target ≤ 2 s), against the same plain simulation of its 25 s.
//!
//! Best of several runs; no timed assertion. Run with `cargo bench -p vocesc-core --bench orbit`.

use std::time::Instant;

use vocesc_core::integrate::integrate;
use vocesc_core::orbit::{continue_orbit, find_orbit, warm_up, Continuation, Parameter};
use vocesc_core::orbit::{Orbit, PeriodMap, Settings};
use vocesc_core::{ClosedLoop, Model};

const REPEATS: usize = 7;
const STEPS_PER_PERIOD: usize = 1257;

fn model(name: &str) -> Model {
    let path = format!("{}/../models/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    Model::load(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// Best wall time of `f` over REPEATS runs, and its last output.
fn best<T>(mut f: impl FnMut() -> T) -> (f64, T) {
    let mut out = f();
    let mut t_best = f64::INFINITY;
    for _ in 0..REPEATS {
        let start = Instant::now();
        out = std::hint::black_box(f());
        t_best = t_best.min(start.elapsed().as_secs_f64());
    }
    (t_best, out)
}

/// Mass-spring ESC loop written out by hand: x'' = −20x − 2x' + 3û + 0.3·ω cos ωt,
/// û' = 5(x − 1)²·ω cos ωt, ω = 50.
fn hand_rhs(t: f64, s: &[f64; 3]) -> [f64; 3] {
    let omega = 50.0;
    let d = omega * (omega * t).cos();
    let (x, v, u) = (s[0], s[1], s[2]);
    [
        v,
        -20.0 * x - 2.0 * v + 3.0 * u + 0.3 * d,
        5.0 * (x - 1.0) * (x - 1.0) * d,
    ]
}

/// RK4 over `periods` periods from x0.
fn hand_periods(x0: [f64; 3], periods: usize) -> [f64; 3] {
    let h = std::f64::consts::TAU / 50.0 / STEPS_PER_PERIOD as f64;
    let mut s = x0;
    for i in 0..periods * STEPS_PER_PERIOD {
        // The dither is T-periodic: phase within the period keeps t small.
        let t = (i % STEPS_PER_PERIOD) as f64 * h;
        let k1 = hand_rhs(t, &s);
        let a: [f64; 3] = std::array::from_fn(|j| s[j] + 0.5 * h * k1[j]);
        let k2 = hand_rhs(t + 0.5 * h, &a);
        let b: [f64; 3] = std::array::from_fn(|j| s[j] + 0.5 * h * k2[j]);
        let k3 = hand_rhs(t + 0.5 * h, &b);
        let c: [f64; 3] = std::array::from_fn(|j| s[j] + h * k3[j]);
        let k4 = hand_rhs(t + h, &c);
        for j in 0..3 {
            s[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
        }
    }
    s
}

/// Hand-written shooting: 100 warm-up periods from (3, 0, 0), then Newton on P(x) − x with a
/// central-difference Jacobian (3×3, Cramer's rule), to 1e-9.
fn hand_orbit() -> [f64; 3] {
    let mut x = hand_periods([3.0, 0.0, 0.0], 100);
    for _ in 0..20 {
        let px = hand_periods(x, 1);
        let r: [f64; 3] = std::array::from_fn(|i| px[i] - x[i]);
        if r.iter()
            .zip(&x)
            .all(|(r, x)| r.abs() <= 1e-9 * (1.0 + x.abs()))
        {
            break;
        }
        let mut a = [[0.0; 3]; 3];
        for j in 0..3 {
            let h = 1e-6 * (1.0 + x[j].abs());
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let (pp, pm) = (hand_periods(xp, 1), hand_periods(xm, 1));
            for i in 0..3 {
                a[i][j] = (pp[i] - pm[i]) / (2.0 * h) - if i == j { 1.0 } else { 0.0 };
            }
        }
        let det = |m: &[[f64; 3]; 3]| {
            m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
        };
        let d0 = det(&a);
        for k in 0..3 {
            let mut ak = a;
            for (i, row) in ak.iter_mut().enumerate() {
                row[k] = -r[i];
            }
            x[k] += det(&ak) / d0;
        }
    }
    x
}

fn orbit(model: &Model) -> Orbit {
    let settings = Settings::default();
    let mut map = PeriodMap::new(model, settings.options()).expect("the model compiles");
    let guess = warm_up(&mut map, model, 100).expect("warm-up");
    find_orbit(&mut map, &guess, &settings).expect("an orbit")
}

/// One plain simulation of the model's horizon at the orbit's DOP853 tolerance.
fn plain(model: &Model) -> Vec<f64> {
    let mut closed = ClosedLoop::new(model).expect("compiles");
    let opts = Settings::default().options().with_max_steps(100_000_000);
    let (traj, _) = integrate(
        &mut closed,
        0.0,
        &model.initial_state(),
        &[model.simulation.t_end],
        &opts,
    )
    .expect("runs");
    traj.row(0).to_vec()
}

fn line(what: &str, t: f64, target: f64, base: f64, base_what: &str) {
    println!(
        "  {what:<34}: {:9.2} ms  (target ≤ {:.0} ms: {})  = {:.2} × {base_what} ({:.2} ms)",
        t * 1e3,
        target * 1e3,
        if t <= target { "met" } else { "MISSED" },
        t / base,
        base * 1e3
    );
}

fn main() {
    let ms = model("mass_spring");
    let flapper = model("flapper");
    println!("issue 30 targets, best of {REPEATS} runs");

    let (t_hand, x_hand) = best(hand_orbit);
    let (t_orbit, o) = best(|| orbit(&ms));
    let diff = x_hand
        .iter()
        .zip(&o.start)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    line(
        "mass_spring orbit (warm-up+Newton)",
        t_orbit,
        0.2,
        t_hand,
        "hand-written RK4 shooting",
    );
    println!("    max |start − hand-written start| = {diff:.2e} (RK4 at 1257 steps a period)");

    let (t_plain, _) = best(|| plain(&ms));
    let settings = Settings::default();
    let spec = Continuation {
        parameter: Parameter::Omega,
        to: 12.5,
        points: 64,
        max_seconds: 60.0,
    };
    let (t_cont, branch) = best(|| {
        let mut map = PeriodMap::new(&ms, settings.options()).expect("compiles");
        let guess = warm_up(&mut map, &ms, 100).expect("warm-up");
        let start = find_orbit(&mut map, &guess, &settings).expect("an orbit");
        continue_orbit(&mut map, start, &spec, &settings, &mut |_, _, _| {})
    });
    line(
        "mass_spring 64-point continuation",
        t_cont,
        5.0,
        t_plain,
        "one 25 s simulation",
    );
    println!(
        "    {} points, end: {}",
        branch.points.len(),
        branch.end.words(Parameter::Omega)
    );

    let (t_plain_f, _) = best(|| plain(&flapper));
    let (t_flap, of) = best(|| orbit(&flapper));
    line(
        "flapper orbit (warm-up+Newton)",
        t_flap,
        2.0,
        t_plain_f,
        "one 25 s simulation",
    );
    println!(
        "    {} Newton iterations, residual {:.1e}, max|μ| {:.6}",
        of.iterations, of.residual, of.max_multiplier
    );
}
