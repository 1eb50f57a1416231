//! `sweep.png`: for two or more varied names, a heatmap per metric over the first two (any
//! further names held at the value nearest the model file's own); for one, a panel per metric
//! against it, drawn by the run figures' plot layer. The model file's own point is marked
//! (a black ring; a vertical line for one name). Log-spaced names are drawn on log10 axes.
//! Grey cells: light, the metric is null there (not settled, no target, not finite); dark, the
//! case failed (see its status in the CSV).

use std::path::Path;

use plotters::prelude::*;

use super::table::{STATUS_COLUMNS, TAIL_COLUMNS};
use super::{Spacing, Sweep};
use crate::plot::{render, Figure, Panel, Series, Style};

/// One varied name as the figure sees it.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Its name.
    pub name: String,
    /// Its values, in sweep order.
    pub values: Vec<f64>,
    /// Drawn on a log10 axis.
    pub log: bool,
    /// The model file's own value.
    pub own: f64,
}

impl Axis {
    fn at(&self, v: f64) -> f64 {
        if self.log {
            v.abs().log10()
        } else {
            v
        }
    }

    fn label(&self) -> String {
        if self.log {
            format!("log10 {}", self.name)
        } else {
            self.name.clone()
        }
    }

    /// Cell edges in drawn coordinates for the sorted drawn values.
    fn edges(&self) -> (Vec<f64>, Vec<f64>) {
        let mut c: Vec<f64> = self.values.iter().map(|&v| self.at(v)).collect();
        c.sort_by(f64::total_cmp);
        let half = |i: usize| -> f64 {
            if c.len() < 2 {
                0.5 * c[0].abs().max(1.0)
            } else if i + 1 < c.len() {
                0.5 * (c[i + 1] - c[i])
            } else {
                0.5 * (c[i] - c[i - 1])
            }
        };
        let lo = (0..c.len())
            .map(|i| {
                if i == 0 {
                    c[0] - half(0)
                } else {
                    0.5 * (c[i - 1] + c[i])
                }
            })
            .collect();
        let hi = (0..c.len())
            .map(|i| {
                if i + 1 == c.len() {
                    c[i] + half(i)
                } else {
                    0.5 * (c[i] + c[i + 1])
                }
            })
            .collect();
        (lo, hi)
    }
}

/// The axes of a sweep.
pub fn axes(sweep: &Sweep) -> Vec<Axis> {
    sweep
        .vary
        .iter()
        .map(|v| Axis {
            name: v.name.clone(),
            values: v.values.clone(),
            log: v.spacing == Spacing::Log,
            own: v.own,
        })
        .collect()
}

/// Draw `sweep.png` for `sweep`'s rows.
pub fn draw(
    sweep: &Sweep,
    header: &[String],
    rows: &[(usize, String)],
    path: &Path,
) -> std::result::Result<(), String> {
    draw_with_units(
        &axes(sweep),
        &sweep.model.name,
        &Units::of(&sweep.model),
        header,
        rows,
        path,
    )
}

/// Draw `sweep.png` from the axes, the header and the rows of a table (the colour bars name
/// no coordinate units: a merge has only the table).
pub fn draw_axes(
    axes: &[Axis],
    model: &str,
    header: &[String],
    rows: &[(usize, String)],
    path: &Path,
) -> std::result::Result<(), String> {
    draw_with_units(axes, model, &Units::default(), header, rows, path)
}

/// [`draw_axes`] with the units the colour bars name.
pub fn draw_with_units(
    axes: &[Axis],
    model: &str,
    units: &Units,
    header: &[String],
    rows: &[(usize, String)],
    path: &Path,
) -> std::result::Result<(), String> {
    if axes.is_empty() {
        return Err("nothing is varied".into());
    }
    let first = 1 + axes.len() + STATUS_COLUMNS.len();
    let last = header.len().saturating_sub(TAIL_COLUMNS.len());
    let status_col = 1 + axes.len();
    let parsed: Vec<(Vec<f64>, bool, Vec<f64>)> = rows
        .iter()
        .map(|(_, line)| {
            let cells: Vec<&str> = line.split(',').collect();
            let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
            (
                cells[1..1 + axes.len()].iter().map(|s| num(s)).collect(),
                cells.get(status_col) == Some(&"ok"),
                cells[first..last].iter().map(|s| num(s)).collect(),
            )
        })
        .collect();
    // Metrics worth a panel: finite somewhere and not constant.
    let metrics: Vec<usize> = (0..last - first)
        .filter(|&m| {
            let v: Vec<f64> = parsed
                .iter()
                .map(|p| p.2[m])
                .filter(|v| v.is_finite())
                .collect();
            let (lo, hi) = v
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            // Rounding-level differences are not a metric that varies.
            hi - lo > 1e-12 * lo.abs().max(hi.abs())
        })
        .collect();
    if metrics.is_empty() {
        return Err("no metric varies across the finished cases".into());
    }
    if axes.len() == 1 {
        return lines(&axes[0], model, header, first, &parsed, &metrics, path);
    }
    heatmaps(axes, model, units, header, first, &parsed, &metrics, path)
}

