//! The canonical printer (`verify::canon`) changes how an expression reads, never what it is: on
//! every shipped model, every expression the reports print re-parses (core's parser) to the
//! normal form (`verify::normal`) of the expression it was printed from, which is also the
//! normal form of what verify printed before the canonical printer (core's `Display` of the
//! same tree).

use verify::bracket::derive;
use verify::canon::Printer;
use verify::lang::Limits;
use verify::normal::Poly;
use vocesc_core::expr::{parse, Expr};
use vocesc_core::Model;

use crate::model_path;

/// Every shipped model file's stem.
pub fn shipped_models() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut models: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            let stem = p.file_stem()?.to_str()?.to_string();
            (p.extension()? == "toml").then_some(stem)
        })
        .collect();
    models.sort();
    assert!(models.len() >= 9, "{models:?}");
    models
}

/// Every expression a report prints for the model, with what it is.
fn printed_expressions(stem: &str) -> (Printer, Vec<(String, Expr)>) {
    let model = verify::symbolic_gains(&Model::load(model_path(stem)).unwrap());
    let d = derive(&model, 8, &Limits::default()).unwrap();
    let names = &d.fields.state;
    let mut all = Vec::new();
    // The pulled-back field's phase symbol `sin(theta)` is a symbol there and a call when
    // re-parsed; a plain name stands in for it.
    let phase =
        |e: &Expr| e.substitute(&|n| (n == verify::exact::PHASE).then(|| Expr::sym("s_phase")));
    let mut add = |what: &str, exprs: &[Expr]| {
        for (n, e) in names.iter().zip(exprs) {
            all.push((format!("{what}[{n}]"), phase(e)));
        }
    };
    add("Z", &d.fields.z);
    add("Y", &d.fields.y);
    for o in &d.orders {
        add(&format!("ad{}", o.j), &o.exprs);
    }
    add("averaged", &d.averaged);
    let exact = d.exact.as_ref().unwrap();
    add("exact", &exact.printed());
    add("transformed", &exact.transformed);
    for t in &exact.terms {
        all.push(("exact term".into(), phase(&t.term)));
    }
    (Printer::of(&model), all)
}

#[test]
fn printed_text_has_the_normal_form_of_the_expression_on_every_model() {
    let mut checked = 0;
    for stem in shipped_models() {
        let (p, exprs) = printed_expressions(&stem);
        for (what, e) in exprs {
            let before = e.to_string();
            let after = p.text(&e);
            let reparsed = parse(&after)
                .unwrap_or_else(|err| panic!("{stem} {what}: `{after}` does not parse: {err}"))
                .expr;
            let old = Poly::from_expr(&parse(&before).unwrap().expr).unwrap();
            let new = Poly::from_expr(&reparsed).unwrap();
            assert_eq!(new, old, "{stem} {what}: `{before}` printed as `{after}`");
            // The canonical form is a fixed point: printing the printed text again changes nothing.
            assert_eq!(p.text(&reparsed), after, "{stem} {what}");
            checked += 1;
        }
    }
    assert!(checked > 300, "only {checked} expressions");
}

#[test]
fn the_text_report_prints_the_canonical_form() {
    let v = verify::verify(
        &model_path("mass_spring"),
        &verify::Settings {
            derive_only: true,
            ..Default::default()
        },
    )
    .unwrap();
    let text = verify::report::text(&v);
    for line in [
        "x_dot = -alpha/m*x - beta/m*x_dot + c1*u_hat",
        "u_hat = k*(x - x_desired)^2",
        "u_hat = 2*k*(x_desired - x)*x_dot",
        "u_hat' = a1*k*(x_desired - x)",
    ] {
        assert!(text.contains(line), "`{line}` not in\n{text}");
    }
}
