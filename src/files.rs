//! The output-file contract: which files a simulate run or a comparison leaves in its folder.
//! `vocesc simulate`, `vocesc compare` and `vocesc reproduce` all write through here, so the
//! folders they produce cannot drift apart.
//!
//! - a completed run: [`TRAJECTORY`], [`AVERAGED`], [`SUMMARY`], then [`RUN_FIGURE`];
//! - a run that failed part-way: the failed system's CSV (the samples computed before the
//!   failure) and [`SUMMARY`] saying where it stopped;
//! - a comparison: [`PROPOSED`], [`BASELINE`], [`SUMMARY`], then [`COMPARISON_FIGURE`].

use std::path::Path;

use vocesc_core::compare::Comparison;
use vocesc_core::output;
use vocesc_core::simulate::{Run, RunFailure};

use crate::error::{Error, Result};
use crate::figures;
use crate::settle::{Settle, Slowest};

/// The closed loop's output samples.
pub const TRAJECTORY: &str = "trajectory.csv";
/// The averaged system's output samples.
pub const AVERAGED: &str = "averaged.csv";
/// Settings, metrics and solver statistics of a run or a comparison (or where a run failed).
pub const SUMMARY: &str = "summary.json";
/// The figure of a run.
pub const RUN_FIGURE: &str = "figure.png";
/// The proposed ESC's samples in a comparison.
pub const PROPOSED: &str = "proposed.csv";
/// The baseline controller's samples in a comparison.
pub const BASELINE: &str = "baseline.csv";
/// The figure of a comparison.
pub const COMPARISON_FIGURE: &str = "comparison.png";

/// What a completed run or comparison wrote into its folder.
#[derive(Debug)]
pub struct Written {
    /// The data files (CSV and JSON), by name, in the order written.
    pub data: Vec<&'static str>,
    /// The figure's file name, or why it could not be drawn. The data files are kept either
    /// way; each caller decides whether a missing figure is fatal.
    pub figure: Result<&'static str>,
}

impl Written {
    /// Every file written: the data files, then the figure if it was drawn.
    pub fn files(&self) -> Vec<&'static str> {
        let mut files = self.data.clone();
        files.extend(self.figure.as_ref().ok());
        files
    }
}

/// Create `dir` and its parents (nothing happens if it exists).
pub fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Write {
        path: dir.to_path_buf(),
        source,
    })
}

/// Write a completed run into `dir` (created if needed): both trajectories, the summary, then
/// the figure. A data file that cannot be written is an error; a figure that cannot be drawn is
/// reported in [`Written::figure`].
pub fn write_run(run: &Run, dir: &Path) -> Result<Written> {
    write_run_with(run, None, &crate::settle::judge(run), dir)
}

/// [`write_run`], with the lifted trajectory overlaid on the figure when given and the settling
/// verdict already judged ([`crate::settle::judge`], which may solve for a periodic orbit: once
/// a run is enough).
pub fn write_run_with(
    run: &Run,
    lifted: Option<&vocesc_core::integrate::Trajectory>,
    judged: &(Settle, Slowest),
    dir: &Path,
) -> Result<Written> {
    let data = write_run_data(run, judged, dir)?;
    let figure = figures::run_figure_with(run, lifted, &dir.join(RUN_FIGURE)).map(|()| RUN_FIGURE);
    Ok(Written { data, figure })
}

/// [`write_run`] without the figure: the trajectories and the summary (`simulate --no-figure`),
/// with the run's settling verdict.
/// Returns the names of the files written.
pub fn write_run_data(
    run: &Run,
    (verdict, slowest): &(Settle, Slowest),
    dir: &Path,
) -> Result<Vec<&'static str>> {
    create_dir(dir)?;
    let names = run.model.state_names();
    output::write_csv(&dir.join(TRAJECTORY), &names, &run.full.output)?;
    output::write_csv(&dir.join(AVERAGED), &names, &run.averaged.output)?;
    let mut summary = output::summary_json(run);
    summary["settles"] = crate::settle::json(verdict, slowest);
    output::write_json(&dir.join(SUMMARY), &summary)?;
    Ok(vec![TRAJECTORY, AVERAGED, SUMMARY])
}

