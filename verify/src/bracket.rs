//! The drift Z, the dither field Ŷ, the iterated brackets ad_Ŷ^j Z and the closed-form average.
//!
//! Paper eq. (3): x = (q, q̇, û), Z(x) = (q̇, f(q, q̇) + C·û, 0), Ŷ(x) = (0, A, k·J(q)) (the dither
//! field without its factor ω·cos ωt). Bracket convention of eq. (lie_bracket):
//! \[Y, V\] = (∂V/∂x)·Y − (∂Y/∂x)·V. Pulling Z back along the flow of Ŷ·ω cos ωt gives
//! F = Σ_j sin(ωt)^j/j!·ad_Ŷ^j Z, whose period mean is the closed form
//! Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z — the paper's Z + ¼\[Ŷ,\[Ŷ,Z\]\] (eq. x̄-dot) when ad³ = 0.
//!
//! Parameters stay symbols (gains as written in the model file), so the output reads like the
//! paper. Each order is differentiated structurally (core), tested for zero by the normal form
//! of [`crate::normal`], and only then simplified by equality saturation ([`crate::lang`]); the
//! simplified form is checked against the raw one by the same normal form.
//!
//! This derivation is deliberately independent of core's physics: it restates Z and Ŷ from the
//! model's expressions and gains and never calls core's `EscLaw`, `ClosedLoop` or `Plant`, so the
//! numerical checks (which evaluate exactly those) test core against an independent statement of
//! eq. (3). It shares with core only the expression tree, its structural derivative and the
//! smart constructors [`add`], [`sub`], [`mul`] that build the bracket sums.

use std::time::Instant;

use vocesc_core::expr::{add, mul, sub, Expr, Func};
use vocesc_core::Model;

use crate::lang::{simplify_with_alternatives, Const, Limits, RunInfo};
use crate::normal::{Poly, Undecided};
use crate::rational::Rational;

/// Name of the ESC state û in expressions.
pub const U_HAT: &str = "u_hat";

/// Default highest bracket order tried.
pub const DEFAULT_MAX_ORDER: usize = 8;

/// Why a derivation could not be carried out.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum DeriveError {
    /// A parameter or coordinate uses the name of the ESC state.
    #[error(
        "the name `{name}` is reserved for the ESC state û; rename the parameter or coordinate"
    )]
    ReservedName {
        /// The name (`u_hat`).
        name: String,
    },
    /// The exact weight ⟨sin^j⟩/j! of an order does not fit an `i128` fraction.
    #[error("the weight of order {order} overflows")]
    WeightOverflow {
        /// The order j.
        order: usize,
    },
}

/// The two vector fields of paper eq. (3) over the state names.
#[derive(Clone, Debug)]
pub struct Fields {
    /// State names q…, q̇…, `u_hat`.
    pub state: Vec<String>,
    /// The drift Z.
    pub z: Vec<Expr>,
    /// The dither field Ŷ (without ω cos ωt).
    pub y: Vec<Expr>,
}

fn is_zero_literal(e: &Expr) -> bool {
    matches!(e, Expr::Num(v) if *v == 0.0)
}

impl Fields {
    /// Z and Ŷ of `model`. Fails when a model name collides with the state name `u_hat`.
    pub fn of(model: &Model) -> Result<Fields, DeriveError> {
        if let Some(name) = model
            .parameters
            .iter()
            .map(|p| &p.name)
            .chain(&model.coordinates)
            .find(|n| *n == U_HAT)
        {
            return Err(DeriveError::ReservedName { name: name.clone() });
        }
        let n = model.n();
        let mut z: Vec<Expr> = (0..n).map(|i| Expr::Sym(model.velocity(i))).collect();
        let mut y: Vec<Expr> = vec![Expr::Num(0.0); n];
        for i in 0..n {
            z.push(add(
                model.f[i].clone(),
                mul(model.gains.c[i].expr.clone(), Expr::sym(U_HAT)),
            ));
            y.push(model.gains.a[i].expr.clone());
        }
        z.push(Expr::Num(0.0));
        y.push(mul(model.gains.k.expr.clone(), model.j.clone()));
        Ok(Fields {
            state: model.state_names(),
            z,
            y,
        })
    }

    /// \[Ŷ, V\] = (∂V/∂x)·Ŷ − (∂Ŷ/∂x)·V, unsimplified, and whether a derivative of a non-smooth
    /// function (abs, sign) along a direction it depends on was taken (almost-everywhere rule).
    pub fn bracket_y(&self, v: &[Expr]) -> (Vec<Expr>, bool) {
        let mut nonsmooth = false;
        let out = (0..self.state.len())
            .map(|i| {
                let mut acc = Expr::Num(0.0);
                for (m, name) in self.state.iter().enumerate() {
                    if !is_zero_literal(&self.y[m]) && v[i].depends_on(name) {
                        nonsmooth |= nonsmooth_in(&v[i], name);
                        acc = add(acc, mul(v[i].diff(name), self.y[m].clone()));
                    }
                }
                for (m, name) in self.state.iter().enumerate() {
                    if !is_zero_literal(&v[m]) && self.y[i].depends_on(name) {
                        nonsmooth |= nonsmooth_in(&self.y[i], name);
                        acc = sub(acc, mul(self.y[i].diff(name), v[m].clone()));
                    }
                }
                acc
            })
            .collect();
        (out, nonsmooth)
    }
}

