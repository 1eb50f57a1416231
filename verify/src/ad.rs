//! The iterated brackets ad_Ŷ^j Z = \[Ŷ, ad_Ŷ^{j−1} Z\] of [`crate::fields`], order by order
//! until one vanishes: each order is differentiated structurally, tested for zero by the normal
//! form of [`crate::normal`], and only then simplified by equality saturation ([`crate::lang`]);
//! the simplified form is checked against the raw one by the same normal form.

use vocesc_core::expr::Expr;

use crate::fields::Fields;
use crate::lang::{simplify_with_alternatives, Limits, RunInfo};
use crate::normal::{Poly, Undecided};
use crate::rational::Rational;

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
pub(crate) fn simplify_checked(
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

/// The brackets ad^1 Z, ad^2 Z, … up to the first that vanishes (included) or `max_order`; the
/// first vanishing order, if any; and whether a derivative of abs/sign was taken.
pub fn iterate(fields: &Fields, max_order: usize, limits: &Limits) -> Iterated {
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
    Iterated {
        orders,
        vanishing,
        almost_everywhere,
    }
}

/// What [`iterate`] found.
#[derive(Clone, Debug)]
pub struct Iterated {
    /// ad^1 Z, ad^2 Z, … up to the first that vanishes (included) or the maximum order.
    pub orders: Vec<Order>,
    /// First j with ad^j Z ≡ 0, if found within the maximum order.
    pub vanishing: Option<usize>,
    /// Whether a derivative of abs/sign was taken (the result holds almost everywhere only).
    pub almost_everywhere: bool,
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
}
