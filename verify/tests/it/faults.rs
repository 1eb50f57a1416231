//! Seeded faults: plausible mistakes in the derivation or in the numerical side, applied through
//! verify's public API ([`verify::verify_derived`] takes a derivation and the model whose plant
//! and simulations the checks use). Each must make verify fail (exit status 1) on a shipped
//! model, and the test pins which check catches it — so a check that stops catching its fault
//! fails here.

use std::time::Instant;

use verify::bracket::{derive, Derivation};
use verify::lang::Limits;
use verify::{symbolic_gains, verify_derived, Settings};
use vocesc_core::expr::{add, mul, neg, parse, Expr};
use vocesc_core::Model;

use crate::model_path;

fn load(stem: &str) -> Model {
    symbolic_gains(&Model::load(model_path(stem)).unwrap())
}

fn derived(model: &Model) -> Derivation {
    derive(model, 8, &Limits::default()).unwrap()
}

fn expr(src: &str) -> Expr {
    parse(src).unwrap().expr
}

/// Set parameter `name` of `model` to `f(old value)` (gains included: verify names them).
fn scale_parameter(model: &mut Model, name: &str, f: impl Fn(f64) -> f64) {
    let p = model
        .parameters
        .iter_mut()
        .find(|p| p.name == name)
        .unwrap_or_else(|| panic!("no parameter {name}"));
    p.value = f(p.value);
    p.expr = Expr::Num(p.value);
}

/// The checks that failed (not as declared) when `derivation` is checked against `numeric`.
fn caught(numeric: Model, derivation: Derivation) -> Vec<&'static str> {
    let v = verify_derived(numeric, derivation, &Settings::default(), Instant::now()).unwrap();
    assert!(!v.ok(), "the fault went unnoticed: verify would exit 0");
    // The verdict in words must not read as a clean bill: a defect, a "no", or a check that
    // fails (not as declared) beyond the paper's claims.
    let said = verify::report::short::verdict(&v);
    assert!(
        said.starts_with("verify found a defect")
            || said.contains("holds for this plant: no —")
            || said.contains(") fails: "),
        "the verdict hides the fault: {said}"
    );
    v.results
        .iter()
        .filter(|(_, o)| !o.ok())
        .map(|(r, _)| r.id)
        .collect()
}

/// A fault: its name, the model it is tried on, how it is made, and the check expected to catch
/// it (others may catch it too).
struct Fault {
    name: &'static str,
    stem: &'static str,
    make: fn(&mut Model, &mut Derivation),
    caught_by: &'static str,
}

