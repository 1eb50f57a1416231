//! Whether the dither reaches J: the first-order learning law of the closed form,
//! ⟨û'⟩ = −(k/2)·A·∇J (the û component of ¼·ad²_Ŷ Z, paper eq. x̄-dot), vanishes identically
//! when A·∇J ≡ 0 — the dither moves only coordinates J does not depend on, so ESC cannot seek
//! whatever the gains. Decided by the exact zero test of [`crate::normal`], with every dither
//! amplitude whose value is 0 written as 0 (verify names numeric gains a1…, so a2 = 0 is a
//! symbol in the derivation).

use vocesc_core::expr::{add, mul, Expr};
use vocesc_core::Model;

use crate::normal::Poly;

/// The dither does not reach J.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Unreached {
    /// The coordinates J depends on (∂J/∂q_i not identically zero), none of them dithered: one
    /// of them must be.
    pub coordinates: Vec<String>,
}

impl Unreached {
    /// The statement in words.
    pub fn text(&self) -> String {
        format!(
            "ESC cannot seek here: the dither does not reach J (A·∇J ≡ 0, so the first-order \
             learning law û' = −(k/2)·A·∇J vanishes identically); dither a coordinate J depends \
             on: {}",
            self.coordinates.join(", ")
        )
    }
}

/// Whether A·∇J ≡ 0 for `model` (as derived: gains named); `None` when it is not identically
/// zero, or when the zero test cannot decide (treated as reached: sound).
pub fn unreached(model: &Model) -> Option<Unreached> {
    let mut law = Expr::Num(0.0);
    let mut depends = Vec::new();
    for (i, q) in model.coordinates.iter().enumerate() {
        let grad = model.j.diff(q);
        if !Poly::from_expr(&grad).is_ok_and(|p| p.is_zero()) {
            depends.push(q.clone());
        }
        let a = &model.gains.a[i];
        let a = if a.value == 0.0 {
            Expr::Num(0.0)
        } else {
            a.expr.clone()
        };
        law = add(law, mul(a, grad));
    }
    let zero = Poly::from_expr(&law).is_ok_and(|p| p.is_zero());
    (zero && !depends.is_empty()).then_some(Unreached {
        coordinates: depends,
    })
}
