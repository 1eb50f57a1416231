//! Check 6: higher-order averaging ([`crate::higher`]). The O(1/ω) term g₂ of the averaged field
//! must vanish (symbolically by the normal form when F is polynomial in sin θ, numerically
//! otherwise); the O(1/ω²) correction g₃ is simulated where it has a closed form, and the loop is
//! compared at ω, 2ω, 4ω with the first-order lift Φ(z + u₁/ω), z' = g₁, and the second-order
//! lift Φ(z + u₁/ω + u₂/ω²), z' = g₁ + g₃/ω² (observed orders ≈ 2 and ≈ 3 expected on smooth
//! models), and by period means with the bare average (z(0) = x(0)), the first-order average
//! started on the transformed state, and the corrected average.

use vocesc_core::average::Autonomous;
use vocesc_core::integrate::{integrate, Options, Trajectory};
use vocesc_core::metrics::period_means;
use vocesc_core::Run;

use super::{compared, g, CheckResult, Context, RunError};
use crate::higher::{Compiled, Spectral, Symbolic};

/// Lowest acceptable observed order of the second-order lift (3 predicted).
pub const MIN_ORDER: f64 = 2.5;
/// Largest acceptable |g₂| relative to max_τ |DF·u₁| (the terms it is the mean of), when
/// computed numerically: rounding level.
pub const G2_TOL: f64 = 1e-8;
/// Phases of the spectral route.
pub const NODES: usize = 64;
/// States of the base run at which the spectral terms are evaluated.
const POINTS: usize = 50;

fn order(a: f64, b: f64) -> f64 {
    let o = (a / b).log2();
    if o.is_nan() {
        0.0
    } else {
        o
    }
}

/// Integrate an averaged field from z0 on `times`: DP5 at tight tolerances within the step
/// budget simulate gives its own averaged run (a multiple of the loop's `full_steps`), then
/// fixed-step RK4 at simulate's fallback step for `run`, which cannot stall (a field that is
/// rough in the state makes the adaptive method crawl).
fn averaged(
    field: &mut dyn vocesc_core::average::AveragedField,
    z0: &[f64],
    times: &[f64],
    run: &Run,
) -> Result<Trajectory, String> {
    let bound = run.options.bound;
    let budget = vocesc_core::simulate::averaged_step_budget(run.full.stats.steps);
    let mut o = Options::dp5(1e-11, 1e-13).with_max_steps(budget);
    o.bound = bound;
    let what = field.describe();
    let mut system = Autonomous(field);
    match integrate(&mut system, 0.0, z0, times, &o) {
        Ok((t, _)) => Ok(t),
        Err(vocesc_core::integrate::IntegrateError::TooManySteps { .. }) => {
            let mut fixed = Options::rk4(vocesc_core::simulate::fallback_step(&run.options));
            fixed.bound = bound;
            integrate(&mut system, 0.0, z0, times, &fixed)
                .map(|(t, _)| t)
                .map_err(|e| {
                    format!("{what}: not resolved within the budget ({budget} DP5 steps, then RK4): {e}")
                })
        }
        Err(e) => Err(format!("{what}: {e}")),
    }
}

