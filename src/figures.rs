//! The figures: `figure.png` laid out like the paper's Figs. 2–3 and 6 (q, q̇ and û with the
//! averaged trajectory overlaid, then the Lyapunov rate), and `comparison.png` (Fig. 4).

use std::path::Path;

use crate::error::{Error, Result};
use crate::plot::{render, Figure, Panel, Series, Style};
use vocesc_core::compare::Comparison;
use vocesc_core::integrate::Trajectory;
use vocesc_core::metrics::period_means;
use vocesc_core::model::Model;
use vocesc_core::simulate::Run;

fn label(model: &Model, i: usize, velocity: bool) -> String {
    let name = &model.coordinates[i];
    let unit = model.units.coordinates[i].as_deref();
    let time = &model.units.time;
    match (velocity, unit) {
        (false, Some(u)) => format!("{name} [{u}]"),
        (false, None) => name.clone(),
        (true, Some(u)) => format!("{name}_dot [{u}/{time}]"),
        (true, None) => format!("{name}_dot"),
    }
}

fn series(label: &str, traj: &Trajectory, col: usize, style: Style) -> Series {
    Series {
        label: label.into(),
        t: traj.t.clone(),
        y: traj.column(col).collect(),
        style,
    }
}

/// The fine metric grid ends at t_end, so it may start a fraction of a sample after t = 0:
/// put the initial state (the first output sample) in front so curves start where runs do.
fn from_start(fine: &Trajectory, output: &Trajectory) -> Trajectory {
    let mut t = fine.clone();
    if let (Some(&t0), Some(&f0)) = (output.t.first(), fine.t.first()) {
        if t0 < f0 {
            t.t.insert(0, t0);
            let row = output.row(0).to_vec();
            t.x.splice(0..0, row);
        }
    }
    t
}

/// A rendering failure, named by the image it was drawing.
fn to_error(path: &Path, source: crate::plot::PlotError) -> Error {
    Error::Plot {
        path: path.to_path_buf(),
        source,
    }
}

/// Which state columns the run figure shows: positions with a target, then velocities (all of
/// them for n = 1, else those of free coordinates, as the paper's flapper figure shows φ̇).
fn shown(model: &Model) -> Vec<(usize, bool)> {
    let n = model.n();
    let mut cols: Vec<(usize, bool)> = (0..n)
        .filter(|&i| model.minimizer[i].is_some() || n == 1)
        .map(|i| (i, false))
        .collect();
    cols.extend(
        (0..n)
            .filter(|&i| n == 1 || model.minimizer[i].is_none())
            .map(|i| (i, true)),
    );
    cols
}

/// `figure.png` of a run.
pub fn run_figure(run: &Run, path: &Path) -> Result<()> {
    run_figure_with(run, None, path)
}

/// `figure.png` of a run, with the lifted trajectory overlaid when given.
pub fn run_figure_with(run: &Run, lifted: Option<&Trajectory>, path: &Path) -> Result<()> {
    let mut fig = run_plot(run);
    if let Some(lifted) = lifted {
        overlay_lifted(&mut fig, run, lifted);
    }
    render(&fig, path).map_err(|e| to_error(path, e))
}

/// The lifted trajectory of a run ([`vocesc_core::lifted`]) on the figure's times (the first
/// output sample, then the fine metric grid), so its ripple is drawn like the loop's; with
/// [`Run::lift`]'s note when its averaged system needed the fixed-step fallback.
pub fn lifted_for_figure(
    run: &Run,
) -> std::result::Result<vocesc_core::lifted::LiftedRun, vocesc_core::integrate::IntegrateError> {
    let times = from_start(&run.full.fine, &run.full.output).t;
    run.lift(&times)
}

/// Add the lifted trajectory to every state panel of a run figure (they come first, in the
/// order of [`shown`], then û; the Lyapunov panel is left alone).
fn overlay_lifted(fig: &mut Figure, run: &Run, lifted: &Trajectory) {
    let n = run.model.n();
    let cols = shown(&run.model)
        .into_iter()
        .map(|(i, velocity)| if velocity { n + i } else { i })
        .chain(std::iter::once(2 * n));
    for (panel, col) in fig.panels.iter_mut().zip(cols) {
        panel
            .series
            .push(series("lifted", lifted, col, Style::Quaternary));
    }
}

