//! Figure layer over `plotters`: stacked time-series panels rendered to PNG.
//!
//! A [`Figure`] is a title, a shared x axis and a list of [`Panel`]s drawn
//! one above the other. Every panel has its own y axis, its own legend and an
//! optional horizontal reference line; the x axis (tick labels and label) is
//! drawn only once, under the bottom panel, and all panels share the same
//! x range so that events line up vertically.
//!
//! Long series are thinned with [`decimate`] (min/max per pixel column)
//! before drawing, so a fast oscillation still shows its true envelope and
//! runs with millions of samples draw quickly.

use std::path::Path;

use plotters::backend::RGBPixel;
use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Height in pixels of the band above the panels that holds the title.
const TITLE_BAND: u32 = 44;
/// Height in pixels of the band below the panels that holds the x tick
/// labels and the x axis label.
const X_BAND: u32 = 62;
/// Empty space in pixels above each panel's plot area.
const PANEL_GAP: u32 = 12;
/// Empty space in pixels right of the plot areas.
const RIGHT_MARGIN: u32 = 28;
/// Empty space in pixels left of the y axis labels.
const LEFT_MARGIN: u32 = 8;
/// Smallest plot-area height (pixels) accepted for one panel.
const MIN_PLOT_HEIGHT: u32 = 40;
/// Smallest plot-area width (pixels) accepted.
const MIN_PLOT_WIDTH: u32 = 40;
/// Largest image accepted, in pixels (guards the pixel buffer size).
const MAX_PIXELS: u64 = 1 << 27;

/// Font family resolved through fontconfig (DejaVu Sans on most Linux systems).
const FONT: &str = "sans-serif";
/// Tick label size in pixels.
const TICK_PX: u32 = 15;
/// Axis label size in pixels.
const DESC_PX: u32 = 17;
/// Title size in pixels.
const TITLE_PX: u32 = 22;
/// Legend text size in pixels.
const LEGEND_PX: u32 = 15;

/// Legend geometry, in pixels.
const LEGEND_INSET: i32 = 8;
const LEGEND_PAD: i32 = 8;
const LEGEND_SWATCH: i32 = 30;
const LEGEND_GAP: i32 = 8;
const LEGEND_ROW: i32 = LEGEND_PX as i32 + 7;

/// Colour of the reference line (near-black, dashed).
const REFERENCE_COLOR: RGBColor = RGBColor(60, 60, 60);

/// Drawing style of a series.
///
/// Colours come from the Okabe–Ito palette, which stays distinguishable
/// under the common forms of colour blindness:
///
/// * `Primary`: blue, 2 px solid line.
/// * `Secondary`: vermillion, 3 px solid line, always drawn after the other
///   series of its panel. It is meant for an "averaged" overlay on top of an
///   oscillating "full" signal: thicker and of a contrasting colour, it stays
///   readable across the band, whereas dashes would vanish into a dense
///   oscillation underneath. (A white halo around it was tried and rejected:
///   it erased small residual oscillations of the signal below.)
/// * `Tertiary`: bluish green, 2 px solid line.
/// * `Quaternary`: reddish purple, 2 px solid line.
///
/// Reference lines (see [`Panel::reference`]) are drawn dashed in near-black,
/// so they never look like a data series.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Blue, 2 px solid: the main signal.
    Primary,
    /// Vermillion, 3 px solid, drawn on top: an overlay such as an averaged
    /// signal.
    Secondary,
    /// Bluish green, 2 px solid.
    Tertiary,
    /// Reddish purple, 2 px solid.
    Quaternary,
}

impl Style {
    fn color(self) -> RGBColor {
        match self {
            Style::Primary => RGBColor(0, 114, 178),
            Style::Secondary => RGBColor(213, 94, 0),
            Style::Tertiary => RGBColor(0, 158, 115),
            Style::Quaternary => RGBColor(204, 121, 167),
        }
    }

    /// The style's colour as RGB bytes (for tests that look for a curve in a rendered image).
    pub fn rgb(self) -> [u8; 3] {
        let c = self.color();
        [c.0, c.1, c.2]
    }

    fn stroke_width(self) -> u32 {
        match self {
            Style::Secondary => 3,
            _ => 2,
        }
    }

    fn line_style(self) -> ShapeStyle {
        ShapeStyle {
            color: self.color().to_rgba(),
            filled: false,
            stroke_width: self.stroke_width(),
        }
    }
}

/// One curve: samples `y[i]` at times `t[i]`, with a legend label.
///
/// Points where `t` or `y` is not finite are skipped. If `t` and `y` differ
/// in length, the extra samples of the longer one are ignored. An empty
/// label keeps the series out of the legend.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label (empty: not listed in the legend).
    pub label: String,
    /// Sample times (x values), expected in increasing order.
    pub t: Vec<f64>,
    /// Sample values (y values).
    pub y: Vec<f64>,
    /// Colour and line style.
    pub style: Style,
}

/// One panel of a figure: a y axis with its label and the series drawn on it.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Label of the y axis, also used to name the panel in errors.
    pub y_label: String,
    /// Series drawn in this panel.
    pub series: Vec<Series>,
    /// optional horizontal reference line (e.g. a target value) with its label
    pub reference: Option<(f64, String)>,
}

/// A figure: a title, a shared x axis and panels stacked vertically.
#[derive(Clone, Debug)]
pub struct Figure {
    /// Title drawn centred above the panels.
    pub title: String,
    /// Label of the shared x axis, drawn under the bottom panel.
    pub x_label: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
    /// Image width in pixels.
    pub width: u32,
    /// Height in pixels of each panel.
    pub panel_height: u32,
}

