//! Panel legends: which entries a panel lists, how big its box is, the
//! head-room that keeps it clear of the data, and drawing it.

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::data::SeriesData;
use super::text::{text_style, widest, Measure, LEGEND_PX};
use super::{Style, REFERENCE_COLOR};

/// Gap in pixels between the legend box and the plot area's top-right corner.
const LEGEND_INSET: i32 = 8;
/// Padding in pixels inside the legend box.
const LEGEND_PAD: i32 = 8;
/// Length in pixels of a line swatch.
const LEGEND_SWATCH: i32 = 30;
/// Gap in pixels between a swatch and its label.
const LEGEND_GAP: i32 = 8;
/// Height in pixels of one legend row.
const LEGEND_ROW: i32 = LEGEND_PX as i32 + 7;

/// One legend entry: label and how its swatch is drawn.
pub(super) struct LegendEntry {
    /// Text shown right of the swatch.
    label: String,
    /// `None`: the dashed reference line.
    style: Option<Style>,
}

/// A panel's legend: its entries, top to bottom, and its box size.
pub(super) struct Legend {
    /// Entries, top to bottom.
    entries: Vec<LegendEntry>,
    /// Width and height of the box, in pixels.
    size: (i32, i32),
}

impl Legend {
    /// The legend of a panel with the given reference line and series: the
    /// labelled reference line first, then every labelled series in the
    /// panel's order. `None` when nothing is labelled.
    ///
    /// # Errors
    ///
    /// When a label cannot be measured (font problem).
    pub(super) fn for_panel(
        reference: &Option<(f64, String)>,
        series: &[SeriesData],
        measure: Measure,
    ) -> Result<Option<Self>, String> {
        let mut entries = Vec::new();
        if let Some((r, label)) = reference {
            // A non-finite reference is not drawn, so it is not listed either.
            if r.is_finite() && !label.is_empty() {
                entries.push(LegendEntry {
                    label: label.clone(),
                    style: None,
                });
            }
        }
        for s in series.iter().filter(|s| !s.label.is_empty()) {
            entries.push(LegendEntry {
                label: s.label.clone(),
                style: Some(s.style),
            });
        }
        if entries.is_empty() {
            return Ok(None);
        }
        let size = box_size(&entries, measure)?;
        Ok(Some(Legend { entries, size }))
    }

    /// Width and height of the legend box, in pixels.
    pub(super) fn size(&self) -> (i32, i32) {
        self.size
    }
}

/// Size in pixels of a box holding `entries`: one row per entry, each a
/// swatch and a label, as wide as the widest label needs.
fn box_size(entries: &[LegendEntry], measure: Measure) -> Result<(i32, i32), String> {
    let tw = widest(entries.iter().map(|e| e.label.as_str()), LEGEND_PX, measure)?;
    let rows = i32::try_from(entries.len()).unwrap_or(i32::MAX / LEGEND_ROW);
    Ok((
        2 * LEGEND_PAD + LEGEND_SWATCH + LEGEND_GAP + tw as i32,
        2 * LEGEND_PAD + rows.saturating_mul(LEGEND_ROW),
    ))
}

/// Raises the top of `y_range` so that no point of `shown` (the polylines
/// drawn, reference line included) falls under a legend of `legend_size`
/// pixels in the top-right corner of a plot area of `plot_size` pixels.
/// Leaves the range alone when nothing is under the legend.
pub(super) fn legend_headroom<'a>(
    y_range: (f64, f64),
    x_range: (f64, f64),
    shown: impl IntoIterator<Item = &'a [(f64, f64)]>,
    legend_size: (i32, i32),
    plot_size: (u32, u32),
) -> (f64, f64) {
    let (lo, hi) = y_range;
    let (pw, ph) = (f64::from(plot_size.0), f64::from(plot_size.1));
    let lw = f64::from(legend_size.0 + LEGEND_INSET + 4);
    let lh = f64::from(legend_size.1 + LEGEND_INSET + 4);
    let x_left = x_range.1 - (x_range.1 - x_range.0) * (lw / pw);
    let y_below = hi - (hi - lo) * (lh / ph);
    let covered = shown
        .into_iter()
        .any(|pts| pts.iter().any(|&(x, y)| x >= x_left && y >= y_below));
    if !covered {
        return y_range;
    }
    // Fraction of the plot height the legend needs; beyond ~60% the legend
    // cannot be kept clear without squashing the data, so stop there.
    let f = (lh / ph).min(0.6);
    (lo, hi + (hi - lo) * f / (1.0 - f))
}

