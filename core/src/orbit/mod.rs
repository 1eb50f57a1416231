//! The loop's exact periodic steady state: the orbit x* = P(x*) of the period map, found by
//! shooting, its Floquet multipliers, and its continuation in ω or k.
//!
//! The one idea: the loop ẋ = Z(x) + Ŷ(x)·ω cos ωt is T-periodic in t (T = 2π/ω), so its
//! steady state is a fixed point of the map P that integrates one period from dither phase 0.
//! A cyclic coordinate (neither f nor J depends on its position, such as the flapper's wing
//! angle) is left out of the unknowns: its position advances by a constant drift per period (a
//! relative periodic orbit), and its trivial multiplier 1 is set aside.

mod continuation;
mod period_map;
mod shoot;

pub use continuation::{continue_orbit, Branch, BranchEnd, BranchPoint, Continuation, Parameter};
pub use period_map::{cyclic_coordinates, JacobianMethod, MapError, PeriodMap};
pub use shoot::{find_orbit, NotFound, Orbit, OrbitError, Settings, Stability};

use crate::integrate::integrate;
use crate::model::Model;

/// Most integrator steps of a warm-up, whatever its length (a budget: a loop with dense kinks
/// stops here and Newton starts from another guess).
pub const WARM_UP_STEPS: u64 = 2_000_000;

/// A guess for Newton: the loop integrated from the model's initial state for `periods` periods,
/// its state at the last period boundary (cyclic positions set to 0).
pub fn warm_up(
    map: &mut PeriodMap,
    model: &Model,
    periods: usize,
) -> std::result::Result<Vec<f64>, MapError> {
    let x0 = model.initial_state();
    let t = map.period() * periods as f64;
    let mut closed = crate::esc::ClosedLoop::from_parts(
        crate::plant::Plant::new(model).map_err(|e| MapError::Setup(e.to_string()))?,
        map.law().clone(),
    )
    .map_err(|e| MapError::Setup(e.to_string()))?;
    let options = map.options().clone().with_max_steps(
        map.options()
            .max_steps
            .saturating_mul(periods.max(1) as u64),
    );
    let (traj, _) =
        integrate(&mut closed, 0.0, &x0, &[t], &options).map_err(|source| MapError::Diverged {
            start: x0.clone(),
            source: Box::new(source),
        })?;
    let mut x = traj.last().map(|(_, x)| x.to_vec()).unwrap_or(x0);
    for (i, c) in map.cyclic().iter().enumerate() {
        if *c {
            x[i] = 0.0;
        }
    }
    Ok(x)
}
