//! `vocesc sweep MODEL --vary NAME=RANGE ... [--out DIR] [--jobs N] [--shard I/N]` and
//! `vocesc sweep --merge DIR... --out DIR`.

use std::path::PathBuf;

use anyhow::{bail, Result};

use crate::integrator::{self, IntegratorArg};
use crate::sweep::{self, merge, Shard, Sweep};

/// Options of `vocesc sweep`.
#[derive(clap::Args)]
#[command(
    long_about = "Run the closed loop and its averaged system (as `vocesc simulate` does) for every \
combination of the varied values, on all cores. Each finished case is appended to DIR/sweep.csv at \
once: rerun the same command after an interruption (Ctrl-C, a kill) and only the missing cases run. \
Ctrl-C lets the running cases finish, prints how many are done and the command that resumes, and \
exits with status 130 (a second Ctrl-C stops at once). \
DIR/sweep.json holds the sweep's definition; a rerun with other arguments into the same folder is \
refused. DIR/sweep.png shows a heatmap per metric over the first two varied names (lines for one), \
with the model file's own point marked.\n\n\
Names (as the model file names them): k, omega, c[i], a[i] (i from 1; plain c, a for one \
coordinate), any [parameters] entry by its name, initial.q[i], initial.q_dot[i], initial.u_hat. \
A prefix esc., parameters. or initial. may be written, and must be where a bare name is ambiguous.\n\n\
Ranges: lo:hi:lin:n or lo:hi:log:n (n values, both ends included; log needs lo and hi of one sign), \
or a list a,b,c. The first --vary varies slowest.\n\n\
A case that diverges, stalls or is refused by the model file's checks is a row with its status \
(ok, diverged, step_size_underflow, too_many_steps, rejected, panicked), the time it stopped and \
a message; the sweep goes on.\n\n\
Every case runs with the model file's [simulation] integrator and tolerances unless --integrator, \
--steps-per-period, --rtol or --atol override them, as they override `vocesc simulate`'s: a row \
is, bit for bit, the `vocesc simulate` run of its case's model file with the same flags.",
    after_help = "Examples:\n  vocesc sweep models/mass_spring.toml --vary k=1:100:log:16 --vary omega=25:400:log:16\n  \
vocesc sweep models/flapper.toml --vary 'c[1]=0.5,1,2' --vary omega=50:200:lin:4 --t-end 2\n  \
vocesc sweep models/mass_spring.toml --vary k=2:10:log:40 --vary a=0.2:0.4:lin:25 --integrator dop853 --rtol 1e-11 --atol 1e-13\n  \
vocesc sweep models/mass_spring.toml --vary k=1:100:log:16 --shard 2/4 --out s2   # one of 4 jobs\n  \
vocesc sweep --merge s1 s2 s3 s4 --out whole"
)]
pub struct SweepArgs {
    /// Model file (TOML), e.g. models/mass_spring.toml.
    #[arg(required_unless_present = "merge")]
    pub model: Option<PathBuf>,
    /// A name and its values, NAME=lo:hi:lin|log:n or NAME=a,b,c; repeat for more names.
    #[arg(long, value_name = "NAME=RANGE")]
    pub vary: Vec<String>,
    /// End time in seconds of every case [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    pub t_end: Option<f64>,
    /// Integrator of every case's closed loop, as `vocesc simulate --integrator` [default: the
    /// model file's simulation.integrator].
    #[arg(long, value_enum)]
    pub integrator: Option<IntegratorArg>,
    /// RK4 steps per dither period [default: the model file's, else the smallest with
    /// h ≤ 1e-4 s].
    #[arg(long, value_name = "N")]
    pub steps_per_period: Option<u64>,
    /// Relative tolerance of dp5/dop853 [default: the model file's, else 1e-8].
    #[arg(long)]
    pub rtol: Option<f64>,
    /// Absolute tolerance of dp5/dop853 [default: the model file's, else 1e-10].
    #[arg(long)]
    pub atol: Option<f64>,
    /// Output directory [default: results/(model file stem)/sweep].
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Worker threads [default: one per core].
    #[arg(long, value_name = "N")]
    pub jobs: Option<usize>,
    /// Run only shard I of N (1-based; the cases whose index is I−1 modulo N), e.g. for a job
    /// array; join the shards' folders with --merge.
    #[arg(long, value_name = "I/N")]
    pub shard: Option<String>,
    /// Join the sweep.csv of these shard folders into --out (checks they are shards of one
    /// sweep, with no case missing or twice).
    #[arg(long, value_name = "DIR", num_args = 1.., conflicts_with_all = ["model", "vary", "t_end", "integrator", "steps_per_period", "rtol", "atol", "jobs", "shard"])]
    pub merge: Vec<PathBuf>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Ctrl-C during a sweep: the first stops starting cases (the running ones finish and are
/// written), the second ends the process at once, between two rows.
mod interrupt {
    use std::sync::atomic::{AtomicBool, Ordering};

    /// Exit status of an interrupted sweep (128 + SIGINT, as shells report it).
    pub const EXIT_INTERRUPTED: i32 = 130;

    static STOP: AtomicBool = AtomicBool::new(false);

    /// Install the handler (once per process) and return the flag it raises.
    pub fn install() -> &'static AtomicBool {
        // ctrlc runs this on its own thread, not in the signal handler, so printing and locking
        // are safe. It fails only if this process installed a handler before (one is allowed);
        // the sweep then runs without this one.
        let _ = ctrlc::set_handler(|| {
            if STOP.swap(true, Ordering::SeqCst) {
                // Not in the middle of a row; rows cut off otherwise are dropped on resume.
                let _writing = crate::sweep::table::ROW_WRITE
                    .lock()
                    .unwrap_or_else(|p| p.into_inner());
                eprintln!("\ninterrupted again: stopped; rerun the same command to resume");
                std::process::exit(EXIT_INTERRUPTED);
            }
            eprintln!("\ninterrupted: finishing the running cases (Ctrl-C again to stop now)");
        });
        &STOP
    }

    /// This process's command line, each argument quoted for a POSIX shell where it needs it.
    pub fn command_line() -> String {
        std::env::args_os()
            .map(|a| quote(&a.to_string_lossy()))
            .collect::<Vec<_>>()
            .join(" ")
    }

    fn quote(arg: &str) -> String {
        let plain = |c: char| c.is_ascii_alphanumeric() || "_-+=/.,:@%".contains(c);
        if !arg.is_empty() && arg.chars().all(plain) {
            arg.to_string()
        } else {
            format!("'{}'", arg.replace('\'', "'\\''"))
        }
    }

    #[cfg(test)]
    mod tests {
        #[test]
        fn arguments_are_quoted_for_a_shell_where_needed() {
            assert_eq!(super::quote("k=1:100:log:16"), "k=1:100:log:16");
            assert_eq!(super::quote("c[1]=0.5,1"), "'c[1]=0.5,1'");
            assert_eq!(super::quote("it's"), "'it'\\''s'");
            assert_eq!(super::quote(""), "''");
        }
    }
}

fn statuses(counts: &std::collections::BTreeMap<sweep::case::Status, usize>) -> String {
    counts
        .iter()
        .map(|(s, n)| format!("{n} {}", s.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Run `vocesc sweep`. Every error is bad input (or a file that cannot be written).
pub fn run(a: SweepArgs) -> Result<()> {
    // The messages already name their causes (an OS error, a model file's location); the error
    // chain would repeat them.
    run_inner(a).map_err(|e| anyhow::anyhow!("{e}"))
}

fn run_inner(a: SweepArgs) -> Result<()> {
    if !a.merge.is_empty() {
        let Some(out) = &a.out else {
            bail!("--merge needs --out DIR, the folder the whole sweep is written to");
        };
        let m = merge::merge(&a.merge, out)?;
        if let Err(e) = &m.figure {
            eprintln!("warning: no {}: {e}", sweep::FIGURE);
        }
        if !a.quiet {
            println!(
                "merged {} folders: {} cases ({}); wrote {}",
                a.merge.len(),
                m.cases,
                statuses(&m.statuses),
                out.join(sweep::TABLE).display()
            );
        }
        return Ok(());
    }
    let Some(model) = &a.model else {
        bail!("give a model file, or --merge DIR...");
    };
    if a.vary.is_empty() {
        bail!("nothing to sweep: give at least one --vary NAME=RANGE (see --help for the names)");
    }
    if a.jobs == Some(0) {
        bail!("--jobs 0: give at least 1 worker thread");
    }
    let shard = a.shard.as_deref().map(Shard::parse).transpose()?;
    let mut sw = Sweep::new(model, &a.vary, a.t_end, shard)?;
    let flags = integrator::Flags {
        integrator: a.integrator,
        steps_per_period: a.steps_per_period,
        rtol: a.rtol,
        atol: a.atol,
    };
    if flags.any() {
        let choice = flags.apply(sw.model.simulation.integrator)?;
        sw = sw.with_integrator(choice);
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = model
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        PathBuf::from("results").join(stem).join("sweep")
    });
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:30} {pos}/{len} cases, {elapsed} elapsed, about {eta} left",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    if !a.quiet {
        let names: Vec<String> = sw
            .vary
            .iter()
            .map(|v| format!("{} ({} values)", v.name, v.values.len()))
            .collect();
        eprintln!(
            "sweeping {} over {}: {} cases{}",
            sw.model.name,
            names.join(" × "),
            sw.cases(),
            shard.map_or(String::new(), |s| format!(", shard {s}"))
        );
    }
    let stop = interrupt::install();
    let report = sweep::run_until(
        &sw,
        &out,
        a.jobs,
        &|done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
        stop,
    )?;
    bar.finish_and_clear();
    if report.interrupted {
        eprintln!(
            "interrupted: {} of {} cases done (their rows are in {}); resume with:\n  {}",
            report.done,
            report.total,
            out.join(sweep::TABLE).display(),
            interrupt::command_line()
        );
        std::process::exit(interrupt::EXIT_INTERRUPTED);
    }
    if let Err(e) = &report.figure {
        eprintln!("warning: no {}: {e}", sweep::FIGURE);
    }
    if !a.quiet {
        println!(
            "ran {} of {} cases ({} already in {}): {}",
            report.ran,
            report.total,
            report.already_done,
            sweep::TABLE,
            statuses(&report.statuses)
        );
        let mut files = vec![sweep::TABLE, sweep::DEFINITION];
        if report.figure.is_ok() {
            files.push(sweep::FIGURE);
        }
        println!("wrote {}", crate::files::listing(&out, &files));
    }
    Ok(())
}
