//! `vocesc tune`: gains that meet a settling time (and optionally a ripple and a peak force). Every
//! candidate on a log grid is judged cheaply — by the averaged system where averaging holds, by the
//! loop's exact periodic orbit where it does not — and the nearest passing ones are confirmed by
//! full-loop runs. The method, step by step, is in docs/tune.md.

mod averaged;
pub mod file;
mod knob;
mod measure;
mod orbit;
mod prediction;
mod report;
mod search;

pub use crate::linear;
pub use averaged::PREDICTION_STEP_BUDGET;
pub use knob::{default_knobs, grid, parse_knob, Knob};
pub use measure::{measured, measured_with, Measured};
pub use orbit::{exact_orbit, orbit_settings, ORBIT_MIN_WARM_UP_PERIODS, ORBIT_WARM_UP_PERIODS};
pub use prediction::{admissible, Judge, OrbitVerdict, Prediction};
pub use report::sig;
pub use search::{
    Outcome, Shortfall, Targets, Tuner, CONFIRM, GRID_POINTS, MARGIN, PREDICTION_SECONDS,
};
