//! `vocesc map`: the validity map of averaging. A [`Sweep`] of `omega` and `k` (multipliers of
//! the model's own, log-spaced) in which every case runs the full loop once, as `vocesc simulate`
//! runs it, and measures how far each averaged model (the closed form, the exact first-order
//! average, the lifted trajectory) is from the loop at the run's output times. Its table is read,
//! resumed and merged by the sweep's machinery; why the error is measured this way is in
//! docs/map.md.
//!
//! - [`case`]: one case: the runs, the errors, its CSV row;
//! - [`mod@run`]: the parallel loop, resuming, shards and merging;
//! - [`closed_form`]: the closed form's trajectory, once per k (ω does not enter it);
//! - [`figure`]: one PNG per averaged model.

pub mod case;
pub mod closed_form;
pub mod figure;
pub mod onset;
pub mod run;

use std::path::Path;

use vocesc_core::model::IntegratorChoice;

use crate::sweep::{Shard, Sweep, SweepError};

pub use case::Averaged;
pub use run::{merge, run, Report};

/// The results table of a map.
pub const TABLE: &str = "map.csv";
/// The definition of a map.
pub const DEFINITION: &str = "map.json";

/// Default multipliers of ω: ×1/4 … ×256.
pub const DEFAULT_OMEGA_RANGE: (f64, f64) = (0.25, 256.0);
/// Default multipliers of k: ×1/4 … ×4.
pub const DEFAULT_K_RANGE: (f64, f64) = (0.25, 4.0);
/// Default points along ω and k.
pub const DEFAULT_POINTS: (usize, usize) = (16, 16);
/// Default RK4 steps per dither period of the full loop: one per metric-grid sample (T/128),
/// so every ω is resolved alike.
///
/// Why RK4 and not DOP853 (measured on 9 × 2 maps, ω ×1 … ×256, k ×1/2 and ×1): DOP853 at
/// rtol 1e-8 takes 14–16× fewer steps, but on the flapper (kinks of |φ̇|) its largest errors
/// |q − q_model| differ from RK4-128's by up to 14 % (3× the larger of 1 % and 1e-3); at rtol
/// 1e-10 they agree to 0.04 of that allowance (mass_spring: to 1e-5 at either tolerance), so
/// RK4-128 is accurate enough. A case's cost is mostly not the steps but the work per
/// metric-grid sample in `simulate` (the sampled averaged system alone ~100 ns per sample,
/// the loop's sampling as much again; see `benches/map.rs`), so DOP853 at the accuracy the
/// flapper needs buys little.
pub const DEFAULT_STEPS_PER_PERIOD: u64 = 128;
/// The map's default integrator: RK4 at [`DEFAULT_STEPS_PER_PERIOD`] steps per period.
pub fn default_integrator() -> IntegratorChoice {
    IntegratorChoice::Rk4 {
        steps_per_period: Some(DEFAULT_STEPS_PER_PERIOD),
    }
}

/// Default tolerance on the largest error, in each coordinate's unit.
pub const DEFAULT_TOLERANCE: f64 = 0.1;
/// Most points along one axis.
pub const MAX_POINTS: usize = vocesc_core::model::map::MAX_POINTS;

/// What to map: the model file, the multiplier ranges and counts, the horizon, the integrator.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Multipliers of ω, lo and hi (log-spaced, both included).
    pub omega_range: (f64, f64),
    /// Multipliers of k, lo and hi (log-spaced, both included).
    pub k_range: (f64, f64),
    /// Points along ω and along k.
    pub points: (usize, usize),
    /// End time (s) [default: the model's `simulation.t_end`].
    pub t_end: Option<f64>,
    /// The full loop's integrator (`None`: RK4 with [`DEFAULT_STEPS_PER_PERIOD`]).
    pub integrator: Option<IntegratorChoice>,
    /// The shard of this run.
    pub shard: Option<Shard>,
}

impl Default for Settings {
    /// The tool's defaults ([`DEFAULT_OMEGA_RANGE`], [`DEFAULT_K_RANGE`], [`DEFAULT_POINTS`]),
    /// whatever the model file's `[map]` section says (see [`Settings::for_model`]).
    fn default() -> Self {
        Settings {
            omega_range: DEFAULT_OMEGA_RANGE,
            k_range: DEFAULT_K_RANGE,
            points: DEFAULT_POINTS,
            t_end: None,
            integrator: None,
            shard: None,
        }
    }
}

impl Settings {
    /// The defaults of `model`'s map: its `[map]` section where it has one, the tool's
    /// defaults elsewhere. `vocesc map` starts from these and applies its flags.
    pub fn for_model(model: &vocesc_core::Model) -> Settings {
        let d = Settings::default();
        Settings {
            omega_range: model.map.omega_range.unwrap_or(d.omega_range),
            k_range: model.map.k_range.unwrap_or(d.k_range),
            points: model.map.points.unwrap_or(d.points),
            ..d
        }
    }
}