/// Whether `e` contains `abs(u)` or `sign(u)` with `u` depending on `var`.
pub fn nonsmooth_in(e: &Expr, var: &str) -> bool {
    match e {
        Expr::Num(_) | Expr::Sym(_) => false,
        Expr::Neg(a) => nonsmooth_in(a, var),
        Expr::Call(f, a) => {
            (matches!(f, Func::Abs | Func::Sign | Func::Sat) && a.depends_on(var))
                || nonsmooth_in(a, var)
        }
        Expr::Bin(_, a, b) => nonsmooth_in(a, var) || nonsmooth_in(b, var),
    }
}

/// Outcome of the zero test of one component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Zero {
    /// Identically zero (wherever defined).
    Yes,
    /// Not identically zero as a polynomial over its atoms.
    No,
    /// The normal form could not be computed; treated as non-zero.
    Undecided(Undecided),
}

/// One order ad_Ŷ^j Z.
#[derive(Clone, Debug)]
pub struct Order {
    /// j.
    pub j: usize,
    /// Components as differentiated, before e-graph simplification.
    pub raw: Vec<Expr>,
    /// Components after simplification (zero components are the literal 0).
    pub exprs: Vec<Expr>,
    /// Zero test of each raw component.
    pub zero: Vec<Zero>,
    /// The e-graph run (none when every component is zero).
    pub egg: Option<RunInfo>,
    /// Components whose simplified form did not match the raw normal form (should be empty;
    /// non-empty means an unsound rewrite).
    pub mismatched: Vec<usize>,
}

impl Order {
    /// Whether every component is identically zero.
    pub fn vanishes(&self) -> bool {
        self.zero.iter().all(|z| *z == Zero::Yes)
    }
}

/// The whole derivation for one model.
#[derive(Clone, Debug)]
pub struct Derivation {
    /// Z and Ŷ.
    pub fields: Fields,
    /// ad^1 Z, ad^2 Z, … up to the first that vanishes (included) or the maximum order.
    pub orders: Vec<Order>,
    /// First j with ad^j Z ≡ 0, if found within the maximum order.
    pub vanishing: Option<usize>,
    /// Highest order tried.
    pub max_order: usize,
    /// Whether a derivative of abs/sign was taken (d|u| = sign(u)u', d sign = 0): the result
    /// then holds almost everywhere only.
    pub almost_everywhere: bool,
    /// The weights ⟨sin^j⟩/j! used, with j.
    pub weights: Vec<(usize, Rational)>,
    /// The closed-form averaged field, per component.
    pub averaged: Vec<Expr>,
    /// The e-graph run of the averaged field.
    pub averaged_egg: RunInfo,
    /// Components of the averaged field whose simplified form did not match the raw one.
    pub averaged_mismatched: Vec<usize>,
    /// The exact first-order average ⟨F⟩ (kinks and Bessel terms in closed form), or why it
    /// could not be formed.
    pub exact: Result<crate::exact::ExactAverage, crate::exact::ExactError>,
    /// Whether the Taylor form (the series cut at `max_order`) converges, when it does not end.
    pub series: crate::series::Series,
    /// Set when the dither does not reach J (A·∇J ≡ 0): the learning law vanishes.
    pub unreached: Option<crate::reach::Unreached>,
    /// Wall time of the whole derivation (s).
    pub seconds: f64,
}

impl Derivation {
    /// The bracket of order j, if computed.
    pub fn order(&self, j: usize) -> Option<&Order> {
        self.orders.get(j.checked_sub(1)?)
    }

    /// Whether the bracket series was cut at the maximum order without vanishing (then the
    /// closed form is a truncation).
    pub fn truncated(&self) -> bool {
        self.vanishing.is_none()
    }

    /// Whether the Taylor form [`Self::averaged`] is the averaged system: the series ends, or
    /// [`crate::series`] finds it converged at the cut. Otherwise the exact average is.
    pub fn taylor_is_average(&self) -> bool {
        self.series.taylor_is_average()
    }
}

/// ⟨sin^j θ⟩/j! = (j−1)!!/(j!!·j!) for even j (0 for odd j), exactly.
pub fn average_weight(j: usize) -> Option<Rational> {
    if j % 2 == 1 {
        return Some(Rational::ZERO);
    }
    let mut w = Rational::ONE;
    for i in 1..=j / 2 {
        w = w.checked_mul(Rational::new(2 * i as i128 - 1, 2 * i as i128)?)?;
    }
    for i in 1..=j {
        w = w.checked_div(Rational::int(i as i128))?;
    }
    Some(w)
}

