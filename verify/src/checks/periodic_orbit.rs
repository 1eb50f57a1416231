//! Check 7: the loop's exact periodic steady state (core's [`vocesc_core::orbit`]) at ω, 2ω and
//! 4ω, against what averaging predicts for it — check 4's averaged equilibrium against the orbit's
//! mean, the predicted ripple against its peak-to-peak, the averaged decay rate against the Floquet
//! rate −ln max|μ|/T — with the observed orders in 1/ω (at least [`MIN_ORDER`]).
//!
//! The one idea: an error already at the orbit's own accuracy (its Newton residual and the
//! integrator's tolerance, amplified by 1/|1 − max|μ||) has no order to measure, so such a
//! criterion holds and says so; an orbit that is not found leaves the check undetermined. Cost is
//! bounded by [`MAX_ITERATIONS`], [`MAX_STEPS_PER_PERIOD`] and [`BUDGET_SECONDS`].

use std::time::Instant;

use vocesc_core::integrate::integrate;
use vocesc_core::lifted::{Lift, DEFAULT_PHASES};
use vocesc_core::orbit::{find_orbit, Orbit, PeriodMap, Settings, Stability};
use vocesc_core::{ClosedLoop, EscLaw, Plant};

use super::trajectories::order;
use super::{compared, g, AveragedEquilibrium, CheckResult, Context};

/// Lowest acceptable observed order of each error (theory: 2 for the mean and the ripple, at
/// least 1 for the decay rate; check 3 asks the same of the trajectories).
pub const MIN_ORDER: f64 = 0.7;

/// The multiples of the model's ω at which the orbit is computed.
pub const FACTORS: [f64; 3] = [1.0, 2.0, 4.0];

/// Suffixes of the per-ω numbers.
const SUFFIX: [&str; 3] = ["1w", "2w", "4w"];

/// Newton iterations per guess (from a good guess it converges in a handful).
pub const MAX_ITERATIONS: usize = 20;

/// Integrator steps per period (DOP853 at rtol 1e-11 takes tens to hundreds on a smooth loop);
/// a stiff loop stops here, and its orbit is not found.
pub const MAX_STEPS_PER_PERIOD: u64 = 20_000;

/// Wall time after which no further guess is tried (the check is meant to cost well under it).
pub const BUDGET_SECONDS: f64 = 1.0;

/// How far above the orbit's own accuracy an error must be for its order to mean anything.
pub const FLOOR_FACTOR: f64 = 100.0;

/// Relative accuracy of the orbit's ripple (extrema of 1024 samples refined by parabolas).
pub const RIPPLE_ACCURACY: f64 = 1e-7;

/// Fraction of the largest predicted ripple below which a coordinate's prediction counts as
/// none (its relative error is taken against this instead).
pub const RIPPLE_FLOOR: f64 = 1e-4;

/// The settings of the orbits: core's defaults within this check's budget.
pub fn settings() -> Settings {
    Settings {
        max_iterations: MAX_ITERATIONS,
        max_steps: MAX_STEPS_PER_PERIOD,
        ..Settings::default()
    }
}

/// One orbit and what it is set against.
struct AtOmega {
    omega: f64,
    orbit: Orbit,
    /// Which guess Newton converged from.
    from: &'static str,
    /// Ripple of each q_i (a cyclic position's with its drift taken out).
    ripple: Vec<f64>,
    /// 2|A_i|/ω.
    leading: Vec<f64>,
    /// The lifted trajectory's ripple at the averaged equilibrium (None without one).
    lifted: Option<Vec<f64>>,
}

