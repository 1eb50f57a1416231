//! The zoo (models/zoo/): plants an engineer would write that the paper's models do not cover,
//! each against a reference derived by hand or by SymPy (issue 28, items 4 and 5).

use std::f64::consts::PI;

use serde_json::Value;
use verify::series::Series;
use verify::validity::{indicators, Reading};
use vocesc_core::Model;

/// A zoo model file.
fn zoo_path(stem: &str) -> std::path::PathBuf {
    super::model_path(&format!("zoo/{stem}"))
}

/// The derivation of a zoo model as verify makes it (gains named).
fn derived(stem: &str) -> (Model, verify::bracket::Derivation) {
    let model = verify::symbolic_gains(&Model::load(zoo_path(stem)).unwrap());
    let s = verify::Settings::default();
    let d = verify::bracket::derive(&model, s.max_order, &s.limits).unwrap();
    (model, d)
}

/// A one-coordinate model with acceleration `f`, dither amplitude `a`, J = (x − 1)².
fn one(f: &str, a: f64) -> (Model, verify::bracket::Derivation) {
    let src = format!(
        "[plant]\ncoordinates = [\"x\"]\nf = [\"{f}\"]\nJ = \"(x - 1)^2\"\nminimizer = {{ x = \"1\" }}\n\
         [esc]\nc = [1]\na = [{a}]\nk = 1\nomega = 50\n[initial]\nq = [0]\n[simulation]\nt_end = 1\n"
    );
    let model = verify::symbolic_gains(&Model::parse(&src, "t.toml", "t").unwrap());
    let s = verify::Settings::default();
    let d = verify::bracket::derive(&model, s.max_order, &s.limits).unwrap();
    (model, d)
}

/// Stribeck friction regularized with tanh(50·ẋ): tanh has poles at ±iπ/2, so the series in the
/// dither amplitude has radius π/(2·50) = π/100 in ẋ (by hand), against a sweep of ±a1 = ±0.5.
/// The ratio of the last two even terms is, with ad^j Z_ẋ = a^j·∂^j f/∂ẋ^j for j ≥ 2 (F_ẋ(s) =
/// f(x, ẋ + a s) + c(û + s k J)), w₈a⁸f⁽⁸⁾/(w₆a⁶f⁽⁶⁾) at ẋ = a/2 = 0.25 (the largest of the sampled
/// states; at ẋ = 0 the even derivatives of this odd f vanish): SymPy 12.97869120447 (script in
/// the commit message; ∂^8 in f64 of the e-graph's expression carries ~1e-7 of rounding).
#[test]
fn stribeck_series_diverges_at_the_tanh_radius() {
    let (_, d) = derived("stribeck");
    assert_eq!(d.vanishing, None);
    let Series::Diverges {
        singular: Some(s),
        ratio,
        cut,
    } = &d.series
    else {
        panic!("{:?}", d.series)
    };
    assert_eq!(*cut, 8);
    assert_eq!(s.factor, "tanh(50*x_dot)");
    assert_eq!(s.velocity.as_deref(), Some("x_dot"));
    assert!((s.radius - PI / 100.0).abs() <= 1e-12, "{}", s.radius);
    assert!((s.reach - 0.5).abs() <= 1e-15, "{}", s.reach);
    let want = 12.978_691_204_47;
    assert!((ratio - want).abs() <= 1e-5 * want, "{ratio}");
    assert!(!d.taylor_is_average());
    let problem = d.series.problem().unwrap();
    assert!(
        problem.starts_with(
            "the Taylor form diverges here: tanh(50*x_dot) has radius 0.0314 in x_dot"
        ),
        "{problem}"
    );
    assert!(problem.ends_with("the dither sweeps ±0.5000"), "{problem}");
}

