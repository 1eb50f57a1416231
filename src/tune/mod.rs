//! `vocesc tune`: gains that meet a settling time (and optionally a ripple and a peak force),
//! found on the averaged system (or, where averaging does not hold, on the loop's exact periodic
//! orbit) and confirmed by full-loop runs.
//!
//! 1. **Grid.** Each tuned gain (default k, ω and every a_i, each within ×1/10…×10 of the
//!    model file's value; `--vary` restricts, extends or fixes them) takes a few log-spaced values;
//!    the grid is a [`Sweep`], so every candidate is the model file with those entries replaced,
//!    exactly as a sweep case is.
//! 2. **Averaged prediction** (cheap, every candidate): the equilibrium of core's exact
//!    first-order average and its linearization ([`linear`]; a slowest eigenvalue with Re λ ≥ 0 is
//!    refused); the validity indicators of `verify::validity` (largest < 1 required); the
//!    averaged system integrated from the initial state, whose settling time in the loop's 5% band
//!    (plus T/2, the lag of the loop's trailing period means) is the predicted settling time; the
//!    lifted trajectory's ripple at the equilibrium (≈ 2|a|/ω); and a peak force
//!    max_t |c_i ū| + √((c_i k J(q̄))² + (a_i ω)²) along the average.
//!    **Where averaging does not hold** (largest validity indicator ≥
//!    [`verify::validity::FAILS_FROM`]) the candidate is judged by its exact periodic orbit
//!    instead ([`vocesc_core::orbit`], Newton from a short warm-up run of [`ORBIT_WARM_UP_PERIODS`]
//!    periods, then from averaging's equilibrium): it must be stable (every nontrivial Floquet
//!    multiplier inside the unit circle), its mean within the settling band of q*, and its
//!    settling time is estimated from the Floquet decay rate σ = −ln max|μ| / T as
//!    ln(‖q0 − q̄‖ / (band − ‖q̄ − q*‖)) / σ + T/2, the time the slowest mode takes to bring the
//!    period mean from the initial state into the band. Ripple and peak force are the orbit's.
//! 3. **Choice.** Of the candidates predicted to meet every target with a margin (×[`MARGIN`]),
//!    the nearest to the model file's gains (sum of squared log ratios).
//! 4. **Confirmation.** The nearest [`CONFIRM`] of them run as full loops (as `vocesc simulate`
//!    runs the model file) in parallel; the first that meets every target, measured, is the
//!    proposal. A run of an orbit-judged candidate is held to the settling rule with the orbit's
//!    decay rate as its slowest mode (the averaged linearization does not describe it).

pub mod file;
pub use crate::linear;

use std::path::Path;

use rayon::prelude::*;
use vocesc_core::integrate::{integrate, Options};
use vocesc_core::metrics::settling_time;
use vocesc_core::orbit::{find_orbit, warm_up, Orbit, PeriodMap, Settings, Stability};
use vocesc_core::{Model, Plant};

use crate::sweep::{vary, Slot, Sweep};

/// Predicted values must be within this fraction of a target to count as meeting it.
pub const MARGIN: f64 = 0.9;
/// How many of the nearest predicted candidates are run as full loops.
pub const CONFIRM: usize = 4;
/// About how many grid points the averaged search visits.
pub const GRID_POINTS: usize = 1000;

/// What the loop must achieve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Targets {
    /// Settling time into the 5% band (s).
    pub settle: f64,
    /// Peak-to-peak ripple of every coordinate over the last period.
    pub ripple: Option<f64>,
    /// Peak |u_i| over the run.
    pub max_force: Option<f64>,
}

/// A tuned gain and its allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct Knob {
    /// Where it lives in the model file.
    pub slot: Slot,
    /// Its name (as `--vary` writes it).
    pub name: String,
    /// The model file's value.
    pub own: f64,
    /// Lower end of the range.
    pub lo: f64,
    /// Upper end of the range.
    pub hi: f64,
}

/// Which system judged a candidate.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Judge {
    /// The averaged system: averaging holds (largest validity indicator below
    /// [`verify::validity::FAILS_FROM`]).
    Averaged,
    /// The loop's exact periodic orbit: averaging does not hold.
    Orbit,
}

impl Judge {
    /// In words, with the largest validity indicator `validity`.
    pub fn words(&self, validity: f64) -> String {
        match self {
            Judge::Averaged => "judged by the averaged system".into(),
            Judge::Orbit => format!(
                "judged by the exact periodic orbit (averaging does not hold: largest validity \
                 indicator {})",
                sig(validity)
            ),
        }
    }
}

/// What the exact periodic orbit says about a candidate where averaging does not hold.
#[derive(Clone, Debug)]
pub struct OrbitVerdict {
    /// The orbit's stability; `None` when Newton found no orbit (see `failure`).
    pub stability: Option<Stability>,
    /// ‖q̄ − q*‖ over the coordinates with a minimizer, q̄ the orbit's mean.
    pub offset: f64,
    /// The settling band: 5% of ‖q0 − q*‖.
    pub band: f64,
    /// −ln max|μ| / T (1/s): positive when perturbations decay.
    pub decay_rate: f64,
    /// The largest modulus of a nontrivial Floquet multiplier.
    pub max_multiplier: f64,
    /// Why no orbit was found.
    pub failure: Option<String>,
}

