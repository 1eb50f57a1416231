//! `vocesc reproduce`: run every scenario, evaluate the paper's claims on the measured numbers,
//! and write `REPORT.md`. Verdicts are computed, never written by hand: a claim that does not
//! hold says so.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use vocesc_core::baseline::Variant;
use vocesc_core::compare::{compare, Comparison};
use vocesc_core::error::{Error, Result};
use vocesc_core::model::Model;
use vocesc_core::output;
use vocesc_core::simulate::{simulate, Run, RunOptions};

/// "Far lower" ripple, as a factor: the claim holds when the baseline's ripple is at least this
/// many times the proposed ESC's.
pub const FAR_LOWER_RIPPLE: f64 = 5.0;

/// "Average control near 0": the period-mean control force on z stays below this fraction of g.
pub const NEAR_ZERO_CONTROL: f64 = 0.05;

/// One evaluated claim.
#[derive(Clone, Debug)]
pub struct Claim {
    /// Where the paper makes it.
    pub source: &'static str,
    /// The claim.
    pub text: String,
    /// The numbers it was judged on.
    pub measured: String,
    /// The rule applied.
    pub criterion: String,
    /// `Some(true)` holds, `Some(false)` does not, `None` could not be evaluated (and why is in
    /// `measured`).
    pub holds: Option<bool>,
}

impl Claim {
    /// "holds", "does not hold" or "not evaluated".
    pub fn verdict(&self) -> &'static str {
        match self.holds {
            Some(true) => "holds",
            Some(false) => "does not hold",
            None => "not evaluated",
        }
    }
}

/// Result of one scenario.
pub struct Scenario {
    /// File stem.
    pub stem: String,
    /// The model (if it loaded).
    pub model: Option<Model>,
    /// The simulate run, or why it failed.
    pub run: std::result::Result<Run, String>,
    /// Comparisons by variant (paper first), for models with a baseline.
    pub comparisons: Vec<(Variant, std::result::Result<Comparison, String>)>,
}

/// The whole reproduction.
pub struct Report {
    /// Scenarios in file-name order.
    pub scenarios: Vec<Scenario>,
    /// Evaluated claims.
    pub claims: Vec<Claim>,
    /// Wall time of all runs (s).
    pub seconds: f64,
}

enum Job {
    Simulate(usize),
    Compare(usize, Variant),
}

enum JobResult {
    Simulate(usize, Box<std::result::Result<Run, String>>),
    Compare(usize, Variant, Box<std::result::Result<Comparison, String>>),
}

/// Run every `*.toml` in `models_dir`, writing per-scenario outputs under `out`, and evaluate the
/// claims. `progress(done, total, what)` is called as jobs finish.
pub fn reproduce(
    models_dir: &Path,
    out: &Path,
    progress: &(dyn Fn(usize, usize, &str) + Sync),
) -> Result<Report> {
    let start = Instant::now();
    let mut files: Vec<PathBuf> = std::fs::read_dir(models_dir)
        .map_err(|source| Error::Read {
            path: models_dir.display().to_string(),
            source,
        })?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::Read {
            path: models_dir.display().to_string(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no model files (*.toml) in this folder",
            ),
        });
    }
    let mut scenarios: Vec<Scenario> = files
        .iter()
        .map(|f| {
            let stem = f
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let model = Model::load(f);
            let run = match &model {
                Ok(_) => Err("not run".to_string()),
                Err(e) => Err(e.to_string()),
            };
            Scenario {
                stem,
                model: model.ok(),
                run,
                comparisons: Vec::new(),
            }
        })
        .collect();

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
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results = Mutex::new(Vec::new());
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::SeqCst);
                let Some(job) = jobs.get(k) else { break };
                let (result, what) = run_job(job, &scenarios, out);
                results.lock().map(|mut r| r.push(result)).ok();
                let d = done.fetch_add(1, Ordering::SeqCst) + 1;
                progress(d, jobs.len(), &what);
            });
        }
    });
    for r in results.into_inner().unwrap_or_default() {
        match r {
            JobResult::Simulate(i, run) => scenarios[i].run = *run,
            JobResult::Compare(i, v, c) => scenarios[i].comparisons.push((v, *c)),
        }
    }
    for s in &mut scenarios {
        s.comparisons.sort_by_key(|(v, _)| *v != Variant::Paper);
    }
    let claims = evaluate(&scenarios);
    Ok(Report {
        scenarios,
        claims,
        seconds: start.elapsed().as_secs_f64(),
    })
}

