//! The loop's split fields on a two-coordinate plant, against the flapper's equations written out
//! by hand (paper Section III.D, eq. flap), at states where every term of f matters.
//!
//! verify builds its Lie brackets from [`ClosedLoop::drift`] (Z) and [`ClosedLoop::dither_field`]
//! (Ŷ) and the FMUs report [`ClosedLoop::control`]; core's own tests use only the right-hand side,
//! and only on one-coordinate plants, where `2·n` and `2 + n` or `2 / n` coincide. Here n = 2, and
//! the parameters are the model file's numbers typed in again, not read back from the crate.

use vocesc_core::integrate::OdeSystem;
use vocesc_core::{ClosedLoop, Model};

/// The model file's parameters, typed in from models/flapper.toml.
const I_F: f64 = 1.3179e-7;
const K_D1: f64 = 0.0353739;
const K_L: f64 = 0.000621676;
const K_D2: f64 = 0.33915;
const K_D3: f64 = 16.5766;
const G: f64 = 9.81;
const C: [f64; 2] = [0.15, 1.0];
const K: f64 = 7.12e3;
const OMEGA: f64 = 2.0 * std::f64::consts::PI * 26.3;

fn a() -> [f64; 2] {
    [5.322e-13 / I_F, 2.575e-5 / I_F]
}

/// models/flapper.toml, parsed.
fn flapper_model() -> Model {
    Model::parse(
        include_str!("../../models/flapper.toml"),
        "flapper.toml",
        "flapper",
    )
    .unwrap()
}

fn flapper() -> ClosedLoop {
    ClosedLoop::new(&flapper_model()).unwrap()
}

/// f(q, q̇) of eq. (flap), by hand.
fn f(x: &[f64; 5]) -> [f64; 2] {
    let [_z, _phi, z_dot, phi_dot, _] = *x;
    [
        -K_D1 * phi_dot.abs() * z_dot + G - K_L * phi_dot * phi_dot,
        -K_D3 * z_dot * phi_dot - K_D2 * phi_dot.abs() * phi_dot,
    ]
}

/// States with z ≠ φ, ż ≠ φ̇ and û ≠ 0, so that a swapped or shifted index shows.
const STATES: [[f64; 5]; 4] = [
    [0.3, -1.7, 0.42, 13.0, 2.5],
    [1.9, 4.0, -0.8, -55.0, -0.7],
    [-0.6, 0.2, 1.3, 0.9, 11.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
];

fn close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-12 * w.abs().max(1.0),
            "{what}[{i}]: {g} vs {w} (all: {got:?} vs {want:?})"
        );
    }
}

/// Z(x) = (q̇, f(q, q̇) + C û, 0) (eq. 3).
#[test]
fn the_drift_is_qdot_f_plus_c_u_hat_and_zero() {
    let mut sys = flapper();
    for x in STATES {
        let mut out = [f64::NAN; 5];
        sys.drift(&x, &mut out);
        let fx = f(&x);
        let want = [x[2], x[3], fx[0] + C[0] * x[4], fx[1] + C[1] * x[4], 0.0];
        close(&out, &want, &format!("Z at {x:?}"));
    }
}

/// Ŷ(x) = (0, A, k·J(q)) with J = (z − 1)² (eq. 3).
#[test]
fn the_dither_field_is_zero_a_and_k_j() {
    let mut sys = flapper();
    let a = a();
    for x in STATES {
        let mut out = [f64::NAN; 5];
        sys.dither_field(&x, &mut out);
        let want = [0.0, 0.0, a[0], a[1], K * (x[0] - 1.0) * (x[0] - 1.0)];
        close(&out, &want, &format!("Ŷ at {x:?}"));
    }
}

/// The right-hand side is Z + ω cos ωt · Ŷ, and the force is C û + A ω cos ωt, at times across
/// a dither period.
#[test]
fn rhs_is_drift_plus_dither_times_dither_field_and_the_force_is_c_u_hat_plus_a_d() {
    let mut sys = flapper();
    let a = a();
    for (i, x) in STATES.iter().enumerate() {
        for t in [0.0, 0.0031, 0.0117, 0.37 + i as f64] {
            let d = OMEGA * (OMEGA * t).cos();
            let fx = f(x);
            let j = (x[0] - 1.0) * (x[0] - 1.0);
            let want = [
                x[2],
                x[3],
                fx[0] + C[0] * x[4] + a[0] * d,
                fx[1] + C[1] * x[4] + a[1] * d,
                K * j * d,
            ];
            let mut dx = [f64::NAN; 5];
            sys.rhs(t, x, &mut dx);
            close(&dx, &want, &format!("rhs at t = {t}, {x:?}"));

            let mut u = [f64::NAN; 2];
            sys.control(t, x, &mut u);
            let force = [C[0] * x[4] + a[0] * d, C[1] * x[4] + a[1] * d];
            close(&u, &force, &format!("u at t = {t}, {x:?}"));
            // The same force through the trait the comparisons (Section III.C) read it by.
            let mut u = [f64::NAN; 2];
            vocesc_core::esc::Controlled::force(&mut sys, t, x, &mut u);
            close(&u, &force, &format!("Controlled::force at t = {t}, {x:?}"));
        }
    }
}

