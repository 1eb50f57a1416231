//! The JSON report is self-contained: every expression in it evaluates with the report's own
//! symbol table and state names, and it says which layout it has.

use std::collections::BTreeSet;
use std::path::PathBuf;

use serde_json::Value;
use std::process::Command;

use crate::model_path;

fn report(stem: &str) -> Value {
    let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("{stem}-schema.json"));
    let o = Command::new(env!("CARGO_BIN_EXE_verify"))
        .args(["--derive-only", "--json"])
        .arg(&out)
        .arg(model_path(stem))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap()
}

/// Every string under a key `expr` or `term`, anywhere in the report.
fn expressions(v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                match (k.as_str(), x) {
                    ("expr" | "term", Value::String(s)) => out.push(s.clone()),
                    _ => expressions(x, out),
                }
            }
        }
        Value::Array(a) => a.iter().for_each(|x| expressions(x, out)),
        _ => {}
    }
}

#[test]
fn every_expression_evaluates_with_the_reports_own_symbols() {
    for stem in ["flapper", "mass_spring", "friction_drag"] {
        let v = report(stem);
        assert_eq!(v["schema_version"], 1, "{stem}");
        let table = v["symbols"].as_object().unwrap();
        let states: BTreeSet<String> = v["state"]
            .as_array()
            .unwrap()
            .iter()
            .map(|s| s.as_str().unwrap().to_string())
            .collect();
        let phase = v["exact_average"]["phase_symbol"]
            .as_str()
            .unwrap()
            .to_string();
        let mut exprs = Vec::new();
        expressions(&v, &mut exprs);
        assert!(exprs.len() > 20, "{stem}: only {} expressions", exprs.len());
        for src in &exprs {
            // The phase symbol `sin(theta)` is not a name in the model syntax; stand in a name.
            let text = src.replace(&phase, "s_phase");
            let e = vocesc_core::expr::parse(&text)
                .unwrap_or_else(|err| panic!("{stem}: `{src}` does not parse: {err}"))
                .expr;
            let env = |n: &str| {
                if n == "s_phase" {
                    Some(0.3)
                } else if states.contains(n) {
                    Some(0.7)
                } else {
                    table.get(n).and_then(Value::as_f64)
                }
            };
            let value = e
                .eval(&env)
                .unwrap_or_else(|name| panic!("{stem}: `{name}` in `{src}` has no value"));
            assert!(
                !value.is_nan() || src.contains("asin"),
                "{stem}: `{src}` = NaN"
            );
        }
    }
}
