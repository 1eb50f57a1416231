//! Check 1: the symbolic ad¹Z and ad²Z against brackets computed numerically from the compiled
//! model at random states in a box around the simulated trajectory. The states come from a
//! seeded ChaCha8 generator (`seed_from_u64` is portable across `rand` versions), so reports are
//! reproducible.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vocesc_core::expr::Expr;

use super::{g, ranges, CheckResult, Context, Verdict};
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
/// A component whose largest magnitude over the sample is at most this fraction of the whole
/// vector's is treated as numerically zero.
pub const ZERO_SCALE: f64 = 1e-7;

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
    let points: Vec<Vec<f64>> = (0..POINTS)
        .map(|_| {
            bounds
                .iter()
                .map(|(lo, hi)| lo + (hi - lo) * rng.random::<f64>())
                .collect()
        })
        .collect();
    let mut numeric = match NumericFields::new(model) {
        Ok(n) => n,
        Err(e) => return r.failed(format!("the closed loop does not compile: {e}")),
    };
    let mut pass = true;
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
        let mut sym = vec![vec![0.0; dim]; POINTS];
        let mut num = vec![vec![0.0; dim]; POINTS];
        for (k, x) in points.iter().enumerate() {
            tape.eval(x, &mut sym[k]);
            numeric.ad(j, x, &mut num[k]);
        }
        let scale: Vec<f64> = (0..dim)
            .map(|i| {
                (0..POINTS)
                    .map(|k| num[k][i].abs().max(sym[k][i].abs()))
                    .fold(0.0, f64::max)
            })
            .collect();
        let overall = scale.iter().copied().fold(0.0, f64::max);
        let mut worst = (0.0f64, 0usize, 0usize);
        for k in 0..POINTS {
            for i in 0..dim {
                let diff = (sym[k][i] - num[k][i]).abs();
                // A component that is zero up to difference noise (≤ ZERO_SCALE of the vector's
                // size) is compared with the vector's size.
                let denom = if scale[i] <= ZERO_SCALE * overall {
                    overall
                } else {
                    num[k][i].abs().max(FLOOR * scale[i])
                };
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
        pass &= err <= tol;
    }
    r.details.push(format!(
        "{POINTS} random states in the box [{}] (full-loop range widened by 10% + 0.1)",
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
    r.verdict = if pass { Verdict::Pass } else { Verdict::Fail };
    r
}