fn run_job(job: &Job, scenarios: &[Scenario], out: &Path) -> (JobResult, String) {
    match *job {
        Job::Simulate(i) => {
            let s = &scenarios[i];
            let Some(model) = &s.model else {
                return (
                    JobResult::Simulate(i, Box::new(Err("model did not load".into()))),
                    s.stem.clone(),
                );
            };
            let dir = out.join(&s.stem);
            let result = simulate(model, &RunOptions::from_model(model))
                .map_err(|f| f.to_string())
                .and_then(|run| {
                    write_run(&run, &dir).map_err(|e| e.to_string())?;
                    Ok(run)
                });
            (
                JobResult::Simulate(i, Box::new(result)),
                format!("{} simulated", s.stem),
            )
        }
        Job::Compare(i, variant) => {
            let s = &scenarios[i];
            let mut model = s
                .model
                .clone()
                .expect("compare jobs exist only for loaded models");
            model.baseline = model.baseline.map(|b| b.with_variant(variant));
            let dir = out.join(&s.stem).join(variant.name());
            let result = compare(&model, &RunOptions::from_model(&model))
                .map_err(|e| e.to_string())
                .and_then(|c| {
                    write_comparison(&c, &dir).map_err(|e| e.to_string())?;
                    Ok(c)
                });
            (
                JobResult::Compare(i, variant, Box::new(result)),
                format!("{} compared ({} variant)", s.stem, variant.name()),
            )
        }
    }
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|source| Error::Write {
        path: dir.display().to_string(),
        source,
    })
}

/// The files `vocesc simulate` writes, plus `figure.png`.
pub fn write_run(run: &Run, dir: &Path) -> Result<()> {
    create_dir(dir)?;
    let names = run.model.state_names();
    output::write_csv(&dir.join("trajectory.csv"), &names, &run.full.output)?;
    output::write_csv(&dir.join("averaged.csv"), &names, &run.averaged.output)?;
    output::write_json(&dir.join("summary.json"), &output::summary_json(run))?;
    crate::figures::run_figure(run, &dir.join("figure.png"))
}

/// The files `vocesc compare` writes.
pub fn write_comparison(c: &Comparison, dir: &Path) -> Result<()> {
    create_dir(dir)?;
    output::write_csv(
        &dir.join("proposed.csv"),
        &c.proposed.table.0,
        &c.proposed.table.1,
    )?;
    output::write_csv(
        &dir.join("baseline.csv"),
        &c.baseline.table.0,
        &c.baseline.table.1,
    )?;
    output::write_json(&dir.join("summary.json"), &output::comparison_json(c))?;
    crate::figures::comparison(c, &dir.join("comparison.png"))
}

// ---------------------------------------------------------------------------------------------
// Claims.

fn find<'a>(scenarios: &'a [Scenario], stem: &str) -> Option<&'a Scenario> {
    scenarios.iter().find(|s| s.stem == stem)
}

fn run_of<'a>(scenarios: &'a [Scenario], stem: &str) -> std::result::Result<&'a Run, String> {
    match find(scenarios, stem) {
        None => Err(format!("models/{stem}.toml is missing")),
        Some(s) => s.run.as_ref().map_err(|e| format!("{stem}: {e}")),
    }
}

fn not_evaluated(source: &'static str, text: String, criterion: String, why: String) -> Claim {
    Claim {
        source,
        text,
        measured: why,
        criterion,
        holds: None,
    }
}

