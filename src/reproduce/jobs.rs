//! The worker pool of `vocesc reproduce`: every loaded model is simulated, and models with a
//! baseline are also compared under both baseline variants. Jobs run on a few threads and each
//! writes its own folder, so no two jobs touch the same file.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use vocesc_core::baseline::Variant;
use vocesc_core::compare::{compare, Comparison};
use vocesc_core::simulate::{simulate, Run, RunOptions};

use super::Scenario;
use crate::files;

/// Progress callback: `progress(done, total, what)` after each finished job, `what` saying which
/// one. Called from the worker threads, hence `Sync`.
pub type Progress<'a> = dyn Fn(usize, usize, &str) + Sync + 'a;

/// At most this many worker threads: more would only contend for memory bandwidth.
const MAX_WORKERS: usize = 4;

enum Job {
    Simulate(usize),
    Compare(usize, Variant),
}

enum JobResult {
    Simulate(usize, Box<Result<Run, String>>),
    Compare(usize, Variant, Box<Result<Comparison, String>>),
}

/// Run every scenario's jobs, writing their files under `out`, and store the results in the
/// scenarios (comparisons ordered paper variant first).
pub(super) fn run_all(scenarios: &mut [Scenario], out: &Path, progress: &Progress<'_>) {
    let jobs = plan(scenarios);
    let results = run_pool(&jobs, scenarios, out, progress);
    for r in results {
        match r {
            JobResult::Simulate(i, run) => scenarios[i].run = *run,
            JobResult::Compare(i, v, c) => scenarios[i].comparisons.push((v, *c)),
        }
    }
    // Jobs finish in any order; the report lists the paper's variant first.
    for s in scenarios {
        s.comparisons.sort_by_key(|(v, _)| *v != Variant::Paper);
    }
}

/// One simulation per loaded model, plus one comparison per variant for models with a baseline.
fn plan(scenarios: &[Scenario]) -> Vec<Job> {
    let mut jobs = Vec::new();
    for (i, s) in scenarios.iter().enumerate() {
        if let Some(m) = &s.model {
            jobs.push(Job::Simulate(i));
            if m.baseline.is_some() {
                jobs.push(Job::Compare(i, Variant::Paper));
                jobs.push(Job::Compare(i, Variant::Authors));
            }
        }
    }
    jobs
}

/// Run `jobs` on a few threads, each taking the next job until none is left; results come back
/// in the order they finished.
fn run_pool(
    jobs: &[Job],
    scenarios: &[Scenario],
    out: &Path,
    progress: &Progress<'_>,
) -> Vec<JobResult> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get().min(MAX_WORKERS));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = jobs.get(k) else { break };
                let (result, what) = run_job(job, scenarios, out);
                results.lock().map(|mut r| r.push(result)).ok();
                let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                progress(d, jobs.len(), &what);
            });
        }
    });
    results.into_inner().unwrap_or_default()
}

/// Run one job; also returns what to show as progress.
fn run_job(job: &Job, scenarios: &[Scenario], out: &Path) -> (JobResult, String) {
    match *job {
        Job::Simulate(i) => {
            let s = &scenarios[i];
            let result = simulate_scenario(s, &out.join(&s.stem));
            (
                JobResult::Simulate(i, Box::new(result)),
                format!("{} simulated", s.stem),
            )
        }
        Job::Compare(i, variant) => {
            let s = &scenarios[i];
            let result = compare_scenario(s, variant, &out.join(&s.stem).join(variant.name()));
            (
                JobResult::Compare(i, variant, Box::new(result)),
                format!("{} compared ({} variant)", s.stem, variant.name()),
            )
        }
    }
}

/// Simulate a scenario's model and write the run into `dir`. Unlike `vocesc simulate`, a failed
/// run leaves no files, and a figure that cannot be drawn fails the scenario: the report links
/// every figure, so a missing one must show as a failure.
fn simulate_scenario(s: &Scenario, dir: &Path) -> Result<Run, String> {
    let Some(model) = &s.model else {
        return Err("model did not load".into());
    };
    let run = simulate(model, &RunOptions::from_model(model)).map_err(|f| f.to_string())?;
    files::write_run(&run, dir)
        .and_then(|w| w.figure)
        .map_err(|e| e.to_string())?;
    Ok(run)
}

/// Compare a scenario's model with its baseline in `variant` and write the comparison into
/// `dir`; as for a run, a figure that cannot be drawn fails the comparison.
fn compare_scenario(s: &Scenario, variant: Variant, dir: &Path) -> Result<Comparison, String> {
    let mut model = s
        .model
        .clone()
        .expect("compare jobs exist only for loaded models");
    model.baseline = model.baseline.map(|b| b.with_variant(variant));
    let c = compare(&model, &RunOptions::from_model(&model)).map_err(|e| e.to_string())?;
    files::write_comparison(&c, dir)
        .and_then(|w| w.figure)
        .map_err(|e| e.to_string())?;
    Ok(c)
}