impl Figure {
    /// Creates an empty figure, 1200 px wide with 260 px per panel.
    pub fn new(title: &str, x_label: &str) -> Self {
        Figure {
            title: title.to_string(),
            x_label: x_label.to_string(),
            panels: Vec::new(),
            width: 1200,
            panel_height: 260,
        }
    }

    /// Total image height in pixels: title band + panels × `panel_height` +
    /// x-label band (saturating on overflow).
    pub fn height(&self) -> u32 {
        let panels = u32::try_from(self.panels.len()).unwrap_or(u32::MAX);
        TITLE_BAND
            .saturating_add(panels.saturating_mul(self.panel_height))
            .saturating_add(X_BAND)
    }
}

/// Errors from rendering a figure.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// The figure has no panels, or a panel has no finite point to draw; the
    /// payload names the figure or the panel (by its y label).
    #[error("figure has no data to plot: {0}")]
    Empty(String),
    /// Drawing failed (bad size, font or file problem); `path` is the output
    /// file, or `<memory buffer>` for [`render_to_buffer`].
    #[error("cannot draw {path}: {message}")]
    Draw {
        /// Output file (or `<memory buffer>`).
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Render panels stacked vertically (shared x range = union of all series' t), each with its own y range (from its data plus the reference line, padded 5%; a constant series gets a small symmetric range), axis labels, tick labels readable at 100% zoom (≥ 14 px text), a legend per panel (top-right, with a semi-opaque background), the title on top, x label only on the bottom panel. Non-finite points are skipped. Series longer than ~2 points per pixel column are decimated by min/max per pixel column (keep both the min and the max of each column, in time order) so an oscillating signal shows its envelope truthfully and long runs draw fast.
///
/// The image is `fig.width` × [`Figure::height`] pixels. When data would
/// run under the legend, extra head-room is added at the top of that panel's
/// y range so the legend sits above the curves. Series with
/// [`Style::Secondary`] are drawn after the others of their panel.
///
/// # Errors
///
/// [`PlotError::Empty`] for a figure without panels or a panel without any
/// finite point (naming the panel's y label); [`PlotError::Draw`] when the
/// image is too small or too large, a font cannot be loaded or the file
/// cannot be written. Nothing is written when the figure is empty.
pub fn render(fig: &Figure, path: &Path) -> Result<(), PlotError> {
    let where_ = path.display().to_string();
    let data = prepare(fig)?;
    let width = fig.width;
    let height = fig.height();
    let heights = panel_heights(fig.panels.len(), height).map_err(|m| draw_err(&where_, m))?;
    check_size(width, height).map_err(|m| draw_err(&where_, m))?;
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    draw_figure(&root, fig, &data, &heights).map_err(|m| draw_err(&where_, m))?;
    root.present().map_err(|e| draw_err(&where_, e.to_string()))
}

/// Renders `fig` into an in-memory RGB buffer (3 bytes per pixel, row-major,
/// `width` × `height`), laid out exactly as [`render`] does but with the
/// panels sharing whatever height is left after the title and x-label bands.
///
/// # Errors
///
/// As [`render`]; `Draw` errors name `<memory buffer>` as their path.
pub fn render_to_buffer(fig: &Figure, width: u32, height: u32) -> Result<Vec<u8>, PlotError> {
    const WHERE: &str = "<memory buffer>";
    let data = prepare(fig)?;
    let heights = panel_heights(fig.panels.len(), height).map_err(|m| draw_err(WHERE, m))?;
    check_size(width, height).map_err(|m| draw_err(WHERE, m))?;
    // check_size bounds width × height, so this cannot overflow.
    let len = width as usize * height as usize * 3;
    let mut buf = vec![255u8; len];
    {
        let backend = BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut buf, (width, height))
            .map_err(|e| draw_err(WHERE, e.to_string()))?;
        let root = backend.into_drawing_area();
        draw_figure(&root, fig, &data, &heights).map_err(|m| draw_err(WHERE, m))?;
        root.present().map_err(|e| draw_err(WHERE, e.to_string()))?;
    }
    Ok(buf)
}

/// The min/max-per-column decimation used by render, exposed for tests: returns (t, y) with at most 2*columns points, preserving the global min and max of y and the first and last t.
///
/// Inputs of at most `2 * columns` points are returned unchanged (truncated
/// to the shorter of `t` and `y`). Longer inputs keep their first and last
/// finite points plus, for each of `columns - 1` equal-width time bins over
/// the rest, the point with the smallest and the point with the largest `y`;
/// the kept points stay in their original order. Points with a non-finite
/// `t` or `y` are dropped from long inputs. `columns` below 2 is treated as 2.
pub fn decimate(t: &[f64], y: &[f64], columns: usize) -> (Vec<f64>, Vec<f64>) {
    let n = t.len().min(y.len());
    let columns = columns.max(2);
    if n <= columns.saturating_mul(2) {
        return (t[..n].to_vec(), y[..n].to_vec());
    }
    let finite = |i: &usize| t[*i].is_finite() && y[*i].is_finite();
    let (first, last) = match ((0..n).find(finite), (0..n).rev().find(finite)) {
        (Some(f), Some(l)) => (f, l),
        _ => return (Vec::new(), Vec::new()),
    };
    let (t_min, t_max) = (first..=last)
        .filter(finite)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
            (lo.min(t[i]), hi.max(t[i]))
        });
    let bins = columns - 1;
    let span = t_max - t_min;
    // Per bin: (index of min y, index of max y).
    let mut extrema: Vec<Option<(usize, usize)>> = vec![None; bins];
    for i in (first + 1..last).filter(finite) {
        let frac = if span > 0.0 && span.is_finite() {
            (t[i] - t_min) / span
        } else {
            0.0
        };
        // Float-to-int casts saturate, so this stays in 0..bins.
        let b = ((frac * bins as f64) as usize).min(bins - 1);
        extrema[b] = Some(match extrema[b] {
            None => (i, i),
            Some((lo, hi)) => (
                if y[i] < y[lo] { i } else { lo },
                if y[i] > y[hi] { i } else { hi },
            ),
        });
    }
    let mut keep = Vec::with_capacity(2 * columns);
    keep.push(first);
    keep.push(last);
    for (lo, hi) in extrema.into_iter().flatten() {
        keep.push(lo);
        keep.push(hi);
    }
    keep.sort_unstable();
    keep.dedup();
    keep.iter().map(|&i| (t[i], y[i])).unzip()
}

