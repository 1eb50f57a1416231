//! One case of a map: the full loop and the exact first-order average as `vocesc simulate` runs
//! them (the same call, [`vocesc_core::simulate()`], with the map's integrator and horizon), then
//! the closed form and the lifted trajectory on the same output times, and the CSV row: the
//! sweep's metric columns (settling time, final error, ripple, …) and, per averaged model, its
//! status and per coordinate the largest and the final |q − q_model| over the output times.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::Arc;

use vocesc_core::integrate::{IntegrateError, Trajectory};
use vocesc_core::{Model, Run};

use super::Map;
use crate::sweep::case::Status;
use crate::sweep::table::{cell, metric_cells, metric_columns, text_cell, STATUS_COLUMNS};

/// Metric-grid samples a case keeps (two periods): the map reads only the metrics and the
/// output samples, so a run of any length stays in bounded memory.
pub const FINE_KEPT: usize = 2 * vocesc_core::simulate::METRIC_SAMPLES_PER_PERIOD;

/// Columns between the status columns and the metrics.
pub const FACTOR_COLUMNS: [&str; 2] = ["omega_factor", "k_factor"];
/// Columns after the averaged models' columns.
/// `settles` is `vocesc simulate`'s settling verdict (src/settle.rs).
pub const TAIL_COLUMNS: [&str; 4] = ["settles", "steps_closed_loop", "steps_averaged", "message"];

/// An averaged model the loop is compared with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Averaged {
    /// verify's closed form Z + Σ ⟨sin^j⟩/j!·ad^j Z (the paper's averaged system).
    ClosedForm,
    /// The exact first-order average (core's quadrature average, `simulate`'s).
    Exact,
    /// The lifted trajectory: the exact average from the shifted start, lifted back.
    Lifted,
}

impl Averaged {
    /// Every model, in column order.
    pub const ALL: [Averaged; 3] = [Averaged::ClosedForm, Averaged::Exact, Averaged::Lifted];

    /// The name in column names and file names.
    pub fn name(self) -> &'static str {
        match self {
            Averaged::ClosedForm => "closed_form",
            Averaged::Exact => "exact",
            Averaged::Lifted => "lifted",
        }
    }

    /// What it is, for figure titles.
    pub fn title(self) -> &'static str {
        match self {
            Averaged::ClosedForm => "closed-form averaged system (verify)",
            Averaged::Exact => "exact first-order average",
            Averaged::Lifted => "lifted trajectory",
        }
    }

    /// The column of its status.
    pub fn status_column(self) -> String {
        format!("{}.status", self.name())
    }

    /// The column of its largest error in coordinate `q`.
    pub fn max_column(self, q: &str) -> String {
        format!("{}.max_error[{q}]", self.name())
    }

    /// The column of its error at t_end in coordinate `q`.
    pub fn final_column(self, q: &str) -> String {
        format!("{}.final_error[{q}]", self.name())
    }

    fn columns(self, coordinates: &[String]) -> Vec<String> {
        let mut c = vec![self.status_column(), format!("{}.stop_time", self.name())];
        c.extend(coordinates.iter().map(|q| self.max_column(q)));
        c.extend(coordinates.iter().map(|q| self.final_column(q)));
        c
    }
}