fn lines(
    axis: &Axis,
    model: &str,
    header: &[String],
    first: usize,
    parsed: &[(Vec<f64>, bool, Vec<f64>)],
    metrics: &[usize],
    path: &Path,
) -> std::result::Result<(), String> {
    let mut order: Vec<usize> = (0..parsed.len()).collect();
    order.sort_by(|&a, &b| parsed[a].0[0].total_cmp(&parsed[b].0[0]));
    let mut fig = Figure::new(&format!("{model}: sweep over {}", axis.name), &axis.label());
    fig.panel_height = 200;
    for &m in metrics {
        let t: Vec<f64> = order.iter().map(|&i| axis.at(parsed[i].0[0])).collect();
        let y: Vec<f64> = order.iter().map(|&i| parsed[i].2[m]).collect();
        let finite = y.iter().filter(|v| v.is_finite());
        let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
        let x = axis.at(axis.own);
        fig.panels.push(Panel {
            y_label: header[first + m].clone(),
            series: vec![
                Series {
                    label: String::new(),
                    t,
                    y,
                    style: Style::Primary,
                },
                Series {
                    label: "model file".into(),
                    t: vec![x, x],
                    y: vec![lo, hi],
                    style: Style::Quaternary,
                },
            ],
            reference: None,
        });
    }
    render(&fig, path).map_err(|e| e.to_string())
}

/// Viridis, by five stops, at `f` in [0, 1] (clamped).
pub fn colour(f: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let x = f.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let w = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * w).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// How a metric's values map to colours: linear, or by log10 where a positive metric spans
/// more than two decades.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ColourScale {
    /// The smallest value (the first colour).
    pub lo: f64,
    /// The largest value (the last colour).
    pub hi: f64,
    /// Colours by log10.
    pub log: bool,
}

impl ColourScale {
    /// The scale of the finite values among `values` (`None`: none is finite).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<ColourScale> {
        let (lo, hi) = values
            .into_iter()
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if lo > hi {
            return None;
        }
        Some(ColourScale {
            lo,
            hi,
            log: lo > 0.0 && hi / lo > 100.0,
        })
    }

    /// Where `v` falls, in [0, 1] (0.5 when every value is the same).
    pub fn fraction(&self, v: f64) -> f64 {
        if self.log {
            (v / self.lo).log10() / (self.hi / self.lo).log10()
        } else if self.hi > self.lo {
            (v - self.lo) / (self.hi - self.lo)
        } else {
            0.5
        }
    }

    /// The colour of `v`.
    pub fn colour(&self, v: f64) -> RGBColor {
        colour(self.fraction(v))
    }
}

/// Width in pixels of the colour bar beside a heatmap.
pub const COLOUR_BAR_WIDTH: u32 = 92;

/// Draw a vertical colour bar for `scale` on `area`, labelled `label` (the metric's name and
/// unit); log scales are labelled by log10 of the value.
pub fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scale: &ColourScale,
    label: &str,
) -> std::result::Result<(), String> {
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (lo, hi) = if scale.log {
        (scale.lo.log10(), scale.hi.log10())
    } else if scale.hi > scale.lo {
        (scale.lo, scale.hi)
    } else {
        (
            scale.lo - 0.5 * scale.lo.abs().max(1.0),
            scale.hi + 0.5 * scale.hi.abs().max(1.0),
        )
    };
    let desc = if scale.log {
        format!("log10 {label}")
    } else {
        label.to_string()
    };
    let mut chart = ChartBuilder::on(area)
        .margin_top(34)
        .margin_bottom(44)
        .margin_right(4)
        .y_label_area_size(58)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|x| e(&x))?;
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(5)
        .y_desc(desc)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 12))
        .draw()
        .map_err(|x| e(&x))?;
    const STEPS: usize = 64;
    let strips = (0..STEPS).map(|i| {
        let (a, b) = (
            lo + (hi - lo) * i as f64 / STEPS as f64,
            lo + (hi - lo) * (i + 1) as f64 / STEPS as f64,
        );
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            colour((i as f64 + 0.5) / STEPS as f64).filled(),
        )
    });
    chart.draw_series(strips).map_err(|x| e(&x))?;
    Ok(())
}

