//! The seven numerical checks of the derivation (issues 4, 9), each with named numbers, named
//! sub-criteria ([`Criterion`]) and a verdict: pass exactly when every sub-criterion holds.

mod assumptions;
mod brackets;
mod closed_form;
mod decay;
mod equilibrium;
mod higher;
mod lifted;
mod newton;
mod periodic_orbit;
mod trajectories;

use std::sync::Arc;

use vocesc_core::average::{Autonomous, AveragedField};
use vocesc_core::expr::{Expr, Tape};
use vocesc_core::integrate::{IntegrateError, Options, Trajectory};
use vocesc_core::simulate::{run_sampled, Outcome};
use vocesc_core::{Model, Plant, Run, RunFailure, RunOptions};

pub(crate) use crate::number::g;

use crate::average::ClosedForm;
use crate::bracket::Derivation;

pub use assumptions::check_assumptions;
pub use brackets::check_brackets;
pub use closed_form::check_closed_form;
pub use equilibrium::check_equilibrium;
pub use higher::check_higher_order;
pub use periodic_orbit::check_periodic_orbit;
pub use trajectories::check_trajectories;

/// Pass or fail, before expectations are applied.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The check's criterion holds.
    Pass,
    /// It does not (or the check could not be carried out).
    Fail,
}

/// One sub-criterion of a check: a stable id (what `failing = [...]` in a model file's
/// `[verify.expect.<check>]` names), whether it holds, and the measured reason in words.
#[derive(Clone, Debug, PartialEq)]
pub struct Criterion {
    /// Stable identifier (`order_1w_2w`, `equilibrium_found`, ...).
    pub id: &'static str,
    /// Whether it holds.
    pub holds: bool,
    /// What was measured against what ("observed order 1.98 ≥ 0.7").
    pub text: String,
}

/// The result of one check.
#[derive(Clone, Debug)]
pub struct CheckResult {
    /// Check number 1–7 as in the issue.
    pub number: usize,
    /// Stable identifier used in `[verify.expect.<id>]`.
    pub id: &'static str,
    /// What is checked.
    pub title: &'static str,
    /// Verdict: [`Verdict::Pass`] exactly when every sub-criterion holds (kept in step as each
    /// sub-criterion is recorded).
    pub verdict: Verdict,
    /// The sub-criteria, in the order the check decides them; the verdict is "all hold". A
    /// check that could not be carried out reports one, `carried_out`, that fails.
    pub criteria: Vec<Criterion>,
    /// Named numbers (the ones expectations may bound).
    pub numbers: Vec<(String, f64)>,
    /// The criterion, in words ("max relative error ≤ 1e-6").
    pub criterion: String,
    /// Further lines for the report.
    pub details: Vec<String>,
    /// A plain-words remark, when the numbers need one.
    pub note: Option<String>,
    /// The check fails because one of the computations it compares did not resolve its own
    /// problem (its error estimate exceeds the tolerance), not because they disagree: the
    /// verdict names no defect for it.
    pub undetermined: bool,
}

impl CheckResult {
    fn new(number: usize, id: &'static str, title: &'static str) -> Self {
        CheckResult {
            number,
            id,
            title,
            verdict: Verdict::Fail,
            criteria: Vec::new(),
            numbers: Vec::new(),
            criterion: String::new(),
            details: Vec::new(),
            note: None,
            undetermined: false,
        }
    }

    fn num(&mut self, name: &str, v: f64) {
        self.numbers.push((name.to_string(), v));
    }

    /// A named number.
    pub fn number(&self, name: &str) -> Option<f64> {
        self.numbers
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, v)| *v)
    }

    /// Record a sub-criterion; the verdict becomes "every sub-criterion recorded so far holds".
    fn criterion(&mut self, id: &'static str, holds: bool, text: impl Into<String>) {
        debug_assert!(
            self.criteria.iter().all(|c| c.id != id),
            "{}: sub-criterion {id} twice",
            self.id
        );
        self.criteria.push(Criterion {
            id,
            holds,
            text: text.into(),
        });
        self.verdict = if self.criteria.iter().all(|c| c.holds) {
            Verdict::Pass
        } else {
            Verdict::Fail
        };
    }

    /// A sub-criterion by id.
    pub fn criterion_named(&self, id: &str) -> Option<&Criterion> {
        self.criteria.iter().find(|c| c.id == id)
    }

    /// Whether the check could be carried out (no failing `carried_out` sub-criterion).
    pub fn carried_out(&self) -> bool {
        self.criterion_named(NOT_CARRIED_OUT).is_none()
    }

    /// The check could not be carried out: a failing `carried_out` sub-criterion saying why.
    fn failed(mut self, why: String) -> Self {
        self.details.push(why.clone());
        self.criterion(NOT_CARRIED_OUT, false, why);
        self
    }

    /// One report line listing the sub-criteria and whether each holds.
    pub(crate) fn list_criteria(&mut self) {
        let line = self
            .criteria
            .iter()
            .map(|c| format!("{} {}", c.id, if c.holds { "holds" } else { "FAILS" }))
            .collect::<Vec<_>>()
            .join(", ");
        self.details.push(format!("sub-criteria: {line}"));
    }
}