/// Top-left and bottom-right corners of a legend box of `size` pixels in the
/// top-right corner of a plot area `area_width` pixels wide.
fn box_corners(area_width: u32, (w, h): (i32, i32)) -> [(i32, i32); 2] {
    let x0 = area_width as i32 - LEGEND_INSET - w;
    let y0 = LEGEND_INSET;
    [(x0, y0), (x0 + w, y0 + h)]
}

/// Vertical centre of legend row `row` in a box whose top is at `y0`.
fn row_centre(y0: i32, row: usize) -> i32 {
    let row = i32::try_from(row).unwrap_or(i32::MAX / LEGEND_ROW);
    y0 + LEGEND_PAD + row.saturating_mul(LEGEND_ROW) + LEGEND_ROW / 2
}

/// Draws `legend` in the top-right corner of `area` (plot-area pixels).
///
/// # Errors
///
/// When plotters fails to draw.
pub(super) fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    legend: &Legend,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let corners = box_corners(area.dim_in_pixel().0, legend.size);
    // Semi-opaque, so curves running under the box still show faintly.
    area.draw(&Rectangle::new(corners, WHITE.mix(0.85).filled()))?;
    area.draw(&Rectangle::new(corners, BLACK.mix(0.45).stroke_width(1)))?;
    let label_style = text_style(LEGEND_PX).pos(Pos::new(HPos::Left, VPos::Center));
    let [(x0, y0), _] = corners;
    for (row, entry) in legend.entries.iter().enumerate() {
        let yc = row_centre(y0, row);
        let sx = x0 + LEGEND_PAD;
        draw_swatch(area, entry.style, (sx, yc))?;
        area.draw_text(
            &entry.label,
            &label_style,
            (sx + LEGEND_SWATCH + LEGEND_GAP, yc),
        )?;
    }
    Ok(())
}

/// Draws the swatch of an entry, starting at `(sx, yc)`: a short line in the
/// series' style, or two dashes for the reference line.
fn draw_swatch<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    style: Option<Style>,
    (sx, yc): (i32, i32),
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    match style {
        Some(style) => {
            area.draw(&PathElement::new(
                vec![(sx, yc), (sx + LEGEND_SWATCH, yc)],
                style.line_style(),
            ))?;
        }
        None => {
            for (a, b) in [(0, 10), (16, 26)] {
                area.draw(&PathElement::new(
                    vec![(sx + a, yc), (sx + b, yc)],
                    REFERENCE_COLOR.stroke_width(2),
                ))?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn legend_gets_headroom_only_when_data_runs_under_it() {
        let x = (0.0, 10.0);
        let low = [(0.0, 0.0), (10.0, 0.0), (5.0, 1.0)];
        let high = [(0.0, 0.0), (9.9, 1.0)];
        let r = (0.0, 1.0);
        assert_eq!(legend_headroom(r, x, [&low[..]], (100, 40), (500, 200)), r);
        let (lo, hi) = legend_headroom(r, x, [&high[..]], (100, 40), (500, 200));
        assert_eq!(lo, 0.0);
        // The legend needs (40 + 12) / 200 = 26% of the height.
        assert!((1.0 - 1.0 / hi - 0.26).abs() < 1e-9, "{hi}");
    }
}
