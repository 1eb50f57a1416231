//! Integration tests of the core crate and the `vocesc` binary.

mod baselines;
mod cli;
mod figures;
mod model_errors;
mod paper;
mod reproduce;
mod settle;

#[path = "../common/mod.rs"]
mod common;

use common::model_path;

/// Load a shipped model.
pub fn model(name: &str) -> vocesc_core::Model {
    vocesc_core::Model::load(model_path(name)).unwrap_or_else(|e| panic!("{e}"))
}
