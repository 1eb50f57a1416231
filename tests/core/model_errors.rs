//! Bad model files: every error names file, line and column and says what was expected.
//! Expected positions are found in the test text itself, independently of the code under test.

use std::time::{Duration, Instant};

use vocesc_core::Model;

const GOOD: &str = include_str!("../fixtures/mass_spring.toml");

/// `m.toml:<line>:` of the fixture's `J = ...` line.
fn j_line() -> String {
    let line = GOOD[..GOOD.find("\nJ = ").expect("the fixture defines J") + 1]
        .matches('\n')
        .count()
        + 1;
    format!("m.toml:{line}:")
}

fn error_of(text: &str) -> String {
    match Model::parse(text, "m.toml", "m") {
        Ok(_) => panic!("accepted a bad model:\n{text}"),
        Err(e) => e.to_string(),
    }
}

/// `m.toml:line:column` of the first occurrence of `needle` (plus `offset` characters).
fn at(text: &str, needle: &str, offset: usize) -> String {
    let byte = text
        .find(needle)
        .unwrap_or_else(|| panic!("{needle} not in text"));
    let line = text[..byte].matches('\n').count() + 1;
    let line_start = text[..byte].rfind('\n').map_or(0, |i| i + 1);
    let col = text[line_start..byte].chars().count() + 1 + offset;
    format!("m.toml:{line}:{col}:")
}

fn check(text: &str, needle: &str, offset: usize, message: &str) {
    let e = error_of(text);
    let want = at(text, needle, offset);
    assert!(e.starts_with(&want), "want {want} ... got:\n{e}");
    assert!(e.contains(message), "want `{message}` in:\n{e}");
}

#[test]
fn the_good_model_loads() {
    let m = Model::parse(GOOD, "m.toml", "m").unwrap();
    assert_eq!(m.name, "m");
    assert_eq!(m.state_names(), ["x", "x_dot", "u_hat"]);
    assert_eq!(m.initial_state(), [3.0, 0.0, 0.0]);
    assert_eq!(m.minimizer, [Some(1.0)]);
}

#[test]
fn unknown_parameter_in_f_points_inside_the_string() {
    let text = GOOD.replace("(beta/m)", "(betta/m)");
    check(&text, "betta", 0, "unknown name `betta`");
    // And the message lists what would have been valid.
    assert!(error_of(&text).contains("`beta`"));
}

#[test]
fn unknown_variable_in_j() {
    let text = GOOD.replace("(x - 1)^2", "(y - 1)^2");
    check(&text, "(y - 1)", 1, "unknown name `y` in plant.J");
}

#[test]
fn j_must_not_use_velocities() {
    let text = GOOD.replace("(x - 1)^2", "(x - 1)^2 + x_dot^2");
    check(&text, "x_dot^2", 0, "velocity `x_dot`");
}

