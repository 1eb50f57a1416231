//! `vocesc tune` through the binary. Each proposal is checked by a full simulation of the written
//! model file (`vocesc simulate`, independent of the tuner's prediction), and the averaged
//! linearization against the characteristic polynomial of the averaged mass_spring derived by hand.

use std::path::{Path, PathBuf};
use std::process::Output;

use assert_cmd::Command;
use serde_json::Value as Json;
use vocesc_core::Model;

fn model_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(format!("{name}.toml"))
}

fn vocesc() -> Command {
    Command::cargo_bin("vocesc").expect("the vocesc binary is built for its tests")
}

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("vocesc-tune-{name}-"))
        .tempdir()
        .expect("a scratch folder")
}

fn run(args: &[&str]) -> Output {
    vocesc().args(args).output().expect("vocesc runs")
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// `vocesc simulate FILE` into `out`; its summary.json.
fn simulate(file: &Path, out: &Path) -> Json {
    let o = run(&["simulate", s(file), "--out", s(out), "--quiet"]);
    assert!(
        o.status.success(),
        "simulate {}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
}

fn settling(summary: &Json) -> f64 {
    summary["metrics"]["settling_time"]
        .as_f64()
        .unwrap_or_else(|| panic!("no settling time in {summary}"))
}

/// The number after `label` in `text`, e.g. "measured by a full-loop run: settling 5.591 s".
fn number_after(text: &str, label: &str) -> f64 {
    let at = text
        .find(label)
        .unwrap_or_else(|| panic!("no {label:?} in {text}"));
    let rest = &text[at + label.len()..];
    let end = rest
        .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
        .unwrap_or(rest.len());
    rest[..end]
        .trim_end_matches('.')
        .parse()
        .unwrap_or_else(|_| panic!("no number after {label:?}"))
}

/// Issue 11's acceptance: on mass_spring (its own gains settle in 10.2 s), `--settle 7` writes a
/// model file whose full loop settles within 7 s, and `vocesc simulate` on that file gives the
/// settling time and ripple the tuner printed as measured.
#[test]
fn issue_11_settle_7_on_mass_spring_is_met_by_the_written_file() {
    let dir = scratch("settle7");
    let o = run(&[
        "tune",
        s(&model_path("mass_spring")),
        "--settle",
        "7",
        "--out",
        s(dir.path()),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "tune: {}{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(
        stdout.contains("predicted") && stdout.contains("measured"),
        "{stdout}"
    );
    let file = dir.path().join("mass_spring_tuned.toml");
    let text = std::fs::read_to_string(&file).expect("the tuned file is written");
    assert!(text.starts_with("# Tuned by `vocesc tune"), "{text}");
    // A valid model file, with other gains than the original.
    let tuned = Model::load(&file).expect("the tuned file parses");
    let original = Model::load(model_path("mass_spring")).unwrap();
    assert_ne!(tuned.gains, original.gains);
    assert_eq!(tuned.parameters, original.parameters);
    assert_eq!(tuned.initial, original.initial);

    // The independent check: a full simulation of the written file.
    let summary = simulate(&file, &dir.path().join("sim"));
    let t = settling(&summary);
    assert!(t <= 7.0, "the tuned loop settles at {t} s, not within 7 s");
    // ... and the numbers the tuner wrote as measured are the simulation's.
    let measured = number_after(&text, "full-loop run: settling ");
    assert!(
        (measured - t).abs() <= 5e-4,
        "{measured} written, {t} simulated"
    );
    let ripple = summary["metrics"]["ripple"][0].as_f64().unwrap();
    let written = number_after(&text, &format!("settling {measured:.3} s, ripple "));
    assert!(
        (written - ripple).abs() <= 1e-3 * ripple,
        "{written} written, {ripple} simulated"
    );
}

/// The original gains do not meet 7 s (so the test above tests the tuner, not the model).
#[test]
fn the_original_gains_do_not_settle_within_7_s() {
    let dir = scratch("original");
    let t = settling(&simulate(&model_path("mass_spring"), dir.path()));
    assert!(t > 7.0 && (t - 10.2).abs() < 0.1, "{t}");
}

/// A target no gains can meet: exit status 1, the failed target and by how much; nothing written.
#[test]
fn impossible_settling_exits_1_with_the_reason() {
    let dir = scratch("impossible");
    let o = run(&[
        "tune",
        s(&model_path("mass_spring")),
        "--settle",
        "0.01",
        "--out",
        s(dir.path()),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("no gains in the ranges meet the targets"),
        "{err}"
    );
    assert!(
        err.contains("settling time (s): target 0.01000, best predicted"),
        "{err}"
    );
    assert!(err.contains(" over ("), "{err}");
    assert!(!dir.path().join("mass_spring_tuned.toml").exists());
}

/// A ripple target that needs a larger ω than allowed: the ripple is named as the failed target.
#[test]
fn a_ripple_out_of_reach_names_the_ripple() {
    let dir = scratch("ripple");
    // ω fixed at the file's 50 rad/s and a ≥ 0.3: the ripple 2a/ω is at least 0.012.
    let o = run(&[
        "tune",
        s(&model_path("mass_spring")),
        "--settle",
        "20",
        "--ripple",
        "0.005",
        "--vary",
        "omega=50",
        "--vary",
        "a=0.3:3",
        "--out",
        s(dir.path()),
        "--quiet",
    ]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    let best = number_after(&err, "ripple: target 0.005000, best predicted ");
    assert!((best - 0.012).abs() < 1e-3, "{err}");
}

/// `--help` explains the method and the exit statuses.
#[test]
fn help_says_how_and_the_exit_statuses() {
    let o = run(&["tune", "--help"]);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{out}");
    for needle in [
        "averaged system",
        "full loops",
        "_tuned.toml",
        "Exit status: 0",
        "--vary",
    ] {
        assert!(out.contains(needle), "{needle}: {out}");
    }
}

/// Bad input is exit status 2 with a located reason.
#[test]
fn bad_input_is_status_2() {
    for (args, needle) in [
        (vec!["--settle=-1"], "--settle must be a positive"),
        (vec!["--settle", "7", "--vary", "alpha=1:2"], "[esc] only"),
        (
            vec!["--settle", "7", "--vary", "k=-1:2"],
            "cannot reach or cross 0",
        ),
        (vec!["--settle", "99"], "beyond the model's horizon"),
    ] {
        let mut full = vec![
            "tune",
            model_path("mass_spring")
                .to_str()
                .unwrap()
                .to_owned()
                .leak(),
        ];
        full.extend(args.iter().copied());
        let o = run(&full);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// The roots of λ³ + b λ² + c λ + d (real coefficients, one real root found by Newton from 0,
/// the other two from the deflated quadratic).
fn cubic_roots(b: f64, c: f64, d: f64) -> [(f64, f64); 3] {
    let p = |x: f64| ((x + b) * x + c) * x + d;
    let dp = |x: f64| (3.0 * x + 2.0 * b) * x + c;
    let mut r = 0.0;
    for _ in 0..200 {
        r -= p(r) / dp(r);
    }
    assert!(
        p(r).abs() < 1e-9,
        "Newton did not converge: p({r}) = {}",
        p(r)
    );
    // λ³ + bλ² + cλ + d = (λ − r)(λ² + e λ + f)
    let e = b + r;
    let f = c + r * e;
    let disc = e * e - 4.0 * f;
    if disc >= 0.0 {
        [
            (r, 0.0),
            ((-e + disc.sqrt()) / 2.0, 0.0),
            ((-e - disc.sqrt()) / 2.0, 0.0),
        ]
    } else {
        let im = (-disc).sqrt() / 2.0;
        [(r, 0.0), (-e / 2.0, im), (-e / 2.0, -im)]
    }
}

/// The averaged mass_spring (paper Sec. III.A, models/mass_spring.toml) is linear:
/// x̄' = v̄, v̄' = −(α/m) x̄ − (β/m) v̄ + c ū (the dither's ⟨−(β/m) a sin θ⟩ is 0), ū' = −(k/2)·2(x̄ − x_d)·a.
/// Its Jacobian [[0, 1, 0], [−α/m, −β/m, c], [−k a, 0, 0]] has det(λI − J) =
/// λ³ + (β/m) λ² + (α/m) λ + c k a; Routh–Hurwitz: stable iff (β/m)(α/m) > c k a.
#[test]
fn slowest_averaged_eigenvalue_of_mass_spring_is_the_hand_derived_root() {
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let (m, alpha, beta, c) = (1.0, 20.0, 2.0, 3.0);
    for (k, a) in [
        (5.0, 0.3),
        (5.0, 0.5334838230116771),
        (2.0, 1.5),
        (12.0, 1.0),
        (30.0, 0.5),
    ] {
        let t = text
            .replace("k = 5\n", &format!("k = {k:?}\n"))
            .replace("a = [0.3]", &format!("a = [{a:?}]"));
        let model = Model::parse(&t, "mass_spring.toml", "mass_spring").unwrap();
        assert_eq!((model.gains.k.value, model.gains.a[0].value), (k, a));
        let lin = vocesc::tune::linear::linearize(&model, 32).unwrap();
        // The equilibrium: x = x_d, v = 0, c ū = α x_d / m.
        let eq = &lin.equilibrium;
        assert!((eq[0] - 1.0).abs() < 1e-9 && eq[1].abs() < 1e-9, "{eq:?}");
        assert!((eq[2] - alpha / (m * c)).abs() < 1e-8, "{eq:?}");
        let roots = cubic_roots(beta / m, alpha / m, c * k * a);
        let slowest = roots
            .iter()
            .copied()
            .max_by(|x, y| x.0.total_cmp(&y.0))
            .unwrap();
        let got = lin.slowest;
        assert!(
            (got.re - slowest.0).abs() < 1e-6 && (got.im.abs() - slowest.1.abs()).abs() < 1e-6,
            "k = {k}, a = {a}: linearization {got}, by hand {slowest:?} (all {roots:?})"
        );
        assert_eq!(
            got.re < 0.0,
            (beta / m) * (alpha / m) > c * k * a,
            "Routh–Hurwitz at k = {k}, a = {a}: {got}"
        );
    }
}

/// A coordinate on which neither f nor J depends has no equilibrium position. Here y is added to
/// mass_spring, driven to a steady drift ẏ = 2 by ÿ = −γ(ẏ − 2) and not moved by û (c₂ = 0):
/// the linearization must leave y's position out, find the relative equilibrium (x, ẋ, ẏ, ū) =
/// (x_d, 0, 2, α x_d/(m c)) and have as eigenvalues the three roots of mass_spring's cubic above
/// and −γ — not the zero eigenvalue y's position would add.
#[test]
fn a_cyclic_coordinate_is_left_out_of_the_linearization() {
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let (m, alpha, beta, c, k, a) = (1.0, 20.0, 2.0, 3.0, 5.0, 0.3);
    for gamma in [0.05, 5.0] {
        let t = text
            .replace("coordinates = [\"x\"]", "coordinates = [\"x\", \"y\"]")
            .replace(
                "f = [\"-(alpha/m)*x - (beta/m)*x_dot\"]",
                &format!("f = [\"-(alpha/m)*x - (beta/m)*x_dot\", \"-{gamma:?}*(y_dot - 2)\"]"),
            )
            .replace("units = { x = \"m\" }", "units = { x = \"m\", y = \"m\" }")
            .replace("c = [3]", "c = [3, 0]")
            .replace("a = [0.3]", "a = [0.3, 0.1]")
            .replace("q = [3]", "q = [3, 0]")
            .replace("q_dot = [0]", "q_dot = [0, 0]");
        let model = Model::parse(&t, "cyclic.toml", "cyclic").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(model.coordinates, ["x", "y"]);
        let lin = vocesc::tune::linear::linearize(&model, 32).unwrap();
        assert_eq!(lin.cyclic, ["y"]);
        // States (x, y, ẋ, ẏ, û).
        let eq = &lin.equilibrium;
        assert!(
            lin.residual < 1e-9,
            "γ = {gamma}: residual {}",
            lin.residual
        );
        assert!((eq[0] - 1.0).abs() < 1e-9 && eq[2].abs() < 1e-9, "{eq:?}");
        assert!((eq[3] - 2.0).abs() < 1e-9, "γ = {gamma}: ẏ* = {}", eq[3]);
        assert!((eq[4] - alpha / (m * c)).abs() < 1e-8, "{eq:?}");
        let mut want: Vec<(f64, f64)> = cubic_roots(beta / m, alpha / m, c * k * a).to_vec();
        want.push((-gamma, 0.0));
        assert_eq!(lin.eigenvalues.len(), want.len(), "{:?}", lin.eigenvalues);
        let mut got = lin.eigenvalues.clone();
        for (re, im) in &want {
            let i = got
                .iter()
                .position(|z| (z.re - re).abs() < 1e-6 && (z.im.abs() - im.abs()).abs() < 1e-6)
                .unwrap_or_else(|| {
                    panic!(
                        "γ = {gamma}: no eigenvalue {re} ± {im}i in {:?}",
                        lin.eigenvalues
                    )
                });
            got.remove(i);
        }
        let slowest = want.iter().map(|w| w.0).fold(f64::NEG_INFINITY, f64::max);
        assert!(
            (lin.slowest.re - slowest).abs() < 1e-6,
            "γ = {gamma}: {}",
            lin.slowest
        );
    }
}