/// Errors of one frequency: (lift 1, lift 2, period-mean bare, period-mean order 1, order 2).
fn errors(cx: &Context, c: &mut Compiled, run: &Run, omega: f64) -> Result<[f64; 5], String> {
    let n = cx.model.n();
    let x0 = cx.model.initial_state();
    let full = &run.full.output;
    let mut e = [0.0f64; 5];
    for (order, slot) in [(1usize, 0usize), (2, 1)] {
        let z0 = c.initial(&x0, omega, order);
        let mut field = c.field(omega, order);
        let z = averaged(&mut field, &z0, &full.t, run)?;
        for k in 0..full.len() {
            let lifted = c.lift(full.t[k], z.row(k), omega, order);
            for (a, b) in full.row(k)[..n].iter().zip(&lifted) {
                e[slot] = e[slot].max((a - b).abs());
            }
        }
    }
    // Period means of the loop (window [t − T, t]) against z at the window's centre.
    let period = std::f64::consts::TAU / omega;
    let means: Vec<Vec<(f64, f64)>> = (0..n).map(|i| period_means(&run.full.fine, i)).collect();
    let centres: Vec<f64> = means[0].iter().map(|(t, _)| t - 0.5 * period).collect();
    if centres.is_empty() {
        return Ok(e);
    }
    let starts = [
        (x0.clone(), 1usize),
        (c.initial(&x0, omega, 1), 1),
        (c.initial(&x0, omega, 2), 2),
    ];
    let mut times = vec![0.0];
    times.extend(centres.iter().copied().filter(|t| *t > 0.0));
    let skip = times.len() - centres.len();
    for (slot, (z0, order)) in starts.iter().enumerate() {
        let mut field = c.field(omega, *order);
        let z = averaged(&mut field, z0, &times, run)?;
        for k in skip..times.len() {
            for (i, m) in means.iter().enumerate() {
                let d = (m[k - skip].1 - z.row(k)[i]).abs();
                e[2 + slot] = e[2 + slot].max(d);
            }
        }
    }
    Ok(e)
}

/// Run check 6.
pub fn check_higher_order(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(
        6,
        "higher_order",
        "higher-order averaging: the O(1/ω) term vanishes; the O(1/ω²) correction",
    );
    let exact = match &cx.derivation.exact {
        Ok(e) => e,
        Err(e) => return r.failed(format!("no pulled-back field: {e}")),
    };
    let fields = &cx.derivation.fields;
    let Some(sym) = Symbolic::derive(fields, &exact.transformed) else {
        return spectral_only(cx, r, &exact.transformed);
    };
    r.num("g2_vanishes", if sym.g2_vanishes { 1.0 } else { 0.0 });
    r.criterion(
        "g2_vanishes",
        sym.g2_vanishes,
        if sym.g2_vanishes {
            "g2 = ⟨DF·u1⟩ ≡ 0 by the normal form"
        } else {
            "g2 = ⟨DF·u1⟩ NOT identically zero by the normal form"
        },
    );
    r.details.push(format!(
        "g2 = ⟨DF·u1⟩ {} by the normal form (F is a polynomial in sin θ: closed form)",
        if sym.g2_vanishes {
            "≡ 0"
        } else {
            "NOT identically zero"
        }
    ));
    let names = cx.model.state_names();
    for (name, e) in names.iter().zip(&sym.g3) {
        r.details.push(format!("g3 {name} = {e}"));
    }
    let mut c = match Compiled::new(cx.model, fields, &sym) {
        Ok(c) => c,
        Err(e) => return r.failed(format!("the higher-order terms do not compile: {e}")),
    };
    let omega = cx.options.omega;
    let mut rows = Vec::new();
    for factor in [1.0, 2.0, 4.0] {
        let run: Result<Run, RunError> = cx.run_at(factor);
        let e = match &run {
            Ok(run) => errors(cx, &mut c, run, factor * omega),
            Err(err) => Err(err.to_string()),
        };
        rows.push(e.unwrap_or_else(|err| {
            r.details
                .push(format!("at ω = {}: {err}", g(factor * omega)));
            [f64::INFINITY; 5]
        }));
    }
    let labels = ["1w", "2w", "4w"];
    for (row, l) in rows.iter().zip(labels) {
        r.num(&format!("lift1_max_q_error_{l}"), row[0]);
        r.num(&format!("lift2_max_q_error_{l}"), row[1]);
    }
    let o1 = [order(rows[0][0], rows[1][0]), order(rows[1][0], rows[2][0])];
    let o2 = [order(rows[0][1], rows[1][1]), order(rows[1][1], rows[2][1])];
    r.num("lift1_order_1w_2w", o1[0]);
    r.num("lift1_order_2w_4w", o1[1]);
    r.num("lift2_order_1w_2w", o2[0]);
    r.num("lift2_order_2w_4w", o2[1]);
    for (row, l) in rows.iter().zip(labels) {
        r.num(&format!("mean_error_bare_{l}"), row[2]);
        r.num(&format!("mean_error_first_{l}"), row[3]);
        r.num(&format!("mean_error_corrected_{l}"), row[4]);
    }
    r.details.push(format!(
        "first-order lift Φ(z + u1/ω), z' = g1: max ‖q − q_lift‖∞ {} / {} / {} at ω, 2ω, 4ω \
         (orders {}, {})",
        g(rows[0][0]),
        g(rows[1][0]),
        g(rows[2][0]),
        g(o1[0]),
        g(o1[1])
    ));
    r.details.push(format!(
        "second-order lift Φ(z + u1/ω + u2/ω²), z' = g1 + g3/ω²: {} / {} / {} (orders {}, {})",
        g(rows[0][1]),
        g(rows[1][1]),
        g(rows[2][1]),
        g(o2[0]),
        g(o2[1])
    ));
    r.details.push(format!(
        "period means of q against z: bare average from x(0) {} / {} / {}; first order from the \
         transformed state {} / {} / {}; corrected {} / {} / {}",
        g(rows[0][2]),
        g(rows[1][2]),
        g(rows[2][2]),
        g(rows[0][3]),
        g(rows[1][3]),
        g(rows[2][3]),
        g(rows[0][4]),
        g(rows[1][4]),
        g(rows[2][4]),
    ));
    r.note = Some(lift_statement(o1, o2));
    r.criterion = format!(
        "g2 ≡ 0, and the second-order lift converges at observed order ≥ {MIN_ORDER} for both \
         doublings of ω"
    );
    // The O(1/ω²) expansion differentiates f and J twice; where they have a kink (|·|, sign,
    // sat, min, max of a state: a contact, a deadzone, a flat J) the order is only reported.
    let smooth = super::lifted::smooth(cx.model);
    if !smooth {
        r.note = Some(format!(
            "{} f or J has a kink (abs, sign, sat, min or max of a state), where the O(1/ω²) \
             expansion, which needs them twice differentiable, does not apply: the orders are \
             reported, not required.",
            r.note.take().unwrap_or_default()
        ));
    }
    for (id, o) in ["lift2_order_1w_2w", "lift2_order_2w_4w"]
        .into_iter()
        .zip(o2)
    {
        let reached = o >= MIN_ORDER;
        r.criterion(
            id,
            reached || !smooth,
            if smooth {
                format!(
                    "second-order lift: observed order {}",
                    compared(o, "≥", MIN_ORDER, reached)
                )
            } else {
                format!(
                    "second-order lift: observed order {} (f or J has a kink: reported, not \
                     required)",
                    g(o)
                )
            },
        );
    }
    r
}