#[test]
fn f_of_the_wrong_length() {
    let text = GOOD.replace(
        r#"f = ["-(alpha/m)*x - (beta/m)*x_dot"]"#,
        r#"f = ["-x", "-x_dot"]"#,
    );
    check(&text, r#"["-x""#, 0, "plant.f has 2 entries, expected 1");
}

#[test]
fn gain_vector_of_the_wrong_length() {
    let text = GOOD.replace("a = [0.3]", "a = [0.3, 1]");
    check(&text, "[0.3, 1]", 0, "esc.a has 2 entries, expected 1");
}

#[test]
fn non_finite_gains() {
    let text = GOOD.replace("k = 5", "k = \"1/(m - 1)\"");
    check(&text, "\"1/(m", 0, "esc.k must be a finite number");
    let text = GOOD.replace("k = 5", "k = nan");
    check(&text, "nan", 0, "esc.k must be a finite number");
    let text = GOOD.replace("c = [3]", "c = [inf]");
    check(&text, "inf]", 0, "esc.c[1] must be a finite number");
}

#[test]
fn syntax_error_points_at_the_token() {
    let text = GOOD.replace("(x - 1)^2", "(x - * 1)^2");
    check(&text, "* 1)", 0, "expected");
    let text = GOOD.replace("(x - 1)^2", "(x - 1^2");
    let e = error_of(&text);
    assert!(e.contains(&j_line()), "{e}");
    let text = GOOD.replace("(x - 1)^2", "sinn(x)");
    check(&text, "sinn", 0, "unknown function `sinn`");
    let text = GOOD.replace("(x - 1)^2", "x $ 1");
    check(&text, "$", 0, "`$`");
}

#[test]
fn multi_line_and_literal_strings_are_located_too() {
    let text = GOOD.replace("J = \"(x - 1)^2\"", "J = '''\n(x - 1)^2 + qq'''");
    check(&text, "qq", 0, "unknown name `qq`");
    let text = GOOD.replace("J = \"(x - 1)^2\"", "J = '(x - 1)^2 + qq'");
    check(&text, "qq", 0, "unknown name `qq`");
}

#[test]
fn missing_fields() {
    let text = GOOD.replace("k = 5\n", "");
    let e = error_of(&text);
    assert!(
        e.starts_with(&at(&text, "c = [3]", 0)) || e.contains("m.toml:"),
        "{e}"
    );
    assert!(e.contains("missing field `k`"), "{e}");
    let text = GOOD.replace("[esc]", "[escc]");
    let e = error_of(&text);
    assert!(e.contains("m.toml:") && e.contains("escc"), "{e}");
}

#[test]
fn unknown_fields() {
    let text = GOOD.replace("omega = 50", "omega = 50\nomegaa = 3");
    check(&text, "omegaa", 0, "unknown field `omegaa`");
    let text = GOOD.replace("[simulation]\n", "[simulation]\nstep = 1e-4\n");
    check(&text, "step = ", 0, "unknown field `step`");
}

#[test]
fn wrong_types_and_unknown_integrator() {
    let text = GOOD.replace("k = 5", "k = true");
    check(&text, "true", 0, "a number or an expression");
    let text = GOOD.replace("t_end = 25", "t_end = 25\nintegrator = \"rk5\"");
    check(&text, "\"rk5\"", 0, "rk4");
}

#[test]
fn parameters_may_only_use_earlier_parameters() {
    let text = GOOD.replace("m = 1\n", "m = \"2*alpha\"\n");
    check(&text, "\"2*alpha\"", 0, "defined below it");
    let text = GOOD.replace("beta = 2", "beta = \"2*gamma\"");
    check(&text, "gamma", 0, "unknown name `gamma`");
    let text = GOOD.replace("beta = 2", "sin = 2");
    check(&text, "sin = 2", 0, "reserved");
}

#[test]
fn gains_cannot_use_state_variables() {
    let text = GOOD.replace("k = 5", "k = \"5*x\"");
    check(&text, "5*x", 2, "must be a constant");
}

#[test]
fn bad_toml_syntax_is_located() {
    let text = GOOD.replace("omega = 50", "omega = = 50");
    let e = error_of(&text);
    let line = text.lines().position(|l| l.contains("omega = =")).unwrap() + 1;
    assert!(e.starts_with(&format!("m.toml:{line}:")), "{e}");
}

fn quick(text: &str, message: &str) {
    let start = Instant::now();
    let e = error_of(text);
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "took {:?}",
        start.elapsed()
    );
    assert!(
        e.contains(message),
        "want `{message}` in: {}",
        &e[..e.len().min(400)]
    );
}

#[test]
fn hostile_input_is_an_error_not_a_crash() {
    let deep = format!("{}x{}", "(".repeat(40_000), ")".repeat(40_000));
    let text = GOOD.replace("(x - 1)^2", &deep);
    quick(&text, "deep");
    let deeper = format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000));
    let text = GOOD.replace("(x - 1)^2", &deeper);
    quick(&text, "long");
    let long = vec!["x"; 5_000_000].join("+");
    let text = GOOD.replace("(x - 1)^2", &long);
    quick(&text, "long");
    let chain = vec!["x"; 20_000].join("+");
    let text = GOOD.replace("(x - 1)^2", &chain);
    quick(&text, "deep");
    let minus = format!("{}x", "-".repeat(50_000));
    let text = GOOD.replace("(x - 1)^2", &minus);
    quick(&text, "deep");
    // The error still points at the expression's line.
    let e = error_of(&text);
    assert!(e.starts_with(&j_line()), "{}", &e[..80]);
}