/// Write what a failed run computed into `dir` (created if needed): the samples before the
/// failure, in the CSV of the system that failed, and a summary saying where it stopped.
/// Returns the names of the files written.
pub fn write_failure(failure: &RunFailure, dir: &Path) -> Result<Vec<&'static str>> {
    create_dir(dir)?;
    let csv = if failure.system == "closed loop" {
        TRAJECTORY
    } else {
        AVERAGED
    };
    let names = failure.model.state_names();
    output::write_csv(&dir.join(csv), &names, &failure.partial)?;
    let mut written = vec![csv];
    if let Some(full) = &failure.full_loop {
        output::write_csv(&dir.join(TRAJECTORY), &names, full)?;
        written.insert(0, TRAJECTORY);
    }
    output::write_json(&dir.join(SUMMARY), &output::failure_json(failure))?;
    written.push(SUMMARY);
    Ok(written)
}

/// Write a comparison into `dir` (created if needed): both controllers' samples, the summary,
/// then the figure, with the same error rules as [`write_run`].
pub fn write_comparison(c: &Comparison, dir: &Path) -> Result<Written> {
    create_dir(dir)?;
    for (file, r) in [(PROPOSED, &c.proposed), (BASELINE, &c.baseline)] {
        output::write_csv(&dir.join(file), &r.table.0, &r.table.1)?;
    }
    output::write_json(&dir.join(SUMMARY), &output::comparison_json(c))?;
    let figure = figures::comparison(c, &dir.join(COMPARISON_FIGURE)).map(|()| COMPARISON_FIGURE);
    Ok(Written {
        data: vec![PROPOSED, BASELINE, SUMMARY],
        figure,
    })
}

/// The files `names` in `dir` as the command line lists them: full paths, comma-separated.
pub fn listing(dir: &Path, names: &[&str]) -> String {
    names
        .iter()
        .map(|n| dir.join(n).display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

#[cfg(test)]
mod tests {
    use vocesc_core::integrate::{IntegrateError, Trajectory};
    use vocesc_core::{Model, RunFailure, RunOptions};

    /// A failure of the averaged system after the loop completed writes both trajectories.
    #[test]
    fn a_failure_of_the_averaged_system_writes_the_full_loop_too() {
        let model = Model::parse(
            include_str!("../tests/fixtures/mass_spring.toml"),
            "mass_spring.toml",
            "mass_spring",
        )
        .unwrap();
        let row = |t: &[f64]| Trajectory {
            dim: 3,
            t: t.to_vec(),
            x: t.iter().flat_map(|&t| [t, 0.0, 0.0]).collect(),
        };
        let mut failure = RunFailure {
            options: RunOptions::from_model(&model),
            model,
            system: "averaged system",
            error: IntegrateError::StepUnresolvable {
                h: 0.0,
                t_scale: 1.0,
            },
            partial: row(&[0.0, 0.5]),
            full_loop: Some(row(&[0.0, 0.5, 1.0])),
        };
        let dir = tempfile::tempdir().unwrap();
        let lines = |f: &str| {
            std::fs::read_to_string(dir.path().join(f))
                .unwrap()
                .lines()
                .count()
        };
        let written = super::write_failure(&failure, dir.path()).unwrap();
        assert_eq!(
            written,
            vec![super::TRAJECTORY, super::AVERAGED, super::SUMMARY]
        );
        assert_eq!((lines(super::TRAJECTORY), lines(super::AVERAGED)), (4, 3));
        let summary = std::fs::read_to_string(dir.path().join(super::SUMMARY)).unwrap();
        assert!(
            summary.contains("\"full_loop_completed\": true"),
            "{summary}"
        );
        failure.full_loop = None;
        let dir2 = tempfile::tempdir().unwrap();
        let written = super::write_failure(&failure, dir2.path()).unwrap();
        assert_eq!(written, vec![super::AVERAGED, super::SUMMARY]);
        assert!(!dir2.path().join(super::TRAJECTORY).exists());
    }
}
