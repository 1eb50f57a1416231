//! Layout: what goes where in a figure, worked out before anything is drawn.
//!
//! [`plan_figure`] turns a figure's finite data ([`FigureData`]) into a
//! [`FigurePlan`]: axis ranges, tick formats, pixel sizes, legends and the
//! decimated points of every series. Nothing here draws.

use super::data::{FigureData, PanelData, SeriesData};
use super::decimate::{decimated, zigzags};
use super::legend::{legend_headroom, Legend};
use super::text::{widest, Measure, DESC_PX, TICK_PX};
use super::ticks::{tick_labels, x_label_count, y_label_count, TickFormat};
use super::{Figure, Panel, Style};

/// Height in pixels of the band above the panels that holds the title.
pub(super) const TITLE_BAND: u32 = 44;
/// Height in pixels of the band below the panels that holds the x tick
/// labels and the x axis label.
pub(super) const X_BAND: u32 = 62;
/// Empty space in pixels above each panel's plot area.
pub(super) const PANEL_GAP: u32 = 12;
/// Empty space in pixels right of the plot areas.
pub(super) const RIGHT_MARGIN: u32 = 28;
/// Empty space in pixels left of the y axis labels.
pub(super) const LEFT_MARGIN: u32 = 8;
/// Smallest plot-area height (pixels) accepted for one panel.
const MIN_PLOT_HEIGHT: u32 = 40;
/// Smallest plot-area width (pixels) accepted.
const MIN_PLOT_WIDTH: u32 = 40;
/// Largest image accepted, in pixels (guards the pixel buffer size).
const MAX_PIXELS: u64 = 1 << 27;

/// Title size in pixels.
const TITLE_PX: u32 = 22;

/// Error message for a y range that cannot be mapped to pixels.
const Y_RANGE_TOO_LARGE: &str = "y range is too large to plot";

/// Splits `height` into one height per panel (the bottom one also holds the
/// x-label band, the top one sits under the title band).
///
/// # Errors
///
/// When a panel would get less than its gap plus the smallest plot height.
pub(super) fn panel_heights(n: usize, height: u32) -> Result<Vec<u32>, String> {
    let n32 = u32::try_from(n).map_err(|_| "too many panels".to_string())?;
    let avail = height.saturating_sub(TITLE_BAND + X_BAND);
    let each = avail / n32.max(1);
    if each < PANEL_GAP + MIN_PLOT_HEIGHT {
        return Err(format!(
            "image height {height} px leaves {each} px per panel; need at least {}",
            PANEL_GAP + MIN_PLOT_HEIGHT
        ));
    }
    let mut heights = vec![each; n];
    // The bottom panel takes the pixels the even split leaves over.
    if let Some(last) = heights.last_mut() {
        *last = avail - each * (n32 - 1);
    }
    Ok(heights)
}

/// Checks that an image of `width` × `height` pixels is neither too large
/// for its pixel buffer nor too narrow to hold a plot area.
///
/// # Errors
///
/// A message saying which limit is exceeded.
pub(super) fn check_size(width: u32, height: u32) -> Result<(), String> {
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(format!(
            "image of {width} x {height} px is too large (limit {MAX_PIXELS} pixels)"
        ));
    }
    if width < LEFT_MARGIN + RIGHT_MARGIN + MIN_PLOT_WIDTH + 60 {
        return Err(format!("image width {width} px is too small"));
    }
    Ok(())
}

/// Whether `range` is wide enough, and not too wide, to map to pixels.
fn usable_span(range: (f64, f64)) -> bool {
    let span = range.1 - range.0;
    span.is_finite() && span > 0.0
}

