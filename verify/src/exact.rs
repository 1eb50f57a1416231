//! The exact first-order average ⟨F⟩ of the pulled-back field, in closed form, also where f has
//! kinks on the dither path (|·|, sign, sat of a velocity).
//!
//! With the flow of Ŷ for time s = sin θ, Φ_s(x) = x + s·Ŷ(x) (exact: Ŷ = (0, A, k J(q)) does not
//! change along itself), the loop pulled back along the dither is y' = F(θ, y) with
//!
//! F(θ, x) = Z(x + s Ŷ(x)) − s·(∂Ŷ/∂x)·Z(x + s Ŷ(x)),  s = sin θ,
//!
//! and its first-order average is ⟨F⟩ = (1/2π)∫ F dθ. Each component of F is expanded into
//! monomials (normal form of [`crate::normal`], where |u| = u·sign(u)) and every monomial is
//! averaged on its own:
//!
//! - s^n times factors free of s: ⟨sin^n θ⟩ = (n−1)!!/n!! for even n, 0 for odd n;
//! - s^n·sign(α + β s) (one kink argument, affine in s; all velocities move as v + A s): the
//!   phase splits where α + β sin θ = 0, and integrating sin^n over each arc gives
//!   ⟨s^n sign(α + β s)⟩ = sign(β)^n·K_n(σ), σ = sat(α/|β|), with
//!   K_0 = (2/π)·asin σ, K_1 = (2/π)·√(1 − σ²),
//!   K_n = (2/(nπ))·(−σ)^{n−1}·√(1 − σ²) + ((n−1)/n)·K_{n−2}.
//!   sat makes this one formula for every state: for |α| ≥ |β| the dither never reaches the kink
//!   and it reduces to sign(α)·⟨s^n⟩. E.g. ⟨|v + A s|⟩ = (2/π)(v·asin(v/A) + √(A² − v²)) for
//!   |v| ≤ A and |v| otherwise, ⟨sign(v + A s)⟩ = (2/π)·asin(v/A);
//! - sin/cos of an argument affine in s, times s^0 or s^1 (Bessel functions):
//!   ⟨sin(α + β s)⟩ = J₀(β) sin α, ⟨cos(α + β s)⟩ = J₀(β) cos α, ⟨s sin(α + β s)⟩ = J₁(β) cos α,
//!   ⟨s cos(α + β s)⟩ = −J₁(β) sin α;
//! - anything else (two different kinks in one monomial, s inside another function, …) is kept
//!   as a term of F and averaged numerically ([`ExactField`]: Gauss–Chebyshev quadrature); each
//!   such term is listed with the reason.
//!
//! The result is independent of core's quadrature average and is checked against it (check 2).

use vocesc_core::average::AveragedField;
use vocesc_core::expr::{add, call, div, mul, neg, sub, Expr, Func, Tape};
use vocesc_core::{Model, Plant};

use crate::bracket::Fields;
use crate::normal::{rational_to_expr, Atom, Mono, Poly};
use crate::rational::Rational;

/// The symbol standing for s = sin θ in F (not a valid model name, so it cannot collide).
pub const PHASE: &str = "sin(theta)";

/// Gauss–Chebyshev nodes for the terms averaged numerically.
pub const FALLBACK_NODES: usize = 64;

/// How a monomial of F was averaged.
#[derive(Clone, Debug, PartialEq)]
pub enum Method {
    /// A polynomial in sin θ: its moments.
    Moments,
    /// sign(α + β sin θ) times a polynomial in sin θ: split at the kink.
    Kink {
        /// The kink argument α + β s.
        argument: Expr,
    },
    /// sin/cos of an argument affine in sin θ: Bessel functions.
    Bessel,
    /// No closed form here; averaged numerically.
    Quadrature {
        /// Why.
        reason: String,
    },
}

/// One averaged monomial of F.
#[derive(Clone, Debug)]
pub struct Term {
    /// Component of the state it belongs to.
    pub component: usize,
    /// The monomial of F (in `sin(theta)`).
    pub term: Expr,
    /// How it was averaged.
    pub method: Method,
}

