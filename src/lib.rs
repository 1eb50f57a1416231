//! # vocesc — the application side of the toolkit
//!
//! The physics, model files and simulator live in [`vocesc_core`]; this crate holds what only the
//! `vocesc` binary needs: subcommands ([`cli`]), figures ([`plot`], [`figures`]) and the reproduction of the paper
//! ([`reproduce`]).

pub mod cli;
pub mod figures;
pub mod plot;
pub mod reproduce;
