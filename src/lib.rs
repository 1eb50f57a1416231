//! # vocesc — the application side of the toolkit
//!
//! The physics, model files and simulator live in [`vocesc_core`]; this crate holds what only the
//! `vocesc` binary needs: its subcommands ([`cli`], one file each, and the [`integrator`] flags
//! they share), figures ([`plot`], [`figures`]), the files a run leaves in its folder
//! ([`files`]), what `simulate` and `compare` print ([`summary`], [`settle`]), the reproduction
//! of the paper ([`reproduce`]), parameter sweeps ([`sweep`]), the validity [`map`], periodic
//! orbits ([`orbit`]), gain tuning ([`tune`], [`linear`]) and their errors ([`error`]).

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
