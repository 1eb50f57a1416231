//! Integration tests of the verify crate: the derivation against the paper's formulas written
//! out by hand, against SymPy (golden values), and every exit-status path of the binary.

mod averaging;
mod canon;
mod checks;
mod cli;
mod docs;
mod expect;
mod faults;
mod latex;
mod orbit;
mod paper;
mod report_json;
mod sympy;
mod validity;
mod zoo;

use std::path::PathBuf;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use vocesc_core::expr::{Expr, Tape};
use vocesc_core::{Model, Plant};

/// A shipped model file.
pub fn model_path(stem: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("models")
        .join(format!("{stem}.toml"))
}

/// Deterministic sample points: a seeded ChaCha8 generator (portable across `rand` versions).
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// Compile expressions over the full state (q, q̇, û) of `model` with core's `Plant::compile`.
pub fn compile_state(model: &Model, exprs: &[Expr]) -> Tape {
    let names = model.state_names();
    let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
    Plant::new(model)
        .unwrap()
        .compile(exprs, &inputs, "test expressions")
        .unwrap()
}