/// The radius of the other non-polynomial factors, by hand: atan(κv) has branch points at
/// v = ±i/κ (radius 1/κ); ln(P) and 1/P a singularity where P = 0 (for P = 2 + 10·ẋ at the sampled
/// states ẋ ∈ {0, a/2}: |P|/10, smallest 0.2 at ẋ = 0); sin is entire (no singularity) and its
/// series converges; tanh(ẋ) has radius π/2 > a = 0.3 and converges too.
#[test]
fn radii_of_the_other_factors() {
    let radius = |f: &str, a: f64| match one(f, a).1.series {
        Series::Diverges {
            singular: Some(s), ..
        } => (s.factor, s.radius, true),
        Series::Converges {
            nearest: Some(s), ..
        } => (s.factor, s.radius, false),
        other => panic!("{f}: {other:?}"),
    };
    let (factor, r, diverges) = radius("-x - atan(20*x_dot)", 0.3);
    assert_eq!(factor, "atan(20*x_dot)");
    assert!((r - 1.0 / 20.0).abs() <= 1e-12 && diverges, "{r}");
    let (factor, r, diverges) = radius("-x - ln(2 + 10*x_dot)", 0.3);
    assert_eq!(factor, "ln(2 + 10*x_dot)");
    assert!((r - 0.2).abs() <= 1e-12 && diverges, "{r}");
    let (factor, r, diverges) = radius("-x - 1/(2 + 10*x_dot)", 0.3);
    assert_eq!(factor, "1/(2 + 10*x_dot)");
    assert!((r - 0.2).abs() <= 1e-12 && diverges, "{r}");
    let (factor, r, diverges) = radius("-x - tanh(x_dot)", 0.3);
    assert_eq!(factor, "tanh(x_dot)");
    assert!((r - PI / 2.0).abs() <= 1e-12 && !diverges, "{r}");
    // Entire: no singular factor, and the remainder after order 8 is tiny: the largest even
    // term at the cut is ⟨sin⁸⟩/8!·a⁸ = 0.3⁸/147456 = 4.45e-10 of |sin| ≤ 1.
    match one("-x - sin(x_dot)", 0.3).1.series {
        Series::Converges {
            nearest: None,
            remainder,
            ..
        } => assert!(remainder < 1e-9, "{remainder}"),
        other => panic!("{other:?}"),
    }
}

/// The JSON's exact average is a complete field: evaluating its components (the `avg_theta(g)`
/// terms by a 20 000-point midpoint rule in θ, everything else as written) gives the phase mean
/// of the model's own f(x, ẋ + a sin θ) + c·û, formed here from the model file alone.
#[test]
fn stribeck_json_exact_average_is_complete() {
    let v = verify::verify(&zoo_path("stribeck"), &verify::Settings::default()).unwrap();
    let json = verify::report::json(&v);
    assert_eq!(json["averaged_system"], "exact_average");
    assert_eq!(json["series"]["verdict"], "diverges");
    assert!(json["exact_average"]["numerical_terms"]["avg_theta"]
        .as_str()
        .unwrap()
        .starts_with("avg_theta(g) = (1/2π)"));
    let comps = json["exact_average"]["components"].as_array().unwrap();
    let xdot = comps.iter().find(|c| c["state"] == "x_dot").unwrap()["expr"]
        .as_str()
        .unwrap()
        .to_string();
    assert_eq!(xdot.matches("avg_theta(").count(), 2, "{xdot}");
    let symbols = json["symbols"].as_object().unwrap().clone();
    let (x, xd, u) = (0.3, 0.2, 0.1);
    let n = 20_000;
    let env = |theta: f64| {
        let symbols = symbols.clone();
        move |name: &str| match name {
            "x" => Some(x),
            "x_dot" => Some(xd),
            "u_hat" => Some(u),
            "theta" => Some(theta),
            s => symbols.get(s).and_then(Value::as_f64),
        }
    };
    let eval = |src: &str, theta: f64| {
        vocesc_core::expr::parse(src)
            .unwrap()
            .expr
            .eval(&env(theta))
            .unwrap()
    };
    let mean = |g: &mut dyn FnMut(f64) -> f64| {
        (0..n)
            .map(|i| g(2.0 * PI * (i as f64 + 0.5) / n as f64))
            .sum::<f64>()
            / n as f64
    };
    // Split off each avg_theta(…) (balanced parentheses); the rest is the closed part.
    let mut rest = xdot.clone();
    let mut got = 0.0;
    while let Some(start) = rest.find("avg_theta(") {
        let open = start + "avg_theta".len();
        let mut depth = 0;
        let close = rest[open..]
            .char_indices()
            .find(|&(_, c)| {
                depth += match c {
                    '(' => 1,
                    ')' => -1,
                    _ => 0,
                };
                depth == 0
            })
            .unwrap()
            .0
            + open;
        let inner = rest[open + 1..close].to_string();
        got += mean(&mut |t| eval(&inner, t));
        rest.replace_range(start..=close, "0");
    }
    got += eval(&rest, 0.0);
    // Reference: the model's f at ẋ + a1 sin θ, phase-averaged, plus c1·û.
    let model = Model::load(zoo_path("stribeck")).unwrap();
    let mut plant = vocesc_core::Plant::new(&model).unwrap();
    let want = mean(&mut |t| {
        let mut o = [0.0];
        plant.f(&[x, xd + 0.5 * t.sin()], &mut o);
        o[0]
    }) + 2.0 * u;
    assert!(
        (got - want).abs() <= 1e-9 * want.abs(),
        "{got} vs {want}: {xdot}"
    );
}

