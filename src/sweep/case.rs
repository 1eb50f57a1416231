//! One case of a sweep: the model file with the varied entries replaced by the case's values,
//! run exactly as `vocesc simulate` runs a model file (its settings, `--t-end` if given, the
//! quadrature average), and its row of the CSV. A case that fails is a row with a status.

use std::panic::{catch_unwind, AssertUnwindSafe};

use vocesc_core::integrate::IntegrateError;
use vocesc_core::{Model, RunOptions};

use super::table::{cell, metric_cells, metric_columns, text_cell};
use super::Sweep;

/// How a case ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Status {
    /// Both systems reached t_end; every metric is there.
    Ok,
    /// A state left the bound (or became non-finite) at `stop_time`.
    Diverged,
    /// The adaptive integrator's step became too small at `stop_time`.
    StepSizeUnderflow,
    /// The integrator's step limit was reached at `stop_time`.
    TooManySteps,
    /// The case's model file or settings were refused before running (a value out of range, a
    /// run longer than the limits); `message` says why.
    Rejected,
    /// The run panicked (a bug; reported so the sweep goes on).
    Panicked,
}

impl Status {
    /// The name written in the CSV.
    pub fn name(self) -> &'static str {
        match self {
            Status::Ok => "ok",
            Status::Diverged => "diverged",
            Status::StepSizeUnderflow => "step_size_underflow",
            Status::TooManySteps => "too_many_steps",
            Status::Rejected => "rejected",
            Status::Panicked => "panicked",
        }
    }

    /// Every status, for summaries.
    pub const ALL: [Status; 6] = [
        Status::Ok,
        Status::Diverged,
        Status::StepSizeUnderflow,
        Status::TooManySteps,
        Status::Rejected,
        Status::Panicked,
    ];

    /// The status named `s` in a CSV.
    pub fn from_name(s: &str) -> Option<Status> {
        Status::ALL.into_iter().find(|st| st.name() == s)
    }
}

/// A finished case: its index, status and CSV row.
#[derive(Clone, Debug)]
pub struct CaseRow {
    /// Index in the whole sweep.
    pub case: usize,
    /// How it ended.
    pub status: Status,
    /// The CSV line (no line break).
    pub line: String,
}

impl Sweep {
    /// The model file of case `case`, as text (what `vocesc simulate` would be given).
    pub fn case_text(&self, case: usize) -> String {
        let mut doc = self.doc.clone();
        for (v, x) in self.vary.iter().zip(self.values(case)) {
            v.slot.set(&mut doc, self.model.n(), x);
        }
        toml::to_string(&doc).unwrap_or_default()
    }

    /// The model of case `case`: the sweep's model with the values written in where only
    /// gains vary ([`super::Slot::set_in_model`]: the same model, without printing and parsing
    /// a file per case), else [`Sweep::case_text`] parsed.
    pub fn case_model(&self, case: usize) -> vocesc_core::Result<Model> {
        let mut model = self.model.clone();
        let direct = self
            .vary
            .iter()
            .zip(self.values(case))
            .all(|(v, x)| v.slot.set_in_model(&mut model, x));
        if direct {
            Ok(model)
        } else {
            Model::parse(&self.case_text(case), &self.model.file, &self.model.name)
        }
    }

    /// The model and run settings of case `case`.
    pub fn case_setup(&self, case: usize) -> vocesc_core::Result<(Model, RunOptions)> {
        let model = self.case_model(case)?;
        let mut options = RunOptions::from_model(&model);
        if let Some(t) = self.t_end {
            options.t_end = t;
        }
        if let Some(i) = self.integrator {
            options.integrator = i;
        }
        options.validate()?;
        Ok((model, options))
    }

