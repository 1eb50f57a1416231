//! The settling verdict of `vocesc simulate` (src/settle.rs) on plants whose averaged loop is
//! linear, against its characteristic polynomial solved here by hand: a stay in the band counts
//! only for the longest of 10 dither periods, 20% of the run and 3 time constants of the slowest
//! mode, and an unstable averaged equilibrium is said with its doubling time.

use serde_json::Value;

use crate::common::{model_path, scratch, vocesc};

/// The real root of the monic cubic s³ + b s² + c s + d in [lo, hi] (a sign change), by
/// bisection, and the real part of the other two roots, −(b + r)/2 (their sum is −b − r).
fn cubic(b: f64, c: f64, d: f64, (mut lo, mut hi): (f64, f64)) -> (f64, f64) {
    let p = |s: f64| ((s + b) * s + c) * s + d;
    assert!(p(lo) * p(hi) < 0.0, "no sign change on [{lo}, {hi}]");
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if (p(mid) < 0.0) == (p(lo) < 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let r = 0.5 * (lo + hi);
    (r, -(b + r) / 2.0)
}

/// `vocesc simulate` at `t_end`: its verdict line and summary.json's `settles`.
fn simulate(model: &std::path::Path, t_end: &str) -> (String, Value) {
    let guard = scratch("settle");
    let out = vocesc()
        .args([
            "simulate",
            model.to_str().unwrap(),
            "--t-end",
            t_end,
            "--out",
        ])
        .arg(guard.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line = stdout
        .lines()
        .find(|l| l.contains("verdict:"))
        .unwrap_or_else(|| panic!("no verdict: {stdout}"))
        .to_string();
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(guard.path().join("summary.json")).unwrap())
            .unwrap();
    (line, summary["settles"].clone())
}

fn zoo(name: &str) -> std::path::PathBuf {
    model_path(&format!("zoo/{name}"))
}

/// lightly_damped (issue 28): the averaged loop x'' = −25x − 0.02x' + 10u, u' = −0.2(x − 1) has
/// s³ + 0.02s² + 25s + 2, whose complex pair has real part +0.0300 (Routh: 0.02·25 < 2). Main
/// said "settles: yes" at t_end = 40 s; over 40 s the loop ends outside the band, and the verdict
/// is no, naming the instability and its doubling time ln 2/0.0300 = 23.1 s.
#[test]
fn an_unstable_averaged_loop_is_named_with_its_doubling_time() {
    let (r, re) = cubic(0.02, 25.0, 2.0, (-1.0, 0.0));
    assert!(
        (r + 0.08).abs() < 2e-3 && (re - 0.03).abs() < 1e-3,
        "{r} {re}"
    );
    let (line, settles) = simulate(&zoo("lightly_damped"), "40");
    assert!(
        line.contains(": no —") && line.contains("unstable"),
        "{line}"
    );
    let got = settles["slowest_re"].as_f64().unwrap();
    assert!(
        (got - re).abs() <= 1e-4 * re.abs().max(1e-3) + 1e-6,
        "{got} against {re}"
    );
    let doubling = std::f64::consts::LN_2 / re;
    assert!(
        line.contains(&format!("doubling time {doubling:.3} s")),
        "{line} ({doubling})"
    );
    assert_eq!(settles["verdict"], "no");
}

/// inverted_pendulum (paper III.B), linearized at θ* = 2 by hand: θ'' = (g/L)·cos 2·δθ −
/// 10δθ' + u, u' = −(k/2)·2δθ·a = −δθ, so s³ + 10s² − 9.81·cos(2)·s + 1. Its complex pair has real
/// part −0.2075: 3τ = 14.457 s. The loop enters the band at 23.38 s; over 25 s that stay is too
/// short (undetermined, with a run to 23.38 + 14.457 s), over 40 s it is enough (yes).
#[test]
fn a_short_stay_is_undetermined_and_a_long_one_settles() {
    let c = -9.81 * 2f64.cos();
    let (_, re) = cubic(10.0, c, 1.0, (-20.0, -5.0));
    let required = 3.0 / -re;
    assert!((required - 14.457).abs() < 1e-2, "{required}");
    let (line, settles) = simulate(&model_path("inverted_pendulum"), "25");
    assert_eq!(settles["verdict"], "undetermined", "{line}");
    let entered = settles["entered"].as_f64().unwrap();
    assert!((entered - 23.38).abs() < 0.01, "{entered}");
    let run_to = settles["run_to"].as_f64().unwrap();
    assert!(
        (run_to - (entered + required)).abs() < 1e-3 * required,
        "{run_to}"
    );
    assert!(
        line.contains("undetermined") && line.contains("run to at least t = "),
        "{line}"
    );
    let (line, settles) = simulate(&model_path("inverted_pendulum"), "40");
    assert_eq!(settles["verdict"], "yes", "{line}");
    let got = settles["required_stay"].as_f64().unwrap();
    assert!(
        (got - required).abs() < 1e-3 * required,
        "{got} against {required}"
    );
}

/// quartic_J: J = (x − 1)⁴ has a zero Hessian at x*, so the averaged loop's learning law has a
/// zero linearization (u' ∝ (x − 1)³) and the slowest eigenvalue is 0: no time constant bounds
/// the approach, and no run length makes the verdict "yes".
#[test]
fn a_flat_minimum_never_settles_by_linearization() {
    let (line, settles) = simulate(&zoo("quartic_J"), "60");
    assert_ne!(settles["verdict"], "yes", "{line}");
    let re = settles["slowest_re"].as_f64().unwrap_or(0.0);
    assert!(re.abs() < 1e-6, "{re}");
}
