//! The tuning problem ([`Tuner`]: the grid of candidates as a sweep, and the targets) and its
//! search: predict every candidate, nearest the model file's gains first, then confirm the
//! nearest passing ones by full-loop runs.

use std::path::Path;

use rayon::prelude::*;
use vocesc_core::orbit::Stability;
use vocesc_core::Model;

use crate::settle::Slowest;
use crate::sweep::Sweep;
use crate::tune::knob::{default_knobs, grid, parse_knob, Knob};
use crate::tune::measure::{measured, measured_with, Measured};
use crate::tune::prediction::{admissible, Judge, Prediction};
use crate::tune::{averaged, orbit};

/// Predicted values must be within this fraction of a target to count as meeting it.
pub const MARGIN: f64 = 0.9;
/// How many of the nearest predicted candidates are run as full loops.
pub const CONFIRM: usize = 4;
/// About how many grid points the averaged search visits.
pub const GRID_POINTS: usize = 1000;

/// Wall time (s) the predictions of one search may take before the rest are left unpredicted.
pub const PREDICTION_SECONDS: f64 = 12.0;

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

    /// Predict case `case`: from the averaged system, or, where averaging does not hold (largest
    /// validity indicator ≥ [`verify::validity::FAILS_FROM`]), from its exact orbit. `None` when
    /// the case's model is refused.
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
            return Some(orbit::predict(
                &model, &options, case, values, distance, validity,
            ));
        }
        averaged::predict(&model, &options, case, values, distance, validity)
    }

    /// Whether a prediction meets every target with the margin.
    pub fn predicted_ok(&self, p: &Prediction) -> bool {
        admissible(p)
            && p.settle.is_some_and(|t| t <= MARGIN * self.targets.settle)
            && self.targets.ripple.is_none_or(|r| p.ripple <= MARGIN * r)
            && self.targets.max_force.is_none_or(|u| p.force <= MARGIN * u)
    }

    /// Whether a measurement meets every target.
    pub fn measured_ok(&self, m: &Measured) -> bool {
        m.failure.is_none()
            && m.settle.is_some_and(|t| t <= self.targets.settle)
            && self.targets.ripple.is_none_or(|r| m.ripple <= r)
            && self.targets.max_force.is_none_or(|u| m.force <= u)
    }

    /// Run candidate `p` as a full loop, as `vocesc simulate` runs its model file, holding it to
    /// the settling rule with the slowest mode of its judge: the averaged linearization's, or,
    /// when the exact orbit judged it, the orbit's Floquet decay rate.
    pub fn measure_prediction(&self, p: &Prediction) -> Measured {
        match &p.orbit {
            Some(o) if o.decay_rate > 0.0 => {
                self.measure_with(p.case, Some(Slowest::Decays { re: -o.decay_rate }))
            }
            _ => self.measure(p.case),
        }
    }

    /// Run case `case` as a full loop, as `vocesc simulate` runs its model file.
    pub fn measure(&self, case: usize) -> Measured {
        self.measure_with(case, None)
    }

    /// [`Tuner::measure`] with the settling rule's slowest mode given (`None`: the averaged
    /// linearization's).
    fn measure_with(&self, case: usize, slowest: Option<Slowest>) -> Measured {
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
        let ripple_ok = |p: &Prediction| t.ripple.is_none_or(|r| p.ripple <= MARGIN * r);
        let force_ok = |p: &Prediction| t.max_force.is_none_or(|u| p.force <= MARGIN * u);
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
}