/// The exact average of one model.
#[derive(Clone, Debug)]
pub struct ExactAverage {
    /// The pulled-back field F(θ, x), per component, with s = `sin(theta)`.
    pub transformed: Vec<Expr>,
    /// ⟨F⟩ in closed form, per component (the terms with [`Method::Quadrature`] excluded).
    pub closed: Vec<Expr>,
    /// The terms of F averaged numerically, per component (0 where there are none).
    pub numeric: Vec<Expr>,
    /// Every monomial and how it was averaged.
    pub terms: Vec<Term>,
}

impl ExactAverage {
    /// Whether every term has a closed form.
    pub fn is_closed(&self) -> bool {
        self.numeric
            .iter()
            .all(|e| matches!(e, Expr::Num(v) if *v == 0.0))
    }

    /// Number of terms averaged with each method: (moments, kinks, Bessel, quadrature).
    pub fn counts(&self) -> (usize, usize, usize, usize) {
        let mut c = (0, 0, 0, 0);
        for t in &self.terms {
            match t.method {
                Method::Moments => c.0 += 1,
                Method::Kink { .. } => c.1 += 1,
                Method::Bessel => c.2 += 1,
                Method::Quadrature { .. } => c.3 += 1,
            }
        }
        c
    }
}

/// Why the exact average could not be formed.
#[derive(Clone, Debug, thiserror::Error)]
pub enum ExactError {
    /// Ŷ is not of the form (0, A, k J(q)): its flow is not x + s Ŷ.
    #[error(
        "the dither field is not of the form of paper eq. (3): its component `{component}` depends on `{on}`, which the dither moves"
    )]
    NotTranslation {
        /// The component of Ŷ.
        component: String,
        /// The dithered state it depends on.
        on: String,
    },
}

/// F(θ, x) = Z(x + sŶ) − s (∂Ŷ/∂x) Z(x + sŶ), s = [`PHASE`].
pub fn transformed_field(fields: &Fields) -> Result<Vec<Expr>, ExactError> {
    let state = &fields.state;
    let moved: Vec<usize> = (0..state.len())
        .filter(|&m| !is_zero(&fields.y[m]))
        .collect();
    for &m in &moved {
        if let Some(&l) = moved.iter().find(|&&l| fields.y[m].depends_on(&state[l])) {
            return Err(ExactError::NotTranslation {
                component: state[m].clone(),
                on: state[l].clone(),
            });
        }
    }
    let s = || Expr::sym(PHASE);
    let shift = |name: &str| {
        let m = state.iter().position(|n| n == name)?;
        (!is_zero(&fields.y[m])).then(|| add(Expr::sym(name), mul(s(), fields.y[m].clone())))
    };
    let z_moved: Vec<Expr> = fields.z.iter().map(|z| z.substitute(&shift)).collect();
    Ok((0..state.len())
        .map(|i| {
            let mut acc = z_moved[i].clone();
            for (m, name) in state.iter().enumerate() {
                if fields.y[i].depends_on(name) && !is_zero(&z_moved[m]) {
                    acc = sub(
                        acc,
                        mul(s(), mul(fields.y[i].diff(name), z_moved[m].clone())),
                    );
                }
            }
            acc
        })
        .collect())
}

/// The exact average ⟨F⟩ of the model whose fields are `fields`.
pub fn derive(fields: &Fields) -> Result<ExactAverage, ExactError> {
    let transformed = transformed_field(fields)?;
    let mut closed = Vec::with_capacity(transformed.len());
    let mut numeric = Vec::with_capacity(transformed.len());
    let mut terms = Vec::new();
    for (i, f) in transformed.iter().enumerate() {
        let (c, n) = average_component(i, f, &mut terms);
        closed.push(c);
        numeric.push(n);
    }
    Ok(ExactAverage {
        transformed,
        closed,
        numeric,
        terms,
    })
}

fn is_zero(e: &Expr) -> bool {
    matches!(e, Expr::Num(v) if *v == 0.0)
}

fn depends_on_phase(a: &Atom) -> bool {
    a.to_expr().depends_on(PHASE)
}

/// c·Π atom^e over the factors of `m` for which `keep` holds.
fn mono_expr(m: &Mono, c: Rational, keep: impl Fn(&Atom) -> bool) -> Expr {
    let mut e = rational_to_expr(c);
    for (a, k) in m.factors() {
        if keep(a) {
            e = mul(e, power(a.to_expr(), k));
        }
    }
    e
}

fn power(base: Expr, k: i64) -> Expr {
    match k {
        1 => base,
        k => vocesc_core::expr::pow(base, Expr::Num(k as f64)),
    }
}