/// The sub-criterion of a check that could not be carried out (it never holds).
pub const NOT_CARRIED_OUT: &str = "carried_out";

/// The identifiers of the checks, in order.
pub const CHECK_IDS: [&str; 7] = [
    "brackets",
    "closed_form",
    "trajectories",
    "equilibrium",
    "assumptions",
    "higher_order",
    "periodic_orbit",
];

/// Why a run the checks share could not be made (shared, so it is cheap to clone).
#[derive(Clone, Debug, thiserror::Error)]
pub enum RunError {
    /// Core's simulator failed (the full loop or its quadrature average).
    #[error("{0}")]
    Simulate(Arc<RunFailure>),
    /// The closed-form averaged system could not be integrated.
    #[error("closed-form averaged system of {model}: {source}")]
    ClosedForm {
        /// The model's name.
        model: String,
        /// The integrator's error.
        #[source]
        source: Arc<IntegrateError>,
    },
    /// There is no averaged system to integrate (the Taylor form is not the average and the
    /// exact average was not formed).
    #[error("no averaged system: {0}")]
    NoAverage(String),
    /// The closed form was not integrated because the base run failed.
    #[error("no base run: {0}")]
    NoBaseRun(Arc<RunFailure>),
}

impl From<Box<RunFailure>> for RunError {
    fn from(e: Box<RunFailure>) -> Self {
        RunError::Simulate(Arc::from(e))
    }
}

/// What the checks share: the model, its derivation, the compiled closed form, one run of the
/// full loop and core's exact (quadrature) average at the model's own settings, and the
/// closed-form averaged trajectory on the same output times.
pub struct Context<'a> {
    /// The model.
    pub model: &'a Model,
    /// Its compiled plant (core), for J, ∇J and compiling derived expressions.
    pub plant: Plant,
    /// Its derivation.
    pub derivation: &'a Derivation,
    /// The compiled closed-form average (the Taylor form, as derived; check 2 measures it).
    pub closed: ClosedForm,
    /// The averaged system the checks integrate: the Taylor form where the series is the
    /// average, else the exact average ([`crate::average::Averaged`]); or why neither is.
    pub averaged: Result<crate::average::Averaged, String>,
    /// The model's run settings.
    pub options: RunOptions,
    /// Full loop and quadrature average at the model's ω (or why it failed).
    pub base: Result<Run, RunError>,
    /// [`Self::averaged`] from the same initial state, on the base run's output times (or why
    /// it failed).
    pub closed_run: Result<Trajectory, RunError>,
    /// The runs at 2ω and 4ω, made on first use and shared by checks 3 and 6.
    scaled: [std::sync::OnceLock<Result<Run, RunError>>; 2],
}

/// What check 4 found, handed to check 7 by [`run_all`]: the averaged system's equilibrium (the closed form where it
/// is the average, else the exact average), core's quadrature average's beside it, and the
/// slowest decay rate the linearization predicts.
#[derive(Clone, Debug)]
pub(crate) struct AveragedEquilibrium {
    /// The averaged system's equilibrium x̄* = (q*, q̇*, û*), when Newton found one.
    pub(crate) closed: Option<Vec<f64>>,
    /// The quadrature average's equilibrium, when found (the lifted ripple is predicted there).
    pub(crate) quadrature: Option<Vec<f64>>,
    /// −Re of the slowest eigenvalue of the averaged Jacobian, when the linearization decays
    /// (NaN otherwise).
    pub(crate) decay_rate: f64,
    /// Largest real part of those eigenvalues (NaN when unknown).
    pub(crate) max_real: f64,
    /// The same for the quadrature average at its equilibrium (NaN without one).
    pub(crate) quadrature_max_real: f64,
}

impl AveragedEquilibrium {
    /// Nothing found: no equilibrium, every rate unknown.
    pub(crate) fn unknown() -> Self {
        AveragedEquilibrium {
            closed: None,
            quadrature: None,
            decay_rate: f64::NAN,
            max_real: f64::NAN,
            quadrature_max_real: f64::NAN,
        }
    }
}

