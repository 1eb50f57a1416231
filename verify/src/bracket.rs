//! The derivation of one model: the iterated brackets ad_Ŷ^j Z of [`crate::ad`] over the
//! fields Z, Ŷ of [`crate::fields`], their closed-form average, and beside it the exact
//! average ([`crate::exact`]), the verdict on the series ([`crate::series`]) and whether the
//! dither reaches J ([`crate::reach`]).
//!
//! Pulling Z back along the flow of Ŷ·ω cos ωt gives F = Σ_j sin(ωt)^j/j!·ad_Ŷ^j Z, whose period
//! mean is the closed form Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z — the paper's
//! Z + ¼\[Ŷ,\[Ŷ,Z\]\] (eq. x̄-dot) when ad³ = 0. Parameters stay symbols (gains as written in the
//! model file), so the output reads like the paper.

use std::time::Instant;

use vocesc_core::expr::{add, mul, Expr};
use vocesc_core::Model;

use crate::ad::{average_weight, simplify_checked, Iterated, Order};
use crate::fields::{is_zero_literal, ReservedName};
use crate::lang::{Const, Limits, RunInfo};
use crate::normal::Poly;
use crate::rational::Rational;

// The derivation carries its fields (`Derivation::fields`), so their type is named here too.
pub use crate::fields::Fields;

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

impl From<ReservedName> for DeriveError {
    fn from(e: ReservedName) -> Self {
        DeriveError::ReservedName { name: e.name }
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

/// Derive ad_Ŷ^j Z for j = 1, 2, … until it vanishes or `max_order`, and the closed-form average.
pub fn derive(model: &Model, max_order: usize, limits: &Limits) -> Result<Derivation, DeriveError> {
    let start = Instant::now();
    let fields = Fields::of(model)?;
    let Iterated {
        orders,
        vanishing,
        almost_everywhere,
    } = crate::ad::iterate(&fields, max_order, limits);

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
    use crate::fields::U_HAT;

    /// A parameter named like the ESC state û is refused by the derivation, by name, with the
    /// message of [`ReservedName`] (the fields refuse it, the derivation says so).
    #[test]
    fn a_parameter_named_like_the_esc_state_is_refused() {
        let text = "name = \"clash\"\n[parameters]\nu_hat = 1\n\
             [plant]\ncoordinates = [\"x\"]\nf = [\"-u_hat*x - x_dot\"]\nJ = \"(x - 2)^2\"\n\
             [esc]\nc = [1]\na = [0.1]\nk = 0.5\nomega = 40\n[initial]\nq = [2]\n\
             [simulation]\nt_end = 5\n";
        let model = Model::parse(text, "clash.toml", "clash").unwrap();
        let e = derive(&model, DEFAULT_MAX_ORDER, &Limits::default()).unwrap_err();
        assert_eq!(
            e,
            DeriveError::ReservedName {
                name: U_HAT.to_string()
            }
        );
        assert_eq!(
            e.to_string(),
            "the name `u_hat` is reserved for the ESC state û; rename the parameter or coordinate"
        );
        assert_eq!(e.to_string(), Fields::of(&model).unwrap_err().to_string());
    }
}
