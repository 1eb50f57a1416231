//! The ESC controller of Elgohary & Eisa (2025, eq. 3) and model-file plants as FMI 2.0 and
//! FMI 3.0 co-simulation FMUs (one library exports both APIs, [`ffi`] and [`fmi3::ffi`]).
//!
//! One shared library serves both FMUs: `resources/vocesc-fmu.toml` says which one an instance
//! is and names the model file next to it. The variable table ([`variables`]) is the single
//! description from which the modelDescription.xml is written and through which values are
//! read and written, so the two cannot drift.

pub mod crosscheck;
pub mod description;
mod error;
pub mod ffi;
pub mod fmi3;
mod guard;
pub mod instance;
pub mod log;
pub mod package;
pub mod resources;
pub mod slave;
pub mod snapshot;
pub mod state;
pub mod units;
pub mod uri;
pub mod variables;

pub use error::Error;
pub use state::CallError;
