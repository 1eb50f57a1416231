//! Whether the bracket series Σ_j ⟨sin^j θ⟩/j!·ad_Ŷ^j Z (the paper's Taylor form, cut at the
//! maximum order) converges, when ad^j Z does not vanish.
//!
//! The one idea: the series is the Taylor series of the pulled-back field in the dither amplitude
//! s = sin θ ∈ [−1, 1], so it converges on the whole sweep exactly when f is analytic in s on a
//! disc of radius > 1. Two estimates decide: the radius of f's non-polynomial factors whose
//! argument moves with the dither (tanh, atan, tan, 1/P, ln, √, P^e, asin; kinks are left to
//! [`crate::exact`]) against the dither's reach, and the ratio of the last two even terms with the
//! tail it implies ([`CUT_TOLERANCE`]). Where the series diverges or has not converged, the Taylor
//! form is not the averaged system: the reports show the exact average instead.

use vocesc_core::expr::{BinOp, Expr, Func};
use vocesc_core::{Model, Plant};

use crate::ad::{average_weight, Order};

/// Largest estimated remainder of the series past the cut, relative to the size of the sum, for
/// which the Taylor form still counts as converged.
pub const CUT_TOLERANCE: f64 = 1e-6;

/// A non-polynomial factor of f whose singularity the dither reaches or nears.
#[derive(Clone, Debug, PartialEq)]
pub struct Singular {
    /// The factor as written in f, e.g. `tanh(50*x_dot)`.
    pub factor: String,
    /// The one dithered velocity its argument depends on (then [`Self::radius`] is in it), or
    /// `None` (several: the radius is in the dither amplitude s).
    pub velocity: Option<String>,
    /// Radius of convergence: in [`Self::velocity`], or in s.
    pub radius: f64,
    /// How far the dither moves that velocity, |A_i| (1 in s).
    pub reach: f64,
    /// What the singularity is ("poles at ±iπ/2 of tanh", …).
    pub why: &'static str,
}

impl Singular {
    /// Radius over reach: the radius in the dither amplitude s; the series diverges below 1.
    pub fn ratio(&self) -> f64 {
        self.radius / self.reach
    }
}

/// The verdict on the series.
#[derive(Clone, Debug, PartialEq)]
pub enum Series {
    /// ad^j Z ≡ 0 from order `vanishing` on: a finite sum, the Taylor form is the average.
    Ends {
        /// The first vanishing order.
        vanishing: usize,
    },
    /// Cut at `cut` without vanishing, and both estimates say it has converged there.
    Converges {
        /// The maximum order.
        cut: usize,
        /// The nearest singularity, if any factor has one (outside the reach).
        nearest: Option<Singular>,
        /// The estimated remainder past the cut, relative to the sum.
        remainder: f64,
    },
    /// The dither reaches a singularity (radius in s ≤ 1), or the terms grow.
    Diverges {
        /// The maximum order.
        cut: usize,
        /// The factor whose singularity is reached, when the radius says so.
        singular: Option<Singular>,
        /// The ratio of the last two even terms kept (largest over the sampled states).
        ratio: f64,
    },
    /// Cut at `cut`: the terms decrease, but the estimated remainder is above
    /// [`CUT_TOLERANCE`].
    NotConverged {
        /// The maximum order.
        cut: usize,
        /// The estimated remainder past the cut, relative to the sum.
        remainder: f64,
        /// The ratio of the last two even terms kept.
        ratio: f64,
    },
    /// The terms could not be evaluated (the plant does not compile).
    Unknown {
        /// Why.
        why: String,
    },
}

impl Series {
    /// Whether the Taylor form is the averaged system (the series ends or has converged).
    pub fn taylor_is_average(&self) -> bool {
        matches!(self, Series::Ends { .. } | Series::Converges { .. })
    }

    /// The verdict in words, when the Taylor form is not the averaged system (`None` otherwise).
    pub fn problem(&self) -> Option<String> {
        let g = crate::number::g;
        match self {
            Series::Ends { .. } | Series::Converges { .. } => None,
            Series::Diverges {
                singular: Some(s), ..
            } => {
                Some(format!(
                "the Taylor form diverges here: {} has radius {} in {} ({}), the dither sweeps ±{}",
                s.factor,
                g(s.radius),
                s.velocity.as_deref().unwrap_or("the dither amplitude s = sin θ"),
                s.why,
                g(s.reach)
            ))
            }
            Series::Diverges {
                singular: None,
                ratio,
                cut,
            } => Some(format!(
                "the Taylor form diverges here: its terms grow (ratio {} between the last two even \
                 orders up to {cut})",
                g(*ratio)
            )),
            Series::NotConverged {
                cut,
                remainder,
                ratio,
            } => Some(format!(
                "the Taylor form has not converged at the cut (order {cut}): the terms fall by {} \
                 per two orders, leaving an estimated {} of the sum (at most {} accepted)",
                g(*ratio),
                g(*remainder),
                g(CUT_TOLERANCE)
            )),
            Series::Unknown { why } => Some(format!(
                "whether the Taylor form converges is not known ({why})"
            )),
        }
    }
}

