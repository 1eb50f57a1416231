//! The comparison controllers (paper Section III.C) against independent predictions, and the
//! paper's comparison claims as assertions on computed metrics.

use super::model;
use vocesc_core::baseline::Variant;
use vocesc_core::compare::compare;
use vocesc_core::integrate::IntegrateError;
use vocesc_core::metrics::period_means;
use vocesc_core::{Model, RunOptions};

/// GE2021 on a plant much faster than its dither, ẍ = −10⁴x − 200ẋ + 10⁴u (x settles to u), with
/// J = (x − 1)². Lie-bracket averaging of Eq. 6, u' = κ√ω_b (g1 cos + g2 sin), κ² = A²/ω_b,
/// A = 2√π/(η√ε), ω_b = 2π/(ηε) ⇒ κ² = 2/η, gives u' = ½κ²[g1, g2] = −(κ²γ/2)·dJ/du
/// = −κ²γ (u − 1): u(t) = 1 − e^{−2γt/η} from u(0) = 0. With γ = 0.05, η = 1: rate 0.1/s.
#[test]
fn ge2021_follows_its_lie_bracket_average_to_the_minimizer() {
    let text = r#"
[plant]
coordinates = ["x"]
f = ["-1e4*x - 200*x_dot"]
J = "(x - 1)^2"
minimizer = { x = 1 }
[esc]
c = [0]
a = [0]
k = 0
omega = "2*pi/0.314"
[initial]
q = [0]
[simulation]
t_end = 30
[baseline]
kind = "ge2021"
gamma = 0.05
epsilon = 0.314
eta = 1
input = [1e4]
[baseline.initial]
q = [0]
q_dot = [0]
u = 0
"#;
    let m = Model::parse(text, "fast.toml", "fast").unwrap();
    let c = compare(&m, &RunOptions::from_model(&m)).unwrap();
    assert!(c.baseline.failure.is_none());
    let u = period_means(&c.baseline.fine, 2);
    let x = period_means(&c.baseline.fine, 0);
    for t_check in [15.0, 20.0, 25.0, 29.9] {
        let k = u.partition_point(|&(t, _)| t < t_check);
        let (t, got) = u[k];
        let predicted = 1.0 - (-0.1 * t).exp();
        assert!(
            (got - predicted).abs() < 0.012,
            "ū({t}) = {got}, Lie-bracket average predicts {predicted}"
        );
        assert!((x[k].1 - predicted).abs() < 0.012, "x̄({t}) = {}", x[k].1);
    }
}

/// Paper: "our proposed ESC achieved faster convergence than [GE2021]" with linear and cubic
/// damping. Margin: the proposed ESC settles (5% band) in less than half the 500 s horizon,
/// and GE2021 either never settles or settles at least twice as late, in both variants.
#[test]
fn proposed_esc_settles_faster_than_ge2021() {
    for name in ["compare_mass_spring", "compare_mass_spring_cubic"] {
        let base = model(name);
        for variant in [Variant::Paper, Variant::Authors] {
            let mut m = base.clone();
            m.baseline = m.baseline.map(|b| b.with_variant(variant));
            let c = compare(&m, &RunOptions::from_model(&m)).unwrap();
            let p = c.proposed.metrics.settling_time.expect("proposed settles");
            assert!(p < 250.0, "{name}: proposed settles at {p}");
            if let Some(b) = c.baseline.metrics.settling_time {
                assert!(
                    b > 2.0 * p,
                    "{name} {variant:?}: GE2021 {b} vs proposed {p}"
                );
            }
        }
    }
}

/// Paper: the proposed ESC has "significantly lower oscillations throughout, including around
/// the equilibrium" than Suttner 2022. Margin: at least 5× lower peak-to-peak, both over the
/// second half and over the last 10 dither periods (authors' variant: see the next test).
#[test]
fn proposed_esc_ripples_far_less_than_suttner2022() {
    let mut m = model("compare_pendulum");
    m.baseline = m.baseline.map(|b| b.with_variant(Variant::Authors));
    let c = compare(&m, &RunOptions::from_model(&m)).unwrap();
    assert!(c.baseline.failure.is_none());
    let (p, b) = (&c.proposed.metrics, &c.baseline.metrics);
    for (what, pv, bv) in [
        (
            "second half",
            p.ripple_second_half[0],
            b.ripple_second_half[0],
        ),
        (
            "last 10 periods",
            p.ripple_last_10_periods[0],
            b.ripple_last_10_periods[0],
        ),
    ] {
        assert!(bv >= 5.0 * pv, "{what}: proposed {pv}, Suttner {bv}");
    }
    assert!(c.baseline.metrics.peak_force.is_finite());
}

/// Finding: Suttner's Eq. 9 as the paper's text writes it (u1 = ω sin(ωt)·λ1·J, linear in J)
/// blows up in finite time on the pendulum from θ = 3, θ̇ = −1, before t = 1 s, with RK4 at the
/// authors' step and with DP5 at tight tolerance alike; the comparison reports it rather than
/// failing.
#[test]
fn suttner2022_as_written_in_the_paper_blows_up_on_the_pendulum() {
    let m = model("compare_pendulum");
    let mut o = RunOptions::from_model(&m);
    o.t_end = 2.0;
    for integrator in [
        o.integrator,
        vocesc_core::model::IntegratorChoice::Dp5 {
            rtol: 1e-10,
            atol: 1e-10,
        },
    ] {
        let opts = RunOptions {
            integrator,
            ..o.clone()
        };
        let c = compare(&m, &opts).unwrap();
        let failure = c.baseline.failure.as_ref().expect("diverges");
        assert_eq!(failure.controller, c.baseline.short);
        assert!(
            matches!(failure.error, IntegrateError::Diverged { t, .. } if (0.4..0.5).contains(&t)),
            "{failure:?}"
        );
        let failure = failure.to_string();
        assert!(
            failure.starts_with(&format!(
                "{} diverged: solution diverged at t = 0.4",
                c.baseline.short
            )),
            "{failure}"
        );
        // The summary JSON carries the message, as a string.
        let json = vocesc_core::output::controller_json(&c.baseline);
        assert_eq!(json["failure"].as_str(), Some(failure.as_str()));
        assert_eq!(json["status"], "failed");
        assert!(c.proposed.failure.is_none());
    }
}

#[test]
fn baseline_section_errors_are_located() {
    let good = std::fs::read_to_string(crate::common::model_path("compare_mass_spring")).unwrap();
    for (from, to, message) in [
        (
            "kind = \"ge2021\"",
            "kind = \"ge2022\"",
            "unknown baseline.kind `ge2022`",
        ),
        (
            "\ngamma = 100",
            "\ngamma = 100\nlambda = [1, 2]",
            "baseline.lambda does not apply",
        ),
        ("\ngamma = 100\n", "\n", "needs `gamma`"),
        (
            "variant = \"paper\"",
            "variant = \"papr\"",
            "unknown baseline.variant",
        ),
        ("\neta = 25", "\neta = -25", "baseline.eta must be positive"),
        (
            "q = [1.68]",
            "q = [1.68, 2]",
            "baseline.initial.q has 2 entries",
        ),
    ] {
        let text = good.replace(from, to);
        assert_ne!(text, good, "{from}");
        let e = Model::parse(&text, "m.toml", "m").unwrap_err().to_string();
        assert!(e.starts_with("m.toml:"), "{e}");
        assert!(e.contains(message), "want {message} in {e}");
    }
}
