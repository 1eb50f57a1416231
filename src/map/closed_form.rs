//! The closed form's trajectory, integrated once per k of a map and shared along the ω axis: the
//! closed form Z + Σ ⟨sin^j⟩/j!·ad^j Z is a first-order average, which ω does not enter, so the
//! cases of one k share one trajectory, to the bit (docs/map.md).

use std::sync::{Arc, Mutex};

use vocesc_core::average::{Autonomous, AveragedField};
use vocesc_core::integrate::{integrate, IntegrateError, Options, Trajectory};
use vocesc_core::model::DEFAULT_MAX_STEP;
use vocesc_core::simulate::averaged_step_budget;
use vocesc_core::Model;

use super::case::Derived;

/// What integrating the closed form gave: the trajectory, the integrator's error, or (outer
/// error) why there is no closed form for this model.
pub type Outcome = Result<Result<Trajectory, IntegrateError>, String>;

/// The closed form integrated on `times`: adaptively (as `simulate` integrates an averaged
/// system) where it is smooth, within [`averaged_step_budget`]'s floor, then, past that budget,
/// with fixed RK4 steps of 1e-4 s (as `simulate`'s averaged run falls back); with fixed RK4 steps
/// of 1e-4 s from the start where it has kinks (it has no fast time scale: ω does not enter it).
/// The fixed steps are budgeted too (the steps to the last time, and 1% more). The outer error:
/// no closed form for this model, the Taylor form is not its averaged system (the bracket series
/// diverges or has not converged at the cut: verify's [`verify::series`]; the exact column is
/// the averaged system then), or the closed form was not resolved within the budget.
pub fn integrate_on(model: &Model, derived: &Derived, times: &[f64], bound: f64) -> Outcome {
    let d = derived
        .as_ref()
        .map_err(|e| format!("no closed form: {e}"))?;
    if let Some(problem) = d.series.problem() {
        return Err(format!(
            "not integrated: {problem}, so the Taylor form is not the averaged system (the exact \
             average is)"
        ));
    }
    let m = verify::symbolic_gains(model);
    let mut field = verify::average::ClosedForm::new(&m, &d.averaged, &verify::averaged_label(d))
        .map_err(|e| format!("the closed form does not compile: {e}"))?;
    let h = DEFAULT_MAX_STEP;
    let span = times.last().copied().unwrap_or(0.0);
    let fixed_steps = ((span / h).ceil() as u64).saturating_mul(101) / 100 + 1;
    let fixed = Options::rk4(h)
        .with_bound(bound)
        .with_max_steps(fixed_steps);
    let adaptive =
        vocesc_core::lifted::averaged_options(bound).with_max_steps(averaged_step_budget(0));
    let x0 = model.initial_state();
    let piecewise = field.piecewise_smooth();
    let mut run = |opts: &Options| {
        integrate(
            &mut Autonomous(&mut field as &mut dyn AveragedField),
            0.0,
            &x0,
            times,
            opts,
        )
        .map(|(t, _)| t)
    };
    if piecewise {
        return Ok(run(&fixed));
    }
    match run(&adaptive) {
        Err(IntegrateError::TooManySteps { max_steps, .. }) => match run(&fixed) {
            Err(e @ IntegrateError::TooManySteps { .. }) => Err(format!(
                "not resolved within the budget: the adaptive method exceeded {max_steps} steps, \
                 then fixed-step RK4 (h = {h:e} s): {e}"
            )),
            other => Ok(other),
        },
        other => Ok(other),
    }
}

/// What a trajectory was computed for: everything it depends on but the model file itself
/// (the same for every case of a map).
#[derive(Clone, Debug, PartialEq)]
struct Key {
    k: u64,
    times: Vec<f64>,
    bound: u64,
}

/// One computed trajectory and what it was computed for.
type Entry = (Key, Arc<Outcome>);

/// Closed-form trajectories of one map, by k (shared by the map's worker threads).
#[derive(Clone, Debug, Default)]
pub struct Cache {
    done: Arc<Mutex<Vec<Entry>>>,
}