/// The same split on the one-coordinate mass-spring loop (models/mass_spring.toml: m = 1,
/// α = 20, β = 2, c = 3, a = 0.3, k = 5, J = (x − 1)²), where `2·n` and `2 + n` differ.
#[test]
fn the_mass_spring_split_is_eq_3_by_hand() {
    let model = Model::parse(
        include_str!("../../models/mass_spring.toml"),
        "mass_spring.toml",
        "mass_spring",
    )
    .unwrap();
    let mut sys = ClosedLoop::new(&model).unwrap();
    for x in [[0.4, -1.2, 2.5], [3.0, 0.7, -1.1]] {
        let mut z = [f64::NAN; 3];
        sys.drift(&x, &mut z);
        close(
            &z,
            &[x[1], -20.0 * x[0] - 2.0 * x[1] + 3.0 * x[2], 0.0],
            "Z",
        );
        let mut y = [f64::NAN; 3];
        sys.dither_field(&x, &mut y);
        close(&y, &[0.0, 0.3, 5.0 * (x[0] - 1.0) * (x[0] - 1.0)], "Ŷ");
    }
}

/// The exact flow of Ŷ for time s on the flapper: Φ_s(q, v, û) = (q, v + A s, û + k J(q) s)
/// (the lifted trajectory's change of variables).
#[test]
fn the_dither_flow_on_the_flapper_is_v_plus_a_s_and_u_hat_plus_k_j_s() {
    let model = flapper_model();
    let mut lift = vocesc_core::lifted::Lift::from_model(&model, 16).unwrap();
    let a = a();
    for x in STATES {
        for s in [0.0, 1e-3, -0.02] {
            let mut out = [f64::NAN; 5];
            lift.dither_flow(s, &x, &mut out);
            let j = (x[0] - 1.0) * (x[0] - 1.0);
            let want = [
                x[0],
                x[1],
                x[2] + a[0] * s,
                x[3] + a[1] * s,
                x[4] + K * j * s,
            ];
            close(&out, &want, &format!("Φ_{s} at {x:?}"));
        }
    }
}

/// The transformed field of the lifted trajectory is the drift pulled back through the dither
/// flow (variation of constants, x = Φ_s(y)): DΦ_s(y)·F(s, y) = Z(Φ_s(y)). Φ_s(q, v, û) =
/// (q, v + A s, û + k J(q) s), so DΦ_s·F = (F_q, F_v, F_û + k s ∇J(q)·F_q), with ∇J = (2(z − 1), 0)
/// by hand; the right side is [`ClosedLoop::drift`] at [`Lift::dither_flow`]'s point. On the
/// flapper, with s across [−1, 1] and states where every term of f and of ∇J matters.
///
/// [`Lift::dither_flow`]: vocesc_core::lifted::Lift::dither_flow
#[test]
fn the_transformed_field_is_the_drift_pulled_back_through_the_dither_flow() {
    let model = flapper_model();
    let mut lift = vocesc_core::lifted::Lift::from_model(&model, 16).unwrap();
    let mut sys = flapper();
    for y in STATES {
        for s in [-1.0, -0.37, 0.0, 0.05, 0.81] {
            let mut field = [f64::NAN; 5];
            lift.transformed_field(s, &y, &mut field);
            let mut x = [f64::NAN; 5];
            lift.dither_flow(s, &y, &mut x);
            let mut z = [f64::NAN; 5];
            sys.drift(&x, &mut z);
            let grad_j = [2.0 * (y[0] - 1.0), 0.0];
            let correction = K * s * (grad_j[0] * field[0] + grad_j[1] * field[1]);
            let pushed = [
                field[0],
                field[1],
                field[2],
                field[3],
                field[4] + correction,
            ];
            for i in 0..5 {
                // The û row is a difference of two terms of size |F_û|: rounding scales with them.
                let scale = z[i]
                    .abs()
                    .max(field[i].abs())
                    .max(correction.abs())
                    .max(1.0);
                assert!(
                    (pushed[i] - z[i]).abs() <= 1e-12 * scale,
                    "s = {s}, y = {y:?}: DΦ·F [{i}] = {} against Z(Φ_s(y)) = {} (F = {field:?})",
                    pushed[i],
                    z[i]
                );
            }
        }
    }
}
