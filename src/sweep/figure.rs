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
    draw_axes(&axes(sweep), &sweep.model.name, header, rows, path)
}

/// Draw `sweep.png` from the axes, the header and the rows of a table.
pub fn draw_axes(
    axes: &[Axis],
    model: &str,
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
    heatmaps(axes, model, header, first, &parsed, &metrics, path)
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

/// Viridis, by five stops.
fn colour(f: f64) -> RGBColor {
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

fn heatmaps(
    axes: &[Axis],
    model: &str,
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
    let (pw, ph) = (460u32, 380u32);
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
    for (area, &m) in areas.iter().zip(metrics) {
        let vals: Vec<f64> = slice
            .iter()
            .map(|p| p.2[m])
            .filter(|v| v.is_finite())
            .collect();
        let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        // Colours by log10 where a positive metric spans more than two decades.
        let log = lo > 0.0 && hi / lo > 100.0;
        let scale = |v: f64| {
            if log {
                (v / lo).log10() / (hi / lo).log10()
            } else if hi > lo {
                (v - lo) / (hi - lo)
            } else {
                0.5
            }
        };
        let scale_name = if log { ", log colours" } else { "" };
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