/// The unit of a sweep metric column, from the model's units (empty when unknown).
pub fn metric_unit(column: &str, units: &Units) -> String {
    let time = if units.time.is_empty() {
        "s"
    } else {
        &units.time
    };
    let coordinate = |q: &str| {
        units
            .coordinates
            .iter()
            .find(|(name, _)| name == q)
            .map(|(_, u)| u.clone())
            .unwrap_or_default()
    };
    let common = || {
        let first = units.coordinates.first().map(|(_, u)| u.clone());
        match first {
            Some(u) if units.coordinates.iter().all(|(_, v)| *v == u) => u,
            _ => String::new(),
        }
    };
    if let Some((_, rest)) = column.split_once('[') {
        return coordinate(rest.trim_end_matches(']'));
    }
    match column {
        "settling_time" | "stop_time" => time.to_string(),
        "final_error" | "settling_band" | "max_deviation" => common(),
        "control_effort" => format!("u²·{time}"),
        "lyapunov.fraction_nonpositive" => String::new(),
        c if c.starts_with("lyapunov.") => format!("J/{time}"),
        _ => String::new(),
    }
}

/// A metric's name with its unit, for a colour bar: `settling_time (s)`.
pub fn with_unit(column: &str, units: &Units) -> String {
    match metric_unit(column, units) {
        u if u.is_empty() => column.to_string(),
        u => format!("{column} ({u})"),
    }
}

/// Units the figure knows: of time, and of each coordinate by name.
#[derive(Clone, Debug, Default)]
pub struct Units {
    /// Of time ("s" when empty).
    pub time: String,
    /// (coordinate, unit), for the coordinates that have one.
    pub coordinates: Vec<(String, String)>,
}