impl OrbitVerdict {
    /// Stable, with its mean inside the settling band.
    pub fn admissible(&self) -> bool {
        self.stability == Some(Stability::Stable) && self.offset < self.band
    }

    /// In words, for the printed table.
    pub fn words(&self) -> String {
        match (&self.stability, &self.failure) {
            (Some(s), _) => format!(
                "exact orbit {}: max|μ| {:.6}, decay rate {} 1/s, mean offset from q* {} (band {})",
                s.words(),
                self.max_multiplier,
                sig(self.decay_rate),
                sig(self.offset),
                sig(self.band)
            ),
            (None, Some(why)) => format!("no periodic orbit found: {why}"),
            (None, None) => "no periodic orbit found".into(),
        }
    }
}

/// What the averaged system (or, where averaging does not hold, the exact orbit) predicts for one
/// candidate.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// Sweep case index.
    pub case: usize,
    /// The knobs' values.
    pub values: Vec<f64>,
    /// Slowest eigenvalue of the averaged linearization.
    pub slowest: nalgebra::Complex<f64>,
    /// ln(‖q0 − q*‖/band)/|Re λ|: the settling time of the slowest mode alone.
    pub linear_settle: f64,
    /// The averaged system's settling time (+T/2), `None` if it does not settle by t_end; or,
    /// when the orbit judged, its estimate (which may lie past t_end), `None` when the orbit is
    /// not stable or its mean is outside the band.
    pub settle: Option<f64>,
    /// Largest predicted peak-to-peak ripple over the coordinates.
    pub ripple: f64,
    /// Predicted peak |u_i|.
    pub force: f64,
    /// Largest validity indicator.
    pub validity: f64,
    /// Σ ln²(value/own).
    pub distance: f64,
    /// Which system judged it.
    pub judge: Judge,
    /// The exact orbit's verdict (only when `judge` is [`Judge::Orbit`]).
    pub orbit: Option<OrbitVerdict>,
}

/// What a full-loop run measured.
#[derive(Clone, Debug)]
pub struct Measured {
    /// Settling time (None: not settled by t_end; also when the run failed).
    pub settle: Option<f64>,
    /// Largest peak-to-peak ripple over the coordinates over the last period.
    pub ripple: f64,
    /// Peak |u_i| at the output samples.
    pub force: f64,
    /// Why the run failed, if it did.
    pub failure: Option<String>,
}

/// A target that no gain in the ranges meets.
#[derive(Clone, Debug)]
pub struct Shortfall {
    /// The target's name.
    pub target: &'static str,
    /// Its value.
    pub wanted: f64,
    /// The best reached (predicted, or measured when `measured`).
    pub best: f64,
    /// The knob values where it is reached.
    pub at: Vec<f64>,
    /// Whether `best` was measured by a full loop (else predicted).
    pub measured: bool,
}

/// How a search ended.
#[derive(Debug)]
pub enum Outcome {
    /// Gains that meet every target, measured.
    Found {
        /// The proposal.
        prediction: Prediction,
        /// Its full-loop run.
        measured: Measured,
        /// The other confirmed candidates.
        tried: Vec<(Prediction, Measured)>,
        /// Every candidate predicted (within the budget), by case index.
        candidates: Vec<Prediction>,
    },
    /// Nothing in the ranges meets the targets.
    NotMet {
        /// What failed and by how much.
        shortfalls: Vec<Shortfall>,
        /// Candidates that were predicted to pass but failed the full loop.
        tried: Vec<(Prediction, Measured)>,
        /// Candidates with a stable average inside the validity region, or (where averaging
        /// does not hold) a stable exact orbit whose mean is in the settling band.
        admissible: usize,
        /// Candidates judged by the averaged system whose linearization has Re λ ≥ 0 (or no
        /// equilibrium was found).
        unstable: usize,
        /// Candidates judged by the exact orbit (largest validity indicator ≥ 1).
        by_orbit: usize,
        /// Of those, how many have no stable orbit (unstable, undetermined or not found).
        orbit_unstable: usize,
        /// Of those, how many have a stable orbit whose mean is outside the settling band.
        orbit_off_target: usize,
        /// Every candidate predicted (within the budget), by case index.
        candidates: Vec<Prediction>,
    },
}

impl Outcome {
    /// Every candidate predicted, by case index.
    pub fn candidates(&self) -> &[Prediction] {
        match self {
            Outcome::Found { candidates, .. } | Outcome::NotMet { candidates, .. } => candidates,
        }
    }

    /// How many candidates were predicted.
    pub fn judged(&self) -> usize {
        self.candidates().len()
    }

    /// How many of them the exact orbit judged (averaging does not hold there).
    pub fn by_orbit(&self) -> usize {
        self.candidates()
            .iter()
            .filter(|p| p.judge == Judge::Orbit)
            .count()
    }
}

/// A tuning problem: the model, the knobs and the targets.
pub struct Tuner {
    /// The grid of candidates as a sweep.
    pub sweep: Sweep,
    /// The knobs, in the sweep's order.
    pub knobs: Vec<Knob>,
    /// The targets.
    pub targets: Targets,
}