fn zero_test(p: &Result<Poly, Undecided>) -> Zero {
    match p {
        Ok(p) if p.is_zero() => Zero::Yes,
        Ok(_) => Zero::No,
        Err(u) => Zero::Undecided(*u),
    }
}

/// Simplify `raw` (skipping components known to be zero) and list the components whose result
/// does not have the raw normal form.
fn simplify_checked(
    raw: &[Expr],
    polys: &[Result<Poly, Undecided>],
    limits: &Limits,
) -> (Vec<Expr>, RunInfo, Vec<usize>) {
    let live: Vec<usize> = (0..raw.len())
        .filter(|&i| zero_test(&polys[i]) != Zero::Yes)
        .collect();
    // Seed each e-class with the factored normal form, equal to the input by the normal form.
    let inputs: Vec<Vec<Expr>> = live
        .iter()
        .map(|&i| match &polys[i] {
            Ok(p) => vec![raw[i].clone(), p.to_factored_expr()],
            Err(_) => vec![raw[i].clone()],
        })
        .collect();
    let (simplified, info) = simplify_with_alternatives(&inputs, limits);
    let mut out = vec![Expr::Num(0.0); raw.len()];
    let mut mismatched = Vec::new();
    for (&i, e) in live.iter().zip(simplified) {
        if let Ok(p) = &polys[i] {
            if let Ok(q) = Poly::from_expr(&e) {
                if &q != p {
                    mismatched.push(i);
                }
            }
        }
        out[i] = e;
    }
    (out, info, mismatched)
}

/// Derive ad_Ŷ^j Z for j = 1, 2, … until it vanishes or `max_order`, and the closed-form average.
pub fn derive(model: &Model, max_order: usize, limits: &Limits) -> Result<Derivation, DeriveError> {
    let start = Instant::now();
    let fields = Fields::of(model)?;
    let mut orders = Vec::new();
    let mut vanishing = None;
    let mut almost_everywhere = false;
    let mut v = fields.z.clone();
    for j in 1..=max_order.max(1) {
        let (raw, nonsmooth) = fields.bracket_y(&v);
        almost_everywhere |= nonsmooth;
        let polys: Vec<_> = raw.iter().map(Poly::from_expr).collect();
        let zero: Vec<Zero> = polys.iter().map(zero_test).collect();
        if zero.iter().all(|z| *z == Zero::Yes) {
            orders.push(Order {
                j,
                exprs: vec![Expr::Num(0.0); raw.len()],
                raw,
                zero,
                egg: None,
                mismatched: Vec::new(),
            });
            vanishing = Some(j);
            break;
        }
        let (exprs, info, mismatched) = simplify_checked(&raw, &polys, limits);
        v = exprs.clone();
        orders.push(Order {
            j,
            raw,
            exprs,
            zero,
            egg: Some(info),
            mismatched,
        });
    }

    // Z + Σ_{j even} w_j ad^j Z over the orders that do not vanish.
    let mut weights = Vec::new();
    let mut raw_avg = fields.z.clone();
    for order in &orders {
        if order.j % 2 == 1 || order.vanishes() {
            continue;
        }
        let w = average_weight(order.j).ok_or(DeriveError::WeightOverflow { order: order.j })?;
        weights.push((order.j, w));
        let w_expr = Const::Rat(w).to_expr();
        for (acc, e) in raw_avg.iter_mut().zip(&order.exprs) {
            if !is_zero_literal(e) {
                *acc = add(acc.clone(), mul(w_expr.clone(), e.clone()));
            }
        }
    }
    let polys: Vec<_> = raw_avg.iter().map(Poly::from_expr).collect();
    let (averaged, averaged_egg, averaged_mismatched) = simplify_checked(&raw_avg, &polys, limits);
    let exact = crate::exact::derive(&fields);
    let series = crate::series::assess(model, &orders, vanishing, max_order);
    Ok(Derivation {
        series,
        unreached: crate::reach::unreached(model),
        exact,
        fields,
        orders,
        vanishing,
        max_order,
        almost_everywhere,
        weights,
        averaged,
        averaged_egg,
        averaged_mismatched,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_the_sine_moments_over_factorials() {
        // ⟨sin²⟩ = 1/2, ⟨sin⁴⟩ = 3/8, ⟨sin⁶⟩ = 5/16.
        assert_eq!(average_weight(2), Rational::new(1, 4));
        assert_eq!(average_weight(4), Rational::new(3, 8 * 24));
        assert_eq!(average_weight(6), Rational::new(5, 16 * 720));
        assert_eq!(average_weight(3), Some(Rational::ZERO));
    }

    #[test]
    fn nonsmooth_detection() {
        let e = vocesc_core::expr::parse("-k*abs(phi_dot)*z_dot")
            .unwrap()
            .expr;
        assert!(nonsmooth_in(&e, "phi_dot"));
        assert!(!nonsmooth_in(&e, "z_dot"));
    }
}
