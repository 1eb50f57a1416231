//! The map's figures: one PNG per averaged model (`map_closed_form.png`, `map_exact.png`,
//! `map_lifted.png`), a heatmap per coordinate of the largest |q − q_model| over log10 ω× and
//! log10 k×, with the sweep's colour bar, the model file's point (×1, ×1) ringed and the
//! boundary of the region where the error is below the tolerance drawn in white. Grey cells:
//! light, the model failed there (its status in the CSV); dark, the loop itself failed.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::case::Averaged;
use crate::sweep::figure::{colour_bar, ColourScale, COLOUR_BAR_WIDTH};

/// What the figures know of a map (read from its definition).
#[derive(Clone, Debug)]
pub struct Axes {
    /// The model's name.
    pub model: String,
    /// The ω multipliers, in map order.
    pub omega: Vec<f64>,
    /// The k multipliers, in map order.
    pub k: Vec<f64>,
    /// The horizon (s).
    pub t_end: f64,
    /// (coordinate, unit) for the coordinates that have one.
    pub units: Vec<(String, String)>,
}

/// The file of `m`'s figure.
pub fn file_name(m: Averaged) -> String {
    format!("map_{}.png", m.name())
}

/// One cell: (i along ω, j along k), the loop's status, the model's status, the errors.
struct Cell {
    i: usize,
    j: usize,
    loop_ok: bool,
    model_ok: bool,
    error: Vec<f64>,
}

/// Cell edges (log10) for log-spaced centres `c` (sorted).
fn edges(c: &[f64]) -> Vec<f64> {
    let mut e = Vec::with_capacity(c.len() + 1);
    e.push(c[0] - 0.5 * (c[1] - c[0]));
    for w in c.windows(2) {
        e.push(0.5 * (w[0] + w[1]));
    }
    let n = c.len();
    e.push(c[n - 1] + 0.5 * (c[n - 1] - c[n - 2]));
    e
}

/// Draw every model's figure into `out`.
pub fn draw_all(
    axes: &Axes,
    header: &[String],
    rows: &[(usize, String)],
    tolerance: f64,
    out: &Path,
) -> Vec<Result<PathBuf, String>> {
    Averaged::ALL
        .iter()
        .map(|&m| {
            let path = out.join(file_name(m));
            draw(axes, m, header, rows, tolerance, &path).map(|_| path)
        })
        .collect()
}

/// The coordinates of a map's table (from its `exact.max_error[q]` columns).
pub fn coordinates(header: &[String]) -> Vec<String> {
    let prefix = format!("{}.max_error[", Averaged::Exact.name());
    header
        .iter()
        .filter_map(|h| {
            h.strip_prefix(&prefix)
                .map(|q| q.trim_end_matches(']').to_string())
        })
        .collect()
}

fn cells(
    axes: &Axes,
    m: Averaged,
    header: &[String],
    rows: &[(usize, String)],
    coords: &[String],
) -> Result<Vec<Cell>, String> {
    let col = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .ok_or_else(|| format!("the table has no column {name}"))
    };
    let status = col("status")?;
    let model_status = col(&m.status_column())?;
    let error_cols: Vec<usize> = coords
        .iter()
        .map(|q| col(&m.max_column(q)))
        .collect::<Result<_, _>>()?;
    let nk = axes.k.len();
    Ok(rows
        .iter()
        .map(|(case, line)| {
            let c: Vec<&str> = line.split(',').collect();
            let num = |i: usize| {
                c.get(i)
                    .and_then(|s| s.parse::<f64>().ok())
                    .unwrap_or(f64::NAN)
            };
            Cell {
                i: case / nk,
                j: case % nk,
                loop_ok: c.get(status) == Some(&"ok"),
                model_ok: c.get(model_status) == Some(&"ok"),
                error: error_cols.iter().map(|&k| num(k)).collect(),
            }
        })
        .collect())
}

