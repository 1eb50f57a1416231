//! The command line of verify, as a clap argument group: the `verify` binary flattens
//! [`VerifyArgs`] into its parser, and the application can offer the same as `vocesc verify MODEL`.
//!
//! Several models (files, directories) run in parallel and end in one status. Exit status: 0
//! when every check of every model passes or fails exactly as its model file's `[verify]` table
//! declares; 1 when a check fails otherwise (a declared failure disappears, a sub-criterion's
//! verdict differs from `failing`, or a declared number leaves its tolerance; each is also printed
//! to stderr with its place in the model file); 2 for bad input (command line, model file,
//! `[verify]` table, unwritable report).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::Context as _;

use crate::lang::Limits;
use crate::report::ci::{self, ModelResult};
use crate::{report, verify_with_progress, Settings};

/// How `verify` writes its results on stdout.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// The report for people (default view, `--quiet`, `--verbose`), and a summary table for
    /// several models.
    Text,
    /// One JSON object per model, one per line: the `--json` report's schema, or
    /// `{"file", "status": "bad input", "error"}` for a model refused as bad input.
    Jsonl,
}

/// The options of `verify MODEL...`.
#[derive(clap::Args, Debug, Clone)]
pub struct VerifyArgs {
    /// The model files (TOML, see models/README.md); a directory stands for the `*.toml` files
    /// in it (not its subdirectories). Several are verified in parallel (`--jobs`).
    #[arg(required = true, value_name = "MODEL")]
    pub models: Vec<PathBuf>,
    /// Write the derivation (fields, brackets, averaged system) as a standalone LaTeX document
    /// to this file (one model only).
    #[arg(long, value_name = "FILE")]
    pub latex: Option<PathBuf>,
    /// Write the JSON report to this file (one model only; for several, `--format jsonl`).
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Write a JUnit XML report to this file: a testsuite per model, a testcase per check,
    /// failures naming the model file and the line of its `[verify.expect.<check>]` table.
    #[arg(long, value_name = "FILE")]
    pub junit: Option<PathBuf>,
    /// What stdout carries.
    #[arg(long, value_enum, default_value_t = Format::Text)]
    pub format: Format,
    /// Accept this run's results into each model file's `[verify.expect]` tables: the declared
    /// numbers' measured values and the pinned equations that differ, keeping comments and
    /// layout, and print the diff. Tolerances are kept, and a newly failing check or
    /// sub-criterion is reported, never declared on its own (exit 1 when anything is refused).
    #[arg(long)]
    pub update_expectations: bool,
    /// Models verified at once [default: one per core].
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..))]
    pub jobs: Option<u16>,
    /// Only derive (no numerical checks); exit 0 unless the input is bad.
    #[arg(long)]
    pub derive_only: bool,
    /// Highest bracket order tried before flagging a series that does not vanish.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u16).range(1..=32))]
    pub max_order: u16,
    /// E-graph time limit per simplification, milliseconds (a safety net; the node limit
    /// normally ends saturation first, so output does not depend on machine speed).
    #[arg(long, default_value_t = 100)]
    pub egg_ms: u64,
    /// E-graph node limit per simplification.
    #[arg(long, default_value_t = 3000)]
    pub egg_nodes: usize,
    /// Print only the result line.
    #[arg(long, short, conflicts_with = "verbose")]
    pub quiet: bool,
    /// Print the full report: every bracket with its e-graph statistics, every number and
    /// sub-criterion of every check, the sampled states and the declared expected failures
    /// (the default view shows the averaged system, one line per check and the verdict).
    #[arg(long, short)]
    pub verbose: bool,
}

impl VerifyArgs {
    /// The settings these options ask for.
    pub fn settings(&self) -> Settings {
        Settings {
            max_order: usize::from(self.max_order),
            limits: Limits::default()
                .with_time(Duration::from_millis(self.egg_ms))
                .with_nodes(self.egg_nodes),
            derive_only: self.derive_only,
        }
    }
}

