//! # vocesc — single-dither extremum-seeking control of mechanical systems
//!
//! Implements Elgohary & Eisa, "Extremum Seeking for Controlled Vibrational Stabilization of
//! Mechanical Systems: A Variation-of-Constant Averaging Approach" (IEEE CSL, 2025).
//!
//! Data flows one way: model file → [`Model`] → closed loop ([`esc::ClosedLoop`]) and averaged
//! system ([`average`]) → [`integrate`] → [`metrics`] → [`output`].
//!
//! ```
//! let model = vocesc_core::Model::parse(include_str!("../../models/mass_spring.toml"), "mass_spring.toml", "mass_spring")?;
//! let mut opts = vocesc_core::RunOptions::from_model(&model);
//! opts.t_end = 2.0;
//! let run = vocesc_core::simulate(&model, &opts).expect("mass_spring runs");
//! assert!(run.metrics.final_mean_q[0] < 3.0);
//! # Ok::<(), vocesc_core::Error>(())
//! ```

pub mod average;
pub mod baseline;
pub mod compare;
pub mod error;
pub mod esc;
pub mod expr;
pub mod integrate;
pub mod lifted;
pub mod metrics;
pub mod model;
pub mod orbit;
pub mod output;
pub mod plant;
pub mod quadrature;
pub mod simulate;
#[cfg(test)]
mod test_rng;
pub mod trig;

pub use error::{Error, ModelError, Result, SourceLocation};
pub use esc::{ClosedLoop, EscLaw};
pub use model::Model;
pub use plant::Plant;
pub use simulate::{simulate, simulate_with, Run, RunFailure, RunOptions};