/// The dithered velocities: (state index of q̇_i, its name, A_i as a number).
fn dithered(model: &Model) -> Vec<(usize, String, f64)> {
    let n = model.n();
    (0..n)
        .filter(|&i| model.gains.a[i].value != 0.0)
        .map(|i| (n + i, model.velocity(i), model.gains.a[i].value))
        .collect()
}

/// Every factor of `e` whose argument depends on a dithered velocity and that is not entire:
/// (the factor, its argument P, the kind).
fn factors<'e>(e: &'e Expr, moved: &[String], out: &mut Vec<(&'e Expr, &'e Expr, Kind)>) {
    let moves = |p: &Expr| moved.iter().any(|v| p.depends_on(v));
    match e {
        Expr::Num(_) | Expr::Sym(_) => {}
        Expr::Neg(a) => factors(a, moved, out),
        Expr::Call(f, a) => {
            let kind = match f {
                Func::Tanh => Some(Kind::Tanh),
                Func::Atan => Some(Kind::Atan),
                Func::Tan => Some(Kind::Tan),
                Func::Ln | Func::Sqrt => Some(Kind::Zero),
                Func::Asin => Some(Kind::Asin),
                _ => None,
            };
            if let Some(k) = kind.filter(|_| moves(a)) {
                out.push((e, a, k));
            }
            factors(a, moved, out);
        }
        Expr::Bin(op, a, b) => {
            let natural = matches!(**b, Expr::Num(v) if v >= 0.0 && v.fract() == 0.0);
            match op {
                BinOp::Div if moves(b) => out.push((e, b, Kind::Zero)),
                BinOp::Pow if moves(a) && !natural => out.push((e, a, Kind::Zero)),
                _ => {}
            }
            factors(a, moved, out);
            factors(b, moved, out);
        }
    }
}

#[derive(Clone, Copy, Debug)]
enum Kind {
    Tanh,
    Atan,
    Tan,
    Asin,
    /// A pole or branch point at P = 0.
    Zero,
}

impl Kind {
    /// Distance in P from the real value α to the nearest singularity, and what it is.
    fn distance(self, alpha: f64) -> (f64, &'static str) {
        use std::f64::consts::{FRAC_PI_2, PI};
        match self {
            // Over every real α the loop passes (the velocity crosses 0): the worst case.
            Kind::Tanh => (FRAC_PI_2, "poles of tanh at ±iπ/2"),
            Kind::Atan => (1.0, "branch points of atan at ±i"),
            Kind::Tan => {
                let r = (alpha - FRAC_PI_2).rem_euclid(PI);
                (r.min(PI - r), "poles of tan at the odd multiples of π/2")
            }
            Kind::Asin => ((1.0 - alpha.abs()).max(0.0), "branch points of asin at ±1"),
            Kind::Zero => (
                alpha.abs(),
                "a pole or branch point where its argument is 0",
            ),
        }
    }
}

/// The states the estimates are taken at: the initial state, and the minimizer (where given;
/// the initial q elsewhere) at rest with the initial û, each also with every velocity moved by
/// half its dither amplitude (at rest, the even terms of an odd function of q̇ vanish).
fn sampled_states(model: &Model) -> Vec<Vec<f64>> {
    let x0 = model.initial_state();
    let n = model.n();
    let mut rest = x0.clone();
    for i in 0..n {
        if let Some(q) = model.minimizer[i] {
            rest[i] = q;
        }
        rest[n + i] = 0.0;
    }
    let mut states = vec![x0, rest];
    for k in 0..2 {
        let mut moved = states[k].clone();
        for i in 0..n {
            moved[n + i] += 0.5 * model.gains.a[i].value;
        }
        states.push(moved);
    }
    states
}

/// The nearest singularity the dither nears, over the factors of f and the sampled states.
fn nearest_singularity(model: &Model, plant: &Plant) -> Result<Option<Singular>, String> {
    let moved = dithered(model);
    let names = model.state_names();
    let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
    let velocities: Vec<String> = moved.iter().map(|m| m.1.clone()).collect();
    let mut found = Vec::new();
    for f in &model.f {
        factors(f, &velocities, &mut found);
    }
    let mut best: Option<Singular> = None;
    for (factor, arg, kind) in found {
        // P and ∂P/∂q̇_i at the sampled states.
        let mut exprs = vec![arg.clone()];
        exprs.extend(moved.iter().map(|(_, v, _)| arg.diff(v)));
        let mut tape = plant
            .compile(&exprs, &inputs, "a factor of f")
            .map_err(|e| e.to_string())?;
        let mut out = vec![0.0; exprs.len()];
        let on: Vec<usize> = (0..moved.len())
            .filter(|&i| arg.depends_on(&moved[i].1))
            .collect();
        for x in sampled_states(model) {
            tape.eval(&x, &mut out);
            let beta: f64 = moved.iter().zip(&out[1..]).map(|(m, d)| d * m.2).sum();
            let (d, why) = kind.distance(out[0]);
            let (velocity, radius, reach) = match on.as_slice() {
                [i] => (
                    Some(moved[*i].1.clone()),
                    d / out[1 + i].abs(),
                    moved[*i].2.abs(),
                ),
                _ => (None, d / beta.abs(), 1.0),
            };
            let s = Singular {
                factor: factor.to_string(),
                velocity,
                radius,
                reach,
                why,
            };
            if s.ratio().is_finite() && best.as_ref().is_none_or(|b| s.ratio() < b.ratio()) {
                best = Some(s);
            }
        }
    }
    Ok(best)
}