fn settle_claim(scenarios: &[Scenario], stem: &str, source: &'static str, text: &str) -> Claim {
    let criterion =
        "the period-mean of q enters and stays in the 5% band around q* before t_end".to_string();
    match run_of(scenarios, stem) {
        Err(why) => not_evaluated(source, text.into(), criterion, why),
        Ok(run) => {
            let m = &run.metrics;
            let q: Vec<String> = m.final_mean_q.iter().map(|v| format!("{v:.4}")).collect();
            Claim {
                source,
                text: text.into(),
                measured: format!(
                    "{stem}: period-mean of ({}) at t = {} s is ({}); settling time {} (band ±{:.3})",
                    run.model.coordinates.join(", "),
                    run.options.t_end,
                    q.join(", "),
                    output::opt_time(m.settling_time),
                    m.settling_band.unwrap_or(f64::NAN)
                ),
                criterion,
                holds: Some(m.settling_time.is_some()),
            }
        }
    }
}

/// û* predicted by the averaged system's equilibrium: C·û* = −⟨f(q*, A sin θ)⟩ (n = 1).
fn predicted_u_hat(run: &Run) -> Option<f64> {
    let model = &run.model;
    if model.n() != 1 {
        return None;
    }
    let q = model.minimizer[0]?;
    let mut avg =
        vocesc_core::average::QuadratureAverage::new(model, run.options.average_nodes).ok()?;
    let mut f = [0.0];
    avg.mean_f(&[q], &[0.0], &mut f);
    Some(-f[0] / model.gains.c[0].value)
}

fn sign_claim(
    scenarios: &[Scenario],
    stem: &str,
    source: &'static str,
    text: &str,
    positive: bool,
) -> Claim {
    let criterion = format!(
        "final period-mean of û is {} 0",
        if positive { ">" } else { "<" }
    );
    match run_of(scenarios, stem) {
        Err(why) => not_evaluated(source, text.into(), criterion, why),
        Ok(run) => {
            let u = run.metrics.final_mean_u_hat;
            let predicted = predicted_u_hat(run)
                .map(|p| format!(" (averaged equilibrium −f(q*, 0)/c1 = {p:.4})"))
                .unwrap_or_default();
            Claim {
                source,
                text: text.into(),
                measured: format!(
                    "{stem}: û = {u:.4} at t = {} s{predicted}",
                    run.options.t_end
                ),
                criterion,
                holds: Some(if positive { u > 0.0 } else { u < 0.0 }),
            }
        }
    }
}

/// The comparison used for a claim: the paper-text variant unless it failed, then the authors'.
fn comparison_of<'a>(
    scenarios: &'a [Scenario],
    stem: &str,
) -> std::result::Result<(&'a Comparison, String), String> {
    let s = find(scenarios, stem).ok_or_else(|| format!("models/{stem}.toml is missing"))?;
    let mut notes = Vec::new();
    for (variant, c) in &s.comparisons {
        match c {
            Ok(c) if c.baseline.failure.is_none() => {
                let note = if notes.is_empty() {
                    format!("{} variant", variant.name())
                } else {
                    format!(
                        "{}; evaluated on the {} variant",
                        notes.join("; "),
                        variant.name()
                    )
                };
                return Ok((c, note));
            }
            Ok(c) => notes.push(format!(
                "the {} variant {}",
                variant.name(),
                c.baseline.failure.as_deref().unwrap_or("failed")
            )),
            Err(e) => notes.push(format!("the {} variant failed: {e}", variant.name())),
        }
    }
    Err(format!("{stem}: {}", notes.join("; ")))
}

fn faster_claim(scenarios: &[Scenario], stem: &str, text: &str) -> Claim {
    let criterion =
        "proposed ESC's settling time < baseline's (a baseline that never settles counts as slower)"
            .to_string();
    match comparison_of(scenarios, stem) {
        Err(why) => not_evaluated("III.C", text.into(), criterion, why),
        Ok((c, note)) => {
            let (p, b) = (
                c.proposed.metrics.settling_time,
                c.baseline.metrics.settling_time,
            );
            let holds = match (p, b) {
                (Some(p), Some(b)) => p < b,
                (Some(_), None) => true,
                (None, _) => false,
            };
            Claim {
                source: "III.C",
                text: text.into(),
                measured: format!(
                    "{stem} ({note}): settling proposed {}, {} {}; final period-mean error {:.3e} vs {:.3e}",
                    output::opt_time(p),
                    c.baseline.short,
                    output::opt_time(b),
                    c.proposed.metrics.final_error.unwrap_or(f64::NAN),
                    c.baseline.metrics.final_error.unwrap_or(f64::NAN)
                ),
                criterion,
                holds: Some(holds),
            }
        }
    }
}

