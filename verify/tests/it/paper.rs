//! The derived brackets and averaged system against paper eq. (system9), the ad² formula
//! (0, M22·A, −2k∇J·A) and eq. (x̄-dot) with the ¼·M22·A term, each written out by hand for the
//! model at hand (never taken from the code under test).

use verify::bracket::{derive, Derivation};
use verify::lang::Limits;
use vocesc_core::expr::Expr;
use vocesc_core::Model;

use rand::Rng;

use crate::{compile_state, model_path, rng};

fn load(stem: &str) -> (Model, Derivation) {
    let model = Model::load(model_path(stem)).unwrap();
    let d = derive(&model, 8, &Limits::default()).unwrap();
    (model, d)
}

fn eval(model: &Model, exprs: &[Expr], x: &[f64]) -> Vec<f64> {
    let mut tape = compile_state(model, exprs);
    let mut out = vec![0.0; exprs.len()];
    tape.eval(x, &mut out);
    out
}

fn close(got: &[f64], want: &[f64], what: &str) {
    // A zip over a shorter result would pass on what it leaves out.
    assert_eq!(got.len(), want.len(), "{what}: {got:?} vs {want:?}");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= 1e-10 * w.abs().max(1.0),
            "{what}[{i}]: got {g}, want {w}"
        );
    }
}

type Scalar<'a> = &'a dyn Fn(f64, f64) -> f64;

/// A 1-DOF model: f(q, q̇) and its q̇-derivatives written out by hand, J = (q − q_d)², gains.
struct Case<'a> {
    stem: &'a str,
    vanishing: usize,
    f: Scalar<'a>,
    df_dv: Scalar<'a>,
    d2f_dv2: Scalar<'a>,
    d3f_dv3: Scalar<'a>,
    q_d: f64,
    /// (c, a, k).
    gains: (f64, f64, f64),
}

/// Check ad¹, ad², ad³ and the averaged field at random states against the formulas.
fn check_1dof(case: Case) {
    let Case {
        stem,
        vanishing,
        f,
        df_dv,
        d2f_dv2,
        d3f_dv3,
        q_d,
        gains: (c, a, k),
    } = case;
    let (model, d) = load(stem);
    assert_eq!(d.vanishing, Some(vanishing), "{stem}: vanishing order");
    assert!(!d.almost_everywhere, "{stem}: smooth model");
    for o in &d.orders {
        assert!(
            o.mismatched.is_empty(),
            "{stem}: e-graph changed order {}",
            o.j
        );
    }
    let mut rng = rng(17);
    for _ in 0..50 {
        let (q, v, u) = (
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-10.0..10.0),
        );
        let x = [q, v, u];
        let j = (q - q_d).powi(2);
        let grad = 2.0 * (q - q_d);
        // eq. (system9): [Y, Z] = (A, (∂f/∂q̇)A + kJC, −k∇J·q̇).
        let ad1 = [a, df_dv(q, v) * a + k * j * c, -k * grad * v];
        close(&eval(&model, &d.orders[0].exprs, &x), &ad1, "ad1");
        // [Y,[Y,Z]] = (0, M22·A, −2k∇J·A), M22 = ∂²f/∂q̇²·A.
        let ad2 = [0.0, d2f_dv2(q, v) * a * a, -2.0 * k * grad * a];
        close(&eval(&model, &d.orders[1].exprs, &x), &ad2, "ad2");
        if vanishing > 3 {
            let ad3 = [0.0, d3f_dv3(q, v) * a.powi(3), 0.0];
            close(&eval(&model, &d.orders[2].exprs, &x), &ad3, "ad3");
        }
        // eq. (x̄-dot): (q̇, f + Cû + ¼M22·A, −(k/2)∇J·A).
        let avg = [
            v,
            f(q, v) + c * u + 0.25 * d2f_dv2(q, v) * a * a,
            -0.5 * k * grad * a,
        ];
        close(&eval(&model, &d.averaged, &x), &avg, "averaged");
    }
}

#[test]
fn mass_spring_matches_system9_and_xbar() {
    let (m, alpha, beta) = (1.0, 20.0, 2.0);
    check_1dof(Case {
        stem: "mass_spring",
        vanishing: 3,
        f: &|x, v| -(alpha / m) * x - (beta / m) * v,
        df_dv: &|_, _| -beta / m,
        d2f_dv2: &|_, _| 0.0,
        d3f_dv3: &|_, _| 0.0,
        q_d: 1.0,
        gains: (3.0, 0.3, 5.0),
    });
}

#[test]
fn inverted_pendulum_matches_system9_and_xbar() {
    let (m, l, g, beta) = (1.0, 1.0, 9.81, 10.0);
    check_1dof(Case {
        stem: "inverted_pendulum",
        vanishing: 3,
        f: &|th: f64, v| (g / l) * th.sin() - beta / (m * l) * v,
        df_dv: &|_, _| -beta / (m * l),
        d2f_dv2: &|_, _| 0.0,
        d3f_dv3: &|_, _| 0.0,
        q_d: 2.0,
        gains: (1.0, 0.5, 2.0),
    });
}

