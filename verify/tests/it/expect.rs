//! Declared expected failures (issue 10): two-sided per number, exact per sub-criterion. Each
//! case is a `[verify]` fixture (`tests/fixtures/expect/`) appended to the cubic pendulum
//! (`tests/fixtures/cubic.toml`, checks 3 and 5 fail), run through the real binary; every fixture
//! but the one under test declares both failures as measured, so the exit status is the case's.
//! One case has its own model: a plant that blows up, for a check that cannot be carried out.

use std::path::PathBuf;
use std::process::Command;

const CUBIC: &str = include_str!("../../../tests/fixtures/cubic.toml");

/// The fixture's text.
fn fixture(case: &str) -> String {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../tests/fixtures/expect")
        .join(format!("{case}.toml"));
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Run verify on the cubic pendulum with the case's `[verify]` tables: (exit status, stdout
/// and stderr, the model text).
fn run(case: &str) -> (i32, String, String) {
    let body = format!("{CUBIC}{}", fixture(case));
    let (code, text) = verify_model(case, &body);
    (code, text, body)
}

/// Write `body` as `case.toml` and run verify on it: (exit status, stdout and stderr).
fn verify_model(case: &str, body: &str) -> (i32, String) {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("verify-expect");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{case}.toml"));
    std::fs::write(&path, body).unwrap();
    // The full report: the sub-criteria and declarations are behind --verbose.
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .arg("--verbose")
        .arg(&path)
        .output()
        .expect("the verify binary runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    (o.status.code().expect("exited normally"), text)
}

/// `case.toml:<line>:<column>:` of the first `needle` in the model text (found in the test's own
/// text, independently of the code under test).
fn at(case: &str, body: &str, needle: &str) -> String {
    let byte = body
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} not in {case}"));
    let line = body[..byte].matches('\n').count() + 1;
    let line_start = body[..byte].rfind('\n').map_or(0, |i| i + 1);
    let column = body[line_start..byte].chars().count() + 1;
    format!("{case}.toml:{line}:{column}:")
}

/// Exit 1, and a message that names what moved and where it is declared.
fn fails_with(case: &str, needle: &str, message: &str) {
    let (code, text, body) = run(case);
    assert_eq!(code, 1, "{case}: {text}");
    let want = format!("{} {message}", at(case, &body, needle));
    assert!(text.contains(&want), "{case}: want `{want}` in:\n{text}");
}

/// Exit 2, a located error.
fn refused_with(case: &str, needle: &str, message: &str) {
    let (code, text, body) = run(case);
    assert_eq!(code, 2, "{case}: {text}");
    let want = format!("{} {message}", at(case, &body, needle));
    assert!(text.contains(&want), "{case}: want `{want}` in:\n{text}");
}

#[test]
fn the_failures_as_measured_are_accepted() {
    let (code, text, _) = run("expected");
    assert_eq!(code, 0, "{text}");
    assert_eq!(text.matches("EXPECTED FAIL").count(), 2, "{text}");
    assert!(text.contains("result: ok"), "{text}");
    // The report lists each check's sub-criteria.
    assert!(
        text.contains("sub-criteria: order_1w_2w holds, order_2w_4w holds, lifted_order_1w_2w FAILS, lifted_order_2w_4w holds"),
        "{text}"
    );
    assert!(text.contains("sub-criteria: a2 FAILS, a3 holds"), "{text}");
}

#[test]
fn a_number_above_its_tolerance_fails() {
    fails_with(
        "number_above",
        "lifted_max_q_error_1w = { value = 0.045",
        "number `lifted_max_q_error_1w` = 0.0495 is above the declared 0.0450 ± 0.0022",
    );
}

#[test]
fn a_number_below_its_tolerance_fails() {
    fails_with(
        "number_below",
        "lifted_order_1w_2w = { value = 1.70",
        "number `lifted_order_1w_2w` = 1.5935 is below the declared 1.7000 ± 0.0500",
    );
}

#[test]
fn a_sub_criterion_declared_failing_that_holds_fails() {
    fails_with(
        "criterion_holds",
        "\"a3\"]",
        "sub-criterion `a3` holds but is declared failing",
    );
    let (_, text, _) = run("criterion_holds");
    assert!(!text.contains("not declared in `failing`"), "{text}");
}

#[test]
fn a_failing_sub_criterion_not_declared_fails() {
    fails_with(
        "criterion_undeclared",
        "[\"a3\"]",
        "sub-criterion `a2` fails but is not declared in `failing`",
    );
}

#[test]
fn a_declared_check_that_passes_fails() {
    let (code, text, _) = run("check_passes");
    assert_eq!(code, 1, "{text}");
    assert!(text.contains("expected failure disappeared"), "{text}");
    fails_with(
        "check_passes",
        "[verify.expect.closed_form]",
        "check `closed_form` passes, declared to fail",
    );
}

#[test]
fn unknown_sub_criteria_and_numbers_are_located_errors_listing_the_valid_ones() {
    refused_with(
        "unknown_criterion",
        "\"a4\"",
        "check `assumptions` has no sub-criterion `a4`; it reports a2, a3",
    );
    refused_with(
        "unknown_number",
        "lifted_max_q_error_8w",
        "check `trajectories` reports no number `lifted_max_q_error_8w`; it reports \
         max_q_error_1w, max_q_error_2w",
    );
}

#[test]
fn tolerances_and_the_failing_list_are_required() {
    refused_with(
        "no_tolerance",
        "a2_nonzero_third_derivatives = { value = 1 }",
        "number `a2_nonzero_third_derivatives` needs a tolerance",
    );
    refused_with(
        "negative_tolerance",
        "-1 }",
        "the tolerance of `a2_nonzero_third_derivatives` must be a finite number ≥ 0",
    );
    refused_with(
        "no_failing",
        "[verify.expect.assumptions]",
        "an expected failure lists the sub-criteria that fail: failing = [...]; check \
         `assumptions` reports a2, a3",
    );
}

#[test]
fn the_removed_one_sided_bounds_say_what_replaced_them() {
    refused_with(
        "old_at_least",
        "{ a2_nonzero_third_derivatives = 1 }",
        "`at_least` was removed: declare each number with its measured value and a two-sided \
         tolerance, `numbers = { name = { value = <measured>, rel = 0.05 } }`",
    );
}

/// An expectation on a check that could not be carried out is not refused for the names it
/// declares (such a check reports none of them): verify runs, and the check's outcome says that
/// each declared sub-criterion was not evaluated — exit 1, not a refused model (exit 2). The
/// plant ẍ = 1e300·(ẋ + 1) blows up at once, so check 2 has no trajectory to sample its states
/// from and reports only `carried_out`.
/// cargo-mutants: `CheckResult::carried_out` → `true` refused the model ("has no
/// sub-criterion").
#[test]
fn an_expectation_on_a_check_not_carried_out_names_what_was_not_evaluated() {
    let body = "name = \"blows_up\"\n\
        [plant]\ncoordinates = [\"x\"]\nf = [\"1e300*x_dot + 1e300\"]\nJ = \"(x - 2)^2\"\n\
        minimizer = { x = 2 }\n\
        [esc]\nc = [1]\na = [0.1]\nk = 0.5\nomega = 40\n\
        [initial]\nq = [2]\n\
        [simulation]\nt_end = 5\nsamples = 501\nintegrator = \"rk4\"\n\
        [verify.expect.closed_form]\nverdict = \"fail\"\nreason = \"r\"\n\
        failing = [\"exact_agrees\"]\nnumbers = { max_rel_diff = { value = 1, rel = 0.05 } }\n";
    let (code, text) = verify_model("blows_up", body);
    assert_eq!(code, 1, "{text}");
    let want = format!(
        "{} sub-criterion `exact_agrees` was not evaluated (the check reports carried_out)",
        at("blows_up", body, "\"exact_agrees\"")
    );
    assert!(text.contains(&want), "want `{want}` in:\n{text}");
}