fn ripple_claim(scenarios: &[Scenario], stem: &str, text: &str, near_equilibrium: bool) -> Claim {
    let window = if near_equilibrium {
        "the last 10 dither periods"
    } else {
        "the second half of the run"
    };
    let criterion = format!(
        "baseline's peak-to-peak of q over {window} ≥ {FAR_LOWER_RIPPLE}× the proposed ESC's"
    );
    match comparison_of(scenarios, stem) {
        Err(why) => not_evaluated("III.C", text.into(), criterion, why),
        Ok((c, note)) => {
            let pick = |m: &vocesc_core::metrics::ControllerMetrics| {
                let v = if near_equilibrium {
                    &m.ripple_last_10_periods
                } else {
                    &m.ripple_second_half
                };
                v.first().copied().unwrap_or(f64::NAN)
            };
            let (p, b) = (pick(&c.proposed.metrics), pick(&c.baseline.metrics));
            Claim {
                source: "III.C",
                text: text.into(),
                measured: format!(
                    "{stem} ({note}): ripple over {window}: proposed {p:.3e}, {} {b:.3e} (ratio {:.1})",
                    c.baseline.short,
                    b / p
                ),
                criterion,
                holds: Some(b >= FAR_LOWER_RIPPLE * p),
            }
        }
    }
}

fn hover_control_claim(scenarios: &[Scenario], stem: &str) -> Claim {
    let text = format!("{stem}: average control near 0 after reaching z = 1");
    let criterion = format!(
        "|c1·û| (period-mean force on z at t_end) ≤ {NEAR_ZERO_CONTROL}·g, the weight per unit mass"
    );
    match run_of(scenarios, stem) {
        Err(why) => not_evaluated("III.D", text, criterion, why),
        Ok(run) => {
            let g = run.model.parameter("g").unwrap_or(9.81);
            let u = run.metrics.final_mean_u_hat;
            let force = run.model.gains.c[0].value * u;
            Claim {
                source: "III.D",
                text,
                measured: format!(
                    "û = {u:.4}, force on z c1·û = {force:.4} ({:.1}% of g = {g}); z period-mean {:.4}",
                    100.0 * force.abs() / g,
                    run.metrics.final_mean_q[0]
                ),
                criterion,
                holds: Some(force.abs() <= NEAR_ZERO_CONTROL * g),
            }
        }
    }
}

fn evaluate(s: &[Scenario]) -> Vec<Claim> {
    vec![
        settle_claim(s, "mass_spring", "III.A", "mass-spring: x → 1"),
        sign_claim(
            s,
            "mass_spring",
            "III.A",
            "mass-spring: û* > 0 (stabilizing drift)",
            true,
        ),
        settle_claim(s, "inverted_pendulum", "III.B", "inverted pendulum: θ → 2"),
        sign_claim(
            s,
            "inverted_pendulum",
            "III.B",
            "inverted pendulum: û* < 0 (destabilizing drift)",
            false,
        ),
        settle_claim(
            s,
            "inverted_pendulum_cubic",
            "III.C",
            "inverted pendulum with cubic damping: θ → 2",
        ),
        settle_claim(
            s,
            "compare_mass_spring_cubic",
            "III.C",
            "mass-spring with cubic damping: x → 1",
        ),
        faster_claim(
            s,
            "compare_mass_spring",
            "proposed ESC settles faster than GE2021 (linear damping)",
        ),
        faster_claim(
            s,
            "compare_mass_spring_cubic",
            "proposed ESC settles faster than GE2021 (cubic damping)",
        ),
        ripple_claim(
            s,
            "compare_pendulum",
            "proposed ESC has far lower ripple than Suttner 2022, overall",
            false,
        ),
        ripple_claim(
            s,
            "compare_pendulum",
            "proposed ESC has far lower ripple than Suttner 2022, near the equilibrium",
            true,
        ),
        settle_claim(
            s,
            "flapper",
            "III.D",
            "flapper (paper text): seeks z = 1 and then hovers",
        ),
        hover_control_claim(s, "flapper"),
        settle_claim(
            s,
            "flapper_authors",
            "III.D",
            "flapper (authors' model): seeks z = 1 and then hovers",
        ),
        hover_control_claim(s, "flapper_authors"),
    ]
}

