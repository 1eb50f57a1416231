//! Figure layer over `plotters`: stacked time-series panels rendered to PNG. A [`Figure`] is a
//! title, one shared x axis and [`Panel`]s drawn one above the other, each with its own y axis and
//! legend. A figure is first reduced to its finite data (`data.rs`), then planned (`layout.rs`,
//! with `ticks.rs`, `legend.rs`, `decimate.rs` and the text sizes of `text.rs`: pure
//! computation), and only then drawn (`draw.rs`); this file holds the public model and the entry
//! points [`render`] and [`render_to_buffer`].

mod data;
mod decimate;
mod draw;
mod layout;
mod legend;
mod text;
mod ticks;

use std::path::Path;

use plotters::backend::RGBPixel;
use plotters::prelude::*;

use data::prepare;
pub use decimate::decimate;
use layout::{check_size, panel_heights, TITLE_BAND, X_BAND};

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
    /// The style's line colour.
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

    /// The style's line width in pixels.
    fn stroke_width(self) -> u32 {
        match self {
            Style::Secondary => 3,
            _ => 2,
        }
    }

    /// The style as a plotters stroke.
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
    draw::draw_figure(&root, fig, &data, &heights).map_err(|m| draw_err(&where_, m))?;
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
        draw::draw_figure(&root, fig, &data, &heights).map_err(|m| draw_err(WHERE, m))?;
        root.present().map_err(|e| draw_err(WHERE, e.to_string()))?;
    }
    Ok(buf)
}

/// A [`PlotError::Draw`] for the output `path`.
fn draw_err(path: &str, message: String) -> PlotError {
    PlotError::Draw {
        path: path.to_string(),
        message,
    }
}

#[cfg(test)]
mod tests {
    use super::layout::{PANEL_GAP, RIGHT_MARGIN};
    use super::*;

    fn series(label: &str, t: Vec<f64>, y: Vec<f64>, style: Style) -> Series {
        Series {
            label: label.to_string(),
            t,
            y,
            style,
        }
    }

    pub(super) fn sine_figure(width: u32, panel_height: u32, points: usize) -> Figure {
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
}