fn draw_err(path: &str, message: String) -> PlotError {
    PlotError::Draw {
        path: path.to_string(),
        message,
    }
}

/// Finite data of one series, ready to draw.
struct SeriesData {
    label: String,
    style: Style,
    t: Vec<f64>,
    y: Vec<f64>,
}

/// Finite data of one panel and its raw y extent.
struct PanelData {
    series: Vec<SeriesData>,
    y_min: f64,
    y_max: f64,
}

/// Finite data of a whole figure.
struct FigureData {
    panels: Vec<PanelData>,
    x_range: (f64, f64),
}

/// Keeps the finite points of every series and checks that nothing is empty.
fn prepare(fig: &Figure) -> Result<FigureData, PlotError> {
    if fig.panels.is_empty() {
        return Err(PlotError::Empty(format!(
            "figure \"{}\" has no panels",
            fig.title
        )));
    }
    let mut panels = Vec::with_capacity(fig.panels.len());
    let (mut x_min, mut x_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for panel in &fig.panels {
        let (mut y_min, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY);
        let mut series = Vec::with_capacity(panel.series.len());
        for s in &panel.series {
            let (t, y): (Vec<f64>, Vec<f64>) =
                s.t.iter()
                    .zip(&s.y)
                    .filter(|(t, y)| t.is_finite() && y.is_finite())
                    .map(|(&t, &y)| (t, y))
                    .unzip();
            for (&ti, &yi) in t.iter().zip(&y) {
                x_min = x_min.min(ti);
                x_max = x_max.max(ti);
                y_min = y_min.min(yi);
                y_max = y_max.max(yi);
            }
            series.push(SeriesData {
                label: s.label.clone(),
                style: s.style,
                t,
                y,
            });
        }
        if series.iter().all(|s| s.t.is_empty()) {
            return Err(PlotError::Empty(panel.y_label.clone()));
        }
        if let Some((r, _)) = &panel.reference {
            if r.is_finite() {
                y_min = y_min.min(*r);
                y_max = y_max.max(*r);
            }
        }
        panels.push(PanelData {
            series,
            y_min,
            y_max,
        });
    }
    Ok(FigureData {
        panels,
        x_range: (x_min, x_max),
    })
}

/// Splits `height` into one height per panel (the bottom one also holds the
/// x-label band, the top one sits under the title band).
fn panel_heights(n: usize, height: u32) -> Result<Vec<u32>, String> {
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
    if let Some(last) = heights.last_mut() {
        *last = avail - each * (n32 - 1);
    }
    Ok(heights)
}

fn check_size(width: u32, height: u32) -> Result<(), String> {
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

/// How tick values are printed: enough decimals to tell neighbouring ticks
/// apart, and no more (so 0.1 + 0.2 shows as "0.3").
#[derive(Clone, Copy, Debug, PartialEq)]
struct TickFormat {
    decimals: usize,
    scientific: bool,
}

impl TickFormat {
    /// Chooses the format for the ticks plotters places on `lo..hi` when
    /// asked for at most `n` labels.
    fn for_range(lo: f64, hi: f64, n: usize) -> Self {
        let ticks = RangedCoordf64::from(lo..hi).key_points(n);
        let step = match ticks.as_slice() {
            [a, b, ..] => (b - a).abs(),
            _ => (hi - lo).abs() / n.max(1) as f64,
        };
        let max_abs = if ticks.is_empty() {
            lo.abs().max(hi.abs())
        } else {
            ticks.iter().map(|v| v.abs()).fold(0.0, f64::max)
        };
        if !(step > 0.0 && step.is_finite()) {
            return TickFormat {
                decimals: 3,
                scientific: false,
            };
        }
        // Steps are 1, 2 or 5 times a power of ten; the epsilon absorbs
        // rounding in the tick computation (0.1 may come out as 0.0999…).
        let step_exp = (step.log10() + 1e-6).floor() as i32;
        let max_exp = if max_abs > 0.0 {
            (max_abs.log10() + 1e-9).floor() as i32
        } else {
            step_exp
        };
        // Digits needed after the leading one to tell ticks apart.
        let digits = max_exp - step_exp;
        let tiny = max_abs > 0.0 && max_exp <= -4;
        if tiny || (max_exp >= 6 && digits <= 3) {
            TickFormat {
                decimals: digits.clamp(0, 12) as usize,
                scientific: true,
            }
        } else {
            TickFormat {
                decimals: (-step_exp).clamp(0, 17) as usize,
                scientific: false,
            }
        }
    }

    fn format(self, v: f64) -> String {
        let s = if self.scientific {
            format!("{:.*e}", self.decimals, v)
        } else {
            format!("{:.*}", self.decimals, v)
        };
        let is_zero = s.trim_start_matches('-').parse::<f64>() == Ok(0.0);
        if is_zero && self.scientific {
            // "0" reads better than "0e0".
            "0".to_string()
        } else if is_zero {
            // Avoid "-0.0".
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

/// Number of y tick labels for a plot area `plot_h` pixels high.
fn y_label_count(plot_h: u32) -> usize {
    (plot_h / 45).clamp(2, 8) as usize
}

/// Number of x tick labels for a plot area `plot_w` pixels wide.
fn x_label_count(plot_w: u32) -> usize {
    (plot_w / 110).clamp(2, 15) as usize
}

/// One legend entry: label and how its swatch is drawn.
struct LegendEntry {
    label: String,
    /// `None`: the dashed reference line.
    style: Option<Style>,
}

/// A panel's layout, worked out before anything is drawn.
struct PanelPlan {
    y_range: (f64, f64),
    y_format: TickFormat,
    y_labels: usize,
    legend: Vec<LegendEntry>,
    legend_size: (i32, i32),
    /// Series to draw (decimated), in drawing order.
    draw: Vec<(Style, Vec<(f64, f64)>)>,
}

/// Width of the widest of `texts` in `style`.
fn max_text_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    texts: impl IntoIterator<Item = String>,
    style: &TextStyle,
) -> Result<u32, String> {
    let mut w = 0;
    for text in texts {
        let (tw, _) = area
            .estimate_text_size(&text, style)
            .map_err(|e| e.to_string())?;
        w = w.max(tw);
    }
    Ok(w)
}

/// Width of the y label area needed for the tick labels of `range`.
fn y_area_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    range: (f64, f64),
    format: TickFormat,
    labels: usize,
    tick_style: &TextStyle,
) -> Result<u32, String> {
    let ticks = RangedCoordf64::from(range.0..range.1).key_points(labels);
    let w = max_text_width(
        area,
        ticks.into_iter().map(|v| format.format(v)),
        tick_style,
    )?;
    // Axis label (rotated) + gap + tick labels + tick marks and their gap.
    Ok(DESC_PX + 10 + w + 16)
}

fn draw_figure<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &Figure,
    data: &FigureData,
    heights: &[u32],
) -> Result<(), String> {
    let msg = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let (width, _) = root.dim_in_pixel();
    let tick_style: TextStyle = (FONT, TICK_PX).into_font().color(&BLACK);
    let desc_style: TextStyle = (FONT, DESC_PX).into_font().color(&BLACK);
    let legend_style: TextStyle = (FONT, LEGEND_PX).into_font().color(&BLACK);
    // Shrink a long title until it fits the width (down to the tick size).
    let mut title_px = TITLE_PX;
    while title_px > TICK_PX {
        let style: TextStyle = (FONT, title_px).into_font().into();
        let (tw, _) = root
            .estimate_text_size(&fig.title, &style)
            .map_err(|e| e.to_string())?;
        if tw + 24 <= width {
            break;
        }
        title_px -= 1;
    }
    let title_style: TextStyle = (FONT, title_px)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));

    let x_range = {
        let (lo, hi) = data.x_range;
        if hi > lo {
            (lo, hi)
        } else {
            padded_range(lo, hi)
        }
    };
    let x_span = x_range.1 - x_range.0;
    if !(x_span.is_finite() && x_span > 0.0) {
        return Err("time range is too large to plot".to_string());
    }

    // First pass: raw y ranges, to size the y label area and the plot width.
    let mut left = 0;
    for (pd, &h) in data.panels.iter().zip(heights) {
        let range = padded_range(pd.y_min, pd.y_max);
        if !usable_span(range) {
            return Err("y range is too large to plot".to_string());
        }
        let n = y_label_count(h.saturating_sub(PANEL_GAP));
        let fmt = TickFormat::for_range(range.0, range.1, n);
        left = left.max(y_area_width(root, range, fmt, n, &tick_style)?);
    }
    let plot_w = width
        .saturating_sub(LEFT_MARGIN + RIGHT_MARGIN + left)
        .max(MIN_PLOT_WIDTH);

    // Second pass: decimate, size legends, add head-room under legends.
    let mut plans = Vec::with_capacity(data.panels.len());
    for ((pd, panel), &h) in data.panels.iter().zip(&fig.panels).zip(heights) {
        let plot_h = h.saturating_sub(PANEL_GAP);
        let mut draw = Vec::new();
        for s in pd.series.iter().filter(|s| s.style != Style::Secondary) {
            draw.push((s.style, decimated(s, x_range, plot_w)));
        }
        for s in pd.series.iter().filter(|s| s.style == Style::Secondary) {
            draw.push((s.style, decimated(s, x_range, plot_w)));
        }

        let mut legend = Vec::new();
        if let Some((r, label)) = &panel.reference {
            if r.is_finite() && !label.is_empty() {
                legend.push(LegendEntry {
                    label: label.clone(),
                    style: None,
                });
            }
        }
        for s in pd.series.iter().filter(|s| !s.label.is_empty()) {
            legend.push(LegendEntry {
                label: s.label.clone(),
                style: Some(s.style),
            });
        }
        let legend_size = if legend.is_empty() {
            (0, 0)
        } else {
            let tw = max_text_width(root, legend.iter().map(|e| e.label.clone()), &legend_style)?;
            let rows = i32::try_from(legend.len()).unwrap_or(i32::MAX / LEGEND_ROW);
            (
                2 * LEGEND_PAD + LEGEND_SWATCH + LEGEND_GAP + tw as i32,
                2 * LEGEND_PAD + rows.saturating_mul(LEGEND_ROW),
            )
        };

        let mut y_range = padded_range(pd.y_min, pd.y_max);
        if legend_size.1 > 0 {
            let reference = match &panel.reference {
                Some((r, _)) if r.is_finite() => vec![(x_range.0, *r), (x_range.1, *r)],
                _ => Vec::new(),
            };
            let shown = draw
                .iter()
                .map(|(_, p)| p.as_slice())
                .chain([reference.as_slice()]);
            y_range = legend_headroom(y_range, x_range, shown, legend_size, (plot_w, plot_h));
        }
        if !usable_span(y_range) {
            return Err("y range is too large to plot".to_string());
        }
        let y_labels = y_label_count(plot_h);
        let y_format = TickFormat::for_range(y_range.0, y_range.1, y_labels);
        left = left.max(y_area_width(
            root,
            y_range,
            y_format,
            y_labels,
            &tick_style,
        )?);
        plans.push(PanelPlan {
            y_range,
            y_format,
            y_labels,
            legend,
            legend_size,
            draw,
        });
    }
    let plot_w = width
        .saturating_sub(LEFT_MARGIN + RIGHT_MARGIN + left)
        .max(MIN_PLOT_WIDTH);
    let x_labels = x_label_count(plot_w);
    let x_format = TickFormat::for_range(x_range.0, x_range.1, x_labels);

    root.fill(&WHITE).map_err(msg)?;
    let (title_area, mut rest) = root.split_vertically(TITLE_BAND);
    title_area
        .draw_text(
            &fig.title,
            &title_style,
            (width as i32 / 2, TITLE_BAND as i32 / 2),
        )
        .map_err(msg)?;

    let last = plans.len().saturating_sub(1);
    for (i, ((plan, panel), &h)) in plans.iter().zip(&fig.panels).zip(heights).enumerate() {
        let area = if i == last {
            rest.clone()
        } else {
            let (top, bottom) = rest.split_vertically(h);
            rest = bottom;
            top
        };
        let mut builder = ChartBuilder::on(&area);
        builder
            .margin_top(PANEL_GAP)
            .margin_left(LEFT_MARGIN)
            .margin_right(RIGHT_MARGIN)
            .y_label_area_size(left)
            .x_label_area_size(if i == last { X_BAND } else { 0 });
        let mut chart = builder
            .build_cartesian_2d(x_range.0..x_range.1, plan.y_range.0..plan.y_range.1)
            .map_err(msg)?;

        let y_fmt = |v: &f64| plan.y_format.format(*v);
        let x_fmt = |v: &f64| x_format.format(*v);
        let mut mesh = chart.configure_mesh();
        mesh.x_labels(x_labels)
            .y_labels(plan.y_labels)
            .max_light_lines(0)
            .bold_line_style(BLACK.mix(0.12))
            .axis_style(BLACK.mix(0.75))
            .label_style(tick_style.clone())
            .axis_desc_style(desc_style.clone())
            .x_label_formatter(&x_fmt)
            .y_label_formatter(&y_fmt)
            .y_desc(panel.y_label.as_str());
        if i == last {
            mesh.x_desc(fig.x_label.as_str());
        }
        mesh.draw().map_err(msg)?;

        // Frame, so panels without an x axis still read as closed boxes.
        chart
            .plotting_area()
            .draw(&Rectangle::new(
                [(x_range.0, plan.y_range.0), (x_range.1, plan.y_range.1)],
                BLACK.mix(0.75).stroke_width(1),
            ))
            .map_err(msg)?;

        if let Some((r, _)) = &panel.reference {
            if r.is_finite() {
                chart
                    .draw_series(DashedLineSeries::new(
                        [(x_range.0, *r), (x_range.1, *r)],
                        10,
                        6,
                        REFERENCE_COLOR.stroke_width(2),
                    ))
                    .map_err(msg)?;
            }
        }
        for (style, points) in &plan.draw {
            // A decimated envelope zigzags between each column's min and max; thick strokes
            // join such sharp turns with long mitre spikes far outside the data, so dense series
            // are drawn 1 px wide (the envelope itself fills the band).
            let mut line = style.line_style();
            if points.len() > plot_w as usize && zigzags(points) {
                line.stroke_width = 1;
            }
            chart
                .draw_series(LineSeries::new(points.iter().copied(), line))
                .map_err(msg)?;
        }

        if !plan.legend.is_empty() {
            let plot = chart.plotting_area().strip_coord_spec();
            draw_legend(&plot, &plan.legend, plan.legend_size, &legend_style).map_err(msg)?;
        }
    }
    Ok(())
}