/// Core's run of the full loop and its quadrature average with `options` (the base run, and
/// check 3's runs at 2ω and 4ω).
pub(crate) fn core_run(model: &Model, options: &RunOptions) -> Result<Run, RunError> {
    vocesc_core::simulate(model, options).map_err(RunError::from)
}

/// Integrate the closed form with fixed-step RK4 on `times` (step: the model's RK4 step, at most
/// 1e-4 s), through core's [`run_sampled`]. Fixed steps, not an adaptive method: the closed form
/// can be discontinuous (sign(q̇) in the flapper), where an adaptive method grinds to a halt in a
/// sliding motion. A run that stops early is an error here: the checks compare whole
/// trajectories.
pub fn closed_trajectory<F: AveragedField + Clone>(
    model: &Model,
    options: &RunOptions,
    closed: &F,
    times: &[f64],
) -> Result<Trajectory, RunError> {
    closed_trajectory_within(model, options, closed, times, None)
}

/// [`closed_trajectory`], or, with `budget`, adaptive DP5 (simulate's averaged tolerances) within
/// that many steps first: for a smooth field that is costly to evaluate (the exact average with
/// terms averaged numerically, where the Taylor form diverges), fixed steps at the loop's step
/// took a minute.
pub fn closed_trajectory_within<F: AveragedField + Clone>(
    model: &Model,
    options: &RunOptions,
    closed: &F,
    times: &[f64],
    budget: Option<u64>,
) -> Result<Trajectory, RunError> {
    let x0 = model.initial_state();
    if let Some(steps) = budget {
        let mut field = closed.clone();
        let adaptive = vocesc_core::lifted::averaged_options(options.bound).with_max_steps(steps);
        if let Outcome::Completed(sampled) =
            run_sampled(&mut Autonomous(&mut field), &x0, times, &[], &adaptive)
        {
            return Ok(sampled.output);
        }
    }
    let h = options
        .rk4_step()
        .unwrap_or(options.period() / 64.0)
        .min(1e-4);
    let mut opts = Options::rk4(h);
    opts.bound = options.bound;
    let mut field = closed.clone();
    match run_sampled(&mut Autonomous(&mut field), &x0, times, &[], &opts) {
        Outcome::Completed(sampled) => Ok(sampled.output),
        Outcome::Stopped { error, .. } => Err(RunError::ClosedForm {
            model: model.name.clone(),
            source: Arc::new(error),
        }),
    }
}

impl<'a> Context<'a> {
    /// Compile the plant, simulate the base runs and assemble the context. Fails only when the
    /// model's plant does not compile.
    pub fn new(
        model: &'a Model,
        derivation: &'a Derivation,
        closed: ClosedForm,
    ) -> Result<Self, Box<vocesc_core::Error>> {
        let plant = Plant::new(model)?;
        let options = RunOptions::from_model(model);
        let base = core_run(model, &options);
        let averaged = crate::average::Averaged::of(model, derivation, closed.clone());
        let closed_run = match (&base, &averaged) {
            (Ok(_), Err(why)) => Err(RunError::NoAverage(why.clone())),
            (Ok(run), Ok(avg)) => {
                // The exact average stands in for a divergent Taylor form: costly to evaluate
                // (terms averaged numerically), so adaptive steps first, within simulate's
                // budget for its averaged run, then the fixed steps.
                let budget = matches!(avg, crate::average::Averaged::Exact(_))
                    .then(|| vocesc_core::simulate::averaged_step_budget(run.full.stats.steps));
                closed_trajectory_within(model, &options, avg, &run.full.output.t, budget)
            }
            (Err(RunError::Simulate(e)), _) => Err(RunError::NoBaseRun(e.clone())),
            (Err(e), _) => Err(e.clone()),
        };
        Ok(Context {
            model,
            plant,
            derivation,
            closed,
            averaged,
            options,
            base,
            closed_run,
            scaled: Default::default(),
        })
    }

    /// The full loop and its quadrature average at `factor`·ω for factor 1, 2 or 4 (the base run
    /// for 1; the others simulated once and shared).
    pub fn run_at(&self, factor: f64) -> Result<Run, RunError> {
        let slot = if factor == 1.0 {
            return self.base.clone();
        } else if factor == 2.0 {
            &self.scaled[0]
        } else if factor == 4.0 {
            &self.scaled[1]
        } else {
            let mut opts = self.options.clone();
            opts.omega = factor * self.options.omega;
            return core_run(self.model, &opts);
        };
        slot.get_or_init(|| {
            let mut opts = self.options.clone();
            opts.omega = factor * self.options.omega;
            core_run(self.model, &opts)
        })
        .clone()
    }