impl Units {
    /// The units of `model`.
    pub fn of(model: &vocesc_core::Model) -> Units {
        Units {
            time: model.units.time.clone(),
            coordinates: model
                .coordinates
                .iter()
                .zip(&model.units.coordinates)
                .filter_map(|(q, u)| u.clone().map(|u| (q.clone(), u)))
                .collect(),
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn heatmaps(
    axes: &[Axis],
    model: &str,
    units: &Units,
    header: &[String],
    first: usize,
    parsed: &[(Vec<f64>, bool, Vec<f64>)],
    metrics: &[usize],
    path: &Path,
) -> std::result::Result<(), String> {
    // Further names are held at the value nearest the model file's own.
    let held: Vec<(usize, f64)> = (2..axes.len())
        .map(|k| {
            let a = &axes[k];
            let v = a
                .values
                .iter()
                .copied()
                .min_by(|x, y| (x - a.own).abs().total_cmp(&(y - a.own).abs()))
                .unwrap_or(f64::NAN);
            (k, v)
        })
        .collect();
    let slice: Vec<&(Vec<f64>, bool, Vec<f64>)> = parsed
        .iter()
        .filter(|p| held.iter().all(|&(k, v)| p.0[k] == v))
        .collect();
    let (ax, ay) = (&axes[0], &axes[1]);
    let (xlo, xhi) = ax.edges();
    let (ylo, yhi) = ay.edges();
    let mut xs: Vec<f64> = ax.values.iter().map(|&v| ax.at(v)).collect();
    xs.sort_by(f64::total_cmp);
    let mut ys: Vec<f64> = ay.values.iter().map(|&v| ay.at(v)).collect();
    ys.sort_by(f64::total_cmp);
    let cell_of = |sorted: &[f64], v: f64| sorted.iter().position(|&s| s == v);

    let cols = metrics.len().min(3);
    let rows = metrics.len().div_ceil(cols);
    let (pw, ph) = (460u32 + COLOUR_BAR_WIDTH, 380u32);
    let title_h = 50u32;
    let (w, h) = (pw * cols as u32, title_h + ph * rows as u32);
    let root = BitMapBackend::new(path, (w, h)).into_drawing_area();
    let e = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, body) = root.split_vertically(title_h);
    let mut title = format!("{model}: sweep over {} and {}", ax.name, ay.name);
    for &(k, v) in &held {
        title.push_str(&format!(", {} = {v}", axes[k].name));
    }
    title.push_str("  (ring: the model file's point; grey: null, dark grey: failed)");
    top.draw_text(
        &title,
        &("sans-serif", 18).into_font().color(&BLACK),
        (10, 15),
    )
    .map_err(|x| e(&x))?;
    let areas = body.split_evenly((rows, cols));
    for (cell_area, &m) in areas.iter().zip(metrics) {
        let (area, bar_area) = cell_area.split_horizontally(pw - COLOUR_BAR_WIDTH);
        let area = &area;
        let scale = ColourScale::of(slice.iter().map(|p| p.2[m])).unwrap_or(ColourScale {
            lo: 0.0,
            hi: 1.0,
            log: false,
        });
        let (lo, hi, log) = (scale.lo, scale.hi, scale.log);
        let scale = |v: f64| scale.fraction(v);
        let scale_name = if log { ", log colours" } else { "" };
        colour_bar(
            &bar_area,
            &ColourScale { lo, hi, log },
            &with_unit(&header[first + m], units),
        )?;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("{}  [{lo:.3e} … {hi:.3e}{scale_name}]", header[first + m]),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(xlo[0]..xhi[xhi.len() - 1], ylo[0]..yhi[yhi.len() - 1])
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(ax.label())
            .y_desc(ay.label())
            .x_labels(5)
            .y_labels(5)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        let cells = slice.iter().filter_map(|p| {
            let i = cell_of(&xs, ax.at(p.0[0]))?;
            let j = cell_of(&ys, ay.at(p.0[1]))?;
            let v = p.2[m];
            let fill = if !p.1 {
                RGBColor(90, 90, 90)
            } else if v.is_finite() {
                colour(scale(v))
            } else {
                RGBColor(205, 205, 205)
            };
            Some(Rectangle::new(
                [(xlo[i], ylo[j]), (xhi[i], yhi[j])],
                fill.filled(),
            ))
        });
        chart.draw_series(cells).map_err(|x| e(&x))?;
        let (ox, oy) = (ax.at(ax.own), ay.at(ay.own));
        if (xlo[0]..=xhi[xhi.len() - 1]).contains(&ox)
            && (ylo[0]..=yhi[yhi.len() - 1]).contains(&oy)
        {
            chart
                .draw_series([
                    Circle::new((ox, oy), 7, WHITE.stroke_width(4)),
                    Circle::new((ox, oy), 7, BLACK.stroke_width(2)),
                ])
                .map_err(|x| e(&x))?;
        }
    }
    root.present().map_err(|x| e(&x))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn colour_bars_name_each_metric_with_its_unit() {
        let units = Units {
            time: "s".into(),
            coordinates: vec![("z".into(), "m".into()), ("phi".into(), "rad".into())],
        };
        assert_eq!(with_unit("settling_time", &units), "settling_time (s)");
        assert_eq!(with_unit("ripple[phi]", &units), "ripple[phi] (rad)");
        // Mixed units: the norm over coordinates has none to name.
        assert_eq!(with_unit("final_error", &units), "final_error");
        assert_eq!(
            with_unit("lyapunov.fraction_nonpositive", &units),
            "lyapunov.fraction_nonpositive"
        );
        let one = Units {
            time: String::new(),
            coordinates: vec![("x".into(), "m".into())],
        };
        assert_eq!(with_unit("final_error", &one), "final_error (m)");
    }

    #[test]
    fn the_colour_scale_turns_logarithmic_past_two_decades() {
        let s = ColourScale::of([1.0, 10.0, 1000.0, f64::NAN]).unwrap();
        assert!(s.log);
        assert!((s.fraction(10.0) - 1.0 / 3.0).abs() < 1e-12);
        let s = ColourScale::of([1.0, 3.0]).unwrap();
        assert!(!s.log);
        assert_eq!(s.fraction(2.0), 0.5);
        assert!(ColourScale::of([f64::NAN]).is_none());
    }
}
