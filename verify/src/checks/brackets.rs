//! Check 1: the symbolic ad¹Z and ad²Z against brackets computed numerically from the compiled
//! model at random states in a box around the simulated trajectory. The states come from a
//! seeded ChaCha8 generator (`seed_from_u64` is portable across `rand` versions), so reports are
//! reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vocesc_core::expr::Expr;
use vocesc_core::Plant;

use super::{compared, g, ranges, CheckResult, Context};
use crate::average::unknown_name;
use crate::numeric::NumericFields;

/// Sample states.
pub const POINTS: usize = 64;
/// Tolerance on the relative error of ad¹ (one level of differences).
pub const TOL_AD1: f64 = 1e-7;
/// Tolerance on the relative error of ad² (nested differences).
pub const TOL_AD2: f64 = 1e-5;
/// Absolute floor of the relative error, as a fraction of the component's largest magnitude over
/// the sample (a component that is ~0 at a point is compared against its own scale).
pub const FLOOR: f64 = 1e-6;
/// Where the symbolic and numerical brackets differ by more than the tolerance, the difference is
/// set against the numerical reference's own error, estimated per component as the largest
/// |N(h) − N(h/2)| over the states (the same differences at half the step): a difference within
/// this many times that estimate is the
/// reference's error (rounding when large terms cancel, as in a stiff spring), not a wrong
/// bracket.
pub const REFERENCE_ERROR_MARGIN: f64 = 4.0;
/// A component whose largest magnitude over the sample is at most this fraction of the whole
/// vector's is treated as numerically zero.
pub const ZERO_SCALE: f64 = 1e-7;

/// Whether a kink argument of f changes sign within 3 difference steps of `x` along a velocity.
fn near_kink(plant: &mut Plant, x: &[f64]) -> bool {
    let n = plant.n();
    let k = plant.kink_count();
    let mut base = vec![0.0; k];
    let mut moved = vec![0.0; k];
    let mut p = x[..2 * n].to_vec();
    plant.kinks(&p, &mut base);
    for m in n..2 * n {
        let h = 3.0 * crate::numeric::STEP * (1.0 + x[m].abs());
        for d in [-h, h] {
            p[m] = x[m] + d;
            plant.kinks(&p, &mut moved);
            if base.iter().zip(&moved).any(|(a, b)| a * b <= 0.0) {
                return true;
            }
        }
        p[m] = x[m];
    }
    false
}

/// What a bracket component's difference is measured against: the numerical value, at least
/// [`FLOOR`] of the component's largest magnitude `scale` over the sample (a component that is ~0
/// at a point is compared with its own size); a component that is zero up to difference noise
/// (`scale` ≤ [`ZERO_SCALE`] of the whole vector's, `overall`) is compared with the vector's size.
fn denominator(num: f64, scale: f64, overall: f64) -> f64 {
    if scale <= ZERO_SCALE * overall {
        overall
    } else {
        num.abs().max(FLOOR * scale)
    }
}

