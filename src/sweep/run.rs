//! Running a sweep into a folder: check or write its definition, keep the rows already there,
//! run the missing cases of the shard on a rayon pool, appending each row as it finishes, then
//! sort the table and draw the figure. A raised stop flag (Ctrl-C) starts no further case: the
//! running ones finish and are written, and the run returns as interrupted.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::case::Status;
use super::error::{Result, SweepError};
use super::table::{self, Writer};
use super::{definition, figure, Sweep, DEFINITION, FIGURE, TABLE};

/// What a sweep run did.
#[derive(Debug)]
pub struct Report {
    /// Cases of this shard (or of the whole sweep).
    pub total: usize,
    /// Cases found finished in `sweep.csv` and not run again.
    pub already_done: usize,
    /// Cases run now.
    pub ran: usize,
    /// Cases finished in `sweep.csv` now (those found and those run).
    pub done: usize,
    /// Whether the stop flag ended the run before every case was run.
    pub interrupted: bool,
    /// Finished cases by status (those found and those run).
    pub statuses: BTreeMap<Status, usize>,
    /// The figure, or why it was not drawn.
    pub figure: std::result::Result<(), String>,
}

/// Count the statuses of rows (status is the cell after the varied values).
pub fn count_statuses(rows: &[(usize, String)], vary: usize) -> BTreeMap<Status, usize> {
    let mut counts = BTreeMap::new();
    for (_, line) in rows {
        if let Some(s) = line.split(',').nth(1 + vary).and_then(Status::from_name) {
            *counts.entry(s).or_insert(0) += 1;
        }
    }
    counts
}

/// Run `sweep` into `out` with `jobs` threads (`None`: one per core). `progress(done, to_run)`
/// is called from the workers as cases finish (`to_run` excludes the cases already done).
pub fn run(
    sweep: &Sweep,
    out: &Path,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report> {
    run_until(sweep, out, jobs, progress, &AtomicBool::new(false))
}

/// [`run`], starting no case once `stop` is set (from a signal handler): the cases running then
/// finish and are written, the table is left unsorted for a resume, no figure is drawn, and the
/// report says `interrupted`.
pub fn run_until(
    sweep: &Sweep,
    out: &Path,
    jobs: Option<usize>,
    progress: &(dyn Fn(usize, usize) + Sync),
    stop: &AtomicBool,
) -> Result<Report> {
    std::fs::create_dir_all(out).map_err(SweepError::io("write", out))?;
    let def = definition::of(sweep);
    let def_path = out.join(DEFINITION);
    let csv = out.join(TABLE);
    if def_path.exists() {
        let found = definition::read(&def_path)?;
        if let Some(what) = definition::difference(&found, &def, false) {
            return Err(SweepError::DifferentSweep {
                path: def_path,
                what,
            });
        }
    } else if csv.exists() {
        return Err(SweepError::DifferentSweep {
            path: def_path,
            what: format!("{} is there without it", csv.display()),
        });
    } else {
        definition::write(&def_path, &def)?;
    }
    let header = table::header(sweep);
    let (existing, writer) = if csv.exists() {
        let e = table::read(&csv, &header, sweep)?;
        let w = Writer::resume(&csv, e.valid_len)?;
        (e.rows, w)
    } else {
        (Vec::new(), Writer::create(&csv, &header)?)
    };
    let done: std::collections::HashSet<usize> = existing.iter().map(|(c, _)| *c).collect();
    let mine: Vec<usize> = (0..sweep.cases()).filter(|&c| sweep.in_shard(c)).collect();
    let todo: Vec<usize> = mine.iter().copied().filter(|c| !done.contains(c)).collect();

    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| SweepError::Threads {
            jobs: jobs.unwrap_or(0),
            message: e.to_string(),
        })?;
    let writer = Mutex::new(writer);
    let rows = Mutex::new(existing);
    let finished = AtomicUsize::new(0);
    progress(0, todo.len());
    pool.install(|| {
        todo.par_iter().try_for_each(|&case| -> Result<()> {
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            let row = sweep.run_case(case);
            // A poisoned lock means another worker panicked while writing; its row is lost
            // but the file is whole up to it, so carry on.
            let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
            w.row(&row.line)?;
            drop(w);
            rows.lock()
                .unwrap_or_else(|p| p.into_inner())
                .push((case, row.line));
            let n = finished.fetch_add(1, Ordering::Relaxed) + 1;
            progress(n, todo.len());
            Ok(())
        })
    })?;
    let mut rows = rows.into_inner().unwrap_or_else(|p| p.into_inner());
    let ran = finished.into_inner();
    let interrupted = ran < todo.len();
    if rows.len() == mine.len() {
        table::write_sorted(&csv, &header, &mut rows)?;
    } else {
        rows.sort_by_key(|(c, _)| *c);
    }
    let figure = if interrupted {
        Err("the sweep was interrupted".to_string())
    } else {
        figure::draw(sweep, &header, &rows, &out.join(FIGURE)).map_err(|e| e.to_string())
    };
    Ok(Report {
        total: mine.len(),
        already_done: done.len(),
        ran,
        done: rows.len(),
        interrupted,
        statuses: count_statuses(&rows, sweep.vary.len()),
        figure,
    })
}