/// A state at dither phase 0 from which Newton may start.
type Guess = (&'static str, Vec<f64>);

/// The lifted averaged equilibrium at phase 0: z* + w(0, z*)/ω.
fn lifted_start(model: &vocesc_core::Model, law: &EscLaw, z: &[f64]) -> Option<Vec<f64>> {
    let plant = Plant::new(model).ok()?;
    let mut lift = Lift::new(plant, law.clone(), DEFAULT_PHASES).ok()?;
    let mut out = vec![0.0; z.len()];
    lift.lift_state(0.0, z, &mut out);
    out.iter().all(|v| v.is_finite()).then_some(out)
}

/// The full loop's last state (run at this ω) carried on to the next period boundary.
fn run_end(cx: &Context, factor: f64, law: &EscLaw, settings: &Settings) -> Option<Vec<f64>> {
    let run = cx.run_at(factor).ok()?;
    let (t, x) = run.full.output.last()?;
    let period = law.period();
    let next = (t / period).ceil() * period;
    let plant = Plant::new(cx.model).ok()?;
    let mut closed = ClosedLoop::from_parts(plant, law.clone()).ok()?;
    if next - t <= 0.0 {
        return Some(x.to_vec());
    }
    let (traj, _) = integrate(&mut closed, t, x, &[next], &settings.options()).ok()?;
    traj.last().map(|(_, x)| x.to_vec())
}

/// Peak-to-peak ripple of q_i over the orbit; a cyclic position's is taken with its drift
/// (linear in t over the period) removed.
fn ripple(orbit: &Orbit, n: usize) -> Vec<f64> {
    let full = orbit.ripple();
    (0..n)
        .map(|i| match orbit.drift[i] {
            None => full[i],
            Some(d) => {
                let s = &orbit.period_samples;
                let (lo, hi) = (0..s.len()).fold((f64::INFINITY, f64::NEG_INFINITY), |a, k| {
                    let v = s.row(k)[i] - d * s.t[k] / orbit.period;
                    (a.0.min(v), a.1.max(v))
                });
                hi - lo
            }
        })
        .collect()
}

/// The orbit's own accuracy in a fixed point: (residual or integrator tolerance) amplified by
/// 1/|1 − max|μ|| (a slowly contracting map leaves its fixed point less sharply defined).
fn fixed_point_floor(orbit: &Orbit) -> f64 {
    let gap = (1.0 - orbit.max_multiplier).abs().max(1e-6);
    let gap = if gap.is_finite() { gap } else { 1e-6 };
    FLOOR_FACTOR * orbit.residual.max(orbit.settings.rtol) / gap
}

/// The accuracy of the Floquet rate: of the multipliers (the variational equations to the
/// integrator's tolerance; differences of P to it over their step, 1e-6), over |μ|·T.
fn rate_floor(orbit: &Orbit) -> f64 {
    let dmu = match orbit.jacobian {
        vocesc_core::orbit::JacobianMethod::Variational => orbit.settings.rtol,
        vocesc_core::orbit::JacobianMethod::FiniteDifferences => orbit.settings.rtol / 1e-6,
    };
    FLOOR_FACTOR * dmu / (orbit.max_multiplier * orbit.period)
}

/// Record an order sub-criterion on errors at two ω: holds when the error falls at least at
/// [`MIN_ORDER`], or when it is already at its floor (the order is then undefined, and said so).
fn order_criterion(
    r: &mut CheckResult,
    id: &'static str,
    what: &str,
    (a, b): (f64, f64),
    (floor_a, floor_b): (f64, f64),
    missing: Option<&str>,
) {
    let p = order(a, b);
    // An order is reported only where it is measured (NaN: no prediction, or at the floor).
    let measured = missing.is_none() && a > floor_a && b > floor_b;
    r.num(id, if measured { p } else { f64::NAN });
    let (holds, text) = if let Some(why) = missing {
        (false, format!("{what}: no prediction ({why})"))
    } else if !(a.is_finite() && b.is_finite()) {
        (false, format!("{what}: an error is not finite"))
    } else if a <= floor_a {
        (
            true,
            format!(
                "{what}: error {} already at the orbit's accuracy {}: order undefined",
                g(a),
                g(floor_a)
            ),
        )
    } else if b <= floor_b {
        (
            true,
            format!(
                "{what}: error fell from {} to {}, at the orbit's accuracy {} (order ≥ {})",
                g(a),
                g(b),
                g(floor_b),
                g(order(a, floor_b))
            ),
        )
    } else {
        let holds = p >= MIN_ORDER;
        (
            holds,
            format!(
                "{what}: errors {} → {}, observed order {}",
                g(a),
                g(b),
                compared(p, "≥", MIN_ORDER, holds)
            ),
        )
    };
    r.criterion(id, holds, text);
}

/// Run check 7, with check 4's averaged equilibrium computed here ([`super::run_all`] hands it
/// the one check 4 found instead).
pub fn check_periodic_orbit(cx: &Context) -> CheckResult {
    // Check 4's ripple criterion, the only part of it that reads check 3's verdict, is not used.
    let (_, averaged) = super::equilibrium::check_and_equilibrium(cx, None);
    check_against(cx, &averaged)
}

/// Run check 7 against `averaged`, check 4's averaged equilibrium on the same model.
pub(crate) fn check_against(cx: &Context, averaged: &AveragedEquilibrium) -> CheckResult {
    let mut r = CheckResult::new(
        7,
        "periodic_orbit",
        "exact periodic orbit vs averaging's equilibrium, ripple and decay rate at ω, 2ω, 4ω",
    );
    r.criterion = format!(
        "the orbit (shooting, DOP853) is found at ω, 2ω and 4ω; averaging predicts an \
         equilibrium whose stability the orbit shares; the orbit's mean offset from it, its \
         ripple's relative error against 2|A|/ω and the lifted ripple, and its Floquet rate's \
         relative error against the averaged decay rate fall at an observed order ≥ {MIN_ORDER} \
         from ω to 2ω and from 2ω to 4ω (or are at the orbit's accuracy)"
    );
    let start = Instant::now();
    let model = cx.model;
    let n = model.n();
    let names = model.state_names();
    let settings = settings();
    let law = match EscLaw::from_model(model) {
        Ok(l) => l,
        Err(e) => return r.failed(format!("the ESC law: {e}")),
    };
    let mut map = match PeriodMap::new(model, settings.options()) {
        Ok(m) => m,
        Err(e) => return r.failed(format!("the period map: {e}")),
    };
    let cyclic = map.cyclic().to_vec();
    r.details.push(format!(
        "orbits by single shooting: DOP853 rtol {}, atol {}, Newton tolerance {} (scaled \
         residual), at most {MAX_ITERATIONS} iterations per guess and {MAX_STEPS_PER_PERIOD} \
         steps per period; DP by {}",
        g(settings.rtol),
        g(settings.atol),
        g(settings.tolerance),
        map.jacobian_method().words()
    ));
    let z_lift = averaged.quadrature.clone().or(averaged.closed.clone());
    let mut found: Vec<AtOmega> = Vec::new();
    let mut missing: Option<String> = None;
    for factor in FACTORS {
        let omega = factor * cx.options.omega;
        let law_k = match law.with_omega(omega) {
            Ok(l) => l,
            Err(e) => {
                missing = Some(format!("at ω = {}: the ESC law: {e}", g(omega)));
                break;
            }
        };
        map.set_law(law_k.clone());
        // The orbit the loop settles on, followed in ω: the lower ω's orbit first (the same
        // branch), then the full loop's last state (its attractor; the flappers have an unstable
        // orbit near the quadrature average's equilibrium and a stable one beside it), then the
        // lifted averaged equilibrium.
        let mut tried = Vec::new();
        let mut orbit = None;
        for source in 0..3 {
            let guess: Option<Guess> = match source {
                0 => found
                    .last()
                    .map(|prev| ("the orbit at the lower ω", prev.orbit.start.clone())),
                1 => run_end(cx, factor, &law_k, &settings)
                    .map(|x| ("the full loop's last state", x)),
                _ => z_lift
                    .as_ref()
                    .and_then(|z| lifted_start(model, &law_k, z))
                    .map(|x| ("the lifted averaged equilibrium", x)),
            };
            let Some((from, mut guess)) = guess else {
                continue;
            };
            if start.elapsed().as_secs_f64() > BUDGET_SECONDS {
                tried.push(format!("budget of {BUDGET_SECONDS} s spent"));
                break;
            }
            for (i, c) in cyclic.iter().enumerate() {
                if *c {
                    guess[i] = 0.0;
                }
            }
            match find_orbit(&mut map, &guess, &settings) {
                Ok(o) => {
                    orbit = Some((o, from));
                    break;
                }
                Err(e) => tried.push(format!("from {from}: {e}")),
            }
        }
        if orbit.is_some() && !tried.is_empty() {
            r.details.push(format!(
                "ω = {}: Newton failed {}",
                g(omega),
                tried.join("; ")
            ));
        }
        let Some((orbit, from)) = orbit else {
            missing = Some(format!(
                "no orbit at ω = {} ({})",
                g(omega),
                if tried.is_empty() {
                    "no guess".to_string()
                } else {
                    tried.join("; ")
                }
            ));
            break;
        };
        let lifted = z_lift.as_ref().and_then(|z| {
            let mut lift =
                Lift::new(Plant::new(model).ok()?, law_k.clone(), DEFAULT_PHASES).ok()?;
            Some(lift.predicted_ripple(z))
        });
        let leading = law_k.a().iter().map(|a| 2.0 * a.abs() / omega).collect();
        let ripple = ripple(&orbit, n);
        found.push(AtOmega {
            omega,
            from,
            ripple,
            leading,
            lifted,
            orbit,
        });
    }
    r.num("seconds", start.elapsed().as_secs_f64());

    // Per ω: the orbit's numbers.
    for (k, at) in found.iter().enumerate() {
        let s = SUFFIX[k];
        let o = &at.orbit;
        r.num(&format!("residual_{s}"), o.residual);
        r.num(&format!("max_multiplier_{s}"), o.max_multiplier);
        r.num(&format!("floquet_decay_rate_{s}"), o.decay_rate);
        for i in 0..n {
            let q = &names[i];
            if let Some(d) = o.drift[i] {
                r.num(&format!("drift_{q}_{s}"), d);
                r.num(&format!("mean_{}_{s}", names[n + i]), o.mean[n + i]);
            } else {
                r.num(&format!("mean_{q}_{s}"), o.mean[i]);
            }
        }
        r.num(&format!("mean_{}_{s}", names[2 * n]), o.mean[2 * n]);
        for i in 0..n {
            let q = &names[i];
            r.num(&format!("ripple_{q}_{s}"), at.ripple[i]);
            r.num(&format!("predicted_ripple_{q}_{s}"), at.leading[i]);
            if let Some(l) = &at.lifted {
                r.num(&format!("lifted_ripple_{q}_{s}"), l[i]);
            }
        }
        r.details.push(format!(
            "ω = {}: orbit found from {} (residual {}, {} iterations), max|μ| = {} ({}), Floquet \
             rate {} 1/s; mean [{}]; ripple [{}] against 2|A|/ω [{}]{}",
            g(at.omega),
            at.from,
            g(o.residual),
            o.iterations,
            g(o.max_multiplier),
            o.stability.words(),
            g(o.decay_rate),
            (0..2 * n + 1)
                .map(|i| match o.drift.get(i) {
                    Some(Some(d)) => format!("{}: drift {} per period", names[i], g(*d)),
                    _ => format!("{}: {}", names[i], g(o.mean[i])),
                })
                .collect::<Vec<_>>()
                .join(", "),
            at.ripple
                .iter()
                .map(|v| g(*v))
                .collect::<Vec<_>>()
                .join(", "),
            at.leading
                .iter()
                .map(|v| g(*v))
                .collect::<Vec<_>>()
                .join(", "),
            match &at.lifted {
                Some(l) => format!(
                    " and the lifted [{}]",
                    l.iter().map(|v| g(*v)).collect::<Vec<_>>().join(", ")
                ),
                None => String::new(),
            }
        ));
    }
    // Ripple scaling: the orbit's ripple itself falls as 1/ω (order 1).
    if found.len() == 3 {
        for (i, q) in names.iter().enumerate().take(n) {
            let rr: Vec<f64> = found.iter().map(|a| a.ripple[i]).collect();
            r.num(&format!("ripple_scaling_{q}_1w_2w"), order(rr[0], rr[1]));
            r.num(&format!("ripple_scaling_{q}_2w_4w"), order(rr[1], rr[2]));
        }
    }
    if let Some(why) = missing {
        r.undetermined = true;
        r.note = Some(format!(
            "The exact periodic orbit was not computed ({why}), so averaging's predictions are \
             not tested here; this says nothing against them."
        ));
        return r.failed(why);
    }

    // The averaged equilibrium, as check 4 found it.
    let compared_idx: Vec<usize> = (0..n)
        .map(|i| if cyclic[i] { n + i } else { i })
        .chain([2 * n])
        .collect();
    let eq = averaged.closed.as_ref();
    r.criterion(
        "equilibrium_predicted",
        eq.is_some(),
        match eq {
            Some(_) => "the averaged system has an equilibrium (check 4)".to_string(),
            None => "the averaged system has no equilibrium (check 4), the loop has a periodic \
                     orbit"
                .to_string(),
        },
    );
    let averaged_stable = averaged.decay_rate > 0.0;
    let orbit_words: Vec<&str> = found.iter().map(|a| a.orbit.stability.words()).collect();
    let agrees = found.iter().all(|a| match a.orbit.stability {
        Stability::Stable => eq.is_some() && averaged_stable,
        Stability::Unstable => !(eq.is_some() && averaged_stable),
        Stability::Undetermined => true,
    });
    r.criterion(
        "stability_agrees",
        agrees,
        format!(
            "orbit {} at ω, 2ω, 4ω; averaged equilibrium {}",
            orbit_words.join(", "),
            match (eq.is_some(), averaged_stable) {
                (false, _) => "none".to_string(),
                (true, true) => format!("stable (largest Re λ = {})", g(averaged.max_real)),
                (true, false) => format!("not stable (largest Re λ = {})", g(averaged.max_real)),
            }
        ),
    );

    // (a) Mean against the averaged equilibrium.
    let mut mean_err = [f64::NAN; 3];
    let mut mean_floor = [0.0; 3];
    if let Some(x) = eq {
        for &m in &compared_idx {
            r.num(&format!("averaged_{}", names[m]), x[m]);
        }
        for (k, at) in found.iter().enumerate() {
            let o = &at.orbit;
            let mut worst = 0.0f64;
            for &m in &compared_idx {
                let d = o.mean[m] - x[m];
                r.num(&format!("mean_offset_{}_{}", names[m], SUFFIX[k]), d);
                let scaled = d.abs() / (1.0 + x[m].abs());
                worst = worst.max(if scaled.is_nan() {
                    f64::INFINITY
                } else {
                    scaled
                });
            }
            mean_err[k] = worst;
            mean_floor[k] = fixed_point_floor(o);
            r.num(&format!("mean_error_{}", SUFFIX[k]), worst);
        }
        r.details.push(format!(
            "mean against the averaged equilibrium [{}] ({}): largest |mean − x̄*|/(1 + |x̄*|) {} \
             (ω), {} (2ω), {} (4ω)",
            compared_idx
                .iter()
                .map(|&m| g(x[m]))
                .collect::<Vec<_>>()
                .join(", "),
            compared_idx
                .iter()
                .map(|&m| names[m].as_str())
                .collect::<Vec<_>>()
                .join(", "),
            g(mean_err[0]),
            g(mean_err[1]),
            g(mean_err[2])
        ));
    }
    let no_eq = eq
        .is_none()
        .then_some("the averaged system has no equilibrium");
    for (id, (a, b)) in [("mean_order_1w_2w", (0, 1)), ("mean_order_2w_4w", (1, 2))] {
        order_criterion(
            &mut r,
            id,
            "mean offset",
            (mean_err[a], mean_err[b]),
            (mean_floor[a], mean_floor[b]),
            no_eq,
        );
    }

    // (b) Ripple against 2|A|/ω and the lifted prediction.
    let mut ripple_err = [0.0f64; 3];
    for (k, at) in found.iter().enumerate() {
        let largest = at
            .leading
            .iter()
            .chain(at.lifted.iter().flatten())
            .filter(|v| v.is_finite())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let mut worst = 0.0f64;
        for predictions in [Some(&at.leading), at.lifted.as_ref()]
            .into_iter()
            .flatten()
        {
            for (p, m) in predictions.iter().zip(&at.ripple) {
                let scale = p.abs().max(RIPPLE_FLOOR * largest);
                let rel = if scale > 0.0 {
                    (m - p).abs() / scale
                } else {
                    0.0
                };
                worst = worst.max(if rel.is_nan() { f64::INFINITY } else { rel });
            }
        }
        ripple_err[k] = worst;
        r.num(&format!("ripple_error_{}", SUFFIX[k]), worst);
    }
    r.details.push(format!(
        "ripple: largest relative error against 2|A|/ω{} {} (ω), {} (2ω), {} (4ω)",
        if found.iter().all(|a| a.lifted.is_some()) {
            " and the lifted ripple"
        } else {
            " (no averaged equilibrium to lift)"
        },
        g(ripple_err[0]),
        g(ripple_err[1]),
        g(ripple_err[2])
    ));
    for (id, (a, b)) in [
        ("ripple_order_1w_2w", (0, 1)),
        ("ripple_order_2w_4w", (1, 2)),
    ] {
        order_criterion(
            &mut r,
            id,
            "ripple's relative error",
            (ripple_err[a], ripple_err[b]),
            (RIPPLE_ACCURACY, RIPPLE_ACCURACY),
            None,
        );
    }

    // (c) Floquet rate against the averaged decay rate.
    // −Re of the slowest eigenvalue: a growth rate (negative) where the linearization does not
    // decay, set against the orbit's (−ln max|μ|/T < 0 when unstable) all the same.
    let predicted = if eq.is_some() {
        -averaged.max_real
    } else {
        f64::NAN
    };
    r.num("predicted_decay_rate", predicted);
    let mut rate_err = [f64::NAN; 3];
    let mut rate_fl = [0.0; 3];
    for (k, at) in found.iter().enumerate() {
        rate_err[k] = (at.orbit.decay_rate - predicted).abs() / predicted.abs();
        rate_fl[k] = rate_floor(&at.orbit) / predicted.abs();
        r.num(&format!("decay_error_{}", SUFFIX[k]), rate_err[k]);
    }
    // For reference: the quadrature average's linearization (the exact first-order average,
    // where the closed form is a Taylor form that may differ from it at a kink).
    let quadrature_rate = -averaged.quadrature_max_real;
    r.num("quadrature_decay_rate", quadrature_rate);
    for (k, at) in found.iter().enumerate() {
        r.num(
            &format!("quadrature_decay_error_{}", SUFFIX[k]),
            (at.orbit.decay_rate - quadrature_rate).abs() / quadrature_rate.abs(),
        );
    }
    r.details.push(format!(
        "decay rate: averaged linearization {} 1/s (quadrature average's {}); Floquet {} (ω), \
         {} (2ω), {} (4ω) 1/s",
        g(predicted),
        g(quadrature_rate),
        g(found[0].orbit.decay_rate),
        g(found[1].orbit.decay_rate),
        g(found[2].orbit.decay_rate)
    ));
    let no_rate = if eq.is_none() {
        Some("the averaged system has no equilibrium")
    } else if !predicted.is_finite() {
        Some("the eigenvalues of the averaged linearization are unknown")
    } else {
        None
    };
    for (id, (a, b)) in [("decay_order_1w_2w", (0, 1)), ("decay_order_2w_4w", (1, 2))] {
        order_criterion(
            &mut r,
            id,
            "Floquet rate's relative error",
            (rate_err[a], rate_err[b]),
            (rate_fl[a], rate_fl[b]),
            no_rate,
        );
    }
    r.note = Some(note(&r, &found, &names, n));
    r
}

/// The check in words: where the loop settles and whether averaging said so.
fn note(r: &CheckResult, found: &[AtOmega], names: &[String], n: usize) -> String {
    let o = &found[0].orbit;
    let place = (0..n)
        .map(|i| match o.drift[i] {
            Some(d) => format!("{} drifting {} per period", names[i], g(d)),
            None => format!("mean {} = {}", names[i], g(o.mean[i])),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let head = format!(
        "At ω the loop has a{} periodic orbit ({place}; max|μ| = {}).",
        if o.drift.iter().any(Option::is_some) {
            " relative"
        } else {
            ""
        },
        g(o.max_multiplier)
    );
    let failing: Vec<&str> = r
        .criteria
        .iter()
        .filter(|c| !c.holds)
        .map(|c| c.id)
        .collect();
    if failing.is_empty() {
        format!("{head} Averaging predicts its mean, ripple and decay rate, converging in 1/ω.")
    } else {
        format!(
            "{head} Averaging's prediction fails: {}.",
            failing.join(", ")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn criterion(errors: (f64, f64), floors: (f64, f64), missing: Option<&str>) -> CheckResult {
        let mut r = CheckResult::new(7, "periodic_orbit", "t");
        order_criterion(&mut r, "mean_order_1w_2w", "mean", errors, floors, missing);
        r
    }

    /// An error falling at order 2 holds and is reported; at order 0.5 it fails.
    #[test]
    fn an_order_is_measured_above_the_floor() {
        let r = criterion((4e-4, 1e-4), (1e-9, 1e-9), None);
        assert!(r.criteria[0].holds);
        assert!((r.number("mean_order_1w_2w").unwrap() - 2.0).abs() < 1e-12);
        let r = criterion((4e-4, 2.8e-4), (1e-9, 1e-9), None);
        assert!(!r.criteria[0].holds, "{}", r.criteria[0].text);
    }

    /// An error at the orbit's accuracy has no order: it holds, says so, and reports NaN (a
    /// ratio of rounding errors, 10 or −7, is no measurement).
    #[test]
    fn an_error_at_the_floor_has_no_order() {
        for (errors, floors) in [((3e-9, 2e-12), (2e-6, 2e-6)), ((4e-4, 1e-9), (1e-9, 2e-9))] {
            let r = criterion(errors, floors, None);
            let c = &r.criteria[0];
            assert!(c.holds && c.text.contains("orbit's accuracy"), "{}", c.text);
            assert!(r.number("mean_order_1w_2w").unwrap().is_nan());
        }
    }

    /// No prediction, or an error that is not finite, fails: averaging said nothing to compare.
    #[test]
    fn no_prediction_fails() {
        let r = criterion((f64::NAN, f64::NAN), (0.0, 0.0), Some("no equilibrium"));
        assert!(!r.criteria[0].holds);
        assert!(r.criteria[0]
            .text
            .contains("no prediction (no equilibrium)"));
        let r = criterion((f64::INFINITY, 1.0), (0.0, 0.0), None);
        assert!(!r.criteria[0].holds);
    }
}
