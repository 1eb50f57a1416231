//! Agreement with SymPy at random points. The golden files in `tests/data/` were written by
//! `bench/sympy_brackets.py --golden verify/tests/data` (SymPy, `simplify`, abs/sign
//! differentiated almost everywhere as here); they hold ad¹Z, ad²Z and the averaged field
//! evaluated by SymPy at 20 random states per model.

use verify::bracket::derive;
use verify::lang::Limits;
use vocesc_core::expr::Expr;
use vocesc_core::Model;

use crate::{compile_state, model_path};

fn check(stem: &str) {
    let path = format!(
        "{}/tests/data/sympy_{stem}.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let golden: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let model = Model::load(model_path(stem)).unwrap();
    let d = derive(&model, 8, &Limits::default()).unwrap();
    assert_eq!(
        d.vanishing.map(|v| v as u64),
        golden["vanishing_order"].as_u64(),
        "{stem}"
    );
    let compile = |e: &[Expr]| compile_state(&model, e);
    let mut tapes = [
        ("ad1", compile(&d.orders[0].exprs)),
        ("ad2", compile(&d.orders[1].exprs)),
        ("averaged", compile(&d.averaged)),
    ];
    let points = golden["points"].as_array().unwrap();
    assert!(points.len() >= 10);
    for p in points {
        let x: Vec<f64> = p["x"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        for (key, tape) in &mut tapes {
            let want: Vec<f64> = p[*key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            let mut got = vec![0.0; want.len()];
            tape.eval(&x, &mut got);
            for (i, (g, w)) in got.iter().zip(&want).enumerate() {
                assert!(
                    (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                    "{stem} {key}[{i}] at {x:?}: verify {g}, SymPy {w}"
                );
            }
        }
    }
}

#[test]
fn mass_spring_agrees_with_sympy() {
    check("mass_spring");
}

#[test]
fn cubic_pendulum_agrees_with_sympy() {
    check("inverted_pendulum_cubic");
}

#[test]
fn flapper_agrees_with_sympy() {
    check("flapper");
}