/// Draw `m`'s figure at `path`.
pub fn draw(
    axes: &Axes,
    m: Averaged,
    header: &[String],
    rows: &[(usize, String)],
    tolerance: f64,
    path: &Path,
) -> Result<(), String> {
    let coords = coordinates(header);
    if coords.is_empty() || axes.omega.len() < 2 || axes.k.len() < 2 {
        return Err("nothing to draw".into());
    }
    let cells = cells(axes, m, header, rows, &coords)?;
    let xs: Vec<f64> = axes.omega.iter().map(|v| v.log10()).collect();
    let ys: Vec<f64> = axes.k.iter().map(|v| v.log10()).collect();
    let (xe, ye) = (edges(&xs), edges(&ys));
    let (nx, ny) = (xs.len(), ys.len());
    let e = |e: &dyn std::fmt::Display| e.to_string();
    let (pw, ph, title_h) = (560u32 + COLOUR_BAR_WIDTH, 440u32, 70u32);
    let cols = coords.len() as u32;
    let root = BitMapBackend::new(path, (pw * cols, ph + title_h)).into_drawing_area();
    root.fill(&WHITE).map_err(|x| e(&x))?;
    let (top, body) = root.split_vertically(title_h);
    let lines = [
        (format!("{}: full loop vs {}", axes.model, m.title()), 17),
        (
            format!(
                "largest |q − q_model| over 0 … {} s; white line: below {tolerance} (each \
                 coordinate's unit)",
                axes.t_end
            ),
            13,
        ),
        (
            "ring: the model file's gains (×1, ×1); light grey: the model failed; dark grey: \
             the loop failed"
                .to_string(),
            13,
        ),
    ];
    let mut y = 6;
    for (text, size) in lines {
        top.draw_text(
            &text,
            &("sans-serif", size).into_font().color(&BLACK),
            (10, y),
        )
        .map_err(|x| e(&x))?;
        y += size + 6;
    }
    let panels = body.split_evenly((1, coords.len()));
    for (q, (panel, name)) in panels.iter().zip(&coords).enumerate() {
        let (area, bar) = panel.split_horizontally(pw - COLOUR_BAR_WIDTH);
        let unit = axes
            .units
            .iter()
            .find(|(c, _)| c == name)
            .map(|(_, u)| format!(" ({u})"))
            .unwrap_or_default();
        let label = format!("max |{name} − {name}_model|{unit}");
        let scale = ColourScale::of(
            cells
                .iter()
                .filter(|c| c.loop_ok && c.model_ok)
                .map(|c| c.error[q]),
        )
        .unwrap_or(ColourScale {
            lo: 0.0,
            hi: 1.0,
            log: false,
        });
        colour_bar(&bar, &scale, &label)?;
        let mut chart = ChartBuilder::on(&area)
            .caption(name.as_str(), ("sans-serif", 15))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(52)
            .build_cartesian_2d(xe[0]..xe[nx], ye[0]..ye[ny])
            .map_err(|x| e(&x))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("log10 ω / ω_model")
            .y_desc("log10 k / k_model")
            .x_labels(6)
            .y_labels(6)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|x| e(&x))?;
        let rects = cells.iter().filter(|c| c.i < nx && c.j < ny).map(|c| {
            let v = c.error[q];
            let fill = if !c.loop_ok {
                RGBColor(90, 90, 90)
            } else if !c.model_ok || !v.is_finite() {
                RGBColor(205, 205, 205)
            } else {
                scale.colour(v)
            };
            Rectangle::new(
                [(xe[c.i], ye[c.j]), (xe[c.i + 1], ye[c.j + 1])],
                fill.filled(),
            )
        });
        chart.draw_series(rects).map_err(|x| e(&x))?;
        // The tolerance region's boundary: every cell edge between a cell inside and one
        // outside (or the map's edge).
        let mut inside = vec![vec![false; ny]; nx];
        for c in &cells {
            if c.i < nx && c.j < ny {
                inside[c.i][c.j] = c.loop_ok && c.model_ok && c.error[q] < tolerance;
            }
        }
        let at = |i: isize, j: isize| -> bool {
            i >= 0
                && j >= 0
                && (i as usize) < nx
                && (j as usize) < ny
                && inside[i as usize][j as usize]
        };
        let mut segments = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                if !inside[i][j] {
                    continue;
                }
                let (ii, jj) = (i as isize, j as isize);
                if !at(ii - 1, jj) {
                    segments.push([(xe[i], ye[j]), (xe[i], ye[j + 1])]);
                }
                if !at(ii + 1, jj) {
                    segments.push([(xe[i + 1], ye[j]), (xe[i + 1], ye[j + 1])]);
                }
                if !at(ii, jj - 1) {
                    segments.push([(xe[i], ye[j]), (xe[i + 1], ye[j])]);
                }
                if !at(ii, jj + 1) {
                    segments.push([(xe[i], ye[j + 1]), (xe[i + 1], ye[j + 1])]);
                }
            }
        }
        chart
            .draw_series(
                segments
                    .into_iter()
                    .map(|s| PathElement::new(s.to_vec(), WHITE.stroke_width(3))),
            )
            .map_err(|x| e(&x))?;
        if (xe[0]..=xe[nx]).contains(&0.0) && (ye[0]..=ye[ny]).contains(&0.0) {
            chart
                .draw_series([
                    Circle::new((0.0, 0.0), 8, WHITE.stroke_width(4)),
                    Circle::new((0.0, 0.0), 8, BLACK.stroke_width(2)),
                ])
                .map_err(|x| e(&x))?;
        }
    }
    root.present().map_err(|x| e(&x))
}