/// The short view says the series diverges and shows the exact average, with avg_theta terms.
#[test]
fn stribeck_short_view_shows_the_exact_average() {
    let v = verify::verify(&zoo_path("stribeck"), &verify::Settings::default()).unwrap();
    let short = verify::report::short::summary(&v, verify::report::short::Style::PLAIN);
    let lines: Vec<&str> = short.lines().collect();
    assert!(
        lines[1].starts_with("  the Taylor form diverges here: tanh(50*x_dot) has radius 0.0314"),
        "{short}"
    );
    assert!(
        lines[1].contains("the averaged system is the exact first-order average"),
        "{short}"
    );
    assert!(
        lines[3].contains("avg_theta(-F_c/m*tanh(50*(x_dot + a1*sin(theta))))"),
        "{short}"
    );
    assert!(!short.contains("series cut at order 8"), "{short}");
}

/// Two masses, dither on mass 1, J on mass 2: A·∇J = 0.4·0 + 0·2(x2 − 1) ≡ 0 by hand, so the
/// learning law vanishes and verify says so, naming x2; the same chain dithered on mass 2 as well
/// is reached. Check 1 passes: the symbolic ad²Z is zero at these values, and its numerical
/// difference noise (1.3e-12 of the drift's size) is judged absolutely, not divided by zero.
#[test]
fn two_mass_chain_the_dither_does_not_reach_j() {
    let (model, d) = derived("two_mass_chain");
    let u = d.unreached.as_ref().expect("unreached");
    assert_eq!(u.coordinates, ["x2"]);
    let mut reached = model.clone();
    reached.gains.a[1].value = 0.1;
    assert_eq!(verify::reach::unreached(&reached), None);
    let v = verify::verify(&zoo_path("two_mass_chain"), &verify::Settings::default()).unwrap();
    let verdict = verify::report::short::verdict(&v);
    assert!(
        verdict.starts_with("ESC cannot seek here: the dither does not reach J"),
        "{verdict}"
    );
    assert!(
        verdict.ends_with("dither a coordinate J depends on: x2"),
        "{verdict}"
    );
    let short = verify::report::short::summary(&v, verify::report::short::Style::PLAIN);
    assert!(
        short.lines().nth(1).unwrap().contains("does not reach J"),
        "{short}"
    );
    let json = verify::report::json(&v);
    assert_eq!(json["dither_reaches_j"], false);
    assert_eq!(json["undithered_j_coordinates"], serde_json::json!(["x2"]));
    assert_eq!(json["verdict"], verdict.as_str());
    let (brackets, _) = v.results.iter().find(|(r, _)| r.id == "brackets").unwrap();
    let e = brackets.number("ad2_max_rel_error").unwrap();
    assert!(e.is_finite() && e <= 1e-9, "{e}");
    assert!(
        brackets.criteria.iter().all(|c| c.holds),
        "{:?}",
        brackets.criteria
    );
    assert!(!v.ok(), "a plant ESC cannot seek does not verify");
}

/// A spring 500× stiffer than the paper's: q̈ = −10⁴q − 2q̇ has λ = −1 ± i√9999, |λ| = 100 =
/// ω_n exactly, so 2ω_n/ω = 4 at ω = 50; the paper's own mass_spring has √20: 2√20/50 = 0.1789.
#[test]
fn stiff_plant_is_faster_than_the_dither() {
    let v = indicators(&Model::load(zoo_path("stiff")).unwrap()).unwrap();
    let t = v.term("plant_speed").unwrap();
    assert!((t.value - 4.0).abs() <= 1e-6, "{}", t.value);
    match &v.reading {
        Reading::DoesNotHold { also, .. } => {
            assert!(
                also.contains(&"plant faster than the dither 2ω_n/ω"),
                "{also:?}"
            )
        }
        other => panic!("{other:?}"),
    }
    let m = indicators(&Model::load(super::model_path("mass_spring")).unwrap()).unwrap();
    let want = 2.0 * 20f64.sqrt() / 50.0;
    let got = m.term("plant_speed").unwrap().value;
    assert!((got - want).abs() <= 1e-6 * want, "{got} vs {want}");
}

/// The stiff plant's verdict is the regime, not a defect: check 6's second-order lift fails its
/// order there because averaging does not hold (the indicators say so), and the verdict says
/// that, naming the plant faster than the dither.
#[test]
fn stiff_plant_verdict_is_the_regime_not_a_defect() {
    let v = verify::verify(&zoo_path("stiff"), &verify::Settings::default()).unwrap();
    let verdict = verify::report::short::verdict(&v);
    assert!(
        verdict.starts_with("the paper's averaged system holds for this plant: no — "),
        "{verdict}"
    );
    assert!(
        verdict.contains("the validity indicators read: averaging does not hold")
            && verdict.contains("plant faster than the dither 2ω_n/ω"),
        "{verdict}"
    );
    let (h, _) = v
        .results
        .iter()
        .find(|(r, _)| r.id == "higher_order")
        .unwrap();
    assert!(h
        .criteria
        .iter()
        .any(|c| !c.holds && c.id.starts_with("lift2_order")));
    assert!(!v.ok());
}

