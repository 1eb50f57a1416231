//! The two vector fields of paper eq. (3) over the state x = (q, q̇, û) — the drift
//! Z(x) = (q̇, f(q, q̇) + C·û, 0) and the dither field Ŷ(x) = (0, A, k·J(q)) (without its factor
//! ω·cos ωt) — and one Lie bracket \[Ŷ, V\] = (∂V/∂x)·Ŷ − (∂Ŷ/∂x)·V (convention of eq.
//! lie_bracket).
//!
//! Z and Ŷ are restated here from the model's expressions and gains, never taken from core's
//! `EscLaw`, `ClosedLoop` or `Plant`: the numerical checks evaluate exactly those, so they test
//! core against an independent statement of eq. (3). Only the expression tree, its structural
//! derivative and the smart constructors [`add`], [`sub`], [`mul`] are shared with core.

use vocesc_core::expr::{add, mul, sub, Expr, Func};
use vocesc_core::Model;

/// Name of the ESC state û in expressions.
pub const U_HAT: &str = "u_hat";

/// A parameter or coordinate uses the name of the ESC state.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("the name `{name}` is reserved for the ESC state û; rename the parameter or coordinate")]
pub struct ReservedName {
    /// The name (`u_hat`).
    pub name: String,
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

/// Whether `e` is the literal 0 (a component known to vanish).
pub(crate) fn is_zero_literal(e: &Expr) -> bool {
    matches!(e, Expr::Num(v) if *v == 0.0)
}

impl Fields {
    /// Z and Ŷ of `model`. Fails when a model name collides with the state name `u_hat`.
    pub fn of(model: &Model) -> Result<Fields, ReservedName> {
        if let Some(name) = model
            .parameters
            .iter()
            .map(|p| &p.name)
            .chain(&model.coordinates)
            .find(|n| *n == U_HAT)
        {
            return Err(ReservedName { name: name.clone() });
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nonsmooth_detection() {
        let e = vocesc_core::expr::parse("-k*abs(phi_dot)*z_dot")
            .unwrap()
            .expr;
        assert!(nonsmooth_in(&e, "phi_dot"));
        assert!(!nonsmooth_in(&e, "z_dot"));
    }
}
