//! `vocesc tune` through the binary. Each proposal is checked by a full simulation of the written
//! model file (`vocesc simulate`, independent of the tuner's prediction), and the averaged
//! linearization against the characteristic polynomial of the averaged mass_spring derived by hand.

use std::path::{Path, PathBuf};

use serde_json::Value as Json;
use vocesc_core::Model;

#[path = "../common/mod.rs"]
mod common;
use common::{model_path, run, s, scratch};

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
        "exact periodic orbit",
        "_candidates.csv",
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

/// zoo/stiff.toml (ω_n = √(α/m) = 100 rad/s) made to settle within a test: c = 100, k = 50,
/// ω = 150 rad/s (the validity indicators say first-order averaging does not hold: largest 4.19),
/// started near its orbit (x = 1.2, û = α x_d / c = 100, so the transient stays in the orbit's
/// basin; from x = 3, û = 0 the loop diverges within 0.1 s), t_end = 25 s. `vocesc orbit` on it: a
/// stable periodic orbit with mean x = x_d, ripple 0.007198 and decay rate 0.270 1/s (averaging's
/// linearization: 0.150 1/s); at the zoo file's own gains (c = 3, k = 5, ω = 50) the orbit is
/// unstable (max|μ| = 1.0000189) where averaging's linearization says stable.
fn stiff_near_its_orbit(dir: &Path) -> PathBuf {
    let text = std::fs::read_to_string(
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models/zoo/stiff.toml"),
    )
    .unwrap();
    let t = text
        .replace("c = [3]\n", "c = [100]\n")
        .replace("k = 5\n", "k = 50\n")
        .replace("omega = 50\n", "omega = 150\n")
        .replace("q = [3]\n", "q = [1.2]\n")
        .replace("u_hat = 0\n", "u_hat = 100\n")
        .replace("t_end = 5\n", "t_end = 25\n");
    let model = Model::parse(&t, "stiff_orbit.toml", "stiff_orbit").unwrap();
    assert_eq!(
        (
            model.gains.c[0].value,
            model.gains.k.value,
            model.gains.omega.value,
            model.initial.q[0],
            model.initial.u_hat,
            model.simulation.t_end
        ),
        (100.0, 50.0, 150.0, 1.2, 100.0, 25.0),
        "the replacements took"
    );
    let path = dir.join("stiff_orbit.toml");
    std::fs::write(&path, t).unwrap();
    path
}

/// Issue 30 item 6: where the validity indicators say averaging does not hold, tune judges the
/// candidates by their exact periodic orbit, says so for the proposal, and the full-loop run of
/// the written file agrees with the orbit: it settles within the target, and its last period's
/// ripple is the orbit's. `--settle 12` is not met by the file's own k = 50 (the orbit's estimate
/// is 11.1 s, over the 10% margin), so the proposal changes k; by the averaged system alone no
/// candidate would be admissible here (exit 1).
#[test]
fn issue_30_tune_judges_by_the_exact_orbit_where_averaging_does_not_hold() {
    let dir = scratch("orbit");
    let model = stiff_near_its_orbit(dir.path());
    let validity = verify::validity::indicators(&Model::load(&model).unwrap())
        .unwrap()
        .largest_value();
    assert!(
        validity >= verify::validity::FAILS_FROM,
        "the plant must be outside averaging's validity region: largest indicator {validity}"
    );
    let o = run(&[
        "tune",
        s(&model),
        "--settle",
        "12",
        "--vary",
        "k=20:100",
        "--vary",
        "omega=150",
        "--vary",
        "a=0.3",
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
        stdout.contains(
            "judged by the exact periodic orbit (averaging does not hold: largest validity \
             indicator"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("exact orbit stable"), "{stdout}");
    assert!(
        !stdout.contains("judged by the averaged system"),
        "{stdout}"
    );
    assert!(
        stdout.contains("64 of 64 candidates judged by the exact periodic orbit"),
        "{stdout}"
    );
    let file = dir.path().join("stiff_orbit_tuned.toml");
    let text = std::fs::read_to_string(&file).expect("the tuned file is written");
    assert!(
        text.contains("# Predicted from the exact periodic orbit"),
        "{text}"
    );
    assert!(text.contains(": k 50.00 -> "), "the gains changed: {text}");
    // Every candidate's judge is recorded: here all by the orbit.
    let csv = std::fs::read_to_string(dir.path().join("stiff_orbit_candidates.csv")).unwrap();
    let judges = judges(&csv);
    assert_eq!(judges.len(), 64, "{csv}");
    assert!(judges.iter().all(|j| j == "orbit"), "{csv}");
    // The independent check: a full simulation of the written file settles within the target at
    // the time the tuner wrote as measured ...
    let summary = simulate(&file, &dir.path().join("sim"));
    let t = settling(&summary);
    assert!(
        t <= 12.0,
        "the tuned loop settles at {t} s, not within 12 s"
    );
    let measured = number_after(&text, "full-loop run: settling ");
    assert!(
        (measured - t).abs() <= 5e-4,
        "{measured} written, {t} simulated"
    );
    // ... and its steady ripple is the orbit's: the orbit is the loop's steady state.
    let ripple = summary["metrics"]["ripple"][0].as_f64().unwrap();
    let predicted = number_after(&text, " s, ripple ");
    assert!(
        (predicted - ripple).abs() <= 2e-3 * ripple,
        "orbit's ripple {predicted}, simulated {ripple}"
    );
}

/// Where averaging holds (mass_spring), tune judges by the averaged system, as before issue 30.
#[test]
fn issue_30_mass_spring_is_still_judged_by_the_averaged_system() {
    let dir = scratch("averaged");
    let o = run(&[
        "tune",
        s(&model_path("mass_spring")),
        "--settle",
        "7",
        "--vary",
        "k=5",
        "--vary",
        "omega=50",
        "--vary",
        "a=0.3:3",
        "--out",
        s(dir.path()),
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(
        o.status.success(),
        "tune: {}{stdout}",
        String::from_utf8_lossy(&o.stderr)
    );
    // The proposal's line, under its table.
    assert!(
        stdout.contains("\n  judged by the averaged system\n"),
        "{stdout}"
    );
    assert!(!stdout.contains("exact orbit"), "{stdout}");
    let text = std::fs::read_to_string(dir.path().join("mass_spring_tuned.toml")).unwrap();
    assert!(
        text.contains("# Predicted from the averaged system"),
        "{text}"
    );
    // Inside these ranges (a ≤ 3 at ω = 50) every candidate is inside the validity region.
    let csv = std::fs::read_to_string(dir.path().join("mass_spring_candidates.csv")).unwrap();
    let judges = judges(&csv);
    assert_eq!(judges.len(), 64, "{csv}");
    assert!(judges.iter().all(|j| j == "averaged"), "{csv}");
}

/// The judge column of a `_candidates.csv`.
fn judges(csv: &str) -> Vec<String> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "judge").unwrap();
    lines
        .map(|l| l.split(',').nth(col).unwrap().to_string())
        .collect()
}
