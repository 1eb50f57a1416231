//! # vocesc — the application side of the toolkit
//!
//! The physics, model files and simulator live in [`vocesc_core`]; this crate holds what only the
//! `vocesc` binary needs: subcommands of other crates ([`cli`]), figures ([`plot`], [`figures`]),
//! the files a run leaves in its folder ([`files`]), what `simulate` and `compare` print
//! ([`summary`]), the reproduction of the paper ([`reproduce`]), parameter sweeps ([`sweep`]), gain tuning ([`tune`]) and
//! their errors ([`error`]).

pub mod cli;
pub mod error;
pub mod figures;
pub mod files;
pub mod integrator;
pub mod linear;
pub mod map;
pub mod orbit;
pub mod plot;
pub mod reproduce;
pub mod settle;
pub mod summary;
pub mod sweep;
pub mod tune;
