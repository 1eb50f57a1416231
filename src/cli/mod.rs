//! The subcommands of the `vocesc` binary, one file each, in the library so they can be tested;
//! `main.rs` only parses and dispatches.

pub mod compare;
pub mod failure;
pub mod fmu;
pub mod map;
pub mod orbit;
pub mod reproduce;
pub mod simulate;
pub mod sweep;
pub mod tune;