/// The model files `paths` stand for: each file as given, each directory's `*.toml` files
/// (sorted).
pub fn expand(paths: &[PathBuf]) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for p in paths {
        if p.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(p)
                .map(|entries| {
                    entries
                        .filter_map(|e| e.ok().map(|e| e.path()))
                        .filter(|f| f.is_file() && f.extension().is_some_and(|e| e == "toml"))
                        .collect()
                })
                .unwrap_or_default();
            files.sort();
            if files.is_empty() {
                // Kept, so that verify names it as bad input rather than checking nothing.
                out.push(p.clone());
            }
            out.extend(files);
        } else {
            out.push(p.clone());
        }
    }
    out
}

/// Verify one model on a thread of its own with a large stack (derived expressions can be
/// deeper than parsed ones, and tree walks recurse), telling `progress` its stages.
fn verify_one(
    path: &Path,
    settings: &Settings,
    progress: &(dyn Fn(crate::Stage) + Sync),
) -> ModelResult {
    let file = path.display().to_string();
    let start = Instant::now();
    let result = std::thread::scope(|scope| {
        std::thread::Builder::new()
            .stack_size(256 << 20)
            .spawn_scoped(scope, || {
                verify_with_progress(path, settings, &|stage| progress(stage))
            })
            .map(|h| h.join())
    });
    let seconds = start.elapsed().as_secs_f64();
    match result {
        Ok(Ok(Ok(v))) => ModelResult::Done {
            file,
            verification: Box::new(v),
            seconds,
        },
        Ok(Ok(Err(e))) => ModelResult::Bad {
            file,
            message: format!("{:#}", anyhow::Error::new(e)),
            seconds,
        },
        Ok(Err(_)) => ModelResult::Bad {
            file,
            message: "internal error (panic); please report it".into(),
            seconds,
        },
        Err(e) => ModelResult::Bad {
            file,
            message: format!("cannot start: {e}"),
            seconds,
        },
    }
}

/// The exit status of a run: 2 when any input is bad, else 1 when any model is not as declared
/// (with `--derive-only`, when a pinned equation differs), else 0.
fn status(results: &[ModelResult], derive_only: bool) -> u8 {
    if results.iter().any(|m| matches!(m, ModelResult::Bad { .. })) {
        2
    } else if results.iter().all(|m| match m {
        // With --derive-only only the pinned equations are judged.
        ModelResult::Done { verification, .. } if derive_only => {
            verification.pins.iter().all(crate::pins::Pin::ok)
        }
        m => m.ok(),
    }) {
        0
    } else {
        1
    }
}