// ---------------------------------------------------------------------------------------------
// REPORT.md.

/// Text safe inside a Markdown table cell.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// Render the report as Markdown (figure paths relative to the report).
pub fn markdown(report: &Report) -> String {
    let mut md = String::new();
    let holds = report
        .claims
        .iter()
        .filter(|c| c.holds == Some(true))
        .count();
    let _ = writeln!(md, "# vocesc reproduction report\n");
    let _ = writeln!(
        md,
        "Elgohary & Eisa, *Extremum Seeking for Controlled Vibrational Stabilization of \
         Mechanical Systems* (IEEE CSL 2025). Generated by `vocesc reproduce`: {} scenarios \
         in {:.1} s wall time. Every verdict below is computed from the runs; {holds} of {} \
         claims hold.\n",
        report.scenarios.len(),
        report.seconds,
        report.claims.len()
    );
    let _ = writeln!(md, "## Claims\n");
    let _ = writeln!(md, "| # | paper | claim | measured | criterion | verdict |");
    let _ = writeln!(md, "|---|---|---|---|---|---|");
    for (i, c) in report.claims.iter().enumerate() {
        let verdict = match c.holds {
            Some(true) => "**holds**".to_string(),
            Some(false) => "**does not hold**".to_string(),
            None => "not evaluated".to_string(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {verdict} |",
            i + 1,
            c.source,
            cell(&c.text),
            cell(&c.measured),
            cell(&c.criterion)
        );
    }
    let _ = writeln!(md, "\n## Scenarios\n");
    for s in &report.scenarios {
        let _ = writeln!(md, "### {}\n", s.stem);
        if let Some(m) = &s.model {
            if !m.description.is_empty() {
                let _ = writeln!(md, "{}\n", m.description);
            }
        }
        match &s.run {
            Err(e) => {
                let _ = writeln!(md, "Run failed: {e}\n");
            }
            Ok(run) => {
                let m = &run.metrics;
                let _ = writeln!(md, "![{} figure]({}/figure.png)\n", s.stem, s.stem);
                let _ = writeln!(md, "| metric | value |\n|---|---|");
                for (i, q) in run.model.coordinates.iter().enumerate() {
                    let _ = writeln!(
                        md,
                        "| period-mean of {q} at t_end (full loop / averaged) | {:.5} / {:.5} |",
                        m.final_mean_q[i], m.final_q_averaged[i]
                    );
                    let _ = writeln!(md, "| ripple of {q}, last period | {:.3e} |", m.ripple[i]);
                }
                let _ = writeln!(
                    md,
                    "| settling time | {} |",
                    output::opt_time(m.settling_time)
                );
                let _ = writeln!(md, "| final period-mean of û | {:.5} |", m.final_mean_u_hat);
                let _ = writeln!(md, "| ∫‖u‖² dt | {:.4e} |", m.control_effort);
                let _ = writeln!(
                    md,
                    "| max ‖q − q̄‖ (full vs averaged) | {:.3e} |",
                    m.max_deviation
                );
                let _ = writeln!(
                    md,
                    "| Lyapunov rate along the average: max / min / share ≤ 0 | {:.3e} / {:.3e} / {:.1}% |\n",
                    m.lyapunov.max,
                    m.lyapunov.min,
                    100.0 * m.lyapunov.fraction_nonpositive
                );
            }
        }
        for (variant, c) in &s.comparisons {
            match c {
                Err(e) => {
                    let _ = writeln!(md, "Comparison ({} variant) failed: {e}\n", variant.name());
                }
                Ok(c) => {
                    let _ = writeln!(
                        md,
                        "Comparison with {} ({} variant):\n\n![comparison]({}/{}/comparison.png)\n\n```\n{}```\n",
                        c.spec.name(),
                        variant.name(),
                        s.stem,
                        variant.name(),
                        output::comparison_table(c)
                    );
                }
            }
        }
    }
    md
}
