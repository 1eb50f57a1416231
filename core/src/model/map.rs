//! The `[map]` section of a model file: the model's own defaults for `vocesc map`, for a plant
//! whose interesting region is not the tool's default ω ×1/4 … ×256, k ×1/4 … ×4, 16 × 16.
//! Each entry is overridden by its command-line flag; core reads and locates them (a typo is
//! reported at its line and column), the map uses them.
//!
//! ```toml
//! [map]
//! omega_range = [0.25, 16]   # multipliers of esc.omega, LO < HI, both positive
//! k_range = [0.25, 4]        # multipliers of esc.k
//! points = [16, 16]          # points along ω and along k, 2 … 1000 each
//! ```

/// Most points along one axis of a map.
pub const MAX_POINTS: usize = 1000;

/// A model's own defaults for `vocesc map` (`None` where the file says nothing).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MapDefaults {
    /// Multipliers of ω, LO and HI.
    pub omega_range: Option<(f64, f64)>,
    /// Multipliers of k, LO and HI.
    pub k_range: Option<(f64, f64)>,
    /// Points along ω and along k.
    pub points: Option<(usize, usize)>,
}
