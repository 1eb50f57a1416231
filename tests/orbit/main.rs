//! `vocesc orbit` through the binary, against analytic references: mass_spring's loop is linear
//! in x, so its orbit's x is the forced response to 0.3·ω cos ωt plus the response to û's ripple
//! (about 3e-7 here); the first harmonic alone gives the ripple 2·0.3ω/|20 − ω² + 2iω|. Its mean is
//! x* = 1 exactly: x − 1 has only odd harmonics (J = (x − 1)² then has only even ones, so
//! dû/dt = kJ·ω cos ωt only odd ones, and the plant maps odd harmonics to odd harmonics), a
//! half-wave symmetry the orbit keeps.

use serde_json::Value as Json;

#[path = "../common/mod.rs"]
mod common;
use common::{model_path, run, s, scratch};

/// Peak-to-peak of x's first harmonic on mass_spring at ω (m = 1, α = 20, β = 2, a = 0.3).
fn first_harmonic_ripple(omega: f64) -> f64 {
    let re = 20.0 - omega * omega;
    let im = 2.0 * omega;
    2.0 * 0.3 * omega / (re * re + im * im).sqrt()
}

#[test]
fn mass_spring_orbit_has_the_analytic_mean_and_ripple() {
    let dir = scratch("mass-spring");
    let o = run(&[
        "orbit",
        s(&model_path("mass_spring")),
        "--out",
        s(dir.path()),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("periodic orbit found at ω = 50"), "{out}");
    assert!(out.contains("stability: stable"), "{out}");
    let json: Json =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("orbit.json")).unwrap())
            .unwrap();
    assert_eq!(json["schema_version"], 1);
    let x = &json["states"][0];
    assert_eq!(x["name"], "x");
    let mean = x["mean"].as_f64().unwrap();
    assert!((mean - 1.0).abs() < 1e-8, "mean x = {mean}, x* = 1");
    let ripple = x["ripple"].as_f64().unwrap();
    let want = first_harmonic_ripple(50.0);
    assert!((want - 0.0120870).abs() < 1e-7, "reference {want}");
    assert!((ripple - want).abs() < 1e-6, "ripple {ripple} vs {want}");
    // The ripple averaging predicts, 2|A|/ω, is 0.012: the orbit's differs by 0.7%.
    let leading = x["predicted_ripple"]["leading"].as_f64().unwrap();
    assert!((leading - 0.012).abs() < 1e-15, "{leading}");
    // One dense period in orbit.csv: t from 0 to T, x starting at the orbit's start.
    let csv = std::fs::read_to_string(dir.path().join("orbit.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,phase,x,x_dot,u_hat"));
    let last: Vec<f64> = lines
        .last()
        .unwrap()
        .split(',')
        .map(|c| c.parse().unwrap())
        .collect();
    assert!((last[0] - 2.0 * std::f64::consts::PI / 50.0).abs() < 1e-12);
    assert!((last[1] - 1.0).abs() < 1e-12);
    let start = x["start"].as_f64().unwrap();
    assert!(
        (last[2] - start).abs() < 1e-8,
        "x(T) = {} vs x(0) = {start}",
        last[2]
    );
}

#[test]
fn continuation_in_omega_follows_the_analytic_ripple() {
    let dir = scratch("continue");
    let o = run(&[
        "orbit",
        s(&model_path("mass_spring")),
        "--continue",
        "omega=25:100",
        "--points",
        "9",
        "--out",
        s(dir.path()),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(dir.path().join("continuation.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let rows: Vec<Vec<String>> = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 9, "{csv}");
    for r in &rows {
        let omega: f64 = r[col("omega")].parse().unwrap();
        let ripple: f64 = r[col("ripple_x")].parse().unwrap();
        let want = first_harmonic_ripple(omega);
        // û's ripple adds to x's at ω ≥ 25 less than 1e-5 relative (its force 3û is ~1e-3 of A·ω).
        assert!(
            (ripple - want).abs() < 2e-5 * want,
            "ω = {omega}: ripple {ripple} vs {want}"
        );
        let mean: f64 = r[col("mean_x")].parse().unwrap();
        assert!((mean - 1.0).abs() < 1e-8, "ω = {omega}: mean x {mean}");
    }
    let json: Json = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("continuation.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["ends"][0]["kind"], "reached");
    assert!(dir.path().join("continuation.png").exists());
}

#[test]
fn no_orbit_is_exit_1_with_the_best_residual() {
    // x'' = 1 + a·ω cos ωt with c = 0: ẋ grows by T every period, so no periodic orbit exists.
    // (sign_sin, used before, only made Newton fail; it converges there since core's own trig.)
    let dir = scratch("drift");
    let model = dir.path().join("drift.toml");
    std::fs::write(
        &model,
        "[plant]\ncoordinates = [\"x\"]\nf = [\"1\"]\nJ = \"(x - 1)^2\"\n\
         minimizer = { x = 1 }\n[esc]\nc = [0]\na = [0.3]\nk = 5\nomega = 50\n\
         [initial]\nq = [0]\n[simulation]\nt_end = 1\n",
    )
    .unwrap();
    let o = run(&["orbit", s(&model), "--warm-up", "1", "--out", s(dir.path())]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no periodic orbit found"), "{err}");
    assert!(err.contains("best residual"), "{err}");
    assert!(err.contains("x = "), "the best iterate is printed: {err}");
}

#[test]
fn a_loop_that_diverges_within_a_period_says_when() {
    let dir = scratch("blowup");
    let model = dir.path().join("blowup.toml");
    // x'' = 1e6 (1 + x²) with c = 0: no equilibrium, and x blows up within milliseconds.
    std::fs::write(
        &model,
        "[plant]\ncoordinates = [\"x\"]\nf = [\"1e6*(1 + x^2)\"]\nJ = \"(x - 1)^2\"\n\
         minimizer = { x = 1 }\n[esc]\nc = [0]\na = [0.3]\nk = 5\nomega = 50\n\
         [initial]\nq = [0]\n[simulation]\nt_end = 1\n",
    )
    .unwrap();
    let o = run(&["orbit", s(&model), "--out", s(dir.path())]);
    assert_eq!(
        o.status.code(),
        Some(1),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("diverged at t = "), "{err}");
}

#[test]
fn bad_input_is_exit_2() {
    let dir = scratch("bad");
    let ms = model_path("mass_spring");
    for args in [
        vec!["--continue", "zeta=1:2"],
        vec!["--continue", "omega=5"],
        vec!["--continue", "omega=50:10"],
        vec!["--omega", "-3"],
        vec!["--continue", "omega=10:50", "--from", "70"],
    ] {
        let mut all = vec!["orbit", s(&ms), "--out", s(dir.path())];
        all.extend(args.iter().copied());
        let o = run(&all);
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.starts_with("error: "), "{args:?}: {err}");
    }
    let o = run(&["orbit", "no/such/model.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no/such/model.toml"));
}
