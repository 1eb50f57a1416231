//! The paper's claims for the mass-spring and the inverted pendulum (Sections III.A and III.B),
//! checked against the equilibria of the averaged system worked out by hand:
//! at x̄* = (q*, 0, ū*) the averaged q̄̇' = f(q*, 0) + c1·ū* = 0 (the ¼M22·A term vanishes for
//! damping linear in q̇), so ū* = −f(q*, 0)/c1.

use super::model;
use vocesc_core::{simulate, RunOptions};

#[test]
fn mass_spring_converges_to_x_1_with_u_hat_20_over_3() {
    let m = model("mass_spring");
    // The paper's 25 s horizon shows the approach; 60 s lets the slow û mode settle.
    let mut o = RunOptions::from_model(&m);
    o.t_end = 60.0;
    let run = simulate(&m, &o).expect("runs");
    let x = run.metrics.final_mean_q[0];
    let u = run.metrics.final_mean_u_hat;
    // f(1, 0) = −α·1/m = −20, c1 = 3.
    let u_star = 20.0 / 3.0;
    assert!((x - 1.0).abs() < 1e-3, "period-mean of x at 60 s: {x}");
    assert!((u - u_star).abs() < 5e-3 * u_star, "û: {u} vs {u_star}");
    assert!(u > 0.0, "the paper: û* > 0 for a stabilizing drift");
    let t_s = run.metrics.settling_time.expect("settles");
    assert!(t_s < 25.0, "settling time {t_s}");
    // The averaged system reaches the same equilibrium.
    assert!((run.metrics.final_q_averaged[0] - 1.0).abs() < 1e-3);
}

#[test]
fn inverted_pendulum_converges_to_theta_2_with_negative_u_hat() {
    let m = model("inverted_pendulum");
    let mut o = RunOptions::from_model(&m);
    o.t_end = 60.0;
    let run = simulate(&m, &o).expect("runs");
    let theta = run.metrics.final_mean_q[0];
    let u = run.metrics.final_mean_u_hat;
    // f(2, 0) = (g/L)·sin 2, c1 = 1.
    let u_star = -9.81 * 2f64.sin();
    assert!(
        (theta - 2.0).abs() < 1e-3,
        "period-mean of θ at 60 s: {theta}"
    );
    assert!(
        (u - u_star).abs() < 5e-3 * u_star.abs(),
        "û: {u} vs {u_star}"
    );
    assert!(u < 0.0, "the paper: û* < 0 for a destabilizing drift");
}

/// Corollary 1: ‖x − x̄‖ = O(1/ω). Doubling ω should halve the largest deviation of q from the
/// averaged q̄ over the run.
#[test]
fn deviation_from_the_average_halves_when_omega_doubles() {
    let m = model("mass_spring");
    let mut dev = Vec::new();
    for omega in [50.0, 100.0, 200.0] {
        let mut o = RunOptions::from_model(&m);
        o.omega = omega;
        o.t_end = 8.0;
        let run = simulate(&m, &o).expect("runs");
        dev.push(run.metrics.max_deviation);
    }
    for w in dev.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (1.6..=2.5).contains(&ratio),
            "max‖x − x̄‖ at ω, 2ω, 4ω: {dev:?} (ratio {ratio})"
        );
    }
}

/// The Lyapunov rate V̇ = ∇J(q̄)·q̄̇ reported along the average equals d/dt J(q̄(t)) computed by
/// central differences of the averaged trajectory itself. (V = J is not monotone along the
/// whole averaged mass-spring trajectory: it overshoots, so V̇ takes both signs.)
#[test]
fn lyapunov_rate_matches_the_derivative_of_j_along_the_average() {
    let m = model("mass_spring");
    let run = simulate(&m, &RunOptions::from_model(&m)).expect("runs");
    let fine = &run.averaged.fine;
    let j: Vec<f64> = fine.column(0).map(|x| (x - 1.0).powi(2)).collect();
    let rates: Vec<f64> = (1..j.len() - 1)
        .map(|k| (j[k + 1] - j[k - 1]) / (fine.t[k + 1] - fine.t[k - 1]))
        .collect();
    let max = rates.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let min = rates.iter().cloned().fold(f64::INFINITY, f64::min);
    let ly = &run.metrics.lyapunov;
    assert!(
        (ly.max - max).abs() < 1e-3 * max.abs(),
        "{} vs {max}",
        ly.max
    );
    assert!(
        (ly.min - min).abs() < 1e-3 * min.abs(),
        "{} vs {min}",
        ly.min
    );
    assert!(ly.min < 0.0 && ly.max > 0.0);
}
