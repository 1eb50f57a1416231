//! Agreement with SymPy at random points, for every shipped model. The golden files in
//! `tests/data/` were written by `bench/sympy_brackets.py --golden verify/tests/data` (SymPy
//! 1.14, `simplify`); they hold ad¹Z, ad²Z and the averaged field evaluated by SymPy at 20 random
//! states per model, and the order at which the brackets vanish.
//!
//! abs and sign (flapper, flapper_authors, friction_drag) are differentiated almost everywhere on
//! both sides: SymPy's d|u| = sign(u)·du for real u is verify's (core's `Expr::diff`) rule, and
//! SymPy's d sign(u) = 2·DiracDelta(u)·du is set to 0 by the generator, as core sets sign' = 0.
//! The random states are continuous draws, so none lies on a kink (u = 0), where the two
//! conventions could differ.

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

/// One test per model: `name => stem`.
macro_rules! agrees_with_sympy {
    ($($name:ident => $stem:literal,)*) => {
        $(#[test]
        fn $name() {
            check($stem);
        })*

        /// Every model file has a golden file and a test above.
        #[test]
        fn every_model_has_a_sympy_golden() {
            let tested = [$($stem),*];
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
            for stem in &models {
                assert!(tested.contains(&stem.as_str()), "models/{stem}.toml has no SymPy golden test");
            }
            assert_eq!(models.len(), tested.len(), "{models:?} vs {tested:?}");
        }
    };
}

agrees_with_sympy! {
    compare_mass_spring_agrees_with_sympy => "compare_mass_spring",
    compare_mass_spring_cubic_agrees_with_sympy => "compare_mass_spring_cubic",
    compare_pendulum_agrees_with_sympy => "compare_pendulum",
    flapper_agrees_with_sympy => "flapper",
    flapper_authors_agrees_with_sympy => "flapper_authors",
    friction_drag_agrees_with_sympy => "friction_drag",
    inverted_pendulum_agrees_with_sympy => "inverted_pendulum",
    cubic_pendulum_agrees_with_sympy => "inverted_pendulum_cubic",
    mass_spring_agrees_with_sympy => "mass_spring",
}