/// The header of a map's CSV for `model`.
pub fn header(model: &Model) -> Vec<String> {
    let mut h: Vec<String> = ["case", "omega", "k"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    h.extend(STATUS_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(FACTOR_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(metric_columns(model));
    for m in Averaged::ALL {
        h.extend(m.columns(&model.coordinates));
    }
    h.extend(TAIL_COLUMNS.iter().map(|s| s.to_string()));
    h
}

/// The closed form's derivation, made once per map (it holds the gains as names, so each case
/// compiles it with its own k; ω does not enter a first-order average).
pub type Derived = Result<Arc<verify::bracket::Derivation>, String>;

/// Derive the closed form of `model` as verify does (gains named c1…, a1…, k).
pub fn derive(model: &Model) -> Derived {
    let mut m = model.clone();
    // The case files write k as a number, so the derivation must see it as the name `k`.
    m.gains.k = vocesc_core::model::Value {
        expr: vocesc_core::expr::Expr::Num(m.gains.k.value),
        value: m.gains.k.value,
    };
    let m = verify::symbolic_gains(&m);
    if !matches!(m.gains.k.expr, vocesc_core::expr::Expr::Sym(_)) {
        return Err("the model has a parameter named k, so the closed form cannot take the map's k; rename it".into());
    }
    let settings = verify::Settings::default();
    verify::bracket::derive(&m, settings.max_order, &settings.limits)
        .map(Arc::new)
        .map_err(|e| e.to_string())
}

/// What one averaged model did in a case: its status and stop time, and per coordinate the
/// largest and the final error.
struct Compared {
    status: Status,
    stop: Option<f64>,
    max: Vec<f64>,
    last: Vec<f64>,
    message: Option<String>,
}

impl Compared {
    fn cells(&self, out: &mut Vec<String>) {
        out.push(self.status.name().to_string());
        out.push(self.stop.map(cell).unwrap_or_default());
        out.extend(self.max.iter().map(|&v| cell(v)));
        out.extend(self.last.iter().map(|&v| cell(v)));
    }

    fn failed(n: usize, status: Status, stop: Option<f64>, message: String) -> Compared {
        Compared {
            status,
            stop,
            max: vec![f64::NAN; n],
            last: vec![f64::NAN; n],
            message: Some(message),
        }
    }
}

/// Largest and final |q_loop − q_model| per coordinate over the output samples.
fn errors(n: usize, full: &Trajectory, model: &Trajectory) -> (Vec<f64>, Vec<f64>) {
    let mut max = vec![0.0f64; n];
    let mut last = vec![f64::NAN; n];
    let rows = full.len().min(model.len());
    for r in 0..rows {
        let (a, b) = (full.row(r), model.row(r));
        for i in 0..n {
            let d = (a[i] - b[i]).abs();
            // NaN propagates: a non-finite model is not "close".
            max[i] = if d.is_nan() { f64::NAN } else { max[i].max(d) };
            last[i] = d;
        }
    }
    (max, last)
}

fn status_of(e: &IntegrateError) -> (Status, Option<f64>) {
    match e {
        IntegrateError::Diverged { t, .. } => (Status::Diverged, Some(*t)),
        IntegrateError::StepSizeTooSmall { t, .. } => (Status::StepSizeUnderflow, Some(*t)),
        IntegrateError::TooManySteps { t, .. } => (Status::TooManySteps, Some(*t)),
        _ => (Status::Rejected, None),
    }
}

fn compare(
    n: usize,
    full: &Trajectory,
    result: Result<Result<Trajectory, IntegrateError>, String>,
) -> Compared {
    let result = match result {
        Ok(r) => r,
        Err(why) => return Compared::failed(n, Status::Rejected, None, why),
    };
    match result {
        Ok(traj) => {
            let (max, last) = errors(n, full, &traj);
            Compared {
                status: Status::Ok,
                stop: None,
                max,
                last,
                message: None,
            }
        }
        Err(e) => {
            let (status, stop) = status_of(&e);
            Compared::failed(n, status, stop, e.to_string())
        }
    }
}

impl Map {
    /// The header of this map's CSV.
    pub fn header(&self) -> Vec<String> {
        header(&self.sweep.model)
    }

    /// The model and run settings of case `case`: the sweep's case with the map's integrator,
    /// keeping [`FINE_KEPT`] metric-grid samples.
    pub fn case_setup(&self, case: usize) -> vocesc_core::Result<(Model, vocesc_core::RunOptions)> {
        let (model, mut options) = self.sweep.case_setup(case)?;
        options.integrator = self.integrator;
        options.fine_kept = FINE_KEPT;
        options.validate()?;
        Ok((model, options))
    }

    /// Run case `case` and make its row. Never panics: a panic inside is a
    /// [`Status::Panicked`] row.
    pub fn run_case(&self, case: usize, derived: &Derived) -> (Status, String) {
        let model = &self.sweep.model;
        let n = model.n();
        let (wx, kx) = self.factors(case);
        let mut cells: Vec<String> = vec![case.to_string()];
        cells.extend(self.sweep.values(case).into_iter().map(cell));
        let blank =
            |cells: &mut Vec<String>, status: Status, failed: &str, stop: String, msg: &str| {
                cells.push(status.name().to_string());
                cells.push(failed.to_string());
                cells.push(stop);
                cells.push(cell(wx));
                cells.push(cell(kx));
                cells.extend(std::iter::repeat_n(
                    String::new(),
                    metric_columns(model).len(),
                ));
                for _ in Averaged::ALL {
                    cells.extend(std::iter::repeat_n(String::new(), 2 + 2 * n));
                }
                cells.extend([String::new(), String::new(), String::new(), text_cell(msg)]);
            };
        let outcome = catch_unwind(AssertUnwindSafe(|| self.run_unguarded(case, derived)));
        match outcome {
            Err(p) => {
                let what = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                blank(
                    &mut cells,
                    Status::Panicked,
                    "",
                    String::new(),
                    &format!("panicked: {what}"),
                );
                (Status::Panicked, cells.join(","))
            }
            Ok(Err((status, failed, stop, msg))) => {
                blank(
                    &mut cells,
                    status,
                    failed,
                    stop.map(cell).unwrap_or_default(),
                    &msg,
                );
                (status, cells.join(","))
            }
            Ok(Ok((run, compared))) => {
                cells.extend([Status::Ok.name().to_string(), String::new(), String::new()]);
                cells.push(cell(wx));
                cells.push(cell(kx));
                cells.extend(
                    metric_cells(&run.model, &run.metrics)
                        .into_iter()
                        .map(|(_, c)| c),
                );
                let mut messages = Vec::new();
                for (m, c) in Averaged::ALL.iter().zip(&compared) {
                    c.cells(&mut cells);
                    if let Some(msg) = &c.message {
                        messages.push(format!("{}: {msg}", m.name()));
                    }
                }
                cells.push(crate::settle::judge(&run).0.word().to_string());
                cells.push(run.full.stats.steps.to_string());
                cells.push(run.averaged.stats.steps.to_string());
                cells.push(text_cell(&messages.join("; ")));
                (Status::Ok, cells.join(","))
            }
        }
    }

    #[allow(clippy::type_complexity)]
    fn run_unguarded(
        &self,
        case: usize,
        derived: &Derived,
    ) -> Result<(Run, Vec<Compared>), (Status, &'static str, Option<f64>, String)> {
        let (model, options) = self
            .case_setup(case)
            .map_err(|e| (Status::Rejected, "", None, e.to_string()))?;
        let run = vocesc_core::simulate(&model, &options).map_err(|f| {
            let (status, stop) = status_of(&f.error);
            (status, f.system, stop, f.to_string())
        })?;
        let n = model.n();
        let full = &run.full.output;
        let times = &full.t;
        let exact = compare(n, full, Ok(Ok(run.averaged.output.clone())));
        let closed = compare(
            n,
            full,
            (*self
                .closed_forms
                .get(&run.model, derived, times, options.bound))
            .clone(),
        );
        let lifted = compare(n, full, Ok(run.lift(times).map(|lift| lift.lifted)));
        Ok((run, vec![closed, exact, lifted]))
    }
}
