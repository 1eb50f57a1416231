//! Every exit-status path of the `verify` binary, through the real executable.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use crate::model_path;

fn verify(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_verify"))
        .args(args)
        .output()
        .expect("the verify binary runs")
}

fn code(o: &Output) -> i32 {
    o.status.code().expect("exited normally")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A scratch model file in the target directory.
fn scratch(name: &str, body: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("verify-cli");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, body).unwrap();
    path
}

/// The cubic pendulum without its declared expectation (A2 fails).
const CUBIC: &str = include_str!("../../../tests/fixtures/cubic.toml");

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn exit_0_when_every_check_passes() {
    let o = verify(&[s(&model_path("mass_spring"))]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = text(&o);
    // The default view: the averaged system, one line per check, the verdict in words.
    assert!(t.contains("u_hat' ="), "{t}");
    assert!(!t.contains("egg:") && !t.contains("ad^3 Z"), "{t}");
    for n in 1..=7 {
        assert!(t.contains(&format!("  {n}. ")), "check {n} missing: {t}");
    }
    assert_eq!(t.matches("  PASS  ").count(), 7, "{t}");
    assert!(
        t.contains("verdict: the paper's averaged system holds for this plant: yes — the loop approaches it as O(1/ω)"),
        "{t}"
    );
    assert!(t.ends_with("result: ok\n"), "{t}");
    assert!(t.lines().count() <= 16, "the default view is short: {t}");
    // --verbose: the whole report.
    let o = verify(&["--verbose", s(&model_path("mass_spring"))]);
    let t = text(&o);
    assert!(t.contains("ad^3 Z ≡ 0") && t.contains("egg:"), "{t}");
    assert!(t.contains("result: ok"), "{t}");
}

#[test]
fn the_default_view_says_why_the_paper_does_not_hold() {
    // The flapper (issue 13: its verdict line in docs/verify.md): checks 3, 4 and 7 fail as
    // declared.
    let o = verify(&[s(&model_path("flapper"))]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = text(&o);
    assert_eq!(t.matches("EXPECTED FAIL").count(), 3, "{t}");
    assert!(
        t.contains("holds for this plant: no — the closed-form averaged trajectory does not approach the full loop as O(1/ω)"),
        "{t}"
    );
    assert!(
        t.contains("the closed-form averaged system has no equilibrium here"),
        "{t}"
    );
    assert!(t.contains("(declared in the model file)"), "{t}");
    // The cubic pendulum: the paper's claims hold; what fails is beyond them.
    let o = verify(&[s(&model_path("inverted_pendulum_cubic"))]);
    let t = text(&o);
    assert!(
        t.contains("holds for this plant: yes")
            && t.contains(
                "beyond that, check 3 (trajectories) fails as declared: lifted trajectory"
            ),
        "{t}"
    );
}

#[test]
fn exit_0_when_a_failure_is_declared_as_measured() {
    let o = verify(&[s(&model_path("inverted_pendulum_cubic"))]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert!(text(&o).contains("EXPECTED FAIL"), "{}", text(&o));
}

#[test]
fn exit_1_when_a_check_fails_undeclared() {
    let p = scratch("cubic.toml", CUBIC);
    let o = verify(&[s(&p)]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    // Trajectories too: the lifted trajectory is pre-asymptotic at ω = 50 (order 1.6 from ω to
    // 2ω; models/inverted_pendulum_cubic.toml declares it).
    assert!(
        text(&o).contains("FAILED (trajectories, assumptions)"),
        "{}",
        text(&o)
    );
    assert!(
        text(&o).contains("FAIL           A2: 1 third derivatives of f in q̇ not identically zero"),
        "{}",
        text(&o)
    );
}

#[test]
fn exit_1_when_a_declared_failure_disappears() {
    let body = std::fs::read_to_string(model_path("mass_spring")).unwrap()
        + "\n[verify.expect.closed_form]\nverdict = \"fail\"\nreason = \"test\"\nfailing = [\"exact_agrees\"]\nnumbers = { max_rel_diff = { value = 1, rel = 0.05 } }\n";
    let p = scratch("disappears.toml", &body);
    let o = verify(&[s(&p)]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("expected failure disappeared"),
        "{}",
        text(&o)
    );
}

#[test]
fn exit_1_when_a_declared_number_moves_out_of_its_tolerance() {
    let body = format!(
        "{CUBIC}\n[verify.expect.assumptions]\nverdict = \"fail\"\nreason = \"cubic\"\nfailing = [\"a2\"]\nnumbers = {{ a2_nonzero_third_derivatives = {{ value = 5, abs = 0 }} }}\n"
    );
    let p = scratch("bound.toml", &body);
    let o = verify(&[s(&p)]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("differs from the declared expected failure"),
        "{}",
        text(&o)
    );
}

#[test]
fn exit_2_for_a_missing_file_and_a_bad_model() {
    let o = verify(&["/nonexistent/model.toml"]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    let p = scratch("bad.toml", &CUBIC.replace("theta_dot^3", "theta_dot^*3"));
    let o = verify(&[s(&p)]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(text(&o).contains("bad.toml:7:"), "{}", text(&o));
}

#[test]
fn exit_2_for_bad_verify_tables_with_located_messages() {
    let cases = [
        ("[verify.expect.nonsense]\nverdict = \"fail\"\nreason = \"r\"\nfailing = [\"x\"]\nnumbers = { x = { value = 1, rel = 0.05 } }\n", "unknown check `nonsense`"),
        ("[verify.expect.assumptions]\nverdict = \"pass\"\nreason = \"r\"\nfailing = [\"a2\"]\nnumbers = { x = { value = 1, rel = 0.05 } }\n", "verdict must be \"fail\""),
        ("[verify.expect.assumptions]\nverdict = \"fail\"\nreason = \"r\"\nfailing = [\"a2\"]\n", "declares the measured numbers"),
        ("[verify.expect.assumptions]\nverdict = \"fail\"\nreason = \"r\"\nfailing = [\"a2\"]\nnumbers = { no_such_number = { value = 1, rel = 0.05 } }\n", "reports no number `no_such_number`"),
        ("[verify]\nexpectations = 3\n", "unknown field"),
    ];
    let lines = CUBIC.lines().count();
    for (k, (table, want)) in cases.iter().enumerate() {
        let p = scratch(&format!("table{k}.toml"), &format!("{CUBIC}{table}"));
        let o = verify(&[s(&p)]);
        assert_eq!(code(&o), 2, "{table}: {}", text(&o));
        let t = text(&o);
        assert!(t.contains(want), "{table}: {t}");
        // Located: file:line:col with a line inside the [verify] table.
        let name = format!("table{k}.toml:");
        let at = t.find(&name).unwrap_or_else(|| panic!("{t}"));
        let line: usize = t[at + name.len()..]
            .split(':')
            .next()
            .unwrap()
            .parse()
            .unwrap();
        assert!(line > lines, "{table}: line {line} in {t}");
    }
}

#[test]
fn exit_2_for_bad_arguments_and_0_for_help() {
    let o = verify(&[]);
    assert_eq!(code(&o), 2);
    let o = verify(&["--max-order", "0", s(&model_path("mass_spring"))]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    let o = verify(&["--help"]);
    assert_eq!(code(&o), 0);
    assert!(text(&o).contains("Exit status"), "{}", text(&o));
}

#[test]
fn exit_2_when_the_json_report_cannot_be_written() {
    let o = verify(&[
        "--derive-only",
        "--json",
        "/nonexistent/dir/report.json",
        s(&model_path("mass_spring")),
    ]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(
        text(&o).contains("cannot write the JSON report"),
        "{}",
        text(&o)
    );
}

#[test]
fn json_report_lists_orders_averaged_system_and_checks() {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("flapper.json");
    let o = verify(&["--json", s(&out), s(&model_path("flapper"))]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(v["vanishing_order"], 3);
    assert_eq!(v["almost_everywhere"], true);
    let orders = v["brackets"].as_array().unwrap();
    assert_eq!(orders.len(), 3);
    for o in orders {
        for c in o["components"].as_array().unwrap() {
            vocesc_core::expr::parse(c["expr"].as_str().unwrap()).unwrap();
        }
    }
    for c in v["averaged"]["components"].as_array().unwrap() {
        vocesc_core::expr::parse(c["expr"].as_str().unwrap()).unwrap();
    }
    // The exact average parses in the model syntax, and its kink terms are listed.
    for c in v["exact_average"]["components"].as_array().unwrap() {
        vocesc_core::expr::parse(c["expr"].as_str().unwrap()).unwrap();
    }
    assert_eq!(v["exact_average"]["closed"], true);
    let kinks = v["exact_average"]["terms"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|t| t["method"] == "kink")
        .count();
    assert_eq!(kinks, 7);
    let checks = v["checks"].as_array().unwrap();
    assert_eq!(checks.len(), 7);
    assert_eq!(checks[6]["id"], "periodic_orbit");
    let closed = &checks[1];
    assert_eq!(closed["id"], "closed_form");
    assert_eq!(closed["verdict"], "pass");
    assert!(closed["numbers"]["max_rel_diff"].as_f64().unwrap() < 1e-9);
    // The paper's Taylor form, measured 41.36 relative off, is reported beside it.
    let taylor = closed["numbers"]["taylor_max_rel_diff"].as_f64().unwrap();
    assert!((37.0..46.0).contains(&taylor), "{taylor}");
    let trajectories = &checks[2];
    assert_eq!(trajectories["outcome"], "EXPECTED FAIL");
    assert!(trajectories["expected_failure"]["reason"]
        .as_str()
        .unwrap()
        .contains("diverges"));
}

#[test]
fn latex_document_has_one_block_per_order() {
    let file = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli-pendulum.tex");
    let o = verify(&[
        "--derive-only",
        "--latex",
        s(&file),
        s(&model_path("inverted_pendulum")),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = std::fs::read_to_string(&file).unwrap();
    // Z, Y, ad^1, ad^2, the averaged system and the exact average.
    assert_eq!(t.matches("\\begin{align*}").count(), 6, "{t}");
    assert!(t.contains("\\dot{\\theta}"), "{t}");
    assert!(t.starts_with("\\documentclass"), "{t}");
}

#[test]
fn a_series_that_does_not_vanish_by_the_maximum_order_is_flagged() {
    let o = verify(&[
        "--derive-only",
        "--max-order",
        "3",
        s(&model_path("inverted_pendulum_cubic")),
    ]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let t = text(&o);
    assert!(
        t.contains("FLAG: ad^j Z did not vanish up to the maximum order 3"),
        "{t}"
    );
    assert!(t.contains("series cut at order 3"), "{t}");
}

#[test]
fn colours_only_when_asked_and_never_with_no_color() {
    use verify::report::short::{summary, Style};
    let v = verify::verify(&model_path("mass_spring"), &verify::Settings::default()).unwrap();
    let plain = summary(&v, Style::PLAIN);
    assert!(!plain.contains('\x1b'), "{plain}");
    let coloured = summary(&v, Style { color: true });
    assert_eq!(
        coloured.matches("\x1b[32mPASS\x1b[0m").count(),
        7,
        "{coloured}"
    );
    // Stripped of its escapes, the coloured view is the plain one.
    assert_eq!(
        coloured.replace("\x1b[32m", "").replace("\x1b[0m", ""),
        plain
    );
    // The binary's stdout here is a pipe: never coloured, and NO_COLOR is honoured as well.
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .arg(s(&model_path("mass_spring")))
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert!(!String::from_utf8_lossy(&o.stdout).contains('\x1b'));
}

#[test]
fn the_readme_shows_the_default_output_of_mass_spring_verbatim() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let marker = "<!-- verify-mass-spring:";
    let start = readme.find(marker).expect("the README marks the block");
    let block = &readme[start..];
    let body = &block[block.find("```text\n").unwrap() + 8..];
    let shown = &body[..body.find("```").unwrap()];
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .arg("models/mass_spring.toml")
        .current_dir(&root)
        .env("NO_COLOR", "1")
        .output()
        .unwrap();
    assert_eq!(
        String::from_utf8_lossy(&o.stdout),
        shown,
        "README.md's verify section is out of date"
    );
}

/// A3 with a cost that has a second critical point: J = (x − 1)²((x + 1)² + 0.2) on
/// mass_spring. By hand, J′ = 2(x − 1)(2x² + 2x + 0.2), zero at x = 1 and at
/// x = (−2 ± √2.4)/4 = −0.1127, −0.8873. The run diverges, so the grid's box spans the initial
/// x(0) = 3 and the minimizer 1, widened by half its width plus 0.5 on each side:
/// [1 − 1.5, 3 + 1.5] = [−0.5, 4.5], which holds only the root −0.1127.
#[test]
fn a3_finds_the_one_spurious_critical_point_inside_its_box() {
    let body = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let body = body.replace(
        "J = \"(x - x_desired)^2\"",
        "J = \"(x - x_desired)^2*((x + 1)^2 + 0.2)\"",
    );
    assert!(
        body.contains("((x + 1)^2 + 0.2)"),
        "the J line was replaced"
    );
    let p = scratch("a3_spurious.toml", &body);
    let o = verify(&["--verbose", s(&p)]);
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    let line = t
        .lines()
        .find(|l| l.contains("A3 fails on a"))
        .unwrap_or_else(|| panic!("no A3 line in:\n{t}"));
    assert!(line.contains("over x ∈ [-0.5000, 4.5000]"), "{line}");
    assert!(line.contains(": 1 cells away from q*"), "{line}");
    assert!(
        line.contains("0 grid points away from q* with J ≤ J*"),
        "{line}"
    );
    // The cell found holds the root, to one grid spacing (40,000 points over 5 m).
    let q = line
        .split("first near q = [")
        .nth(1)
        .and_then(|r| r.split(']').next())
        .and_then(|v| v.trim().parse::<f64>().ok())
        .unwrap_or_else(|| panic!("no first point in {line}"));
    let root = (-2.0 + 2.4f64.sqrt()) / 4.0;
    let spacing = 5.0 / 39_999.0;
    assert!((q - root).abs() <= spacing, "{q} vs {root}");
}

/// A plant the normal form gives up on: ẍ = … + ẋ³/(x − x). Its third ẋ-derivative 6/(x − x)
/// divides by an identically zero expression, so A2 is undecided (counted as failing), and the
/// NaN it produces everywhere must neither hang verify (the eigenvalue iteration looped forever
/// on a NaN Jacobian) nor pass any check that needs numbers.
#[test]
fn a_plant_that_divides_by_zero_fails_a2_as_undecided_and_finishes() {
    let body = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let body = body.replace(
        "f = [\"-(alpha/m)*x - (beta/m)*x_dot\"]",
        "f = [\"-(alpha/m)*x - (beta/m)*x_dot + x_dot^3/(x - x)\"]",
    );
    assert!(body.contains("/(x - x)"), "the f line was replaced");
    let p = scratch("divides_by_zero.toml", &body);
    // Both views, each bounded.
    let run = |args: &[&str]| {
        let mut child = Command::new(env!("CARGO_BIN_EXE_verify"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("the verify binary runs");
        let start = std::time::Instant::now();
        while child.try_wait().unwrap().is_none() {
            if start.elapsed().as_secs() > 120 {
                child.kill().ok();
                panic!("verify {args:?} did not finish within 120 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        child.wait_with_output().unwrap()
    };
    let short = run(&[s(&p)]);
    assert_eq!(code(&short), 1, "{}", text(&short));
    assert!(
        text(&short)
            .contains("A2: 1 third derivatives of f in q̇ not identically zero (1 undecided)"),
        "{}",
        text(&short)
    );
    let o = run(&["--verbose", s(&p)]);
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(
        t.contains(
            "A2 fails: ∂³f_1/∂x_dot∂x_dot∂x_dot undecided (division by an identically zero \
             expression)"
        ),
        "{t}"
    );
    assert!(t.contains("eigenvalues: none"), "{t}");
    let result = t
        .lines()
        .find(|l| l.trim_start().starts_with("result: FAILED ("))
        .unwrap_or_else(|| panic!("no result line in:\n{t}"));
    for check in ["brackets", "equilibrium", "assumptions"] {
        assert!(result.contains(check), "{result}");
    }
}

/// A cost undefined below its minimizer, J = √(x − 1): the loop overshoots x = 1 and J turns NaN,
/// so the loop diverges. The verdict says the loop does not run, and does not blame the checks
/// that needed its trajectory as defects of the derivation.
#[test]
fn a_loop_that_does_not_run_is_not_called_a_defect_of_the_derivation() {
    let body = std::fs::read_to_string(model_path("mass_spring"))
        .unwrap()
        .replace("J = \"(x - x_desired)^2\"", "J = \"sqrt(x - x_desired)\"");
    assert!(
        body.contains("sqrt(x - x_desired)"),
        "the J line was replaced"
    );
    let p = scratch("sqrt_j.toml", &body);
    let o = verify(&[s(&p)]);
    let t = text(&o);
    assert_eq!(code(&o), 1, "{t}");
    assert!(
        t.contains(
            "verdict: the paper's averaged system cannot be judged for this plant: the full loop \
             does not run at these gains (closed loop of mass_spring: solution diverged at t = "
        ),
        "{t}"
    );
    assert!(!t.contains("found a defect"), "{t}");
}

/// Check 1 on a stiff spring. The brackets of mass_spring are exact (f is linear), but the
/// numerical ones difference values of size α|x|: at α = 1e6 the numerical ad²Z has an error of
/// about 3e-4 in a component that is identically zero, which check 1 now sets against the
/// reference's own error |N(h) − N(h/2)| and passes; at α = 1e9 that error exceeds the bracket's
/// size, and check 1 says the reference cannot resolve it instead of reporting a wrong bracket.
#[test]
fn check_1_tells_the_references_rounding_from_a_wrong_bracket() {
    let stiff = |alpha: &str| {
        let body = std::fs::read_to_string(model_path("mass_spring"))
            .unwrap()
            .replace("alpha = 20 ", &format!("alpha = {alpha} "));
        assert!(
            body.contains(&format!("alpha = {alpha}")),
            "the alpha line was replaced"
        );
        let p = scratch(&format!("stiff_{alpha}.toml"), &body);
        text(&verify(&[s(&p)]))
    };
    let brackets = |t: &str| {
        t.lines()
            .find(|l| l.contains("1. brackets"))
            .unwrap_or_else(|| panic!("no check 1 line in:\n{t}"))
            .to_string()
    };
    let t = stiff("1e6");
    let line = brackets(&t);
    assert!(line.contains("PASS"), "{line}");
    assert!(
        line.contains("is the numerical reference's own error (beyond it 0.0000 ≤ 1.000e-5)"),
        "{line}"
    );
    let t = stiff("1e9");
    let line = brackets(&t);
    assert!(line.contains("FAIL"), "{line}");
    assert!(
        line.contains("ad^2 Z: not resolved by the numerical reference: its own error reaches"),
        "{line}"
    );
    // The numerical side is the one unsure: undetermined, and the verdict names no defect.
    assert!(line.contains("undetermined, not a defect"), "{line}");
    assert!(!t.contains("verify found a defect"), "{t}");
}

/// verify tells a progress display each stage as it starts: the derivation, the shared runs,
/// then checks 1–7 in the order of the report, each under the id its result carries; with
/// --derive-only, the derivation only; a model that does not load, nothing. The command line
/// draws them only on a terminal: on a pipe stderr stays empty.
#[test]
fn verify_tells_each_stage_as_it_starts() {
    use std::cell::RefCell;
    use verify::{verify_with_progress, Settings, Stage};
    let path = model_path("mass_spring");
    let seen = RefCell::new(Vec::new());
    let v = verify_with_progress(&path, &Settings::default(), &|st| {
        seen.borrow_mut().push(st)
    })
    .unwrap();
    let seen = seen.into_inner();
    let ids: Vec<&str> = v.results.iter().map(|(r, _)| r.id).collect();
    assert_eq!(ids.len(), 7);
    let mut want = vec![Stage::Derive, Stage::BaseRun];
    want.extend(
        ids.iter()
            .enumerate()
            .map(|(i, &id)| Stage::Check { number: i + 1, id }),
    );
    assert_eq!(seen, want);
    assert_eq!(
        seen.iter().map(ToString::to_string).collect::<Vec<_>>()[1..5],
        [
            "running the full loop and its exact average at ω",
            "check 1 of 7: brackets",
            "check 2 of 7: exact average",
            "check 3 of 7: trajectories",
        ]
    );

    let seen = RefCell::new(Vec::new());
    let settings = Settings {
        derive_only: true,
        ..Settings::default()
    };
    verify_with_progress(&path, &settings, &|st| seen.borrow_mut().push(st)).unwrap();
    assert_eq!(seen.into_inner(), [Stage::Derive]);

    let seen = RefCell::new(Vec::new());
    let bad = scratch("progress_bad.toml", "name = \"x\"\n[plant\n");
    assert!(
        verify_with_progress(&bad, &Settings::default(), &|st| seen.borrow_mut().push(st)).is_err()
    );
    assert!(seen.into_inner().is_empty());

    let o = verify(&[s(&path)]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    assert_eq!(String::from_utf8_lossy(&o.stderr), "");
}

/// Several models in one run: one exit status over all of them (0 only when every model is as
/// declared, 1 when one is not, 2 when one is bad input, whatever the others), a summary table
/// with a row per model, and a directory standing for its `*.toml` files.
#[test]
fn several_models_end_in_one_status_and_a_table() {
    let ok = model_path("mass_spring");
    let failing = model_path("zoo/quartic_J");
    let bad = scratch("several_bad.toml", "[plant]\ncoordinates = [\"x\"]\n");
    let o = verify(&[s(&ok), s(&model_path("inverted_pendulum"))]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let table = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(
        table.contains("2 models: 2 as declared, 0 not, 0 bad input"),
        "{table}"
    );
    let o = verify(&[s(&ok), s(&failing)]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let row = out.lines().find(|l| l.contains("quartic_J")).unwrap();
    assert!(row.contains("FAIL") && row.contains("FAILED"), "{row}");
    let o = verify(&[s(&failing), s(&bad), s(&ok)]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    assert!(
        text(&o).contains("3 models: 1 as declared, 1 not, 1 bad input"),
        "{}",
        text(&o)
    );
    // models/ is its nine shipped files (not zoo/, a subdirectory).
    let dir = model_path("mass_spring").parent().unwrap().to_path_buf();
    let o = verify(&["--quiet", s(&dir)]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let lines = String::from_utf8_lossy(&o.stdout).lines().count();
    let shipped = std::fs::read_dir(&dir)
        .unwrap()
        .filter(|e| {
            e.as_ref()
                .unwrap()
                .path()
                .extension()
                .is_some_and(|x| x == "toml")
        })
        .count();
    assert_eq!(lines, shipped, "{}", text(&o));
    // --json writes one model's report.
    let o = verify(&[s(&ok), s(&failing), "--json", "/dev/null"]);
    assert_eq!(code(&o), 2, "{}", text(&o));
}

/// `--format jsonl`: stdout is one JSON object per model, in the order given, each the `--json`
/// report of that model (or a bad-input record), and nothing else.
#[test]
fn jsonl_is_one_report_per_line() {
    let bad = scratch("jsonl_bad.toml", "[plant]\ncoordinates = [\"x\"]\n");
    let o = verify(&[
        "--format",
        "jsonl",
        s(&model_path("mass_spring")),
        s(&bad),
        s(&model_path("zoo/quartic_J")),
    ]);
    assert_eq!(code(&o), 2, "{}", text(&o));
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[0]["model"], "mass_spring", "{}", lines[0]);
    assert_eq!(lines[1]["status"], "bad input");
    assert!(lines[1]["error"]
        .as_str()
        .unwrap()
        .contains("jsonl_bad.toml:"));
    assert_eq!(lines[2]["model"], "quartic_J");
}

/// With GITHUB_ACTIONS=true, each failure is an `::error file=…,line=…` workflow command on
/// stderr: a failing check at line 1 (nothing declared for it), bad input at its own line.
#[test]
fn github_actions_get_annotations() {
    let bad = scratch("gha_bad.toml", "name = \"x\"\n[plant]\ncoordinates = 3\n");
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .args(["--quiet", s(&model_path("zoo/quartic_J")), s(&bad)])
        .env("GITHUB_ACTIONS", "true")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr).to_string();
    let annotations: Vec<&str> = err.lines().filter(|l| l.starts_with("::error ")).collect();
    // quartic_J fails checks 3, 4 and 7 (its orbit is neutral to the margin, its averaged
    // linearization not stable), nothing declared.
    assert_eq!(annotations.len(), 4, "{err}");
    for check in ["equilibrium", "periodic_orbit"] {
        assert!(
            annotations
                .iter()
                .any(|l| l.contains(&format!("quartic_J.toml,line=1,title=verify {check}::"))),
            "{err}"
        );
    }
    assert!(
        annotations
            .iter()
            .any(|l| l.contains("gha_bad.toml,line=3,title=verify model::")),
        "{err}"
    );
    let o = verify(&["--quiet", s(&model_path("zoo/quartic_J"))]);
    assert!(!text(&o).contains("::error"), "{}", text(&o));
}

/// mass_spring with its `[verify.expect.averaged]` u_hat pin (the paper's third row,
/// −(k/2)·2(x − x_desired)·a1) replaced by `pin`.
fn with_u_hat_pin(name: &str, pin: &str) -> PathBuf {
    let text = std::fs::read_to_string(model_path("mass_spring")).unwrap();
    let from = "u_hat = \"(1/4)*(-2*k)*2*(x - x_desired)*a1\"";
    assert!(
        text.contains(from),
        "mass_spring.toml pins u_hat as the paper prints it"
    );
    scratch(name, &text.replace(from, &format!("u_hat = \"{pin}\"")))
}

/// Pinned equations are judged by the exact normal form: the paper's row written reordered and
/// factored agrees (exit 0, also with --derive-only); one sign or a factor 2 off fails (exit 1)
/// with the simplified difference, expected − derived, and the pin's line; an expression that
/// does not parse or names an unknown symbol is bad input at its column (exit 2).
#[test]
fn pinned_equations_are_compared_by_the_normal_form() {
    for (k, pin) in ["-a1*k*(x - x_desired)", "k*a1*x_desired - x*a1*k"]
        .iter()
        .enumerate()
    {
        let p = with_u_hat_pin(&format!("pin_same{k}.toml"), pin);
        let o = verify(&["--derive-only", s(&p)]);
        assert_eq!(code(&o), 0, "{pin}: {}", text(&o));
        assert!(
            text(&o).contains("pinned equations: 3 of 3 agree"),
            "{}",
            text(&o)
        );
    }
    let text_of = |p: &Path| std::fs::read_to_string(p).unwrap();
    for (k, (pin, difference)) in [
        ("k*a1*(x - x_desired)", "2*a1*k*(x - x_desired)"),
        ("-2*k*a1*(x - x_desired)", "a1*k*(x_desired - x)"),
    ]
    .iter()
    .enumerate()
    {
        let p = with_u_hat_pin(&format!("pin_off{k}.toml"), pin);
        let line = text_of(&p)
            .lines()
            .position(|l| l.starts_with("u_hat = \""))
            .unwrap()
            + 1;
        for flags in [&["--derive-only"][..], &[][..]] {
            let mut args = flags.to_vec();
            args.push(s(&p));
            let o = verify(&args);
            assert_eq!(code(&o), 1, "{pin} {flags:?}: {}", text(&o));
            let t = text(&o);
            assert!(
                t.contains(&format!("pin_off{k}.toml:{line}: [verify.expect.averaged] u_hat differs from the derivation: expected − derived = {difference}")),
                "{pin}: {t}"
            );
        }
    }
    for (k, (pin, want, col)) in [
        ("k*a1*(x - x_desired", "expected", 0),
        ("k*a1*(x - x_wanted)", "unknown name `x_wanted`", 10),
    ]
    .iter()
    .enumerate()
    {
        let p = with_u_hat_pin(&format!("pin_bad{k}.toml"), pin);
        let o = verify(&["--derive-only", s(&p)]);
        assert_eq!(code(&o), 2, "{pin}: {}", text(&o));
        let t = text(&o);
        assert!(t.contains(want), "{pin}: {t}");
        if *col > 0 {
            // `u_hat = "` is 9 characters: the name starts at column 9 + 1 + its offset.
            assert!(
                t.contains(&format!(":{}: [verify.expect.averaged]", 10 + col)),
                "{t}"
            );
        }
    }
}

/// `--update-expectations` round trip on a copy of friction_drag whose declared max error at ω is
/// moved outside its 5% (0.2645 → 0.35: verify exits 1) and whose u_hat pin is off by a sign:
/// the update rewrites only `value = …` numbers and the pin, keeps every other line (comments,
/// tolerances) byte for byte, and verify then exits 0. A sub-criterion the run finds failing
/// but the file does not declare is refused, not added (exit 1, the file's `failing` kept).
#[test]
fn update_expectations_accepts_numbers_and_pins_and_never_loosens() {
    let file = std::fs::read_to_string(model_path("friction_drag")).unwrap();
    let edited = file
        .replace(
            "max_q_error_1w = { value = 0.2645, rel = 0.05 }",
            "max_q_error_1w = { value = 0.35, rel = 0.05 }",
        )
        + "\n# pinned by hand, off by a sign\n[verify.expect.averaged]\nu_hat = \"k*a1*(x - x_desired)\"\n";
    let p = scratch("update_round_trip.toml", &edited);
    assert_eq!(code(&verify(&["--quiet", s(&p)])), 1);
    let o = verify(&["--quiet", "--update-expectations", s(&p)]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    let after = std::fs::read_to_string(&p).unwrap();
    assert_eq!(after.lines().count(), edited.lines().count());
    for (a, b) in edited.lines().zip(after.lines()) {
        if a != b {
            let number = a.contains("{ value = ") && b.contains("{ value = ");
            assert!(
                number || a.starts_with("u_hat = "),
                "changed a line that is not a value: {a} → {b}"
            );
            if number {
                // The tolerance is kept as written.
                assert_eq!(a.split(", ").nth(1), b.split(", ").nth(1), "{a} → {b}");
            }
        }
    }
    assert!(after.contains("# pinned by hand, off by a sign"));
    let o = verify(&["--quiet", s(&p)]);
    assert_eq!(code(&o), 0, "{}", text(&o));
    // Declare one sub-criterion too few: the update refuses to add it.
    let fewer = file.replace(
        "failing = [\"order_1w_2w\", \"order_2w_4w\"]",
        "failing = [\"order_1w_2w\"]",
    );
    assert_ne!(
        fewer, file,
        "friction_drag.toml declares order_1w_2w and order_2w_4w"
    );
    let p = scratch("update_refuses.toml", &fewer);
    let o = verify(&["--quiet", "--update-expectations", s(&p)]);
    assert_eq!(code(&o), 1, "{}", text(&o));
    assert!(
        text(&o).contains("order_2w_4w now fails: not added"),
        "{}",
        text(&o)
    );
    let after = std::fs::read_to_string(&p).unwrap();
    assert!(after.contains("failing = [\"order_1w_2w\"]\n"), "{after}");
}