/// ⟨sin^n θ⟩ = (n−1)!!/n!! for even n, 0 for odd n.
fn moment(n: i64) -> Rational {
    if n % 2 == 1 {
        return Rational::ZERO;
    }
    let mut r = Rational::ONE;
    for i in 1..=n / 2 {
        r = r
            .checked_mul(Rational::new(2 * i as i128 - 1, 2 * i as i128).unwrap_or(Rational::ONE))
            .unwrap_or(r);
    }
    r
}

/// α and β with P = α + β·s, when P is affine in s.
fn affine(p: &Poly) -> Option<(Expr, Expr)> {
    let (mut alpha, mut beta) = (Expr::Num(0.0), Expr::Num(0.0));
    for (m, c) in p.terms() {
        let mut degree = 0;
        for (a, k) in m.factors() {
            match a {
                Atom::Sym(s) if s == PHASE => degree = k,
                a if depends_on_phase(a) => return None,
                _ => {}
            }
        }
        let rest = mono_expr(m, c, |a| !matches!(a, Atom::Sym(s) if s == PHASE));
        match degree {
            0 => alpha = add(alpha, rest),
            1 => beta = add(beta, rest),
            _ => return None,
        }
    }
    Some((alpha, beta))
}

fn two_over_pi() -> Expr {
    div(Expr::Num(2.0), Expr::sym("pi"))
}

/// K_n(σ) of the module doc.
fn kink_moment(n: i64, sigma: &Expr) -> Expr {
    let root = || {
        call(
            Func::Sqrt,
            sub(
                Expr::Num(1.0),
                vocesc_core::expr::pow(sigma.clone(), Expr::Num(2.0)),
            ),
        )
    };
    match n {
        0 => mul(two_over_pi(), call(Func::Asin, sigma.clone())),
        1 => mul(two_over_pi(), root()),
        n => {
            let lead = mul(
                div(Expr::Num(2.0), mul(Expr::Num(n as f64), Expr::sym("pi"))),
                mul(power(neg(sigma.clone()), n - 1), root()),
            );
            let tail = mul(
                div(Expr::Num((n - 1) as f64), Expr::Num(n as f64)),
                kink_moment(n - 2, sigma),
            );
            add(lead, tail)
        }
    }
}