fn bad(msg: String) -> anyhow::Error {
    anyhow::anyhow!(msg)
}

/// Parse `NAME=lo:hi` or `NAME=value` into a knob of `model`.
pub fn parse_knob(model: &Model, arg: &str) -> anyhow::Result<Knob> {
    let (name, range) = arg
        .split_once('=')
        .ok_or_else(|| bad(format!("--vary {arg:?}: expected NAME=lo:hi or NAME=value")))?;
    let slot = vary::resolve(model, name)?;
    if !matches!(slot, Slot::Esc { .. }) {
        return Err(bad(format!(
            "--vary {arg:?}: tune varies gains of [esc] only (k, omega, a[i], c[i]); {} is not one",
            slot.name(model)
        )));
    }
    let num = |s: &str| -> anyhow::Result<f64> {
        match s.trim().parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(bad(format!(
                "--vary {arg:?}: {:?} is not a finite number",
                s.trim()
            ))),
        }
    };
    let (lo, hi) = match range.split_once(':') {
        Some((l, h)) => (num(l)?, num(h)?),
        None => {
            let v = num(range)?;
            (v, v)
        }
    };
    let (lo, hi) = (lo.min(hi), lo.max(hi));
    if lo != hi && (lo == 0.0 || hi == 0.0 || lo.signum() != hi.signum()) {
        return Err(bad(format!(
            "--vary {arg:?}: a range cannot reach or cross 0 (it is searched on a log scale)"
        )));
    }
    Ok(Knob {
        name: slot.name(model),
        own: slot.value_in(model),
        slot,
        lo,
        hi,
    })
}

/// The default knobs: k, ω and every a_i within ×1/10…×10 of the model's values.
pub fn default_knobs(model: &Model) -> anyhow::Result<Vec<Knob>> {
    let mut names = vec!["k".to_string(), "omega".to_string()];
    names.extend((1..=model.n()).map(|i| format!("a[{i}]")));
    let mut knobs = Vec::new();
    for name in names {
        let slot = vary::resolve(model, &format!("esc.{name}"))?;
        let own = slot.value_in(model);
        if own == 0.0 {
            // A zero gain has no scale to search around; leave it as written.
            continue;
        }
        let (a, b) = (own / 10.0, own * 10.0);
        knobs.push(Knob {
            name: slot.name(model),
            own,
            slot,
            lo: a.min(b),
            hi: a.max(b),
        });
    }
    Ok(knobs)
}