/// Whether a polyline turns back on itself at a large share of its points, as a min/max envelope
/// of an oscillation does (a smooth curve turns at a handful of extrema).
fn zigzags(points: &[(f64, f64)]) -> bool {
    let turns = points
        .windows(3)
        .filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0)
        .count();
    turns * 4 > points.len()
}

/// Decimates one series for a plot `plot_w` pixels wide spanning `x_range`.
fn decimated(s: &SeriesData, x_range: (f64, f64), plot_w: u32) -> Vec<(f64, f64)> {
    let (lo, hi) =
        s.t.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
                (lo.min(t), hi.max(t))
            });
    let frac = ((hi - lo) / (x_range.1 - x_range.0)).clamp(0.0, 1.0);
    let frac = if frac.is_finite() { frac } else { 1.0 };
    let columns = (f64::from(plot_w) * frac).ceil() as usize;
    let (t, y) = decimate(&s.t, &s.y, columns.max(2));
    t.into_iter().zip(y).collect()
}

/// Raises the top of `y_range` so that no point of `shown` (the polylines
/// drawn, reference line included) falls under a legend of `legend_size`
/// pixels in the top-right corner of a plot area of `plot_size` pixels.
/// Leaves the range alone when nothing is under the legend.
fn legend_headroom<'a>(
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