fn faults() -> Vec<Fault> {
    vec![
        Fault {
            name: "ad² weight ¼ → ½ in the paper's Taylor form",
            stem: "mass_spring",
            make: |_, d| {
                let ad2 = d.order(2).unwrap().exprs.clone();
                d.averaged = d
                    .fields
                    .z
                    .iter()
                    .zip(&ad2)
                    .map(|(z, a)| add(z.clone(), mul(Expr::Num(0.5), a.clone())))
                    .collect();
            },
            caught_by: "trajectories",
        },
        Fault {
            name: "Taylor form without its ad² term (averaged = Z)",
            stem: "inverted_pendulum",
            make: |_, d| d.averaged = d.fields.z.clone(),
            caught_by: "trajectories",
        },
        Fault {
            name: "one component of ad¹Z with its sign flipped",
            stem: "mass_spring",
            make: |_, d| {
                let e = &mut d.orders[0].exprs[1];
                *e = neg(e.clone());
            },
            caught_by: "brackets",
        },
        Fault {
            name: "one component of ad²Z with its sign flipped",
            stem: "inverted_pendulum",
            make: |_, d| {
                let e = &mut d.orders[1].exprs[2];
                *e = neg(e.clone());
            },
            caught_by: "brackets",
        },
        Fault {
            name: "exact average derived with the φ̇ dither amplitude halved",
            stem: "flapper",
            make: |_, d| {
                let mut fields = d.fields.clone();
                fields.y[3] = mul(Expr::Num(0.5), fields.y[3].clone());
                d.exact = verify::exact::derive(&fields);
            },
            caught_by: "closed_form",
        },
        Fault {
            name: "exact average of the Coulomb friction term off by 1%",
            stem: "friction_drag",
            make: |_, d| {
                if let Ok(e) = &mut d.exact {
                    e.closed[1] = mul(Expr::Num(1.01), e.closed[1].clone());
                }
            },
            caught_by: "closed_form",
        },
        Fault {
            name: "damping term dropped from the numerical plant",
            stem: "inverted_pendulum",
            make: |m, _| m.f[0] = expr("(g/L)*sin(theta)"),
            caught_by: "brackets",
        },
        Fault {
            name: "learning law with its sign flipped (numerical side)",
            stem: "mass_spring",
            make: |m, _| scale_parameter(m, "k", |k| -k),
            caught_by: "brackets",
        },
        Fault {
            name: "learning law with a factor 2 (numerical side)",
            stem: "mass_spring",
            make: |m, _| scale_parameter(m, "k", |k| 2.0 * k),
            caught_by: "brackets",
        },
        Fault {
            name: "wrong J, so a wrong ∇J (numerical side)",
            stem: "mass_spring",
            make: |m, _| m.j = expr("(x - 1.2)^2"),
            caught_by: "brackets",
        },
        Fault {
            name: "dither amplitude halved in the numerical loop",
            stem: "inverted_pendulum",
            make: |m, _| scale_parameter(m, "a1", |a| 0.5 * a),
            caught_by: "brackets",
        },
        Fault {
            name: "force gain C halved in the numerical loop",
            stem: "mass_spring",
            make: |m, _| scale_parameter(m, "c1", |c| 0.5 * c),
            caught_by: "brackets",
        },
        Fault {
            name: "minimizer q* shifted by 0.3",
            stem: "mass_spring",
            make: |m, _| m.minimizer[0] = m.minimizer[0].map(|q| q + 0.3),
            // A3's grid finds ∇J = 0 away from the declared q*.
            caught_by: "assumptions",
        },
    ]
}

#[test]
fn every_seeded_fault_makes_verify_fail_at_the_expected_check() {
    let faults = faults();
    assert!(faults.len() >= 10);
    let mut report = Vec::new();
    for f in &faults {
        let mut model = load(f.stem);
        let mut derivation = derived(&model);
        (f.make)(&mut model, &mut derivation);
        let checks = caught(model, derivation);
        report.push(format!(
            "{:<60} {:<20} caught by {}",
            f.name,
            f.stem,
            checks.join(", ")
        ));
        assert!(
            checks.contains(&f.caught_by),
            "{} on {}: expected check {} to catch it, caught by {checks:?}",
            f.name,
            f.stem,
            f.caught_by
        );
    }
    println!("{}", report.join("\n"));
}

/// The same pipeline without a fault passes, as declared, on every shipped model (so what
/// catches a fault is the fault, and a change to a check that moves any declared number of any
/// model fails here, not only in `scripts/verify-all`).
#[test]
fn the_unfaulted_pipeline_passes_on_every_shipped_model() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../models");
    let mut stems: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.ok()?.path();
            (p.extension()? == "toml").then(|| p.file_stem()?.to_str().map(String::from))?
        })
        .collect();
    stems.sort();
    // The four models the faults use are among them.
    for s in [
        "mass_spring",
        "inverted_pendulum",
        "flapper",
        "friction_drag",
    ] {
        assert!(stems.iter().any(|t| t == s), "models/{s}.toml is missing");
    }
    assert_eq!(stems.len(), 9, "shipped models: {stems:?}");
    for stem in &stems {
        let model = load(stem);
        let d = derived(&model);
        let v = verify_derived(model, d, &Settings::default(), Instant::now()).unwrap();
        assert!(v.ok(), "{stem}: {}", verify::report::short::verdict(&v));
    }
}