impl Cache {
    /// The closed form of `model` (a case of the map: its k) on `times`: computed on the first
    /// call for this k, times and bound, shared afterwards. Two threads asking for one k at once
    /// may both compute it (the same bits); neither waits for the other.
    pub fn get(&self, model: &Model, derived: &Derived, times: &[f64], bound: f64) -> Arc<Outcome> {
        let key = Key {
            k: model.gains.k.value.to_bits(),
            times: times.to_vec(),
            bound: bound.to_bits(),
        };
        let lock = || self.done.lock().unwrap_or_else(|p| p.into_inner());
        if let Some((_, o)) = lock().iter().find(|(k, _)| *k == key) {
            return o.clone();
        }
        let o = Arc::new(integrate_on(model, derived, times, bound));
        lock().push((key, o.clone()));
        o
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::map::case::derive;

    fn model(name: &str) -> Model {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("models")
            .join(format!("{name}.toml"));
        Model::load(&path).unwrap()
    }

    fn with_k(m: &Model, k: f64) -> Model {
        let mut m = m.clone();
        m.gains.k = vocesc_core::model::Value {
            expr: vocesc_core::expr::Expr::Num(k),
            value: k,
        };
        m
    }

    fn bits(o: &Outcome) -> Vec<u64> {
        let t = o.as_ref().unwrap().as_ref().unwrap();
        t.x.iter().map(|v| v.to_bits()).collect()
    }

    /// The premise of the cache: the closed form's trajectory is the same at every ω, to the
    /// bit (a smooth model, integrated adaptively, and one with kinks, at fixed steps), and it
    /// does depend on k (so the cache must key on it).
    #[test]
    fn the_closed_form_does_not_depend_on_omega_but_on_k() {
        let times: Vec<f64> = (0..=20).map(|i| i as f64 * 0.025).collect();
        for name in ["mass_spring", "flapper"] {
            let m = model(name);
            let d = derive(&m);
            let omega = m.gains.omega.value;
            let at = |w: f64, k: f64| {
                let case = vocesc_core::simulate::with_omega(&with_k(&m, k), w);
                integrate_on(&case, &d, &times, 1e12)
            };
            let k = m.gains.k.value;
            let own = bits(&at(omega, k));
            assert_eq!(own.len(), times.len() * m.state_names().len(), "{name}");
            for w in [omega / 4.0, 16.0 * omega, 256.0 * omega] {
                assert_eq!(bits(&at(w, k)), own, "{name} at ω = {w}");
            }
            assert_ne!(bits(&at(omega, 2.0 * k)), own, "{name}: k ×2");
            // The cache gives what it was asked for, and keeps k apart.
            let cache = Cache::default();
            for kk in [k, 2.0 * k, k] {
                let case = with_k(&m, kk);
                assert_eq!(
                    bits(&cache.get(&case, &d, &times, 1e12)),
                    bits(&at(omega, kk)),
                    "{name}: cached k = {kk}"
                );
            }
            assert_eq!(
                cache.done.lock().unwrap().len(),
                2,
                "{name}: one entry per k"
            );
        }
    }

    /// A divergent bracket series (models/zoo/stribeck.toml: tanh(50·ẋ) has radius π/100 in ẋ,
    /// the dither sweeps ±0.5) is not integrated as if it were the averaged system: the case
    /// says why instead (on main, its adaptive integration ran for minutes without a budget).
    #[test]
    fn a_divergent_series_is_not_integrated() {
        let m = model("zoo/stribeck");
        let times: Vec<f64> = (0..=20).map(|i| i as f64).collect();
        match integrate_on(&m, &derive(&m), &times, 1e12) {
            Err(why) => assert!(
                why.starts_with(
                    "not integrated: the Taylor form diverges here: tanh(50*x_dot) has radius 0.0314"
                ),
                "{why}"
            ),
            Ok(r) => panic!("integrated: {:?}", r.map(|t| t.len())),
        }
    }

    /// The adaptive run has a budget: a spring of ω_n = 2·10⁴ rad/s (α = 4·10⁸) needs more than
    /// 20 s · 2·10⁴ / 3.3 ≈ 1.2·10⁵ DP5 steps (its stability limit alone), past the 10⁵ floor of
    /// `averaged_step_budget`, so the closed form is integrated again with fixed-step RK4 at
    /// 1e-4 s (stable: h·ω_n = 2 < 2.8): the result is that RK4 run, to the bit (the
    /// unbudgeted adaptive run gives other bits).
    #[test]
    fn the_adaptive_run_falls_back_past_its_budget() {
        let src = "[parameters]\nalpha = 4e8\n[plant]\ncoordinates = [\"x\"]\n\
                   f = [\"-alpha*x - 2*x_dot\"]\nJ = \"(x - 1)^2\"\n[esc]\nc = [3]\na = [0.3]\n\
                   k = 5\nomega = 50\n[initial]\nq = [0.001]\n[simulation]\nt_end = 20\n";
        let m = Model::parse(src, "stiff.toml", "stiff").unwrap();
        let times: Vec<f64> = (0..=20).map(|i| i as f64).collect();
        let d = derive(&m);
        let got = integrate_on(&m, &d, &times, 1e12);
        let d = d.unwrap();
        let mut field = verify::average::ClosedForm::new(
            &verify::symbolic_gains(&m),
            &d.averaged,
            &verify::averaged_label(&d),
        )
        .unwrap();
        let (rk4, _) = integrate(
            &mut Autonomous(&mut field as &mut dyn AveragedField),
            0.0,
            &m.initial_state(),
            &times,
            &Options::rk4(DEFAULT_MAX_STEP).with_bound(1e12),
        )
        .unwrap();
        assert_eq!(
            bits(&got),
            rk4.x.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
    }
}