/// Draws a legend box in the top-right corner of `area` (plot-area pixels).
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[LegendEntry],
    (w, h): (i32, i32),
    text_style: &TextStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (aw, _) = area.dim_in_pixel();
    let x0 = aw as i32 - LEGEND_INSET - w;
    let y0 = LEGEND_INSET;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        WHITE.mix(0.85).filled(),
    ))?;
    area.draw(&Rectangle::new(
        [(x0, y0), (x0 + w, y0 + h)],
        BLACK.mix(0.45).stroke_width(1),
    ))?;
    let text_style = text_style.pos(Pos::new(HPos::Left, VPos::Center));
    for (row, entry) in entries.iter().enumerate() {
        let row = i32::try_from(row).unwrap_or(i32::MAX / LEGEND_ROW);
        let yc = y0 + LEGEND_PAD + row.saturating_mul(LEGEND_ROW) + LEGEND_ROW / 2;
        let sx = x0 + LEGEND_PAD;
        match entry.style {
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
        area.draw_text(
            &entry.label,
            &text_style,
            (sx + LEGEND_SWATCH + LEGEND_GAP, yc),
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random values in [-1, 1).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    fn series(label: &str, t: Vec<f64>, y: Vec<f64>, style: Style) -> Series {
        Series {
            label: label.to_string(),
            t,
            y,
            style,
        }
    }

    fn sine_figure(width: u32, panel_height: u32, points: usize) -> Figure {
        let t: Vec<f64> = (0..points)
            .map(|i| i as f64 * 10.0 / (points - 1) as f64)
            .collect();
        let y: Vec<f64> = t.iter().map(|t| (2.0 * t).sin()).collect();
        let mut fig = Figure::new("sine", "t [s]");
        fig.width = width;
        fig.panel_height = panel_height;
        fig.panels.push(Panel {
            y_label: "y".to_string(),
            series: vec![series("", t, y, Style::Primary)],
            reference: None,
        });
        fig
    }

    fn pixel(buf: &[u8], width: u32, x: u32, y: u32) -> [u8; 3] {
        let i = (y as usize * width as usize + x as usize) * 3;
        [buf[i], buf[i + 1], buf[i + 2]]
    }

    fn rgb(c: RGBColor) -> [u8; 3] {
        [c.0, c.1, c.2]
    }

    #[test]
    fn decimate_is_identity_when_short() {
        let t = vec![0.0, 1.0, 2.0, 3.0, f64::NAN];
        let y = vec![5.0, -1.0, 2.0, 7.0, 1.0];
        let (dt, dy) = decimate(&t, &y, 3);
        assert_eq!(dt.len(), 5);
        assert!(dt[..4] == t[..4] && dt[4].is_nan());
        assert_eq!(dy, y);
        // Unequal lengths: truncated to the shorter one.
        let (dt, dy) = decimate(&t, &y[..2], 3);
        assert_eq!((dt, dy), (vec![0.0, 1.0], vec![5.0, -1.0]));
    }

    #[test]
    fn decimate_keeps_ends_extrema_order_and_bound() {
        let n = 10_007;
        let t: Vec<f64> = (0..n).map(|i| 0.5 + i as f64 * 0.01).collect();
        let y = noise(n, 7);
        let (g_min, g_max) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        for columns in [0, 1, 2, 3, 10, 137, 1000] {
            let (dt, dy) = decimate(&t, &y, columns);
            assert_eq!(dt.len(), dy.len());
            assert!(dt.len() <= 2 * columns.max(2), "{columns}: {}", dt.len());
            assert_eq!(dt[0], t[0]);
            assert_eq!(dt[dt.len() - 1], t[n - 1]);
            assert!(dy.contains(&g_min) && dy.contains(&g_max), "{columns}");
            assert!(dt.windows(2).all(|w| w[0] < w[1]), "time order, {columns}");
            // Every kept point is an original sample.
            for (a, b) in dt.iter().zip(&dy) {
                let i = ((a - 0.5) / 0.01).round() as usize;
                assert_eq!(y[i], *b);
            }
        }
        // With enough columns, both extremes of each column are kept.
        let (dt, _) = decimate(&t, &y, 1000);
        assert!(dt.len() > 1900, "{}", dt.len());
    }

    #[test]
    fn decimate_keeps_each_column_envelope() {
        // Alternating +1/-1 with a slowly growing amplitude: every column
        // must show both signs.
        let n = 20_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + i as f64 * 1e-4))
            .collect();
        let (dt, dy) = decimate(&t, &y, 100);
        for c in 0..99 {
            let lo = 1.0 + c as f64 * (n - 1) as f64 / 99.0;
            let hi = 1.0 + (c + 1) as f64 * (n - 1) as f64 / 99.0;
            let col: Vec<f64> = dt
                .iter()
                .zip(&dy)
                .filter(|(t, _)| **t >= lo && **t < hi - 1.0)
                .map(|(_, y)| *y)
                .collect();
            assert!(
                col.iter().any(|v| *v > 0.9) && col.iter().any(|v| *v < -0.9),
                "{c}"
            );
        }
    }

    #[test]
    fn decimate_skips_non_finite_points_of_long_input() {
        let n = 5000;
        let mut t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y = noise(n, 3);
        t[0] = f64::NAN;
        y[1234] = f64::INFINITY;
        y[n - 1] = f64::NAN;
        let (dt, dy) = decimate(&t, &y, 50);
        assert!(dt.iter().chain(&dy).all(|v| v.is_finite()));
        assert_eq!(dt[0], 1.0);
        assert_eq!(dt[dt.len() - 1], (n - 2) as f64);
        let all_nan = vec![f64::NAN; 1000];
        assert_eq!(decimate(&all_nan, &all_nan, 10), (vec![], vec![]));
    }

    #[test]
    fn decimate_million_point_sine_spans_unit_range() {
        let n = 1_000_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-4).collect();
        let y: Vec<f64> = t.iter().map(|t| (7.0 * t).sin()).collect();
        let (dt, dy) = decimate(&t, &y, 1000);
        assert!(dt.len() <= 2000);
        let max = dy.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = dy.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            (max - 1.0).abs() < 1e-3 && (min + 1.0).abs() < 1e-3,
            "{min} {max}"
        );
        assert_eq!((dt[0], dt[dt.len() - 1]), (t[0], t[n - 1]));
    }

    #[test]
    fn render_writes_png_of_expected_size() {
        let mut fig = sine_figure(360, 110, 400);
        let extra = fig.panels[0].clone();
        fig.panels.push(extra);
        let dir = std::env::temp_dir().join(format!("vocesc_plot_test_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("two_panels.png");
        render(&fig, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |b: &[u8]| u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
        let expected_height = TITLE_BAND + 2 * 110 + X_BAND;
        assert_eq!(fig.height(), expected_height);
        assert_eq!(
            (be(&bytes[16..20]), be(&bytes[20..24])),
            (360, expected_height)
        );
    }

    #[test]
    fn render_reports_unwritable_path() {
        let fig = sine_figure(300, 100, 50);
        let path = std::env::temp_dir()
            .join(format!("vocesc_plot_missing_{}", std::process::id()))
            .join("no")
            .join("such.png");
        match render(&fig, &path) {
            Err(PlotError::Draw { path: p, .. }) => assert!(p.ends_with("such.png")),
            other => panic!("expected Draw error, got {other:?}"),
        }
    }

    #[test]
    fn sine_is_drawn_across_the_plot_area() {
        let (w, h) = (400, TITLE_BAND + 160 + X_BAND);
        let fig = sine_figure(w, 160, 5000);
        let buf = render_to_buffer(&fig, w, h).unwrap();
        assert_eq!(buf.len(), (w * h * 3) as usize);
        let curve = rgb(Style::Primary.color());
        let hits: Vec<(u32, u32)> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| pixel(&buf, w, x, y) == curve)
            .collect();
        // Ten column bands over the right three quarters of the image all
        // contain curve pixels (the left quarter holds the y axis labels).
        for band in 0..10 {
            let x0 = w / 4 + band * (w * 7 / 10) / 10;
            let x1 = w / 4 + (band + 1) * (w * 7 / 10) / 10;
            assert!(hits.iter().any(|&(x, _)| x >= x0 && x < x1), "band {band}");
        }
        // The curve spans (nearly) the whole panel height: 5 pixel rows
        // from the top and bottom of the panel band.
        let (y_top, y_bottom) = (TITLE_BAND + PANEL_GAP, TITLE_BAND + 160);
        let ys = hits.iter().map(|&(_, y)| y);
        let (min_y, max_y) = ys.fold((u32::MAX, 0), |(a, b), y| (a.min(y), b.max(y)));
        assert!(
            min_y < y_top + 25 && max_y > y_bottom - 25,
            "{min_y} {max_y}"
        );
        // Non-white pixels are present in every band too (axes, text, curve).
        let non_white = (w / 4..w - RIGHT_MARGIN)
            .filter(|&x| (0..h).any(|y| pixel(&buf, w, x, y) != [255, 255, 255]))
            .count() as u32;
        assert!(non_white > (w * 3 / 4 - RIGHT_MARGIN) * 9 / 10);
    }

    #[test]
    fn overlay_reference_and_legend_are_drawn() {
        let (w, h) = (420, TITLE_BAND + 170 + X_BAND);
        let t: Vec<f64> = (0..3000).map(|i| i as f64 * 0.01).collect();
        let full: Vec<f64> = t.iter().map(|t| 1.0 + 0.3 * (40.0 * t).sin()).collect();
        let avg = vec![1.0; t.len()];
        let mut fig = Figure::new("overlay", "t");
        fig.panels.push(Panel {
            y_label: "x".to_string(),
            series: vec![
                // Listed first, drawn last: must stay visible.
                series("avg", t.clone(), avg, Style::Secondary),
                series("full", t, full, Style::Primary),
            ],
            reference: Some((1.5, "target".to_string())),
        });
        let buf = render_to_buffer(&fig, w, h).unwrap();
        let count = |c: [u8; 3]| {
            (0..h)
                .flat_map(|y| (0..w).map(move |x| (x, y)))
                .filter(|&(x, y)| pixel(&buf, w, x, y) == c)
                .count()
        };
        // The 3 px overlay spans most of the width.
        assert!(count(rgb(Style::Secondary.color())) > 3 * (w as usize / 2));
        // The dashed reference line covers a good part of the width.
        assert!(count(rgb(REFERENCE_COLOR)) > w as usize / 2);
        assert!(count(rgb(Style::Primary.color())) > w as usize);
    }

    #[test]
    fn empty_figures_and_panels_are_errors() {
        let fig = Figure::new("nothing", "t");
        assert!(matches!(
            render_to_buffer(&fig, 300, 300),
            Err(PlotError::Empty(_))
        ));
        let path = std::env::temp_dir().join("vocesc_plot_never_written.png");
        assert!(matches!(render(&fig, &path), Err(PlotError::Empty(_))));
        assert!(!path.exists());

        let mut fig = sine_figure(300, 100, 50);
        fig.panels.push(Panel {
            y_label: "speed [m/s]".to_string(),
            series: vec![
                series(
                    "nan",
                    vec![0.0, 1.0],
                    vec![f64::NAN, f64::INFINITY],
                    Style::Primary,
                ),
                series("none", vec![], vec![], Style::Tertiary),
            ],
            reference: Some((1.0, "target".to_string())),
        });
        match render_to_buffer(&fig, 300, fig.height()) {
            Err(e @ PlotError::Empty(_)) => assert!(e.to_string().contains("speed [m/s]")),
            other => panic!("expected Empty, got {other:?}"),
        }
        fig.panels[1].series.clear();
        assert!(matches!(render(&fig, &path), Err(PlotError::Empty(m)) if m == "speed [m/s]"));
    }

    #[test]
    fn bad_sizes_are_errors_not_panics() {
        let fig = sine_figure(300, 100, 50);
        for (w, h) in [(0, 0), (300, 10), (10, 300), (u32::MAX, u32::MAX)] {
            assert!(
                matches!(render_to_buffer(&fig, w, h), Err(PlotError::Draw { .. })),
                "{w}x{h}"
            );
        }
        let mut huge = fig.clone();
        huge.panel_height = u32::MAX;
        assert!(matches!(
            render(&huge, Path::new("/nonexistent/x.png")),
            Err(PlotError::Draw { .. })
        ));
    }

    #[test]
    fn odd_data_renders() {
        // Constant series, single point, huge values, NaNs mixed in.
        let cases: Vec<(Vec<f64>, Vec<f64>)> = vec![
            (vec![0.0, 1.0, 2.0], vec![3.0, 3.0, 3.0]),
            (vec![5.0], vec![0.0]),
            (
                vec![0.0, 1.0, f64::NAN, 3.0],
                vec![1e300, -1e300, 0.0, f64::NAN],
            ),
            (vec![0.0, 1e-9], vec![1e-12, 2e-12]),
            (vec![-1e7, 1e7], vec![1e9, 1e9 + 1.0]),
        ];
        for (t, y) in cases {
            let mut fig = Figure::new("odd", "t");
            fig.width = 300;
            fig.panel_height = 100;
            fig.panels.push(Panel {
                y_label: "y".to_string(),
                series: vec![series("s", t.clone(), y.clone(), Style::Quaternary)],
                reference: None,
            });
            let r = render_to_buffer(&fig, 300, fig.height());
            assert!(r.is_ok(), "{t:?} {y:?}: {r:?}");
        }
        let mut fig = Figure::new("too wide", "t");
        fig.panels.push(Panel {
            y_label: "y".to_string(),
            series: vec![series(
                "s",
                vec![0.0, 1.0],
                vec![-f64::MAX, f64::MAX],
                Style::Primary,
            )],
            reference: None,
        });
        assert!(matches!(
            render_to_buffer(&fig, 300, fig.height()),
            Err(PlotError::Draw { .. })
        ));
    }

    #[test]
    fn y_range_is_padded_and_constant_is_symmetric() {
        assert_eq!(padded_range(0.0, 10.0), (-0.5, 10.5));
        let (lo, hi) = padded_range(3.0, 3.0);
        assert!(lo < 3.0 && hi > 3.0 && ((3.0 - lo) - (hi - 3.0)).abs() < 1e-12);
        assert!(hi - lo < 1.0);
        assert_eq!(padded_range(0.0, 0.0), (-0.5, 0.5));
    }

    #[test]
    fn reference_line_widens_the_y_range() {
        let mut fig = sine_figure(300, 100, 50);
        fig.panels[0].reference = Some((5.0, String::new()));
        let data = prepare(&fig).unwrap();
        assert_eq!(data.panels[0].y_max, 5.0);
        assert!(data.panels[0].y_min < -0.9);
    }

    #[test]
    fn tick_labels_have_sensible_precision() {
        let f = TickFormat::for_range(0.0, 1.0, 11);
        assert_eq!(f.format(0.1 + 0.2), "0.3");
        assert_eq!(f.format(-1e-17), "0.0");
        let f = TickFormat::for_range(-12.0, 12.0, 5);
        assert_eq!(f.format(10.0), "10");
        let f = TickFormat::for_range(0.995, 1.005, 5);
        assert_eq!(f.format(1.0 - 1e-15), "1.000");
        let f = TickFormat::for_range(0.0, 3e7, 5);
        assert!(f.scientific && f.format(2e7) == "2e7", "{:?}", f);
        assert_eq!(f.format(0.0), "0");
        let f = TickFormat::for_range(1e9, 1e9 + 1.0, 5);
        assert_eq!(f.format(1e9 + 0.5), "1000000000.5");
        let f = TickFormat::for_range(1e-12, 2e-12, 5);
        assert_eq!(f.format(1.5e-12), "1.5e-12");
        let f = TickFormat::for_range(0.0, 2.5e-5, 5);
        assert!(f.scientific && f.format(2e-5) == "2e-5", "{:?}", f);
    }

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