/// Pads a data range: 5% each side, or a small symmetric range around a
/// constant value.
fn padded_range(lo: f64, hi: f64) -> (f64, f64) {
    let span = hi - lo;
    let scale = lo.abs().max(hi.abs());
    if span <= scale * 1e-12 || span == 0.0 {
        let c = 0.5 * (lo + hi);
        let half = if c != 0.0 { c.abs() * 0.05 } else { 0.5 };
        (c - half, c + half)
    } else {
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

/// Everything the drawing step needs, worked out before anything is drawn.
pub(super) struct FigurePlan {
    /// Title text.
    pub(super) title: String,
    /// Title size in pixels, shrunk so that a long title fits the width.
    pub(super) title_px: u32,
    /// Label of the shared x axis.
    pub(super) x_label: String,
    /// The x range shared by all panels.
    pub(super) x_range: (f64, f64),
    /// Number of x tick labels.
    pub(super) x_labels: usize,
    /// How the x tick labels are printed.
    pub(super) x_format: TickFormat,
    /// Width in pixels of the y label area, the same for every panel so that
    /// their plot areas line up.
    pub(super) y_area: u32,
    /// Panels, top to bottom.
    pub(super) panels: Vec<PanelPlan>,
}

/// A panel's layout and content.
pub(super) struct PanelPlan {
    /// Height in pixels of the panel's band; the bottom panel also gets
    /// whatever is left below it (the x-label band).
    pub(super) height: u32,
    /// Whether this panel carries the x axis (tick labels and label).
    pub(super) x_axis: bool,
    /// Label of the y axis.
    pub(super) y_label: String,
    /// The y range, padded and with head-room for the legend.
    pub(super) y_range: (f64, f64),
    /// Number of y tick labels.
    pub(super) y_labels: usize,
    /// How the y tick labels are printed.
    pub(super) y_format: TickFormat,
    /// Value of the reference line, when it has a finite one.
    pub(super) reference: Option<f64>,
    /// Polylines to draw, in drawing order.
    pub(super) traces: Vec<Trace>,
    /// The legend, when something is labelled.
    pub(super) legend: Option<Legend>,
}

/// One decimated series, as drawn.
pub(super) struct Trace {
    /// Colour and line style.
    pub(super) style: Style,
    /// Line width in pixels (may be thinner than the style's).
    pub(super) stroke_width: u32,
    /// Points to join, in time order.
    pub(super) points: Vec<(f64, f64)>,
}

/// Plans `fig` (with its finite `data` and panel `heights`) for an image
/// `width` pixels wide.
///
/// The plot width depends on the y label area, which depends on the y
/// ranges, which get legend head-room that depends on the plot width. One
/// round settles it: the area needed by the plain padded ranges fixes the
/// width the series are decimated to and the legends are fitted into; the
/// final area also covers the ranges with head-room.
///
/// # Errors
///
/// When the x or a y range cannot be mapped to pixels, or a text cannot be
/// measured.
pub(super) fn plan_figure(
    fig: &Figure,
    data: &FigureData,
    heights: &[u32],
    width: u32,
    measure: Measure,
) -> Result<FigurePlan, String> {
    let title_px = title_px(&fig.title, width, measure)?;
    let x_range = x_range(data.x_range)?;
    let mut y_area = padded_y_area(data, heights, measure)?;
    let fit_w = plot_width(width, y_area);
    let last = data.panels.len().saturating_sub(1);
    let mut panels = Vec::with_capacity(data.panels.len());
    for (i, ((pd, panel), &h)) in data.panels.iter().zip(&fig.panels).zip(heights).enumerate() {
        let plan = plan_panel(pd, panel, (h, i == last), x_range, fit_w, measure)?;
        let needed = y_area_width(plan.y_range, plan.y_labels, plan.y_format, measure)?;
        y_area = y_area.max(needed);
        panels.push(plan);
    }
    let plot_w = plot_width(width, y_area);
    // Strokes are thinned against the final plot width, known only now that
    // every panel's y labels are sized.
    for trace in panels.iter_mut().flat_map(|p| &mut p.traces) {
        thin_if_envelope(trace, plot_w);
    }
    let x_labels = x_label_count(plot_w);
    Ok(FigurePlan {
        title: fig.title.clone(),
        title_px,
        x_label: fig.x_label.clone(),
        x_range,
        x_labels,
        x_format: TickFormat::for_range(x_range.0, x_range.1, x_labels),
        y_area,
        panels,
    })
}

/// Title size: the full size, shrunk one pixel at a time (down to the tick
/// size) while the title is too wide for `width`.
fn title_px(title: &str, width: u32, measure: Measure) -> Result<u32, String> {
    let mut px = TITLE_PX;
    while px > TICK_PX {
        if measure(title, px)? + 24 <= width {
            break;
        }
        px -= 1;
    }
    Ok(px)
}

/// The x range to draw for data spanning `(lo, hi)`: the data range itself
/// (so the curves touch both sides), padded only when it is a single time.
fn x_range((lo, hi): (f64, f64)) -> Result<(f64, f64), String> {
    let range = if hi > lo {
        (lo, hi)
    } else {
        padded_range(lo, hi)
    };
    if !usable_span(range) {
        return Err("time range is too large to plot".to_string());
    }
    Ok(range)
}

/// Width of the y label area needed by the padded y ranges of all panels,
/// before any legend head-room.
fn padded_y_area(data: &FigureData, heights: &[u32], measure: Measure) -> Result<u32, String> {
    let mut y_area = 0;
    for (pd, &h) in data.panels.iter().zip(heights) {
        let range = padded_range(pd.y_min, pd.y_max);
        if !usable_span(range) {
            return Err(Y_RANGE_TOO_LARGE.to_string());
        }
        let n = y_label_count(h.saturating_sub(PANEL_GAP));
        let format = TickFormat::for_range(range.0, range.1, n);
        y_area = y_area.max(y_area_width(range, n, format, measure)?);
    }
    Ok(y_area)
}

/// Width of the y label area needed for `labels` tick labels of `range`.
fn y_area_width(
    range: (f64, f64),
    labels: usize,
    format: TickFormat,
    measure: Measure,
) -> Result<u32, String> {
    let texts = tick_labels(range, labels, format);
    let w = widest(texts.iter().map(String::as_str), TICK_PX, measure)?;
    // Axis label (rotated) + gap + tick labels + tick marks and their gap.
    Ok(DESC_PX + 10 + w + 16)
}

/// Width of the plot areas when the y label area is `y_area` pixels wide.
fn plot_width(width: u32, y_area: u32) -> u32 {
    width
        .saturating_sub(LEFT_MARGIN + RIGHT_MARGIN + y_area)
        .max(MIN_PLOT_WIDTH)
}

/// Plans one panel of band height `height` (`x_axis`: it is the bottom one)
/// whose series are decimated for, and whose legend is fitted into, a plot
/// area `plot_w` pixels wide.
fn plan_panel(
    pd: &PanelData,
    panel: &Panel,
    (height, x_axis): (u32, bool),
    x_range: (f64, f64),
    plot_w: u32,
    measure: Measure,
) -> Result<PanelPlan, String> {
    let plot_h = height.saturating_sub(PANEL_GAP);
    let traces = traces(&pd.series, x_range, plot_w);
    let legend = Legend::for_panel(&panel.reference, &pd.series, measure)?;
    let reference = panel.reference.as_ref().map(|(r, _)| *r);
    let reference = reference.filter(|r| r.is_finite());
    let mut y_range = padded_range(pd.y_min, pd.y_max);
    if let Some(legend) = &legend {
        let content = (&traces[..], reference);
        y_range = clear_legend(y_range, x_range, content, legend, (plot_w, plot_h));
    }
    if !usable_span(y_range) {
        return Err(Y_RANGE_TOO_LARGE.to_string());
    }
    let y_labels = y_label_count(plot_h);
    Ok(PanelPlan {
        height,
        x_axis,
        y_label: panel.y_label.clone(),
        y_range,
        y_labels,
        y_format: TickFormat::for_range(y_range.0, y_range.1, y_labels),
        reference,
        traces,
        legend,
    })
}

/// `y_range` with head-room added, if needed, so that neither the `traces`
/// nor the reference line at `reference` run under `legend` on a plot area
/// of `plot_size` pixels.
fn clear_legend(
    y_range: (f64, f64),
    x_range: (f64, f64),
    (traces, reference): (&[Trace], Option<f64>),
    legend: &Legend,
    plot_size: (u32, u32),
) -> (f64, f64) {
    let line = reference.map_or(Vec::new(), |r| vec![(x_range.0, r), (x_range.1, r)]);
    let shown = traces.iter().map(|t| t.points.as_slice());
    let shown = shown.chain([line.as_slice()]);
    legend_headroom(y_range, x_range, shown, legend.size(), plot_size)
}

/// The series decimated for a plot `plot_w` pixels wide, in drawing order:
/// [`Style::Secondary`] overlays last, so they stay on top of the signal
/// they summarise.
fn traces(series: &[SeriesData], x_range: (f64, f64), plot_w: u32) -> Vec<Trace> {
    let (overlays, others): (Vec<_>, Vec<_>) =
        series.iter().partition(|s| s.style == Style::Secondary);
    others
        .into_iter()
        .chain(overlays)
        .map(|s| Trace {
            style: s.style,
            stroke_width: s.style.stroke_width(),
            points: decimated(&s.t, &s.y, x_range, plot_w),
        })
        .collect()
}

/// Draws `trace` 1 px wide when it is a dense min/max envelope on a plot
/// `plot_w` pixels wide.
///
/// A decimated envelope zigzags between each column's min and max; thick
/// strokes join such sharp turns with long mitre spikes far outside the
/// data, whereas the envelope itself already fills the band.
fn thin_if_envelope(trace: &mut Trace, plot_w: u32) {
    if trace.points.len() > plot_w as usize && zigzags(&trace.points) {
        trace.stroke_width = 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn y_range_is_padded_and_constant_is_symmetric() {
        assert_eq!(padded_range(0.0, 10.0), (-0.5, 10.5));
        let (lo, hi) = padded_range(3.0, 3.0);
        assert!(lo < 3.0 && hi > 3.0 && ((3.0 - lo) - (hi - 3.0)).abs() < 1e-12);
        assert!(hi - lo < 1.0);
        assert_eq!(padded_range(0.0, 0.0), (-0.5, 0.5));
    }
}
