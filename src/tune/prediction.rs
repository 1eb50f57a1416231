//! What a candidate is predicted to do ([`Prediction`]), and by which system ([`Judge`]): the
//! averaged system where averaging holds, else the loop's exact periodic orbit ([`OrbitVerdict`]).

use vocesc_core::orbit::Stability;
use vocesc_core::Model;

/// Which system judged a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Judge {
    /// The averaged system: averaging holds (largest validity indicator below
    /// [`verify::validity::FAILS_FROM`]).
    Averaged,
    /// The loop's exact periodic orbit: averaging does not hold.
    Orbit,
}

/// What the exact periodic orbit says about a candidate where averaging does not hold.
#[derive(Clone, Debug)]
pub struct OrbitVerdict {
    /// The orbit's stability; `None` when Newton found no orbit (see `failure`).
    pub stability: Option<Stability>,
    /// ‖q̄ − q*‖ over the coordinates with a minimizer, q̄ the orbit's mean.
    pub offset: f64,
    /// The settling band: 5% of ‖q0 − q*‖.
    pub band: f64,
    /// −ln max|μ| / T (1/s): positive when perturbations decay.
    pub decay_rate: f64,
    /// The largest modulus of a nontrivial Floquet multiplier.
    pub max_multiplier: f64,
    /// Why no orbit was found.
    pub failure: Option<String>,
}

impl OrbitVerdict {
    /// Stable, with its mean inside the settling band.
    pub fn admissible(&self) -> bool {
        self.stability == Some(Stability::Stable) && self.offset < self.band
    }
}

/// What the averaged system (or, where averaging does not hold, the exact orbit) predicts for one
/// candidate.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// Sweep case index.
    pub case: usize,
    /// The knobs' values.
    pub values: Vec<f64>,
    /// Slowest eigenvalue of the averaged linearization.
    pub slowest: nalgebra::Complex<f64>,
    /// ln(‖q0 − q*‖/band)/|Re λ|: the settling time of the slowest mode alone.
    pub linear_settle: f64,
    /// The averaged system's settling time (+T/2), `None` if it does not settle by t_end; or,
    /// when the orbit judged, its estimate (which may lie past t_end), `None` when the orbit is
    /// not stable or its mean is outside the band.
    pub settle: Option<f64>,
    /// Largest predicted peak-to-peak ripple over the coordinates.
    pub ripple: f64,
    /// Predicted peak |u_i|.
    pub force: f64,
    /// Largest validity indicator.
    pub validity: f64,
    /// Σ ln²(value/own).
    pub distance: f64,
    /// Which system judged it.
    pub judge: Judge,
    /// The exact orbit's verdict (only when `judge` is [`Judge::Orbit`]).
    pub orbit: Option<OrbitVerdict>,
}

/// Stable by its judge: the averaged linearization inside the validity region, or the exact
/// orbit with its mean in the settling band.
pub fn admissible(p: &Prediction) -> bool {
    match &p.orbit {
        None => p.slowest.re < 0.0 && p.validity < verify::validity::FAILS_FROM,
        Some(o) => o.admissible(),
    }
}

/// ‖q − q*‖ over the coordinates with a minimizer (the loop's settling distance).
pub(super) fn distance_to_target(model: &Model, q: &[f64]) -> f64 {
    model
        .minimizer
        .iter()
        .zip(q)
        .filter_map(|(t, q)| t.map(|t| (q - t).powi(2)))
        .sum::<f64>()
        .sqrt()
}