/// Parse `LO:HI` (two positive multipliers, LO < HI), as `--omega-range` and `--k-range` take.
pub fn parse_range(flag: &'static str, arg: &str) -> Result<(f64, f64), MapError> {
    let bad = |reason: &str| MapError::Range {
        flag,
        arg: arg.to_string(),
        reason: reason.to_string(),
    };
    let (lo, hi) = arg
        .split_once(':')
        .ok_or_else(|| bad("expected LO:HI, e.g. 0.25:256"))?;
    let num = |s: &str| s.trim().parse::<f64>().map_err(|_| bad("not a number"));
    let (lo, hi) = (num(lo)?, num(hi)?);
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > 0.0) {
        return Err(bad(
            "multipliers must be positive and finite (the axes are logarithmic)",
        ));
    }
    if lo >= hi {
        return Err(bad("LO must be less than HI"));
    }
    Ok((lo, hi))
}

/// Parse `NxM` (points along ω and k), as `--points` takes.
pub fn parse_points(arg: &str) -> Result<(usize, usize), MapError> {
    let bad = |reason: &str| MapError::Points {
        arg: arg.to_string(),
        reason: reason.to_string(),
    };
    let (a, b) = arg
        .split_once(['x', 'X'])
        .ok_or_else(|| bad("expected NxM, e.g. 16x16"))?;
    let num = |s: &str| {
        s.trim()
            .parse::<usize>()
            .map_err(|_| bad("not a whole number"))
    };
    let (a, b) = (num(a)?, num(b)?);
    if a < 2 || b < 2 {
        return Err(bad("at least 2 points along each axis"));
    }
    if a > MAX_POINTS || b > MAX_POINTS {
        return Err(bad("at most 1000 points along an axis"));
    }
    Ok((a, b))
}

/// Errors of `vocesc map` (a case that fails is a row with its status, not an error).
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// A multiplier range that does not describe a log axis.
    #[error("{flag} {arg:?}: {reason}")]
    Range {
        /// The flag.
        flag: &'static str,
        /// The argument as given.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// `--points` that are not NxM.
    #[error("--points {arg:?}: {reason}")]
    Points {
        /// The argument as given.
        arg: String,
        /// What is wrong.
        reason: String,
    },
    /// `--tolerance` not positive.
    #[error("--tolerance {value}: must be positive and finite")]
    Tolerance {
        /// The value.
        value: f64,
    },
    /// The sweep machinery (model file, table, definition, shard, merge).
    #[error(transparent)]
    Sweep(#[from] SweepError),
}

/// A map: the sweep of ω and k and the integrator of its full loop.
#[derive(Clone, Debug)]
pub struct Map {
    /// The sweep over `omega` (slowest) and `k`.
    pub sweep: Sweep,
    /// The settings it was made from.
    pub settings: Settings,
    /// The model's own ω and k (multiplier 1).
    pub own: (f64, f64),
    /// The full loop's integrator.
    pub integrator: IntegratorChoice,
    /// The closed form's trajectory per k, shared along the ω axis.
    pub closed_forms: closed_form::Cache,
}

/// `n` log-spaced multipliers from `lo` to `hi` (by powers of 2, so ×1/4 … ×256 in six points
/// are exact powers of 4) written as a `--vary` list (exact numbers, so
/// the sweep's values are these and ×1 is the model's own value to the bit).
fn values(own: f64, (lo, hi): (f64, f64), n: usize) -> String {
    (0..n)
        .map(|i| {
            let f = if i + 1 == n {
                hi
            } else {
                (lo.log2() + (hi.log2() - lo.log2()) * i as f64 / (n - 1) as f64).exp2()
            };
            format!("{:?}", own * f)
        })
        .collect::<Vec<_>>()
        .join(",")
}

impl Map {
    /// Read the model file and lay out the cases.
    pub fn new(model_file: &Path, settings: Settings) -> Result<Map, MapError> {
        let model = vocesc_core::Model::load(model_file).map_err(SweepError::from)?;
        let own = (model.gains.omega.value, model.gains.k.value);
        let vary = [
            format!(
                "omega={}",
                values(own.0, settings.omega_range, settings.points.0)
            ),
            format!("k={}", values(own.1, settings.k_range, settings.points.1)),
        ];
        let sweep = Sweep::new(model_file, &vary, settings.t_end, settings.shard)?;
        let integrator = settings.integrator.unwrap_or_else(default_integrator);
        Ok(Map {
            sweep,
            settings,
            own,
            integrator,
            closed_forms: closed_form::Cache::default(),
        })
    }

    /// The horizon of every case (s).
    pub fn t_end(&self) -> f64 {
        self.sweep
            .t_end
            .unwrap_or(self.sweep.model.simulation.t_end)
    }

    /// The multipliers (ω×, k×) of case `case`.
    pub fn factors(&self, case: usize) -> (f64, f64) {
        let v = self.sweep.values(case);
        (v[0] / self.own.0, v[1] / self.own.1)
    }

    /// The integrator as `vocesc simulate` flags (`--integrator rk4 --steps-per-period 128`),
    /// for messages and for the tests that rerun a case.
    pub fn integrator_flags(&self) -> Vec<String> {
        crate::integrator::flags_of(self.integrator)
    }
}
