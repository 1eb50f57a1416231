//! The `[map]` section of a model file: the model's own defaults for `vocesc map`, each overridden
//! by its command-line flag. Core reads and locates them (a typo is reported at its line and
//! column); the map uses them. The format is in models/README.md.

use std::ops::Range;

use super::read::{positive_int, scalar, Cx};
use super::schema::{RawMap, RawScalar, SVec};
use super::Parameter;
use crate::error::Result;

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

/// `[map]`: two multiplier ranges (positive, LO < HI) and the points along each axis.
pub(super) fn build_map(cx: &Cx, raw: &RawMap, parameters: &[Parameter]) -> Result<MapDefaults> {
    // Each entry is a pair; `shape` says what its two entries are.
    let two = |span: Range<usize>, len: usize, what: &str, shape: &str| -> Result<()> {
        if len == 2 {
            return Ok(());
        }
        Err(cx.err(
            span,
            format!("{what} has {len} entries, expected 2: {shape}"),
        ))
    };
    let range = |v: &SVec<RawScalar>, what: &str| -> Result<(f64, f64)> {
        let items = v.get_ref();
        two(
            v.span(),
            items.len(),
            what,
            "[LO, HI], multipliers of the model's own value",
        )?;
        let lo = scalar(cx, &items[0], parameters, &format!("{what}[1]"))?.value;
        let hi = scalar(cx, &items[1], parameters, &format!("{what}[2]"))?.value;
        let wrong = if !(lo > 0.0 && hi > 0.0) {
            "multipliers must be positive (the axes are logarithmic)"
        } else if lo >= hi {
            "LO must be less than HI"
        } else {
            return Ok((lo, hi));
        };
        Err(cx.err(v.span(), format!("{what} = [{lo}, {hi}]: {wrong}")))
    };
    let points = |v: &SVec<i64>| -> Result<(usize, usize)> {
        let items = v.get_ref();
        two(v.span(), items.len(), "map.points", "[along ω, along k]")?;
        let max = MAX_POINTS as i64;
        let w = positive_int(cx, &items[0], "map.points[1]", 2, max)?;
        let k = positive_int(cx, &items[1], "map.points[2]", 2, max)?;
        Ok((w as usize, k as usize))
    };
    Ok(MapDefaults {
        omega_range: raw
            .omega_range
            .as_ref()
            .map(|v| range(v, "map.omega_range"))
            .transpose()?,
        k_range: raw
            .k_range
            .as_ref()
            .map(|v| range(v, "map.k_range"))
            .transpose()?,
        points: raw.points.as_ref().map(points).transpose()?,
    })
}