    /// Compile expressions over the full state (q, q̇, û) with the model's parameters folded in
    /// (core's [`Plant::compile`]); `what` names them in the error.
    pub fn compile_state(
        &self,
        exprs: &[Expr],
        what: &str,
    ) -> Result<Tape, Box<vocesc_core::Error>> {
        let names = self.model.state_names();
        let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
        Ok(self.plant.compile(exprs, &inputs, what)?)
    }
}

/// Run every check on `cx`, in the order of its number (1–7, as [`CHECK_IDS`]) and of the
/// report, telling `starting` each check's number and id as it starts; each result with its
/// wall time (s). This is the one place the order and the data between the checks are
/// written: check 4 takes check 3's verdict, and check 7 check 4's averaged equilibrium, as
/// arguments.
pub fn run_all(
    cx: &Context,
    mut starting: impl FnMut(usize, &'static str),
) -> Vec<(CheckResult, f64)> {
    let mut done = Vec::with_capacity(CHECK_IDS.len());
    let mut run = |check: &mut dyn FnMut() -> CheckResult| {
        let number = done.len() + 1;
        starting(number, CHECK_IDS[number - 1]);
        let t = std::time::Instant::now();
        let r = check();
        debug_assert_eq!((r.number, r.id), (number, CHECK_IDS[number - 1]));
        let verdict = r.verdict;
        done.push((r, t.elapsed().as_secs_f64()));
        verdict
    };
    run(&mut || check_brackets(cx));
    run(&mut || check_closed_form(cx));
    let trajectories = run(&mut || check_trajectories(cx));
    let mut averaged = AveragedEquilibrium::unknown();
    run(&mut || {
        let (r, found) = equilibrium::check_and_equilibrium(cx, Some(trajectories));
        averaged = found;
        r
    });
    run(&mut || check_assumptions(cx));
    run(&mut || check_higher_order(cx));
    run(&mut || periodic_orbit::check_against(cx, &averaged));
    done
}

/// Per-component (min, max) of a trajectory.
pub(crate) fn ranges(traj: &Trajectory) -> Vec<(f64, f64)> {
    (0..traj.dim)
        .map(|j| {
            traj.column(j)
                .filter(|v| v.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                })
        })
        .map(|(lo, hi)| if lo > hi { (0.0, 0.0) } else { (lo, hi) })
        .collect()
}

/// "v ≤ bound" when `holds`, "v, not ≤ bound" otherwise (also right for NaN).
pub(crate) fn compared(v: f64, op: &str, bound: f64, holds: bool) -> String {
    if holds {
        format!("{} {op} {}", g(v), g(bound))
    } else {
        format!("{}, not {op} {}", g(v), g(bound))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A component's range is its finite values' (min, max), a constant one included (its min
    /// is its max); a component with no finite value has (0, 0). cargo-mutants: `lo > hi` →
    /// `lo == hi` gave the constant component (0, 0) and the non-finite one (∞, −∞).
    #[test]
    fn ranges_are_over_the_finite_values_of_each_component() {
        let traj = Trajectory {
            dim: 3,
            t: vec![0.0, 1.0, 2.0],
            x: vec![
                1.0,
                f64::NAN,
                5.0,
                -2.0,
                f64::NAN,
                5.0,
                3.0,
                f64::INFINITY,
                5.0,
            ],
        };
        assert_eq!(ranges(&traj), [(-2.0, 3.0), (0.0, 0.0), (5.0, 5.0)]);
    }

    /// Check 7 takes check 4's averaged equilibrium as an argument (it used to read it from
    /// state check 4 left in the context): on mass_spring, which has one, check 7's
    /// `equilibrium_predicted` holds when handed it and fails when handed none, and [`run_all`]
    /// hands check 7 what check 4 found.
    #[test]
    fn check_7_takes_check_4s_equilibrium_as_an_argument() {
        let path = format!("{}/../models/mass_spring.toml", env!("CARGO_MANIFEST_DIR"));
        let model = crate::symbolic_gains(&Model::load(path).unwrap());
        let derivation =
            crate::bracket::derive(&model, 8, &crate::lang::Limits::default()).unwrap();
        let closed = ClosedForm::new(&model, &derivation.averaged, "closed form").unwrap();
        let cx = Context::new(&model, &derivation, closed).unwrap();
        let (_, found) = equilibrium::check_and_equilibrium(&cx, None);
        assert!(found.closed.is_some());
        let predicted = |r: &CheckResult| r.criterion_named("equilibrium_predicted").unwrap().holds;
        assert!(predicted(&periodic_orbit::check_against(&cx, &found)));
        let none = periodic_orbit::check_against(&cx, &AveragedEquilibrium::unknown());
        assert!(!predicted(&none));
        let all = run_all(&cx, |_, _| {});
        assert!(predicted(&all[6].0), "{:?}", all[6].0.details);
    }
}