/// A `[verify]` fixture of verify's expectation tests (`tests/fixtures/expect/`), appended to
/// the good model.
fn with_expect(case: &str) -> String {
    let path = format!(
        "{}/tests/fixtures/expect/{case}.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    GOOD.to_string() + &std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

#[test]
fn verify_expectations_are_typed_and_located() {
    let text = with_expect("expected");
    let m = Model::parse(&text, "m.toml", "m").unwrap();
    let section = m.verify.expect("a [verify] section");
    let t = &section.expect[1];
    assert_eq!(t.check.value, "trajectories");
    let failing = t.failing.as_ref().expect("failing");
    assert_eq!(failing.value.len(), 1);
    assert_eq!(failing.value[0].value, "lifted_order_1w_2w");
    let where_ = |l: &vocesc_core::SourceLocation| format!("m.toml:{}:{}:", l.line, l.column);
    assert_eq!(
        where_(&failing.value[0].location),
        at(&text, "\"lifted_order_1w_2w\"", 0)
    );
    let names: Vec<&str> = t.numbers.iter().map(|n| n.name.value.as_str()).collect();
    assert_eq!(
        names,
        [
            "lifted_order_1w_2w",
            "lifted_max_q_error_1w",
            "lifted_max_q_error_2w"
        ]
    );
    let n = &t.numbers[1];
    assert_eq!(n.value.value, 0.04946);
    assert_eq!(n.rel.as_ref().map(|r| r.value), Some(0.05));
    assert!(n.abs.is_none());
    assert_eq!(
        where_(&n.name.location),
        at(&text, "lifted_max_q_error_1w = {", 0)
    );
    assert_eq!(t.numbers[0].abs.as_ref().map(|a| a.value), Some(0.05));
}

#[test]
fn verify_at_least_and_at_most_are_refused_with_the_form_that_replaced_them() {
    let text = with_expect("old_at_least");
    let hint = "was removed: declare each number with its measured value and a two-sided \
                tolerance, `numbers = { name = { value = <measured>, rel = 0.05 } }`";
    check(
        &text,
        "{ a2_nonzero_third_derivatives = 1 }",
        0,
        &format!("`at_least` {hint}"),
    );
    let text = text.replace("at_least", "at_most");
    check(
        &text,
        "{ a2_nonzero_third_derivatives = 1 }",
        0,
        &format!("`at_most` {hint}"),
    );
    assert!(error_of(&text).contains("failing = ["));
}

#[test]
fn verify_number_fields_other_than_value_rel_abs_are_located_errors() {
    let text = with_expect("expected").replace("{ value = 1, abs = 0 }", "{ value = 1, tol = 0 }");
    let e = error_of(&text);
    assert!(e.contains("unknown field `tol`"), "{e}");
    assert!(e.contains("`value`, `rel`"), "{e}");
}

/// The fixture with a `[map]` section of these lines.
fn with_map(lines: &str) -> String {
    format!("{GOOD}\n[map]\n{lines}\n")
}

#[test]
fn a_map_section_sets_the_models_map_defaults() {
    assert_eq!(
        Model::parse(GOOD, "m.toml", "m").unwrap().map,
        vocesc_core::model::MapDefaults::default()
    );
    let text = with_map("omega_range = [0.25, 16]\nk_range = [\"1/alpha\", 2]\npoints = [9, 5]");
    let m = Model::parse(&text, "m.toml", "m").unwrap();
    // alpha = 20 in the fixture.
    assert_eq!(m.map.omega_range, Some((0.25, 16.0)));
    assert_eq!(m.map.k_range, Some((1.0 / 20.0, 2.0)));
    assert_eq!(m.map.points, Some((9, 5)));
    let text = with_map("points = [16, 17]");
    let m = Model::parse(&text, "m.toml", "m").unwrap();
    assert_eq!((m.map.omega_range, m.map.points), (None, Some((16, 17))));
}

#[test]
fn a_bad_map_section_is_a_located_error() {
    // (the section's line, where the error points, what it says)
    let cases = [
        (
            "omega_range = [0.25, 16, 64]",
            "[0.25, 16, 64]",
            "map.omega_range has 3 entries, expected 2: [LO, HI]",
        ),
        (
            "k_range = [0, 4]",
            "[0, 4]",
            "map.k_range = [0, 4]: multipliers must be positive",
        ),
        (
            "omega_range = [16, 0.25]",
            "[16, 0.25]",
            "LO must be less than HI",
        ),
        ("omega_range = [4, 4]", "[4, 4]", "LO must be less than HI"),
        (
            "points = [16, 1]",
            "1]",
            "map.points[2] must be an integer between 2 and 1000, got 1",
        ),
        (
            "points = [1001, 16]",
            "1001",
            "map.points[1] must be an integer between 2 and 1000",
        ),
        (
            "points = [16]",
            "[16]",
            "map.points has 1 entries, expected 2",
        ),
        (
            "omega_range = [\"1/(m - 1)\", 4]",
            "\"1/(m",
            "map.omega_range[1] must be a finite number",
        ),
    ];
    for (line, needle, message) in cases {
        check(&with_map(line), needle, 0, message);
    }
    let e = error_of(&with_map("omega = [1, 4]"));
    assert!(e.contains("unknown field `omega`"), "{e}");
    assert!(e.contains("`omega_range`, `k_range`, `points`"), "{e}");
}