/// (ratio of the last two even terms, estimated relative remainder), largest over the sampled
/// states; `None` with fewer than two non-zero even terms.
fn term_ratio(
    model: &Model,
    plant: &Plant,
    orders: &[Order],
) -> Result<Option<(f64, f64)>, String> {
    let names = model.state_names();
    let inputs: Vec<&str> = names.iter().map(String::as_str).collect();
    let even: Vec<&Order> = orders
        .iter()
        .filter(|o| o.j % 2 == 0 && !o.vanishes())
        .collect();
    if even.len() < 2 {
        return Ok(None);
    }
    let dim = names.len();
    let mut tapes = Vec::new();
    for o in &even {
        tapes.push(
            plant
                .compile(&o.exprs, &inputs, "a bracket")
                .map_err(|e| e.to_string())?,
        );
    }
    let weights: Vec<f64> = even
        .iter()
        .map(|o| average_weight(o.j).map_or(f64::NAN, |w| w.to_f64()))
        .collect();
    let mut worst: Option<(f64, f64)> = None;
    let mut out = vec![0.0; dim];
    for x in sampled_states(model) {
        let sizes: Vec<f64> = tapes
            .iter_mut()
            .zip(&weights)
            .map(|(t, w)| {
                t.eval(&x, &mut out);
                out.iter().fold(0.0f64, |m, v| m.max((w * v).abs()))
            })
            .collect();
        let (last, prev) = (sizes[sizes.len() - 1], sizes[sizes.len() - 2]);
        if prev == 0.0 && last == 0.0 {
            continue;
        }
        let ratio = last / prev;
        let sum: f64 = sizes.iter().sum();
        let remainder = if ratio < 1.0 {
            last * ratio / (1.0 - ratio) / sum
        } else {
            f64::INFINITY
        };
        if worst.is_none_or(|w| ratio > w.0 || ratio.is_nan()) {
            worst = Some((ratio, remainder));
        }
    }
    Ok(worst)
}

/// Judge the series of `model` (as derived: gains named), given its orders.
pub fn assess(model: &Model, orders: &[Order], vanishing: Option<usize>, cut: usize) -> Series {
    if let Some(vanishing) = vanishing {
        return Series::Ends { vanishing };
    }
    let plant = match Plant::new(model) {
        Ok(p) => p,
        Err(e) => return Series::Unknown { why: e.to_string() },
    };
    let nearest = match nearest_singularity(model, &plant) {
        Ok(s) => s,
        Err(why) => return Series::Unknown { why },
    };
    let (ratio, remainder) = match term_ratio(model, &plant, orders) {
        Ok(r) => r.unwrap_or((0.0, 0.0)),
        Err(why) => return Series::Unknown { why },
    };
    let reached = nearest.as_ref().is_some_and(|s| s.ratio() <= 1.0);
    if reached || ratio >= 1.0 || ratio.is_nan() {
        return Series::Diverges {
            cut,
            singular: nearest.filter(|s| s.ratio() <= 1.0),
            ratio,
        };
    }
    if remainder > CUT_TOLERANCE {
        return Series::NotConverged {
            cut,
            remainder,
            ratio,
        };
    }
    Series::Converges {
        cut,
        nearest,
        remainder,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// The distances by hand: tan's poles at ±π/2, 3π/2, …; asin's branch points at ±1; tanh and
    /// atan the worst case over real arguments (iπ/2 and i away at argument 0).
    #[test]
    fn distances_to_the_nearest_singularity() {
        let close = |a: f64, b: f64| assert!((a - b).abs() <= 1e-15, "{a} vs {b}");
        close(Kind::Tan.distance(0.0).0, FRAC_PI_2);
        close(Kind::Tan.distance(1.5).0, FRAC_PI_2 - 1.5);
        close(Kind::Tan.distance(-1.5).0, FRAC_PI_2 - 1.5);
        close(Kind::Tan.distance(PI).0, FRAC_PI_2);
        close(Kind::Asin.distance(0.5).0, 0.5);
        close(Kind::Asin.distance(-0.75).0, 0.25);
        close(Kind::Tanh.distance(3.0).0, FRAC_PI_2);
        close(Kind::Atan.distance(3.0).0, 1.0);
        close(Kind::Zero.distance(-0.2).0, 0.2);
    }
}
