//! Text in a figure: the font and its sizes, and widths measured through a [`Measure`] that the
//! drawing step lends, so that planning does not depend on a drawing backend.

use plotters::prelude::*;

/// Font family resolved through fontconfig (DejaVu Sans on most Linux systems).
pub(super) const FONT: &str = "sans-serif";

/// Tick label size in pixels.
pub(super) const TICK_PX: u32 = 15;
/// Axis label size in pixels.
pub(super) const DESC_PX: u32 = 17;
/// Legend text size in pixels.
pub(super) const LEGEND_PX: u32 = 15;

/// Measures the width in pixels of a text set in the figure font at the
/// given pixel size.
pub(super) type Measure<'a> = &'a dyn Fn(&str, u32) -> Result<u32, String>;

/// Width in pixels of the widest of `texts` at `px` pixels (0 for none).
///
/// # Errors
///
/// When a text cannot be measured (font problem).
pub(super) fn widest<'t>(
    texts: impl IntoIterator<Item = &'t str>,
    px: u32,
    measure: Measure,
) -> Result<u32, String> {
    let mut w = 0;
    for text in texts {
        w = w.max(measure(text, px)?);
    }
    Ok(w)
}

/// Black text in the figure font, `px` pixels high.
pub(super) fn text_style(px: u32) -> TextStyle<'static> {
    (FONT, px).into_font().color(&BLACK)
}
