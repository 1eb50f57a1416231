//! Integration tests of the core crate and the `vocesc` binary.

mod baselines;
mod cli;
mod figures;
mod model_errors;
mod paper;
mod reproduce;
mod settle;

use std::path::PathBuf;

/// Path of a shipped model file.
pub fn model_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("models")
        .join(format!("{name}.toml"))
}

/// Load a shipped model.
pub fn model(name: &str) -> vocesc_core::Model {
    vocesc_core::Model::load(model_path(name)).unwrap_or_else(|e| panic!("{e}"))
}