/// Check 6 in words on the polynomial route, from the observed orders of the first- and
/// second-order lifts at the two doublings of ω.
pub(crate) fn lift_statement(o1: [f64; 2], o2: [f64; 2]) -> String {
    let ok = o2.iter().all(|o| *o >= MIN_ORDER);
    let gain = o2[1] - o1[1];
    if ok {
        format!(
            "The O(1/ω²) correction works as the expansion says: the second-order lift converges \
             at orders {}, {} against {}, {} for the first-order lift ({} orders more at the last \
             doubling).",
            g(o2[0]),
            g(o2[1]),
            g(o1[0]),
            g(o1[1]),
            g(gain)
        )
    } else {
        format!(
            "The O(1/ω²) correction does not improve the lift as the expansion says: the \
             second-order lift converges at orders {}, {} (at least {MIN_ORDER} expected) against \
             {}, {} for the first-order lift, so terms beyond O(1/ω²) or outside the expansion \
             matter at these gains.",
            g(o2[0]),
            g(o2[1]),
            g(o1[0]),
            g(o1[1])
        )
    }
}

/// Threshold of |g₃|/ω² against |g₁| above which a component is said to be outside the regime
/// of the expansion in 1/ω.
pub(crate) const REGIME: f64 = 0.1;

/// Check 6 in words on the spectral route, per component, from max |g₃|/ω² against max |g₁|.
pub(crate) fn spectral_statement(per: &[(String, f64)]) -> String {
    let (big, small): (Vec<_>, Vec<_>) = per.iter().partition(|(_, r)| r.is_nan() || *r >= REGIME);
    let list = |v: &[&(String, f64)]| {
        v.iter()
            .map(|(n, r)| format!("{n} ({})", g(*r)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if big.is_empty() {
        return format!(
            "The O(1/ω²) correction is below {REGIME} of the first-order field along the loop in \
             every component ({}): where the loop departs from the first-order average, the \
             cause lies beyond this expansion (the kink's slowly decaying harmonics, or a horizon \
             long against ω²).",
            list(&small)
        );
    }
    let rest = if small.is_empty() {
        String::new()
    } else {
        format!("; it is small in {}", list(&small))
    };
    format!(
        "The O(1/ω²) correction reaches {REGIME} or more of the first-order field in {}{rest}: \
         the expansion in 1/ω is not in its regime at these gains there, so neither the \
         first-order average nor its O(1/ω²) correction describes {}; a departure of the loop is \
         then not explained by a next term but by the breakdown of the expansion.",
        list(&big),
        if big.len() == 1 {
            "that component"
        } else {
            "those components"
        }
    )
}

/// max |g₃|/ω² per component, against the largest |g₁| of that component along the run, or
/// against 10⁻⁶ of the largest |g₁| of any component when that is larger (a component whose g₁
/// vanishes would otherwise divide by zero).
fn correction_ratios(g1max: &[f64], g3max: &[f64], omega: f64) -> Vec<f64> {
    let overall = g1max.iter().copied().fold(f64::MIN_POSITIVE, f64::max);
    g1max
        .iter()
        .zip(g3max)
        .map(|(g1, g3)| g3 / (omega * omega) / g1.max(1e-6 * overall))
        .collect()
}

/// The spectral route (F not polynomial in sin θ): g₂ ≈ 0 and the size of g₃/ω² along the base
/// run, without simulating the correction.
fn spectral_only(
    cx: &Context,
    mut r: CheckResult,
    transformed: &[vocesc_core::expr::Expr],
) -> CheckResult {
    let mut spec = match Spectral::new(cx.model, transformed, NODES) {
        Ok(s) => s,
        Err(e) => return r.failed(format!("the pulled-back field does not compile: {e}")),
    };
    let run = match &cx.base {
        Ok(run) => run,
        Err(e) => return r.failed(format!("no trajectory to sample: {e}")),
    };
    let traj = &run.full.output;
    let step = (traj.len() / POINTS).max(1);
    let omega = cx.options.omega;
    let d = cx.model.state_names().len();
    let (mut g1max, mut g3max) = (vec![0.0f64; d], vec![0.0f64; d]);
    let mut g2_rel = 0.0f64;
    for k in (0..traj.len()).step_by(step) {
        let t = spec.terms(traj.row(k));
        for i in 0..d {
            g1max[i] = g1max[i].max(t.g1[i].abs());
            g3max[i] = g3max[i].max(t.g3[i].abs());
            if t.g2_scale[i] > 0.0 {
                g2_rel = g2_rel.max(t.g2[i].abs() / t.g2_scale[i]);
            }
        }
    }
    let per_component: Vec<(String, f64)> = cx
        .model
        .state_names()
        .iter()
        .cloned()
        .zip(correction_ratios(&g1max, &g3max, omega))
        .collect();
    let (mut ratio, mut worst) = (0.0f64, 0usize);
    let mut per = Vec::with_capacity(d);
    for (i, (name, rho)) in per_component.iter().enumerate() {
        per.push(format!("{name} {}", g(*rho)));
        if *rho > ratio {
            ratio = *rho;
            worst = i;
        }
    }
    let worst_name = cx.model.state_names()[worst].clone();
    r.num("g2_max_rel", g2_rel);
    r.num("g3_over_omega2_max_rel", ratio);
    r.details.push(format!(
        "F is not a polynomial in sin θ (a kink or a function of a dithered velocity): g2 and g3 \
         by spectral quadrature at {NODES} phases (structural derivatives, almost everywhere at \
         kinks; the harmonics of a kink decay only algebraically), at {} states of the loop",
        traj.len().div_ceil(step)
    ));
    r.details.push(format!(
        "g2 against the size of its terms |DF·u1|: ≤ {}; max |g3|/ω² against max |g1| per \
         component: {} (largest in {})",
        g(g2_rel),
        per.join(", "),
        worst_name
    ));
    r.note = Some(spectral_statement(&per_component));
    r.criterion = format!(
        "g2 = 0 numerically: |g2| ≤ {} of the size of the terms it averages",
        g(G2_TOL)
    );
    let holds = g2_rel <= G2_TOL;
    r.criterion(
        "g2_vanishes",
        holds,
        format!(
            "|g2| against the size of its terms (spectral): {}",
            compared(g2_rel, "≤", G2_TOL, holds)
        ),
    );
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    fn c(name: &str, r: f64) -> (String, f64) {
        (name.to_string(), r)
    }

    /// By hand: 4/2² / 8 = 1/8; a component with g₁ ≡ 0 is measured against 10⁻⁶ · 8, so
    /// 3/2² / (8·10⁻⁶) = 93 750, and so is one whose g₁ is below that floor.
    #[test]
    fn the_correction_is_measured_against_g1_or_a_floor_of_the_largest_g1() {
        let rel = |got: f64, want: f64| ((got - want) / want).abs();
        let r = correction_ratios(&[8.0, 0.0, 1e-9], &[4.0, 3.0, 3.0], 2.0);
        assert_eq!(r.len(), 3);
        assert!(rel(r[0], 0.125) < 1e-15, "{r:?}");
        assert!(rel(r[1], 93_750.0) < 1e-12, "{r:?}");
        assert!(rel(r[2], 93_750.0) < 1e-12, "{r:?}");
        // Every g₁ zero: the floor is a millionth of the smallest positive normal number, so a
        // g₃ that does not vanish is infinitely large against it, and one that does is 0, not NaN.
        let r = correction_ratios(&[0.0, 0.0], &[1.0, 0.0], 1.0);
        assert_eq!(r, [f64::INFINITY, 0.0]);
    }

    /// One test per statement kind; every number in the text is one of its inputs.
    #[test]
    fn the_correction_works() {
        let s = lift_statement([1.98, 2.03], [2.94, 3.42]);
        assert!(s.starts_with("The O(1/ω²) correction works"), "{s}");
        assert!(
            s.contains("orders 2.9400, 3.4200 against 1.9800, 2.0300"),
            "{s}"
        );
        assert!(s.contains("(1.3900 orders more"), "{s}");
    }

    #[test]
    fn the_correction_does_not_work() {
        let s = lift_statement([1.98, 2.03], [2.94, 2.1]);
        assert!(
            s.starts_with("The O(1/ω²) correction does not improve"),
            "{s}"
        );
        assert!(
            s.contains("orders 2.9400, 2.1000 (at least 2.5 expected)"),
            "{s}"
        );
    }

    #[test]
    fn small_in_every_component() {
        let s = spectral_statement(&[c("x", 1e-3), c("u_hat", 0.05)]);
        assert!(s.contains("below 0.1 of the first-order field along the loop in every component (x (0.0010), u_hat (0.0500))"), "{s}");
    }

    #[test]
    fn large_in_some_components() {
        // The flapper: u_hat 8.2e4, phi_dot 0.36, the rest small.
        let s = spectral_statement(&[c("z", 3.3e-18), c("phi_dot", 0.3583), c("u_hat", 82332.9)]);
        assert!(
            s.contains("in phi_dot (0.3583), u_hat (82332.9000); it is small in z (3.300e-18)"),
            "{s}"
        );
        assert!(s.contains("describes those components"), "{s}");
        let s = spectral_statement(&[c("u_hat", f64::NAN)]);
        assert!(
            s.contains("in u_hat (NaN):") && s.contains("that component"),
            "{s}"
        );
    }
}
