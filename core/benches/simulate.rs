//! Benchmark: the model-file-driven closed loop vs the same ODE written by hand in Rust.
//!
//! Both integrate paper Section III.A's mass-spring loop (25 s, ω = 50, RK4 with 1257 steps per
//! dither period, h ≈ 1e-4 s): the model-driven side through the compiled expression tape and the
//! generic RK4 driver, the hand-written side as a plain loop with the right-hand side inlined.
//! Prints wall times (best of several runs), the ratio, and the difference of the final states.
//! Run with `cargo bench --bench simulate`.

use std::time::Instant;

use vocesc_core::esc::ClosedLoop;
use vocesc_core::integrate::{integrate, Options};
use vocesc_core::Model;

const T_END: f64 = 25.0;
const STEPS_PER_PERIOD: u64 = 1257;
const REPEATS: usize = 15;

/// Mass-spring ESC loop written out by hand: x'' = −20x − 2x' + 3û + 0.3·ω cos ωt,
/// û' = 5(x − 1)²·ω cos ωt.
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

fn hand_rk4(h: f64, steps: u64) -> [f64; 3] {
    let mut s = [3.0, 0.0, 0.0];
    for i in 0..steps {
        let t = i as f64 * h;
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

/// Best wall time of each of two workloads, run alternately so that clock-frequency drift and
/// other load affect both alike.
fn best_of_interleaved<A, B>(
    mut a: impl FnMut() -> A,
    mut b: impl FnMut() -> B,
) -> (f64, A, f64, B) {
    let (mut best_a, mut best_b) = (f64::INFINITY, f64::INFINITY);
    let (mut out_a, mut out_b) = (a(), b());
    for _ in 0..REPEATS {
        let start = Instant::now();
        out_a = std::hint::black_box(a());
        best_a = best_a.min(start.elapsed().as_secs_f64());
        let start = Instant::now();
        out_b = std::hint::black_box(b());
        best_b = best_b.min(start.elapsed().as_secs_f64());
    }
    (best_a, out_a, best_b, out_b)
}

fn main() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../models/mass_spring.toml");
    let model = Model::load(path).unwrap_or_else(|e| panic!("{e}"));
    let period = std::f64::consts::TAU / 50.0;
    let h = period / STEPS_PER_PERIOD as f64;
    let steps = (T_END / h).floor() as u64;
    let t_end = steps as f64 * h;

    let (t_hand, x_hand, t_model, x_model) = best_of_interleaved(
        || hand_rk4(h, steps),
        || {
            let mut sys = ClosedLoop::new(&model).expect("the shipped model compiles");
            let x0 = model.initial_state();
            let (traj, _) = integrate(&mut sys, 0.0, &x0, &[t_end], &Options::rk4(h))
                .expect("mass_spring integrates");
            traj.row(0).to_vec()
        },
    );
    let diff = x_hand
        .iter()
        .zip(&x_model)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    println!("mass_spring closed loop, RK4 h = {h:.4e} s, {steps} steps to t = {t_end:.4} s (best of {REPEATS})");
    println!(
        "  hand-written Rust loop : {:8.2} ms  ({:.1} ns/step)",
        t_hand * 1e3,
        t_hand / steps as f64 * 1e9
    );
    println!(
        "  model file (tape)      : {:8.2} ms  ({:.1} ns/step)",
        t_model * 1e3,
        t_model / steps as f64 * 1e9
    );
    println!(
        "  ratio model/hand       : {:8.3}  (target <= 2)",
        t_model / t_hand
    );
    println!("  max |final state difference| = {diff:.3e}");
}
