//! Subcommands of the `vocesc` binary that live in the library so they can be tested.

pub mod fmu;
pub mod integrator;
pub mod map;
pub mod orbit;
pub mod sweep;
pub mod tune;