/// The figure of a run, before rendering: panels q (with target), q̇ and û, each with the
/// averaged trajectory overlaid, then the Lyapunov rate along the average.
pub fn run_plot(run: &Run) -> Figure {
    let model = &run.model;
    let n = model.n();
    let full = &from_start(&run.full.fine, &run.full.output);
    let avg = &from_start(&run.averaged.fine, &run.averaged.output);
    let mut fig = Figure::new(
        &format!(
            "{}: closed loop and VOC average (ω = {} rad/s)",
            model.name,
            (run.options.omega * 1e4).round() / 1e4
        ),
        &format!("t [{}]", model.units.time),
    );
    for (i, velocity) in shown(model) {
        let col = if velocity { n + i } else { i };
        fig.panels.push(Panel {
            y_label: label(model, i, velocity),
            series: vec![
                series("ESC", full, col, Style::Primary),
                series("VOC average", avg, col, Style::Secondary),
            ],
            reference: match (velocity, model.minimizer[i]) {
                (false, Some(q)) => Some((q, format!("{} = {q}", model.coordinates[i]))),
                _ => None,
            },
        });
    }
    fig.panels.push(Panel {
        y_label: "u_hat".into(),
        series: vec![
            series("ESC", full, 2 * n, Style::Primary),
            series("VOC average", avg, 2 * n, Style::Secondary),
        ],
        reference: None,
    });
    // The plant of a model that was simulated compiles; NaN (not drawn) covers the impossible.
    let v_dot = match vocesc_core::Plant::new(model) {
        Ok(mut plant) => vocesc_core::metrics::lyapunov_rate(&mut plant, avg),
        Err(_) => vec![f64::NAN; avg.len()],
    };
    fig.panels.push(Panel {
        y_label: "dV/dt (average)".into(),
        series: vec![Series {
            label: "Lyapunov rate ∇J(q̄)·dq̄/dt".into(),
            t: avg.t.clone(),
            y: v_dot,
            style: Style::Tertiary,
        }],
        reference: Some((0.0, "0".into())),
    });
    fig
}

/// `comparison.png`: q(t) of both controllers, then their period means.
pub fn comparison(c: &Comparison, path: &Path) -> Result<()> {
    render(&comparison_plot(c), path).map_err(|e| to_error(path, e))
}

/// The comparison figure before rendering.
pub fn comparison_plot(c: &Comparison) -> Figure {
    let model = &c.model;
    let mut fig = Figure::new(
        &format!(
            "{}: proposed ESC vs {} [{} variant]",
            model.name,
            c.spec.name(),
            c.spec.variant().name()
        ),
        &format!("t [{}]", model.units.time),
    );
    let runs = [
        (&c.proposed, Style::Primary, Style::Secondary),
        (&c.baseline, Style::Tertiary, Style::Quaternary),
    ];
    for i in 0..model.n() {
        let reference = model.minimizer[i].map(|q| (q, format!("{} = {q}", model.coordinates[i])));
        fig.panels.push(Panel {
            y_label: label(model, i, false),
            // The baseline first, so the (usually smaller) proposed band is drawn on top.
            series: runs
                .iter()
                .rev()
                .map(|(r, style, _)| series(&r.short, &from_start(&r.fine, &r.output), i, *style))
                .collect(),
            reference: reference.clone(),
        });
        fig.panels.push(Panel {
            y_label: format!("period-mean of {}", label(model, i, false)),
            series: runs
                .iter()
                .map(|(r, _, style)| {
                    // A smooth mean needs a few hundred points, not one per sample (and so
                    // keeps its thick stroke).
                    let all = period_means(&r.fine, i);
                    let step = (all.len() / 600).max(1);
                    let m: Vec<(f64, f64)> = all.into_iter().step_by(step).collect();
                    Series {
                        label: format!("{} (period-mean)", r.short),
                        t: m.iter().map(|p| p.0).collect(),
                        y: m.iter().map(|p| p.1).collect(),
                        style: *style,
                    }
                })
                .collect(),
            reference,
        });
    }
    fig
}