/// ⟨F_i⟩: (closed part, numerically averaged part), recording every monomial in `terms`.
fn average_component(component: usize, f: &Expr, terms: &mut Vec<Term>) -> (Expr, Expr) {
    let poly = match Poly::from_expr(f) {
        Ok(p) => p,
        Err(u) => {
            if f.depends_on(PHASE) {
                terms.push(Term {
                    component,
                    term: f.clone(),
                    method: Method::Quadrature {
                        reason: format!("the expansion into monomials stopped: {u}"),
                    },
                });
                return (Expr::Num(0.0), f.clone());
            }
            return (f.clone(), Expr::Num(0.0));
        }
    };
    let (mut closed, mut numeric) = (Expr::Num(0.0), Expr::Num(0.0));
    for (m, c) in poly.terms() {
        let coef = mono_expr(m, c, |a| !depends_on_phase(a));
        let mut n = 0i64;
        let mut kink: Option<&Poly> = None;
        let mut trig: Option<(Func, &Poly)> = None;
        let mut bad: Option<String> = None;
        for (a, k) in m.factors() {
            if !depends_on_phase(a) {
                continue;
            }
            match a {
                Atom::Sym(s) if s == PHASE && k > 0 => n += k,
                Atom::Call(Func::Sign, _) if k % 2 == 0 && k > 0 => {} // sign² = 1 a.e.
                Atom::Call(Func::Sign, p) if k > 0 => match kink {
                    Some(q) if q != p => bad = Some("two different kinks in one term".into()),
                    _ => kink = Some(p),
                },
                Atom::Call(f @ (Func::Sin | Func::Cos), p) if k == 1 && trig.is_none() => {
                    trig = Some((*f, p))
                }
                other => {
                    bad = Some(format!(
                        "`{}` of the dithered state has no closed average here",
                        other.to_expr()
                    ))
                }
            }
        }
        let whole = || mono_expr(m, c, |_| true);
        let averaged = match (bad, kink, trig) {
            (Some(reason), ..) => Err(reason),
            (None, Some(_), Some(_)) => Err("a kink times sin/cos of the dithered state".into()),
            (None, None, None) => Ok((
                Method::Moments,
                mul(coef.clone(), rational_to_expr(moment(n))),
            )),
            (None, Some(p), None) => match affine(p) {
                Some((alpha, beta)) => {
                    let sigma = call(Func::Sat, div(alpha, call(Func::Abs, beta.clone())));
                    let mut avg = kink_moment(n, &sigma);
                    if n % 2 == 1 {
                        avg = mul(call(Func::Sign, beta), avg);
                    }
                    Ok((
                        Method::Kink {
                            argument: p.to_factored_expr(),
                        },
                        mul(coef.clone(), avg),
                    ))
                }
                None => Err("a kink whose argument is not affine in sin θ".into()),
            },
            (None, None, Some((f, p))) => match (affine(p), n) {
                (Some((alpha, beta)), 0 | 1) => {
                    let (order, inner) = match (f, n) {
                        (Func::Sin, 0) => (Func::BesselJ0, call(Func::Sin, alpha)),
                        (Func::Cos, 0) => (Func::BesselJ0, call(Func::Cos, alpha)),
                        (Func::Sin, _) => (Func::BesselJ1, call(Func::Cos, alpha)),
                        _ => (Func::BesselJ1, neg(call(Func::Sin, alpha))),
                    };
                    Ok((
                        Method::Bessel,
                        mul(coef.clone(), mul(call(order, beta), inner)),
                    ))
                }
                (Some(_), _) => Err(format!("sin θ^{n} times sin/cos of the dithered state")),
                (None, _) => Err("sin/cos of an argument not affine in sin θ".into()),
            },
        };
        match averaged {
            Ok((method, e)) => {
                if method != Method::Moments || m.factors().any(|(a, _)| depends_on_phase(a)) {
                    terms.push(Term {
                        component,
                        term: whole(),
                        method,
                    });
                } else {
                    terms.push(Term {
                        component,
                        term: whole(),
                        method: Method::Moments,
                    });
                }
                closed = add(closed, e);
            }
            Err(reason) => {
                terms.push(Term {
                    component,
                    term: whole(),
                    method: Method::Quadrature { reason },
                });
                numeric = add(numeric, whole());
            }
        }
    }
    (closed, numeric)
}

/// The exact average as a compiled field: the closed part plus Gauss–Chebyshev quadrature of
/// the terms without a closed form.
#[derive(Clone, Debug)]
pub struct ExactField {
    closed: Tape,
    numeric: Option<Tape>,
    dim: usize,
    nodes: Vec<f64>,
    inputs: Vec<f64>,
    out: Vec<f64>,
}

impl ExactField {
    /// Compile `avg` over the state names of `model` (parameters folded in by core's
    /// [`Plant::compile`]).
    pub fn new(model: &Model, avg: &ExactAverage) -> Result<Self, Box<vocesc_core::Error>> {
        let names = model.state_names();
        let mut inputs: Vec<&str> = names.iter().map(String::as_str).collect();
        let plant = Plant::new(model)?;
        let closed = plant.compile(&avg.closed, &inputs, "the exact average")?;
        inputs.push(PHASE);
        let numeric = if avg.is_closed() {
            None
        } else {
            Some(plant.compile(&avg.numeric, &inputs, "the terms averaged numerically")?)
        };
        let dim = avg.closed.len();
        Ok(ExactField {
            closed,
            numeric,
            dim,
            nodes: vocesc_core::average::chebyshev_nodes(FALLBACK_NODES),
            inputs: vec![0.0; dim + 1],
            out: vec![0.0; dim],
        })
    }
}

impl AveragedField for ExactField {
    fn describe(&self) -> String {
        match self.numeric {
            None => "exact first-order average in closed form".into(),
            Some(_) => format!(
                "exact first-order average in closed form, some terms by Gauss–Chebyshev \
                 quadrature (M = {FALLBACK_NODES})"
            ),
        }
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        self.closed.eval(x, dx);
        if let Some(tape) = &mut self.numeric {
            self.inputs[..self.dim].copy_from_slice(x);
            let w = 1.0 / self.nodes.len() as f64;
            for &s in &self.nodes {
                self.inputs[self.dim] = s;
                tape.eval(&self.inputs, &mut self.out);
                for (d, v) in dx.iter_mut().zip(&self.out) {
                    *d += w * v;
                }
            }
        }
    }
}