/// The LaTeX document shows the exact average as the averaged system, each quadrature term as
/// ⟨g⟩_θ with its definition, titles the Taylor form as not the averaged system, and compiles
/// with pdflatex without errors or overfull boxes.
#[test]
fn stribeck_latex_shows_the_exact_average_with_its_phase_means() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("latex-zoo-stribeck");
    std::fs::create_dir_all(&dir).unwrap();
    let tex = dir.join("stribeck.tex");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_verify"))
        .args(["--derive-only", "--latex"])
        .arg(&tex)
        .arg(zoo_path("stribeck"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = std::fs::read_to_string(&tex).unwrap();
    let exact = doc
        .find("\\paragraph{Averaged system: the exact first-order average")
        .expect("the exact average titled as the averaged system");
    assert_eq!(doc[exact..].matches("\\bigr\\rangle_{\\theta}").count(), 2);
    assert!(doc[exact..].contains("where $\\langle g\\rangle_\\theta = \\frac{1}{2\\pi}"));
    assert!(doc.contains("\\paragraph{Taylor form"), "{doc}");
    assert!(doc.contains("not the averaged system: the Taylor form diverges here"));
    assert!(!doc.contains("not shown"));
    let o = std::process::Command::new("pdflatex")
        .args(["-interaction=nonstopmode", "-halt-on-error", "stribeck.tex"])
        .current_dir(&dir)
        .output()
        .expect("pdflatex (Debian texlive-latex-base)");
    let log = std::fs::read_to_string(dir.join("stribeck.log")).unwrap_or_default();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let bad: Vec<&str> = log
        .lines()
        .filter(|l| l.starts_with("Overfull \\hbox") || l.starts_with("! "))
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
}

/// Check 4 on stribeck solves the exact average (the Taylor form diverges), by hand: û' = a1·k·(1
/// − x) puts x* = 1; at v = 0 the friction's phase mean vanishes (odd in s), so û* = (k_s + k3)/c1
/// = 2.25; the Jacobian is [[0, 1, 0], [−(k_s + 3k3), D, c1], [−a1·k, 0, 0]] with
/// D = −b − ⟨∂_v[(F_c + F_s e^{−(v/v_s)²}) tanh(50v)] at v = a1 sin θ⟩ (a 20 000-point midpoint
/// rule here). Its largest real eigenvalue against check 4's: the code's phase mean is 64-node
/// Gauss–Chebyshev quadrature of a front 0.02 wide in v, measured 2.3e-4 off (relative), so
/// ±1e-3 relative.
#[test]
fn stribeck_equilibrium_is_the_exact_averages() {
    let v = verify::verify(&zoo_path("stribeck"), &verify::Settings::default()).unwrap();
    let (r, _) = v
        .results
        .iter()
        .find(|(r, _)| r.id == "equilibrium")
        .unwrap();
    let (k_s, k3, b, f_c, f_s, v_s, a1, c1, k) = (4.0, 0.5, 0.2, 0.3, 0.2, 0.1, 0.5, 2.0, 1.0);
    let n = 20_000;
    let dfriction = |w: f64| {
        let t = (50.0 * w).tanh();
        let e = (-(w / v_s).powi(2)).exp();
        (f_s * e * (-2.0 * w / (v_s * v_s))) * t + (f_c + f_s * e) * 50.0 * (1.0 - t * t)
    };
    let mean: f64 = (0..n)
        .map(|i| dfriction(a1 * (2.0 * PI * (i as f64 + 0.5) / n as f64).sin()))
        .sum::<f64>()
        / n as f64;
    let d = -b - mean;
    let jac = nalgebra::DMatrix::from_row_slice(
        3,
        3,
        &[0.0, 1.0, 0.0, -(k_s + 3.0 * k3), d, c1, -a1 * k, 0.0, 0.0],
    );
    let want = verify::linalg::eigenvalues(&jac)
        .unwrap()
        .iter()
        .fold(f64::NEG_INFINITY, |m, l| m.max(l.re));
    let got = r.number("max_real_eigenvalue").unwrap();
    assert!(
        (got - want).abs() <= 1e-3 * want.abs(),
        "{got} vs {want} (D = {d})"
    );
    assert!(want < 0.0);
    assert!(
        r.details
            .iter()
            .any(|d| d.starts_with("the equilibrium of the exact average")),
        "{:?}",
        r.details
    );
}
