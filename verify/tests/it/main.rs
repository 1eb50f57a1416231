//! Integration tests of the verify crate: the derivation against the paper's formulas written
//! out by hand, against SymPy (golden values), and every exit-status path of the binary.

mod cli;
mod paper;
mod sympy;

use std::path::PathBuf;

/// A shipped model file.
pub fn model_path(stem: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("models")
        .join(format!("{stem}.toml"))
}

/// Deterministic sample points.
pub struct Rng(pub u64);

impl Rng {
    pub fn unit(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}
