//! The `vocesc` binary: real runs, files and exit codes.

use std::path::Path;

use crate::common::{model_path, scratch, vocesc};

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
        .collect();
    (header, rows)
}

#[test]
fn simulate_writes_trajectory_averaged_and_summary() {
    let guard = scratch("simulate");
    let out = guard.path().to_path_buf();
    let status = vocesc()
        .args(["simulate", model_path("flapper").to_str().unwrap()])
        .args(["--t-end", "0.5", "--samples", "51", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let expected = ["t", "z", "phi", "z_dot", "phi_dot", "u_hat"];
    for file in ["trajectory.csv", "averaged.csv"] {
        let (header, rows) = read_csv(&out.join(file));
        assert_eq!(header, expected, "{file}");
        assert_eq!(rows.len(), 51, "{file}");
        assert_eq!(rows[0][0], 0.0);
        assert_eq!(rows[50][0], 0.5);
        assert!(rows
            .iter()
            .all(|r| r.len() == 6 && r.iter().all(|v| v.is_finite())));
        // Initial state of the flapper is all zeros.
        assert!(
            rows[0][1..].iter().all(|&v| v == 0.0),
            "{file}: {:?}",
            rows[0]
        );
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["model"], "flapper");
    assert_eq!(summary["status"], "ok");
    assert_eq!(summary["settings"]["t_end"], 0.5);
    assert_eq!(summary["settings"]["integrator"], "rk4");
    let m = &summary["metrics"];
    for key in [
        "final_mean_q",
        "settling_time",
        "ripple",
        "predicted_ripple",
        "final_mean_u_hat",
        "control_effort",
        "lyapunov",
    ] {
        assert!(m.get(key).is_some(), "metrics.{key} missing: {m}");
    }
    assert_eq!(m["final_mean_q"].as_array().unwrap().len(), 2);
    // The human summary names the coordinates.
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(
        stdout.contains("settles at the target (z = 1)")
            && stdout.contains("  z  ")
            && stdout.contains("  phi  "),
        "{stdout}"
    );
}

#[test]
fn overrides_change_the_run() {
    let guard = scratch("overrides");
    let out = guard.path().to_path_buf();
    let status = vocesc()
        .args([
            "simulate",
            model_path("mass_spring").to_str().unwrap(),
            "--quiet",
        ])
        .args([
            "--t-end",
            "1",
            "--omega",
            "80",
            "--samples",
            "11",
            "--integrator",
            "dp5",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["settings"]["omega"], 80.0);
    assert_eq!(summary["settings"]["integrator"], "dp5");
    let (_, rows) = read_csv(&out.join("trajectory.csv"));
    assert_eq!(rows.len(), 11);
}

#[test]
fn bad_model_exits_2_with_file_line_column() {
    let guard = scratch("bad");
    let dir = guard.path().to_path_buf();
    let path = dir.join("bad.toml");
    let text = std::fs::read_to_string(model_path("mass_spring"))
        .unwrap()
        .replace("-(alpha/m)*x", "-(alpah/m)*x");
    std::fs::write(&path, &text).unwrap();
    let out = vocesc()
        .args(["simulate", path.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let line = text.lines().position(|l| l.contains("alpah")).unwrap() + 1;
    let col = text.lines().nth(line - 1).unwrap().find("alpah").unwrap() + 1;
    let want = format!("{}:{line}:{col}:", path.display());
    assert!(stderr.contains(&want), "want {want} in:\n{stderr}");
    assert!(stderr.contains("unknown name `alpah`"), "{stderr}");
}

#[test]
fn bad_option_exits_2() {
    let out = vocesc()
        .args([
            "simulate",
            model_path("mass_spring").to_str().unwrap(),
            "--t-end",
            "-3",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let missing = vocesc()
        .args(["simulate", "no/such/model.toml"])
        .output()
        .unwrap();
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such/model.toml"));
}

/// ẍ = 10x with no useful control: x = cosh(√10 t), and ẋ = √10·sinh(√10 t) passes the bound
/// 1e6 first, at t = asinh(1e6/√10)/√10 ≈ 4.2240 s. The run must stop there, say when, exit 1 and keep the samples.
#[test]
fn divergence_exits_1_and_says_when() {
    let guard = scratch("diverge");
    let dir = guard.path().to_path_buf();
    let path = dir.join("unstable.toml");
    std::fs::write(
        &path,
        r#"
[plant]
coordinates = ["x"]
f = ["10*x"]
J = "x^2"
[esc]
c = [0]
a = [0]
k = 0
omega = 50
[initial]
q = [1]
[simulation]
t_end = 10
samples = 101
bound = 1e6
"#,
    )
    .unwrap();
    let out = vocesc()
        .args(["simulate", path.to_str().unwrap(), "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let t_blow = (1e6 / 10f64.sqrt()).asinh() / 10f64.sqrt();
    let t: f64 = stderr
        .split("at t = ")
        .nth(1)
        .and_then(|s| {
            s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                .next()
        })
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no time in: {stderr}"));
    assert!(
        (t - t_blow).abs() < 1e-3,
        "diverged at {t}, expected {t_blow}"
    );
    let (_, rows) = read_csv(&dir.join("out").join("trajectory.csv"));
    // Samples every 0.1 s up to the blow-up: 0.0 .. 4.2.
    assert_eq!(rows.len(), 43);
    let summary = std::fs::read_to_string(dir.join("out").join("summary.json")).unwrap();
    assert!(summary.contains("\"status\": \"failed\""), "{summary}");
}

/// A stiff spring (α = 1e6, ω_n = 1000 rad/s against ω = 50): the full loop at h ≈ 1e-4 s is
/// well inside RK4's stability limit (h·ω_n = 0.1 < 2.8). Its averaged system makes the adaptive
/// method exceed its budget over 5 s (about 32,000 DP5 steps per second against the loop's
/// 10,000 RK4 steps) and falls back to fixed steps: at the loop's step it runs (h·ω_n = 0.1); at
/// T/8 = 0.0157 s (h·ω_n = 15.7) it diverged in its second step and the loop's trajectory was
/// not written.
#[test]
fn a_stiff_springs_averaged_system_falls_back_to_the_loops_step() {
    let guard = scratch("stiff");
    let dir = guard.path().to_path_buf();
    let body = std::fs::read_to_string(model_path("mass_spring"))
        .unwrap()
        .replace("alpha = 20 ", "alpha = 1e6 ");
    assert!(body.contains("alpha = 1e6"), "the alpha line was replaced");
    let path = dir.join("stiff.toml");
    std::fs::write(&path, body).unwrap();
    let out = vocesc()
        .args(["simulate", path.to_str().unwrap(), "--t-end", "5", "--out"])
        .arg(dir.join("out"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.join("out").join("summary.json")).unwrap(),
    )
    .unwrap();
    let method = summary["averaged_method"].as_str().unwrap();
    assert!(
        method.contains("integrated with fixed-step RK4 (h = 9.9971e-5 s, the full loop's step)"),
        "{method}"
    );
    for file in ["trajectory.csv", "averaged.csv"] {
        let (_, rows) = read_csv(&dir.join("out").join(file));
        assert_eq!(rows.len(), 2501, "{file}");
        assert_eq!(rows.last().unwrap()[0], 5.0, "{file}");
    }
}

#[test]
fn runs_too_large_for_memory_are_refused_up_front() {
    // A run of many periods is no longer refused for its metric grid (the metrics stream); one of
    // 1.6e10 RK4 steps still is, and so is an output that cannot fit.
    for args in [
        ["--omega", "1e9", "--t-end", "25"],
        ["--samples", "100000000", "--t-end", "1"],
        ["--omega", "1e300", "--t-end", "1"],
    ] {
        let out = vocesc()
            .args(["simulate", model_path("mass_spring").to_str().unwrap()])
            .args(args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains("invalid setting"), "{args:?}: {stderr}");
    }
}

#[test]
fn verify_and_fmu_are_subcommands_of_vocesc() {
    let ok = vocesc()
        .args([
            "verify",
            "--quiet",
            model_path("mass_spring").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(
        ok.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&ok.stderr)
    );
    assert!(String::from_utf8_lossy(&ok.stdout).contains("result: ok"));
    let guard = scratch("verify-bad");
    let bad = guard.path().join("bad.toml");
    std::fs::write(&bad, "[plant]\ncoordinates = [\"x\"]\n").unwrap();
    let o = vocesc().args(["verify"]).arg(&bad).output().unwrap();
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(String::from_utf8_lossy(&o.stderr).contains("bad.toml:"));
    let help = vocesc().args(["fmu", "--help"]).output().unwrap();
    assert!(help.status.success());
    assert!(String::from_utf8_lossy(&help.stdout).contains("--reference"));
}

/// `--lifted` adds the lifted trajectory to figure.png and changes no data; summary.json
/// carries the predicted ripple (2|A|/ω for mass_spring: 2·0.3/50) either way.
#[test]
fn lifted_overlay_changes_only_the_figure() {
    let guard = scratch("lifted");
    let run = |dir: &str, lifted: bool| {
        let out = guard.path().join(dir);
        let mut cmd = vocesc();
        cmd.args([
            "simulate",
            model_path("mass_spring").to_str().unwrap(),
            "--quiet",
            "--t-end",
            "1",
            "--out",
            out.to_str().unwrap(),
        ]);
        if lifted {
            cmd.arg("--lifted");
        }
        assert!(cmd.output().unwrap().status.success());
        out
    };
    let (plain, lifted) = (run("plain", false), run("lifted", true));
    for file in ["trajectory.csv", "averaged.csv"] {
        assert_eq!(
            std::fs::read(plain.join(file)).unwrap(),
            std::fs::read(lifted.join(file)).unwrap(),
            "{file}"
        );
    }
    assert_ne!(
        std::fs::read(plain.join("figure.png")).unwrap(),
        std::fs::read(lifted.join("figure.png")).unwrap()
    );
    let summary = |dir: &Path| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
    };
    // The summaries differ only in wall-clock times.
    assert_eq!(summary(&plain)["metrics"], summary(&lifted)["metrics"]);
    let summary = summary(&plain);
    let predicted = summary["metrics"]["predicted_ripple"][0].as_f64().unwrap();
    assert!((predicted - 0.012).abs() < 1e-9, "{predicted}");
}

/// `--averaged exact` integrates verify's closed-form average (fixed steps: it has kinks) and
/// lands where core's quadrature average does on the friction + drag plant; the JSON says which.
#[test]
fn exact_average_matches_the_quadrature_average_in_simulate() {
    let guard = scratch("exact");
    let run = |averaged: &str| {
        let out = guard.path().join(averaged);
        let o = vocesc()
            .args([
                "simulate",
                model_path("friction_drag").to_str().unwrap(),
                "--quiet",
                "--t-end",
                "10",
                "--averaged",
                averaged,
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let (_, rows) = read_csv(&out.join("averaged.csv"));
        let s: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        (rows, s.to_string())
    };
    let (quad, _) = run("quadrature");
    let (exact, summary) = run("exact");
    assert!(summary.contains("fixed-step RK4"), "{summary}");
    assert_eq!(quad.len(), exact.len());
    for (a, b) in quad.iter().zip(&exact) {
        for (x, y) in a.iter().zip(b) {
            assert!((x - y).abs() <= 1e-7 * (1.0 + x.abs()), "{a:?} vs {b:?}");
        }
    }
}

#[test]
fn simulate_prints_a_short_summary_with_a_verdict_and_more_with_verbose() {
    let guard = scratch("summary");
    let run = |extra: &[&str]| {
        let o = vocesc()
            .args([
                "simulate",
                model_path("mass_spring").to_str().unwrap(),
                "--out",
            ])
            .arg(guard.path())
            .args(extra)
            .env("NO_COLOR", "1")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let text = run(&[]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(guard.path().join("summary.json")).unwrap())
            .unwrap();
    let settle = summary["metrics"]["settling_time"].as_f64().unwrap();
    // Issue 11: today's gains settle mass_spring in 10.2 s.
    assert!((settle - 10.2).abs() < 0.05, "{settle}");
    assert!(
        text.contains(&format!(
            "verdict: settles at the target (x = 1): yes — the period-mean stays within ±0.1000 of it from t = {settle:.3} s to t_end = 25 s"
        )),
        "{text}"
    );
    assert!(
        !text.contains("Lyapunov") && !text.contains('\x1b'),
        "{text}"
    );
    assert!(text.lines().count() <= 6, "{text}");
    let verbose = run(&["--verbose"]);
    assert!(
        verbose.contains("Lyapunov rate") && verbose.contains("steps in"),
        "{verbose}"
    );
    // Stopped before it settles: the verdict says no, with the final error against the band.
    let short = run(&["--t-end", "8"]);
    assert!(
        short.contains("settles at the target (x = 1): no — the final period-mean error"),
        "{short}"
    );
}

#[test]
fn compare_ends_with_a_verdict() {
    let guard = scratch("compare-verdict");
    let o = vocesc()
        .args([
            "compare",
            model_path("compare_pendulum").to_str().unwrap(),
            "--out",
        ])
        .arg(guard.path())
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&o.stdout);
    // Suttner 2022's controller as the paper states it (the default variant) diverges on the
    // pendulum at t ≈ 0.42 s; the verdict must say so rather than compare settling times.
    assert!(
        text.contains("verdict: proposed settles first: yes — Suttner2022 stops early: solution diverged at t ="),
        "{text}"
    );
}

#[test]
fn dop853_is_selectable_on_the_command_line() {
    let guard = scratch("dop853");
    let run = |dir: &str, args: &[&str]| {
        let out = guard.path().join(dir);
        let o = vocesc()
            .args([
                "simulate",
                model_path("mass_spring").to_str().unwrap(),
                "--quiet",
            ])
            .args(["--t-end", "2", "--samples", "201", "--out"])
            .arg(&out)
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        out
    };
    let dop = run(
        "dop",
        &[
            "--integrator",
            "dop853",
            "--rtol",
            "1e-10",
            "--atol",
            "1e-10",
        ],
    );
    let reference = run(
        "ref",
        &["--integrator", "dp5", "--rtol", "1e-13", "--atol", "1e-13"],
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dop.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["settings"]["integrator"], "dop853", "{summary}");
    assert_eq!(summary["settings"]["rtol"], 1e-10, "{summary}");
    let (_, a) = read_csv(&dop.join("trajectory.csv"));
    let (_, b) = read_csv(&reference.join("trajectory.csv"));
    let worst = a
        .iter()
        .zip(&b)
        .flat_map(|(r, s)| r.iter().zip(s).map(|(x, y)| (x - y).abs()))
        .fold(0.0, f64::max);
    // At rtol 1e-10 the loop's trajectory is good to a few 1e-9 (core's DOP853 test measures 5e-9
    // against the same reference); a wrong method or lost tolerance is far off.
    assert!(worst > 1e-11 && worst < 3e-8, "{worst:e}");
    // The tolerances belong to the adaptive methods.
    let o = vocesc()
        .args(["simulate", model_path("mass_spring").to_str().unwrap()])
        .args(["--integrator", "dop853", "--steps-per-period", "100"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr)
        .contains("--steps-per-period applies to --integrator rk4"));
}