impl Tuner {
    /// The tuning problem of `model_file` with `--vary` arguments `vary` (each replaces the
    /// default range of its name or adds a name).
    pub fn new(model_file: &Path, vary: &[String], targets: Targets) -> anyhow::Result<Tuner> {
        if !(targets.settle.is_finite() && targets.settle > 0.0) {
            anyhow::bail!("--settle must be a positive number of seconds");
        }
        for (name, v) in [
            ("--ripple", targets.ripple),
            ("--max-force", targets.max_force),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    anyhow::bail!("{name} must be positive");
                }
            }
        }
        let model = Model::load(model_file)?;
        if model.minimizer.iter().all(Option::is_none) {
            anyhow::bail!(
                "{}: the model file names no minimizer ([plant] minimizer), so it has no settling \
                 time to tune",
                model_file.display()
            );
        }
        if model.simulation.t_end < targets.settle {
            anyhow::bail!(
                "--settle {} s is beyond the model's horizon simulation.t_end = {} s, where \
                 settling is measured",
                targets.settle,
                model.simulation.t_end
            );
        }
        let mut knobs = default_knobs(&model)?;
        for arg in vary {
            let k = parse_knob(&model, arg)?;
            match knobs.iter_mut().find(|o| o.slot == k.slot) {
                Some(o) => *o = k,
                None => knobs.push(k),
            }
        }
        let searched = knobs.iter().filter(|k| k.lo != k.hi).count().max(1);
        let per = ((GRID_POINTS as f64).powf(1.0 / searched as f64).floor() as usize).clamp(3, 64);
        let ranges: Vec<String> = knobs
            .iter()
            .map(|k| {
                if k.lo == k.hi {
                    format!("esc.{}={:?}", k.name, k.lo)
                } else {
                    let list: Vec<String> = grid(k, per).iter().map(|v| format!("{v:?}")).collect();
                    format!("esc.{}={}", k.name, list.join(","))
                }
            })
            .collect();
        let sweep = Sweep::new(model_file, &ranges, None, None)?;
        Ok(Tuner {
            sweep,
            knobs,
            targets,
        })
    }

    /// Predict case `case` from the averaged system. `None` when the case's model is refused.
    pub fn predict(&self, case: usize) -> Option<Prediction> {
        let (model, options) = self.sweep.case_setup(case).ok()?;
        let values = self.sweep.values(case);
        let distance = self
            .knobs
            .iter()
            .zip(&values)
            .map(|(k, v)| (v / k.own).abs().ln().powi(2))
            .sum();
        let validity = verify::validity::indicators(&model)
            .map(|v| v.largest_value())
            .unwrap_or(f64::INFINITY);
        if validity >= verify::validity::FAILS_FROM {
            return Some(predict_by_orbit(
                &model, &options, case, values, distance, validity,
            ));
        }
        let lin = linear::linearize(&model, options.average_nodes).ok()?;
        let n = model.n();
        let q0 = &model.initial.q;
        let d0 = distance_to_target(&model, q0);
        let band = 0.05 * d0;
        let sigma = -lin.slowest.re;
        let linear_settle = if sigma > 0.0 && d0 > 0.0 {
            (d0 / band).ln() / sigma
        } else {
            f64::INFINITY
        };
        let mut p = Prediction {
            case,
            values,
            slowest: lin.slowest,
            linear_settle,
            settle: None,
            ripple: f64::INFINITY,
            force: f64::INFINITY,
            validity,
            distance,
            judge: Judge::Averaged,
            orbit: None,
        };
        if sigma.is_nan() || sigma <= 0.0 || lin.residual > 1e-6 {
            return Some(p);
        }
        // The averaged system from the initial state, as `simulate` starts it.
        let mut avg =
            vocesc_core::average::QuadratureAverage::new(&model, options.average_nodes).ok()?;
        let period = options.period();
        let steps = ((options.t_end / period.min(0.01)).ceil() as usize).clamp(100, 20_000);
        let times: Vec<f64> = (0..=steps)
            .map(|i| options.t_end * i as f64 / steps as f64)
            .collect();
        // Within a step budget, as simulate's averaged run: an average that is rough in the state
        // (a steep friction term between quadrature nodes) makes DP5 crawl, so past the budget
        // fixed-step RK4 at simulate's fallback step, which cannot stall.
        let opts = Options::dp5(1e-8, 1e-10)
            .with_bound(options.bound)
            .with_max_steps(PREDICTION_STEP_BUDGET);
        let x0 = model.initial_state();
        let field = &mut vocesc_core::average::Autonomous(&mut avg);
        let traj = match integrate(field, 0.0, &x0, &times, &opts) {
            Ok((traj, _)) => traj,
            Err(vocesc_core::integrate::IntegrateError::TooManySteps { .. }) => {
                let fixed = Options::rk4(vocesc_core::simulate::fallback_step(&options))
                    .with_bound(options.bound);
                match integrate(field, 0.0, &x0, &times, &fixed) {
                    Ok((traj, _)) => traj,
                    Err(_) => return Some(p),
                }
            }
            Err(_) => return Some(p),
        };
        let errors: Vec<(f64, f64)> = (0..traj.len())
            .map(|r| (traj.t[r], distance_to_target(&model, &traj.row(r)[..n])))
            .collect();
        // The loop's settling is judged on trailing period means, which lag the average by T/2.
        p.settle = settling_time(&errors, band)
            .map(|t| t + period / 2.0)
            .filter(|&t| t <= options.t_end);
        p.ripple =
            vocesc_core::lifted::Lift::from_model(&model, vocesc_core::lifted::DEFAULT_PHASES)
                .map(|mut l| {
                    l.predicted_ripple(&lin.equilibrium)
                        .into_iter()
                        .fold(0.0, f64::max)
                })
                .unwrap_or(f64::INFINITY);
        p.force = predicted_force(&model, &traj);
        Some(p)
    }

    /// Whether a prediction meets every target with the margin.
    pub fn predicted_ok(&self, p: &Prediction) -> bool {
        admissible(p)
            && p.settle.is_some_and(|t| t <= MARGIN * self.targets.settle)
            && self.targets.ripple.map_or(true, |r| p.ripple <= MARGIN * r)
            && self
                .targets
                .max_force
                .map_or(true, |u| p.force <= MARGIN * u)
    }

    /// Whether a measurement meets every target.
    pub fn measured_ok(&self, m: &Measured) -> bool {
        m.failure.is_none()
            && m.settle.is_some_and(|t| t <= self.targets.settle)
            && self.targets.ripple.map_or(true, |r| m.ripple <= r)
            && self.targets.max_force.map_or(true, |u| m.force <= u)
    }

    /// Run candidate `p` as a full loop, as `vocesc simulate` runs its model file, holding it to
    /// the settling rule with the slowest mode of its judge: the averaged linearization's, or,
    /// when the exact orbit judged it, the orbit's Floquet decay rate.
    pub fn measure_prediction(&self, p: &Prediction) -> Measured {
        match &p.orbit {
            Some(o) if o.decay_rate > 0.0 => self.measure_with(
                p.case,
                Some(crate::settle::Slowest::Decays { re: -o.decay_rate }),
            ),
            _ => self.measure(p.case),
        }
    }

    /// Run case `case` as a full loop, as `vocesc simulate` runs its model file.
    pub fn measure(&self, case: usize) -> Measured {
        self.measure_with(case, None)
    }

    /// [`Tuner::measure`] with the settling rule's slowest mode given (`None`: the averaged
    /// linearization's).
    fn measure_with(&self, case: usize, slowest: Option<crate::settle::Slowest>) -> Measured {
        let failed = |why: String| Measured {
            settle: None,
            ripple: f64::INFINITY,
            force: f64::INFINITY,
            failure: Some(why),
        };
        let (model, options) = match self.sweep.case_setup(case) {
            Ok(s) => s,
            Err(e) => return failed(e.to_string()),
        };
        match vocesc_core::simulate(&model, &options) {
            Ok(run) => match slowest {
                None => measured(&run),
                Some(slowest) => measured_with(&run, &slowest),
            },
            Err(f) => failed(f.to_string()),
        }
    }

    /// The whole search: predict every grid point, confirm the nearest passing ones.
    /// `progress(done, total)` is called as predictions finish.
    pub fn search(&self, progress: &(dyn Fn(usize, usize) + Sync)) -> Outcome {
        self.search_within(progress, PREDICTION_SECONDS).0
    }

    /// [`Tuner::search`], predicting for at most `seconds` of wall time: candidates not reached
    /// by then are left unpredicted (an average that is costly to evaluate, such as
    /// sign(sin 1000·q̇)'s, took minutes over the grid), and their number is returned beside the
    /// outcome, which covers the ones predicted.
    pub fn search_within(
        &self,
        progress: &(dyn Fn(usize, usize) + Sync),
        seconds: f64,
    ) -> (Outcome, usize) {
        let total = self.sweep.cases();
        let done = std::sync::atomic::AtomicUsize::new(0);
        let skipped = std::sync::atomic::AtomicUsize::new(0);
        let start = std::time::Instant::now();
        // Nearest the model file's gains first, one case at a time from a shared queue, so that
        // a budget that runs out (costly averages, or orbits of slow candidates) leaves the
        // farthest unpredicted, not an arbitrary half of the grid: the choice is the nearest.
        let mut order: Vec<(f64, usize)> = (0..total)
            .map(|c| {
                let v = self.sweep.values(c);
                let d: f64 = self
                    .knobs
                    .iter()
                    .zip(&v)
                    .map(|(k, v)| (v / k.own).abs().ln().powi(2))
                    .sum();
                (d, c)
            })
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let next = std::sync::atomic::AtomicUsize::new(0);
        let workers = rayon::current_num_threads().max(1);
        let mut preds: Vec<Prediction> = (0..workers)
            .into_par_iter()
            .flat_map_iter(|_| {
                let mut mine = Vec::new();
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(_, c)) = order.get(i) else { break };
                    let p = if start.elapsed().as_secs_f64() > seconds {
                        skipped.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        None
                    } else {
                        self.predict(c)
                    };
                    let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                    progress(d, total);
                    mine.extend(p);
                }
                mine
            })
            .collect();
        preds.sort_by_key(|p| p.case);
        let skipped = skipped.into_inner();
        (self.decide(preds), skipped)
    }

    /// Confirm the nearest predicted passing candidates by full runs (`preds`: the predictions).
    fn decide(&self, preds: Vec<Prediction>) -> Outcome {
        let mut passing: Vec<&Prediction> = preds.iter().filter(|p| self.predicted_ok(p)).collect();
        passing.sort_by(|a, b| a.distance.total_cmp(&b.distance));
        let chosen: Vec<&Prediction> = passing.into_iter().take(CONFIRM).collect();
        let runs: Vec<Measured> = chosen
            .par_iter()
            .map(|p| self.measure_prediction(p))
            .collect();
        let mut tried: Vec<(Prediction, Measured)> =
            chosen.into_iter().cloned().zip(runs).collect::<Vec<_>>();
        let by_orbit = preds.iter().filter(|p| p.judge == Judge::Orbit).count();
        if let Some(i) = tried.iter().position(|(_, m)| self.measured_ok(m)) {
            let (prediction, measured) = tried.remove(i);
            return Outcome::Found {
                prediction,
                measured,
                tried,
                candidates: preds,
            };
        }
        let shortfalls = if tried.is_empty() {
            self.predicted_shortfalls(&preds)
        } else {
            self.measured_shortfalls(&tried)
        };
        Outcome::NotMet {
            shortfalls,
            tried,
            admissible: preds.iter().filter(|p| admissible(p)).count(),
            unstable: preds
                .iter()
                .filter(|p| p.judge == Judge::Averaged)
                .filter(|p| p.slowest.re.is_nan() || p.slowest.re >= 0.0)
                .count(),
            by_orbit,
            orbit_unstable: preds
                .iter()
                .filter_map(|p| p.orbit.as_ref())
                .filter(|o| o.stability != Some(Stability::Stable))
                .count(),
            orbit_off_target: preds
                .iter()
                .filter_map(|p| p.orbit.as_ref())
                .filter(|o| o.stability == Some(Stability::Stable) && o.offset >= o.band)
                .count(),
            candidates: preds,
        }
    }

    /// For each target: the best predicted value among admissible candidates that meet the
    /// other targets (with the margin). A target listed with `best` ≤ `wanted`·margin is met on
    /// its own but not together with the others.
    fn predicted_shortfalls(&self, preds: &[Prediction]) -> Vec<Shortfall> {
        let t = &self.targets;
        let settle_ok = |p: &Prediction| p.settle.is_some_and(|s| s <= MARGIN * t.settle);
        let ripple_ok = |p: &Prediction| t.ripple.map_or(true, |r| p.ripple <= MARGIN * r);
        let force_ok = |p: &Prediction| t.max_force.map_or(true, |u| p.force <= MARGIN * u);
        let best = |target: &'static str,
                    wanted: f64,
                    value: &dyn Fn(&Prediction) -> f64,
                    others: &dyn Fn(&Prediction) -> bool| {
            preds
                .iter()
                .filter(|p| admissible(p) && others(p))
                .min_by(|a, b| value(a).total_cmp(&value(b)))
                .map(|p| Shortfall {
                    target,
                    wanted,
                    best: value(p),
                    at: p.values.clone(),
                    measured: false,
                })
                .unwrap_or(Shortfall {
                    target,
                    wanted,
                    best: f64::INFINITY,
                    at: Vec::new(),
                    measured: false,
                })
        };
        let mut out = vec![best(
            "settling time (s)",
            t.settle,
            &|p| p.settle.unwrap_or(f64::INFINITY),
            &|p| ripple_ok(p) && force_ok(p),
        )];
        if let Some(r) = t.ripple {
            out.push(best("ripple", r, &|p| p.ripple, &|p| {
                settle_ok(p) && force_ok(p)
            }));
        }
        if let Some(u) = t.max_force {
            out.push(best("peak force", u, &|p| p.force, &|p| {
                settle_ok(p) && ripple_ok(p)
            }));
        }
        out
    }

    fn measured_shortfalls(&self, tried: &[(Prediction, Measured)]) -> Vec<Shortfall> {
        let t = &self.targets;
        let mut out = Vec::new();
        let mut push = |target, wanted, v: &dyn Fn(&Measured) -> f64| {
            if let Some((p, m)) = tried.iter().min_by(|a, b| v(&a.1).total_cmp(&v(&b.1))) {
                if v(m) > wanted {
                    out.push(Shortfall {
                        target,
                        wanted,
                        best: v(m),
                        at: p.values.clone(),
                        measured: true,
                    });
                }
            }
        };
        push("settling time (s)", t.settle, &|m| {
            m.settle.unwrap_or(f64::INFINITY)
        });
        if let Some(r) = t.ripple {
            push("ripple", r, &|m| m.ripple);
        }
        if let Some(u) = t.max_force {
            push("peak force", u, &|m| m.force);
        }
        out
    }

    /// The knobs' values of a case as `name = value` text.
    pub fn describe(&self, values: &[f64]) -> String {
        self.knobs
            .iter()
            .zip(values)
            .map(|(k, v)| format!("{} = {}", k.name, sig(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The tuned model file's text for a proposal.
    pub fn tuned_text(
        &self,
        p: &Prediction,
        m: &Measured,
        command: &str,
    ) -> anyhow::Result<String> {
        let model = &self.sweep.model;
        let changed: Vec<(&Knob, f64)> = self
            .knobs
            .iter()
            .zip(p.values.iter().copied())
            .filter(|(k, v)| k.own.to_bits() != v.to_bits())
            .collect();
        let changes: Vec<(Slot, f64)> = changed.iter().map(|(k, v)| (k.slot.clone(), *v)).collect();
        let mut was: Vec<String> = changed
            .iter()
            .map(|(k, v)| format!("{} {} -> {}", k.name, sig(k.own), sig(*v)))
            .collect();
        if was.is_empty() {
            was.push("the file's own gains already meet the targets".into());
        }
        let source = match p.judge {
            Judge::Averaged => "the averaged system".to_string(),
            Judge::Orbit => format!(
                "the exact periodic orbit (averaging does not hold: largest validity indicator {})",
                sig(p.validity)
            ),
        };
        let header = format!(
            "# Tuned by `{command}`: {}.\n\
             # Predicted from {source}: settling {} s, ripple {}; measured by a full-loop \
             run: settling {} s, ripple {}.\n\
             # Everything below is the original file with those gains replaced.\n",
            was.join(", "),
            opt(p.settle),
            sig(p.ripple),
            opt(m.settle),
            sig(m.ripple),
        );
        file::tuned_text(&self.sweep.text, &header, model, &changes).map_err(bad)
    }
}

/// `per` log-spaced values from lo to hi, the one nearest the model file's value replaced by it
/// (so a gain left alone is the file's number exactly).
pub fn grid(k: &Knob, per: usize) -> Vec<f64> {
    let last = (per - 1) as f64;
    let (a, b) = (k.lo.abs().ln(), k.hi.abs().ln());
    let mut v: Vec<f64> = (0..per)
        .map(|i| k.lo.signum() * (a + (b - a) * i as f64 / last).exp())
        .collect();
    v[0] = k.lo;
    v[per - 1] = k.hi;
    if k.own != 0.0 && k.own >= k.lo && k.own <= k.hi {
        let near = |x: &f64| (x / k.own).abs().ln().abs();
        if let Some(i) = (0..per).min_by(|&i, &j| near(&v[i]).total_cmp(&near(&v[j]))) {
            v[i] = k.own;
        }
    }
    v
}

/// Stable by its judge: the averaged linearization inside the validity region, or the exact
/// orbit with its mean in the settling band.
pub fn admissible(p: &Prediction) -> bool {
    match &p.orbit {
        None => p.slowest.re < 0.0 && p.validity < verify::validity::FAILS_FROM,
        Some(o) => o.admissible(),
    }
}

/// Periods of the loop run from the initial state for Newton's first guess of an orbit-judged
/// candidate: short, so that one candidate costs milliseconds (averaging's equilibrium is the
/// second guess).
pub const ORBIT_WARM_UP_PERIODS: usize = 200;

/// The fewest warm-up periods, however short the horizon.
pub const ORBIT_MIN_WARM_UP_PERIODS: usize = 10;

/// The shooting settings of an orbit-judged candidate: looser than `vocesc orbit`'s (a verdict
/// on stability, offset and decay rate, not a reference orbit), and a coarser dense period.
pub fn orbit_settings() -> Settings {
    Settings {
        rtol: 1e-9,
        atol: 1e-11,
        tolerance: 1e-7,
        max_iterations: 20,
        samples: 256,
        max_steps: 200_000,
        ..Settings::default()
    }
}

/// The exact orbit of `model`: Newton from the loop's state after [`ORBIT_WARM_UP_PERIODS`]
/// periods (at most a quarter of simulation.t_end, at least [`ORBIT_MIN_WARM_UP_PERIODS`]), then from averaging's equilibrium `equilibrium` (when there is one). The reasons
/// each start failed, when none converged.
pub fn exact_orbit(model: &Model, equilibrium: Option<&[f64]>) -> Result<Orbit, String> {
    let settings = orbit_settings();
    let mut map = PeriodMap::new(model, settings.options()).map_err(|e| e.to_string())?;
    let mut guesses: Vec<(&str, Vec<f64>)> = Vec::new();
    let mut why = Vec::new();
    // At most a quarter of the run's horizon: a low-ω candidate's 200 periods can be longer than
    // the run itself (the flapper at ω = 16.5: 76 s against t_end = 25 s).
    let quarter = (model.simulation.t_end / 4.0 / map.period()).ceil() as usize;
    let periods = ORBIT_WARM_UP_PERIODS
        .min(quarter)
        .max(ORBIT_MIN_WARM_UP_PERIODS);
    match warm_up(&mut map, model, periods) {
        Ok(x) => guesses.push(("the warm-up", x)),
        Err(e) => why.push(format!("the warm-up diverged ({e})")),
    }
    if let Some(eq) = equilibrium.filter(|e| e.iter().all(|v| v.is_finite())) {
        let mut x = eq.to_vec();
        for (i, c) in map.cyclic().iter().enumerate() {
            if *c {
                x[i] = 0.0;
            }
        }
        guesses.push(("averaging's equilibrium", x));
    }
    for (what, guess) in &guesses {
        match find_orbit(&mut map, guess, &settings) {
            Ok(orbit) => return Ok(orbit),
            Err(e) => why.push(format!("from {what}: {e}")),
        }
    }
    if why.is_empty() {
        why.push("no starting guess".into());
    }
    Err(why.join("; "))
}

/// Judge a candidate where averaging does not hold by its exact orbit (module doc, step 2).
fn predict_by_orbit(
    model: &Model,
    options: &vocesc_core::RunOptions,
    case: usize,
    values: Vec<f64>,
    distance: f64,
    validity: f64,
) -> Prediction {
    let n = model.n();
    let q0 = &model.initial.q;
    let d0 = distance_to_target(model, q0);
    let band = 0.05 * d0;
    // Averaging's linearization, for the table only (it does not decide here).
    let lin = linear::linearize(model, options.average_nodes).ok();
    let slowest = lin
        .as_ref()
        .map_or(nalgebra::Complex::new(f64::NAN, f64::NAN), |l| l.slowest);
    let sigma = -slowest.re;
    let linear_settle = if sigma > 0.0 && d0 > 0.0 {
        (d0 / band).ln() / sigma
    } else {
        f64::INFINITY
    };
    let mut p = Prediction {
        case,
        values,
        slowest,
        linear_settle,
        settle: None,
        ripple: f64::INFINITY,
        force: f64::INFINITY,
        validity,
        distance,
        judge: Judge::Orbit,
        orbit: None,
    };
    let equilibrium = lin
        .as_ref()
        .filter(|l| l.residual <= 1e-6)
        .map(|l| &l.equilibrium[..]);
    let orbit = match exact_orbit(model, equilibrium) {
        Ok(o) => o,
        Err(why) => {
            p.orbit = Some(OrbitVerdict {
                stability: None,
                offset: f64::NAN,
                band,
                decay_rate: f64::NAN,
                max_multiplier: f64::NAN,
                failure: Some(why),
            });
            return p;
        }
    };
    let mean = &orbit.mean[..n];
    let offset = distance_to_target(model, mean);
    let verdict = OrbitVerdict {
        stability: Some(orbit.stability.clone()),
        offset,
        band,
        decay_rate: orbit.decay_rate,
        max_multiplier: orbit.max_multiplier,
        failure: None,
    };
    if verdict.admissible() && orbit.decay_rate > 0.0 {
        // The slowest mode brings the period mean from ‖q0 − q̄‖ to within band − offset of
        // q̄; the loop's trailing period means lag by T/2, as on the averaged path.
        let start: f64 = model
            .minimizer
            .iter()
            .zip(q0.iter().zip(mean))
            .filter_map(|(t, (q, m))| t.map(|_| (q - m).powi(2)))
            .sum::<f64>()
            .sqrt();
        // Kept past t_end (unlike the averaged run's, which ends there), so that a shortfall
        // can say how far off a slow orbit is; a target is never beyond t_end.
        p.settle =
            Some((start / (band - offset)).ln().max(0.0) / orbit.decay_rate + orbit.period / 2.0);
    }
    p.ripple = orbit_ripple(&orbit, n);
    p.force = orbit_force(model, &orbit);
    p.orbit = Some(verdict);
    p
}

/// The largest peak-to-peak ripple of a position over the orbit; a cyclic position's about its
/// advance (as the loop's metrics take it).
fn orbit_ripple(orbit: &Orbit, n: usize) -> f64 {
    let ripple = orbit.ripple();
    let samples = &orbit.period_samples;
    let rows = samples.len();
    (0..n)
        .map(|i| match orbit.drift[i] {
            None => ripple[i],
            Some(_) if rows > 1 => {
                let first = samples.row(0)[i];
                let slope = (samples.row(rows - 1)[i] - first) / (rows - 1) as f64;
                let (lo, hi) = (0..rows)
                    .map(|r| samples.row(r)[i] - slope * r as f64)
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                        (lo.min(v), hi.max(v))
                    });
                hi - lo
            }
            Some(_) => 0.0,
        })
        .fold(0.0, f64::max)
}

/// Peak |u_i| = |c_i û + a_i ω cos ωt| over the orbit (the transient's is not predicted; the
/// full-loop run measures it).
fn orbit_force(model: &Model, orbit: &Orbit) -> f64 {
    let n = model.n();
    let Ok(law) = vocesc_core::EscLaw::from_model(model) else {
        return f64::INFINITY;
    };
    let s = &orbit.period_samples;
    let mut peak = 0.0f64;
    for r in 0..s.len() {
        let row = s.row(r);
        let d = law.dither(s.t[r]);
        for i in 0..n {
            peak = peak.max(law.force(i, row[2 * n], d).abs());
        }
    }
    peak
}

/// ‖q − q*‖ over the coordinates with a minimizer (the loop's settling distance).
fn distance_to_target(model: &Model, q: &[f64]) -> f64 {
    model
        .minimizer
        .iter()
        .zip(q)
        .filter_map(|(t, q)| t.map(|t| (q - t).powi(2)))
        .sum::<f64>()
        .sqrt()
}

/// max_i max_t |c_i ū| + √((c_i k J(q̄))² + (a_i ω)²) along the averaged trajectory: û of the loop
/// is ū plus the dither's k J sin ωt, and the dither force a_i ω cos ωt is in quadrature with it.
fn predicted_force(model: &Model, traj: &vocesc_core::integrate::Trajectory) -> f64 {
    let n = model.n();
    let (c, a) = (model.gains.c_values(), model.gains.a_values());
    let (k, w) = (model.gains.k.value, model.gains.omega.value);
    let Ok(mut plant) = Plant::new(model) else {
        return f64::INFINITY;
    };
    let mut peak = 0.0f64;
    for r in 0..traj.len() {
        let row = traj.row(r);
        let j = plant.j(&row[..n]);
        let u = row[2 * n];
        for i in 0..n {
            peak = peak.max((c[i] * u).abs() + (c[i] * k * j).hypot(a[i] * w));
        }
    }
    peak
}

/// Wall time (s) the predictions of one search may take before the rest are left unpredicted.
pub const PREDICTION_SECONDS: f64 = 12.0;

/// Adaptive steps of one prediction's averaged run before it falls back to fixed-step RK4.
pub const PREDICTION_STEP_BUDGET: u64 = 20_000;

/// The measured values of a completed run.
pub fn measured(run: &vocesc_core::Run) -> Measured {
    measured_with(
        run,
        &crate::settle::Slowest::of(&run.model, run.options.average_nodes),
    )
}

/// [`measured`], its settling time held to the rule with the slowest mode `slowest`.
pub fn measured_with(run: &vocesc_core::Run, slowest: &crate::settle::Slowest) -> Measured {
    let n = run.model.n();
    let law = match vocesc_core::EscLaw::from_model(&run.model) {
        Ok(l) => l,
        Err(e) => {
            return Measured {
                settle: None,
                ripple: f64::INFINITY,
                force: f64::INFINITY,
                failure: Some(e.to_string()),
            }
        }
    };
    let out = &run.full.output;
    let mut force = 0.0f64;
    for r in 0..out.len() {
        let row = out.row(r);
        let d = law.dither(out.t[r]);
        for i in 0..n {
            force = force.max(law.force(i, row[2 * n], d).abs());
        }
    }
    // A settling time counts only when the settling rule accepts it (src/settle.rs).
    Measured {
        settle: crate::settle::proven(
            run.metrics.settling_time,
            run.options.t_end,
            run.options.period(),
            slowest,
        ),
        ripple: run.metrics.ripple.iter().copied().fold(0.0, f64::max),
        force,
        failure: None,
    }
}

/// Four significant digits.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("(not settled)".into(), |t| format!("{t:.3}"))
}