    /// Run case `case` and make its row. Never panics: a panic inside the run is a
    /// [`Status::Panicked`] row.
    pub fn run_case(&self, case: usize) -> CaseRow {
        let columns = metric_columns(&self.model).len();
        let outcome = catch_unwind(AssertUnwindSafe(|| self.run_unguarded(case)));
        let (status, failed, stop, metrics, steps, message) = match outcome {
            Ok(r) => r,
            Err(p) => {
                let what = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_else(|| "unknown panic".into());
                (
                    Status::Panicked,
                    String::new(),
                    String::new(),
                    None,
                    (String::new(), String::new(), String::new()),
                    format!("panicked: {what}"),
                )
            }
        };
        let mut cells: Vec<String> = vec![case.to_string()];
        cells.extend(self.values(case).into_iter().map(cell));
        cells.push(status.name().to_string());
        cells.push(failed);
        cells.push(stop);
        match metrics {
            Some(m) => cells.extend(m),
            None => cells.extend(std::iter::repeat_n(String::new(), columns)),
        }
        cells.push(steps.2);
        cells.push(steps.0);
        cells.push(steps.1);
        cells.push(text_cell(&message));
        CaseRow {
            case,
            status,
            line: cells.join(","),
        }
    }

    #[allow(clippy::type_complexity)]
    fn run_unguarded(
        &self,
        case: usize,
    ) -> (
        Status,
        String,
        String,
        Option<Vec<String>>,
        (String, String, String),
        String,
    ) {
        let none = (String::new(), String::new(), String::new());
        let (model, mut options) = match self.case_setup(case) {
            Ok(s) => s,
            Err(e) => {
                return (
                    Status::Rejected,
                    String::new(),
                    String::new(),
                    None,
                    none,
                    e.to_string(),
                )
            }
        };
        // A row needs the metrics only, which are computed over the whole metric grid whatever
        // part of it a run keeps (core's simulate tests pin that): keep none of it.
        options.fine_kept = 0;
        match vocesc_core::simulate(&model, &options) {
            Ok(run) => {
                let m = metric_cells(&run.model, &run.metrics)
                    .into_iter()
                    .map(|(_, c)| c)
                    .collect();
                (
                    Status::Ok,
                    String::new(),
                    String::new(),
                    Some(m),
                    (
                        run.full.stats.steps.to_string(),
                        run.averaged.stats.steps.to_string(),
                        crate::settle::judge(&run).0.word().to_string(),
                    ),
                    String::new(),
                )
            }
            Err(f) => {
                let (status, t) = match &f.error {
                    IntegrateError::Diverged { t, .. } => (Status::Diverged, cell(*t)),
                    IntegrateError::StepSizeTooSmall { t, .. } => {
                        (Status::StepSizeUnderflow, cell(*t))
                    }
                    IntegrateError::TooManySteps { t, .. } => (Status::TooManySteps, cell(*t)),
                    _ => (Status::Rejected, String::new()),
                };
                (status, f.system.to_string(), t, None, none, f.to_string())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;

    /// Gains written straight into the model give the model that the edited file parses to,
    /// field for field (their Debug text prints every f64 so that it reads back to its bits),
    /// whether the file writes the gain as a number or an expression. Except where `[verify]`
    /// pins were read from: the file's own lines for the direct model, the reprinted text's
    /// (no comments) for the parsed one; no run reads them, so they are compared without.
    #[test]
    fn gains_set_directly_are_the_parsed_file() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("models");
        for (file, vary) in [
            ("mass_spring.toml", vec!["k=2:10:log:7", "a=0.2:0.4:lin:3"]),
            (
                "flapper.toml",
                vec!["c[2]=0.5,1.5", "a[1]=0.1,0.3", "k=1,3"],
            ),
        ] {
            let vary: Vec<String> = vary.into_iter().map(String::from).collect();
            let sweep = Sweep::new(&root.join(file), &vary, None, None).unwrap();
            for case in 0..sweep.cases() {
                let mut direct = sweep.case_model(case).unwrap();
                let mut parsed =
                    Model::parse(&sweep.case_text(case), &sweep.model.file, &sweep.model.name)
                        .unwrap();
                let pins = |m: &Model| {
                    m.verify.as_ref().map(|v| {
                        v.pins
                            .iter()
                            .flat_map(|t| {
                                t.pins
                                    .iter()
                                    .map(|(q, e)| (q.value.clone(), e.value.clone()))
                            })
                            .collect::<Vec<_>>()
                    })
                };
                assert_eq!(pins(&direct), pins(&parsed), "{file} case {case}");
                direct.verify = None;
                parsed.verify = None;
                assert_eq!(
                    format!("{direct:?}"),
                    format!("{parsed:?}"),
                    "{file} case {case}"
                );
            }
        }
    }
}