/// Verify every model, print, and write the reports; the exit status.
fn run_inner(args: VerifyArgs) -> anyhow::Result<u8> {
    let models = expand(&args.models);
    let several = models.len() > 1;
    if several && (args.json.is_some() || args.latex.is_some()) {
        anyhow::bail!(
            "--json and --latex write one model's report; for {} models use --format jsonl",
            models.len()
        );
    }
    let settings = args.settings();
    let jobs = args
        .jobs
        .map(usize::from)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(models.len())
        .max(1);
    // Progress on stderr while verify works (drawn only on a terminal, cleared before the
    // report): one model's stage and time, or how many of several are done.
    let quiet = args.quiet || args.format == Format::Jsonl;
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else if several {
        indicatif::ProgressBar::new(models.len() as u64)
    } else {
        indicatif::ProgressBar::new_spinner()
    };
    let template = if several {
        "{elapsed} verified {pos}/{len} models {msg}"
    } else {
        "{spinner} {elapsed} {msg}"
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    bar.enable_steady_tick(Duration::from_millis(200));
    let next = AtomicUsize::new(0);
    let slots: Mutex<Vec<Option<ModelResult>>> =
        Mutex::new((0..models.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(path) = models.get(i) else { break };
                let stage = |stage: crate::Stage| {
                    if !several {
                        bar.set_message(format!("{stage} …"));
                    }
                };
                let result = verify_one(path, &settings, &stage);
                if several {
                    bar.inc(1);
                }
                if let Ok(mut s) = slots.lock() {
                    s[i] = Some(result);
                }
            });
        }
    });
    bar.finish_and_clear();
    let results: Vec<ModelResult> = slots
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect();
    let style = report::short::Style::detect();
    for m in &results {
        match m {
            ModelResult::Bad { message, .. } => eprintln!("verify: {message}"),
            ModelResult::Done {
                verification: v, ..
            } => {
                match args.format {
                    Format::Jsonl => println!("{}", serde_json::to_string(&report::json(v))?),
                    Format::Text if args.quiet => {
                        println!("{}: {}", v.model.file, report::result_line(v))
                    }
                    // Several models: the table below, unless each report is asked for.
                    Format::Text if several && !args.verbose => {}
                    Format::Text if args.verbose && !several => print!("{}", report::text(v)),
                    Format::Text if args.verbose => {
                        print!("{}", report::short::summary(v, style))
                    }
                    Format::Text => print!("{}", report::short::summary(v, style)),
                }
                for p in v.pins.iter().filter_map(|p| p.failure()) {
                    eprintln!("verify: {p}");
                }
                // What differs from a declared expected failure, located in the model file,
                // also on stderr (so it shows with --quiet).
                for (r, o) in &v.results {
                    if let Some(d) = o.description() {
                        for part in d.split("; ") {
                            eprintln!("verify: {}: {}: {part}", v.model.file, r.id);
                        }
                    }
                }
            }
        }
        if let (Format::Jsonl, ModelResult::Bad { file, message, .. }) = (args.format, m) {
            println!(
                "{}",
                serde_json::json!({"file": file, "status": "bad input", "error": message})
            );
        }
    }
    if several && args.format == Format::Text && !args.quiet {
        print!("{}", ci::table(&results));
    }
    if std::env::var("GITHUB_ACTIONS").is_ok_and(|v| v == "true") {
        for line in ci::github_annotations(&results) {
            eprintln!("{line}");
        }
    }
    if let Some(path) = &args.junit {
        std::fs::write(path, ci::junit(&results))
            .with_context(|| format!("cannot write the JUnit report to {}", path.display()))?;
    }
    if let [ModelResult::Done {
        verification: v, ..
    }] = results.as_slice()
    {
        if let Some(path) = &args.latex {
            std::fs::write(path, report::latex::document(v)).with_context(|| {
                format!("cannot write the LaTeX document to {}", path.display())
            })?;
        }
        if let Some(path) = &args.json {
            let body = serde_json::to_string_pretty(&report::json(v))?;
            std::fs::write(path, body + "\n")
                .with_context(|| format!("cannot write the JSON report to {}", path.display()))?;
        }
    }
    if args.update_expectations {
        return Ok(update_files(&results));
    }
    Ok(status(&results, args.derive_only))
}

/// Rewrite each verified model file with its run's results accepted, print the diff and what
/// was refused; the exit status (2 bad input, 1 something refused, 0 otherwise).
fn update_files(results: &[ModelResult]) -> u8 {
    let mut code = 0u8;
    for m in results {
        let ModelResult::Done {
            file,
            verification: v,
            ..
        } = m
        else {
            code = 2;
            continue;
        };
        let old = match std::fs::read_to_string(file) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("verify: cannot read {file}: {e}");
                code = 2;
                continue;
            }
        };
        let u = match crate::update::update(&old, v) {
            Ok(u) => u,
            Err(e) => {
                eprintln!("verify: {file}: cannot edit it: {e}");
                code = 2;
                continue;
            }
        };
        for r in &u.refused {
            eprintln!("verify: {file}: not updated: {r}");
        }
        if !u.refused.is_empty() && code == 0 {
            code = 1;
        }
        if u.text == old {
            println!("{file}: expectations unchanged");
            continue;
        }
        if let Err(e) = std::fs::write(file, &u.text) {
            eprintln!("verify: cannot write {file}: {e}");
            code = 2;
            continue;
        }
        println!("{file}: updated {} value(s)", u.changed.len());
        print!("{}", crate::update::diff(file, &old, &u.text));
    }
    code
}

/// Run verify with these options, printing the report to stdout and problems to stderr.
/// Exit status 0: every check passes or fails as declared; 1: a check failed; 2: bad input.
pub fn run(args: VerifyArgs) -> ExitCode {
    match std::panic::catch_unwind(move || run_inner(args)) {
        Ok(Ok(code)) => ExitCode::from(code),
        Ok(Err(e)) => {
            eprintln!("verify: {e:#}");
            ExitCode::from(2)
        }
        Err(_) => {
            eprintln!("verify: internal error (panic); please report it");
            ExitCode::from(2)
        }
    }
}