/// ad³Z ≠ 0 but ad⁴Z = 0: the cubic damping gives ad³ = (0, −6β/(mL)·a³, 0).
#[test]
fn cubic_pendulum_has_nonzero_ad3_and_vanishing_ad4() {
    let (m, l, g, beta) = (1.0, 1.0, 9.81, 10.0);
    check_1dof(Case {
        stem: "inverted_pendulum_cubic",
        vanishing: 4,
        f: &|th: f64, v: f64| (g / l) * th.sin() - beta / (m * l) * v.powi(3),
        df_dv: &|_, v| -3.0 * beta / (m * l) * v * v,
        d2f_dv2: &|_, v| -6.0 * beta / (m * l) * v,
        d3f_dv3: &|_, _| -6.0 * beta / (m * l),
        q_d: 2.0,
        gains: (1.0, 0.5, 2.0),
    });
}

#[test]
fn cubic_mass_spring_has_nonzero_ad3_and_vanishing_ad4() {
    let (m, alpha, beta) = (1.0, 10.0, 5.0);
    check_1dof(Case {
        stem: "compare_mass_spring_cubic",
        vanishing: 4,
        f: &|x, v: f64| -(alpha / m) * x - (beta / m) * v.powi(3),
        df_dv: &|_, v| -3.0 * (beta / m) * v * v,
        d2f_dv2: &|_, v| -6.0 * (beta / m) * v,
        d3f_dv3: &|_, _| -6.0 * beta / m,
        q_d: 1.0,
        gains: (6.0, 1.0, 0.72),
    });
}

/// The flapper (paper text values): brackets vanish at order 3 almost everywhere, and the
/// averaged field is eq. (x̄-dot) with M22 taken a.e. (∂²|v|v/∂v² = 2 sign v).
#[test]
fn flapper_averaged_field_is_the_almost_everywhere_formula() {
    let (model, d) = load("flapper");
    assert_eq!(d.vanishing, Some(3));
    assert!(d.almost_everywhere);
    let p = |n: &str| model.parameter(n).unwrap();
    let (i_f, kd1, kl, kd2, kd3, g) = (p("I_F"), p("k_d1"), p("k_L"), p("k_d2"), p("k_d3"), p("g"));
    let (a1, a2) = (p("a1") / i_f, p("a2") / i_f);
    let (c1, c2, k) = (0.15, 1.0, 7.12e3);
    let mut rng = rng(5);
    for _ in 0..50 {
        let x: Vec<f64> = [2.0, 10.0, 3.0, 300.0, 50.0]
            .iter()
            .map(|s| rng.random_range(-s..*s))
            .collect();
        let (z, zd, pd, u) = (x[0], x[2], x[3], x[4]);
        let s = pd.signum();
        // M22 = Hessian of f in (z_dot, phi_dot) times A.
        let h1 = [[0.0, -kd1 * s], [-kd1 * s, -2.0 * kl]];
        let h2 = [[0.0, -kd3], [-kd3, -2.0 * kd2 * s]];
        let quad =
            |h: [[f64; 2]; 2]| h[0][0] * a1 * a1 + 2.0 * h[0][1] * a1 * a2 + h[1][1] * a2 * a2;
        let want = [
            zd,
            pd,
            -kd1 * pd.abs() * zd + g - kl * pd * pd + c1 * u + 0.25 * quad(h1),
            -kd3 * zd * pd - kd2 * pd.abs() * pd + c2 * u + 0.25 * quad(h2),
            -0.5 * k * 2.0 * (z - 1.0) * a1,
        ];
        close(&eval(&model, &d.averaged, &x), &want, "flapper averaged");
    }
}

#[test]
fn every_shipped_model_derives_soundly_and_fast() {
    for stem in [
        "mass_spring",
        "inverted_pendulum",
        "inverted_pendulum_cubic",
        "compare_mass_spring",
        "compare_mass_spring_cubic",
        "compare_pendulum",
        "flapper",
        "flapper_authors",
    ] {
        let (_, d) = load(stem);
        assert!(d.vanishing.is_some(), "{stem}");
        assert!(d.averaged_mismatched.is_empty(), "{stem}");
        // Every printed component re-parses to the same normal form.
        for e in d
            .orders
            .iter()
            .flat_map(|o| o.exprs.iter())
            .chain(&d.averaged)
        {
            let back = vocesc_core::expr::parse(&e.to_string()).unwrap().expr;
            assert!(verify::normal::same(e, &back).unwrap(), "{stem}: {e}");
        }
    }
}

/// The e-graph is bounded by node and iteration limits (time is only a safety net), so the
/// printed derivation is the same on every run.
#[test]
fn derivation_output_is_deterministic() {
    let (_, a) = load("flapper");
    let (_, b) = load("flapper");
    let text = |d: &Derivation| {
        d.orders
            .iter()
            .flat_map(|o| o.exprs.iter())
            .chain(&d.averaged)
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
    };
    assert_eq!(text(&a), text(&b));
}