/// Run check 1.
pub fn check_brackets(cx: &Context) -> CheckResult {
    let mut r = CheckResult::new(1, "brackets", "symbolic brackets vs numerical brackets");
    let model = cx.model;
    let dim = 2 * model.n() + 1;
    // The box: the full loop's range in every state component, widened by 10% and 0.1.
    let mut bounds: Vec<(f64, f64)> = match &cx.base {
        Ok(run) => ranges(&run.full.output),
        Err(_) => model.initial_state().iter().map(|&v| (v, v)).collect(),
    };
    for b in &mut bounds {
        let w = 0.1 * (b.1 - b.0) + 0.1;
        *b = (b.0 - w, b.1 + w);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    // The brackets of a nonsmooth f hold almost everywhere: keep the points whose difference
    // stencils (nested, so up to twice the step) stay on one side of every kink of f.
    let mut plant = Plant::new(model).ok().filter(|p| p.kink_count() > 0);
    let mut points: Vec<Vec<f64>> = Vec::with_capacity(POINTS);
    let mut skipped = 0usize;
    while points.len() < POINTS && skipped < 100 * POINTS {
        let x: Vec<f64> = bounds
            .iter()
            .map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>())
            .collect();
        if plant.as_mut().is_some_and(|p| near_kink(p, &x)) {
            skipped += 1;
        } else {
            points.push(x);
        }
    }
    // Fewer than half the states left means the kinks cover most of the box: the comparison
    // would rest on too few states (none at all would pass vacuously).
    if points.len() < POINTS / 2 {
        return r.failed(format!(
            "only {} of {} random states keep their difference stencils off the kinks of f \
             ({skipped} skipped): too few to compare the brackets",
            points.len(),
            POINTS
        ));
    }
    let mut numeric = match NumericFields::new(model) {
        Ok(n) => n,
        Err(e) => return r.failed(format!("the closed loop does not compile: {e}")),
    };
    // The drift's size over the sample: the absolute scale of a bracket that is zero.
    let drift_size = match cx.compile_state(&cx.derivation.fields.z, "the drift") {
        Ok(mut tape) => {
            let mut z = vec![0.0; dim];
            points.iter().fold(0.0f64, |m, x| {
                tape.eval(x, &mut z);
                z.iter().fold(m, |m, v| m.max(v.abs()))
            })
        }
        Err(e) => return r.failed(format!("the drift does not compile: {}", unknown_name(&e))),
    };
    for (j, tol) in [(1usize, TOL_AD1), (2, TOL_AD2)] {
        let exprs: Vec<Expr> = match cx.derivation.order(j) {
            Some(o) => o.exprs.clone(),
            // Vanished earlier: every higher order is zero.
            None => vec![Expr::Num(0.0); dim],
        };
        let mut tape = match cx.compile_state(&exprs, "the bracket") {
            Ok(t) => t,
            Err(e) => {
                return r.failed(format!(
                    "ad^{j} Z does not compile: unknown symbol {}",
                    unknown_name(&e)
                ))
            }
        };
        let mut sym = vec![vec![0.0; dim]; points.len()];
        let mut num = vec![vec![0.0; dim]; points.len()];
        for (k, x) in points.iter().enumerate() {
            tape.eval(x, &mut sym[k]);
            numeric.ad(j, x, &mut num[k]);
        }
        let mut halved = numeric.clone().with_step(0.5 * crate::numeric::STEP);
        let scale: Vec<f64> = (0..dim)
            .map(|i| {
                (0..points.len())
                    .map(|k| num[k][i].abs().max(sym[k][i].abs()))
                    .fold(0.0, f64::max)
            })
            .collect();
        let overall = scale.iter().copied().fold(0.0, f64::max);
        // A component that is exactly zero symbolically at every state is judged absolutely,
        // against the symbolic bracket's overall size (the drift's where the whole bracket is
        // zero): its numerical value is difference noise, with no size of its own to divide by.
        let sym_size = sym.iter().flatten().fold(0.0f64, |m, v| m.max(v.abs()));
        let absolute = if sym_size > 0.0 { sym_size } else { drift_size };
        let exact_zero: Vec<bool> = (0..dim).map(|i| sym.iter().all(|s| s[i] == 0.0)).collect();
        let mut worst = (0.0f64, 0usize, 0usize);
        let mut denoms = vec![vec![0.0; dim]; points.len()];
        for k in 0..points.len() {
            for i in 0..dim {
                let diff = (sym[k][i] - num[k][i]).abs();
                // (One whose noise is below ZERO_SCALE of the vector's is so already.)
                let denom = if exact_zero[i] && scale[i] > ZERO_SCALE * overall {
                    absolute
                } else {
                    denominator(num[k][i], scale[i], overall)
                };
                denoms[k][i] = denom;
                let err = if diff == 0.0 {
                    0.0
                } else if denom > 0.0 {
                    diff / denom
                } else {
                    f64::INFINITY
                };
                let err = if err.is_nan() { f64::INFINITY } else { err };
                if err > worst.0 {
                    worst = (err, k, i);
                }
            }
        }
        r.num(&format!("ad{j}_max_rel_error"), worst.0);
        let (err, k, i) = worst;
        r.details.push(format!(
            "ad^{j} Z: max relative error {} (tolerance {}) at component {} of state [{}]: \
             symbolic {}, numerical {}",
            g(err),
            g(tol),
            model.state_names()[i],
            points[k]
                .iter()
                .map(|v| g(*v))
                .collect::<Vec<_>>()
                .join(", "),
            g(sym[k][i]),
            g(num[k][i]),
        ));
        // Beyond the tolerance: is the difference the numerical reference's own error?
        let mut beyond = None;
        if err > tol && err.is_finite() {
            // The estimate per component, largest over the states: rounding is random from
            // point to point, so one point's |N(h) − N(h/2)| can be small by chance.
            let mut estimate = vec![0.0f64; dim];
            let mut fine = vec![0.0; dim];
            for (k, x) in points.iter().enumerate() {
                halved.ad(j, x, &mut fine);
                for i in 0..dim {
                    estimate[i] = estimate[i].max((num[k][i] - fine[i]).abs());
                }
            }
            let mut worst_beyond = 0.0f64;
            for k in 0..points.len() {
                for i in 0..dim {
                    let denom = denoms[k][i];
                    let excess =
                        (sym[k][i] - num[k][i]).abs() - REFERENCE_ERROR_MARGIN * estimate[i];
                    let rel = if excess <= 0.0 { 0.0 } else { excess / denom };
                    worst_beyond = worst_beyond.max(if rel.is_nan() { f64::INFINITY } else { rel });
                }
            }
            // Against the symbolic bracket's own size (the numerical one contains the noise).
            let worst_estimate = estimate.iter().fold(0.0f64, |m, e| m.max(*e)) / absolute;
            r.num(&format!("ad{j}_beyond_reference_error"), worst_beyond);
            r.details.push(format!(
                "ad^{j} Z: the numerical reference's own error, |N(h) − N(h/2)|, reaches {} of \
                 the symbolic bracket's size; beyond {REFERENCE_ERROR_MARGIN}× it the brackets differ by \
                 at most {}",
                g(worst_estimate),
                g(worst_beyond)
            ));
            beyond = Some((worst_beyond, worst_estimate));
        }
        // The reference resolves the bracket when its own error stays below the bracket's size.
        let resolved = beyond.is_none_or(|(_, e)| e < 1.0);
        let holds = err <= tol || beyond.is_some_and(|(b, e)| b <= tol && e < 1.0);
        // The numerical side did not resolve the bracket: that says nothing against the
        // derivation, so the failure is undetermined, not a defect.
        if !holds && !resolved {
            r.undetermined = true;
        }
        r.criterion(
            if j == 1 { "ad1_agrees" } else { "ad2_agrees" },
            holds,
            match beyond {
                _ if !resolved => format!(
                    "ad^{j} Z: not resolved by the numerical reference: its own error reaches \
                     {} of the symbolic bracket's size (large terms cancel in the differences, \
                     as in a stiff plant, or f has kinks denser than the stencil): undetermined, \
                     not a defect of the derivation",
                    g(beyond.map_or(f64::NAN, |(_, e)| e))
                ),
                Some((b, _)) if b <= tol => format!(
                    "ad^{j} Z: max relative error {} is the numerical reference's own error \
                     (beyond it {})",
                    g(err),
                    compared(b, "≤", tol, true)
                ),
                _ => format!(
                    "ad^{j} Z: max relative error {}",
                    compared(err, "≤", tol, holds)
                ),
            },
        );
    }
    if skipped > 0 {
        r.details.push(format!(
            "{skipped} random states skipped: a kink of f lies within their difference stencil \
             (the brackets hold almost everywhere)"
        ));
    }
    r.details.push(format!(
        "{} random states in the box [{}] (full-loop range widened by 10% + 0.1)",
        points.len(),
        bounds
            .iter()
            .map(|(lo, hi)| format!("{}..{}", g(*lo), g(*hi)))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    r.criterion = format!(
        "relative error ≤ {} (ad¹) and ≤ {} (ad², nested differences)",
        g(TOL_AD1),
        g(TOL_AD2)
    );
    r
}

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use vocesc_core::{Model, Plant};

    use super::{denominator, near_kink};

    /// By hand, with FLOOR = 1e-6 and ZERO_SCALE = 1e-7: a value against itself (−5 → 5); a
    /// value ~0 against 1e-6 of its component's size 1e4, 0.01; a component of size 1e-8
    /// (≤ 1e-7 of the vector's 1) against the vector's size 1, whatever its value.
    #[test]
    fn a_bracket_component_is_measured_against_its_value_its_size_or_the_vectors() {
        assert_eq!(denominator(-5.0, 1e4, 1e4), 5.0);
        assert_eq!(denominator(0.0, 1e4, 1e4), 1e-6 * 1e4);
        assert_eq!(denominator(-3e-3, 1e4, 1e4), 1e-6 * 1e4);
        assert_eq!(denominator(2e-9, 1e-8, 1.0), 1.0);
        assert_eq!(denominator(0.0, 1e-7, 1.0), 1.0);
        assert_eq!(denominator(0.0, 2e-7, 1.0), 1e-6 * 2e-7);
    }

    /// The flapper's only kink argument is φ̇ (|φ̇| in f). Stepping φ̇ by h = 3·STEP·(1 + |φ̇|)
    /// with STEP = 0.01 crosses zero exactly when |φ̇| ≤ 0.03/(1 − 0.03) = 0.0309278…, by hand;
    /// ż and the positions never move it.
    #[test]
    fn a_state_is_near_a_kink_within_three_difference_steps() {
        let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../models/flapper.toml");
        let mut plant = Plant::new(&Model::load(path).unwrap()).unwrap();
        let edge = 0.03 / 0.97;
        // State order: z, φ, ż, φ̇, û.
        let at = |phi_dot: f64, z_dot: f64| vec![1.0, 0.5, z_dot, phi_dot, 2.0];
        for (phi_dot, near) in [
            (0.0, true),
            (edge * (1.0 - 1e-9), true),
            (-edge * (1.0 - 1e-9), true),
            (edge * (1.0 + 1e-9), false),
            (-edge * (1.0 + 1e-9), false),
            (150.0, false),
        ] {
            for z_dot in [0.0, 1e-9, -3.0] {
                assert_eq!(
                    near_kink(&mut plant, &at(phi_dot, z_dot)),
                    near,
                    "phi_dot = {phi_dot}, z_dot = {z_dot}"
                );
            }
        }
    }
}
