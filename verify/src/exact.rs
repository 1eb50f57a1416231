//! The exact first-order average ⟨F⟩ of the pulled-back field
//! F(θ, x) = Z(x + sŶ) − s·(∂Ŷ/∂x)·Z(x + sŶ), s = sin θ, in closed form, also where f has kinks
//! on the dither path (|·|, sign, sat of a velocity).
//!
//! The one idea: each component of F is expanded into monomials (normal form of
//! [`crate::normal`], where |u| = u·sign(u)) and every monomial is averaged on its own — s^n by its
//! moment, s^n·sign(α + β s) by splitting the phase where the kink argument crosses 0 (one formula
//! for every state through sat), sin/cos of an argument affine in s by Bessel functions — and
//! anything else is kept as a labelled term averaged numerically ([`ExactField`]). The formulas are
//! in `docs/verify.md`. The result is independent of core's quadrature average and is checked
//! against it (check 2).

use vocesc_core::average::AveragedField;
use vocesc_core::expr::{add, call, div, mul, neg, sub, Expr, Func, Tape};
use vocesc_core::plant::{affine_in, velocity_kinks, velocity_soft_kinks};
use vocesc_core::quadrature::{gauss_kronrod, Estimate, KinkFinder};
use vocesc_core::{Model, Plant};

use crate::fields::Fields;
use crate::normal::{rational_to_expr, Atom, Mono, Poly};
use crate::rational::Rational;

/// The symbol standing for s = sin θ in F (not a valid model name, so it cannot collide).
pub const PHASE: &str = "sin(theta)";

/// Gauss–Chebyshev nodes of the fallback where the closed form is not a number (a zero dither
/// amplitude given as a parameter).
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

    /// The closed part for printing: each component in the factored normal form of
    /// [`crate::normal`] (equal to [`ExactAverage::closed`] by that normal form), plus, where
    /// some terms have no closed form, `⟨…⟩` of them as a note-free sum (see [`Self::terms`]).
    pub fn printed(&self) -> Vec<Expr> {
        self.closed
            .iter()
            .map(|e| match Poly::from_expr(e) {
                Ok(p) => p.to_factored_expr(),
                Err(_) => e.clone(),
            })
            .collect()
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
pub(crate) fn mono_expr(m: &Mono, c: Rational, keep: impl Fn(&Atom) -> bool) -> Expr {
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

/// K_n(σ), with ⟨s^n sign(α + β s)⟩ = sign(β)^n·K_n(σ), σ = sat(α/|β|): K_0 = (2/π)·asin σ,
/// K_1 = (2/π)·√(1 − σ²), K_n = (2/(nπ))·(−σ)^{n−1}·√(1 − σ²) + ((n−1)/n)·K_{n−2}.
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
                terms.push(Term {
                    component,
                    term: whole(),
                    method,
                });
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

/// The exact average as a compiled field: the closed part plus error-controlled quadrature of the
/// terms without a closed form (core's [`vocesc_core::quadrature`]: adaptive Gauss–Kronrod over
/// the folded phase, split where a kink or steep argument of those terms changes sign).
#[derive(Clone, Debug)]
pub struct ExactField {
    /// Kink terms (asin/√ with an infinite slope at |v| = |A|) or quadrature terms present.
    piecewise: bool,
    closed: Tape,
    numeric: Option<Tape>,
    /// F over (state, s): averaged by quadrature in a component where the closed form is not a
    /// number (0/0 when a dither amplitude is 0 and its velocity too).
    transformed: Tape,
    dim: usize,
    nodes: Vec<f64>,
    inputs: Vec<f64>,
    out: Vec<f64>,
    /// The kink and steep arguments of the numerical terms over (state, s), their ∂/∂s, and
    /// whether each is affine in s (monotone on the fold).
    splits: Tape,
    split_slopes: Tape,
    split_monotone: Vec<bool>,
    finder: KinkFinder,
    breaks: Vec<f64>,
    /// The error estimate of the last [`AveragedField::field`] call.
    last: Estimate,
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
        let transformed = plant.compile(&avg.transformed, &inputs, "the pulled-back field")?;
        let dim = avg.closed.len();
        let piecewise = avg
            .terms
            .iter()
            .any(|t| matches!(t.method, Method::Kink { .. } | Method::Quadrature { .. }));
        let phase = [PHASE.to_string()];
        let mut args = velocity_kinks(&avg.numeric, &phase);
        for g in velocity_soft_kinks(&avg.numeric, &phase) {
            if !args.contains(&g) {
                args.push(g);
            }
        }
        let slopes: Vec<Expr> = args.iter().map(|g| g.diff(PHASE)).collect();
        let split_monotone = args.iter().map(|g| affine_in(g, &phase)).collect();
        Ok(ExactField {
            splits: plant.compile(
                &args,
                &inputs,
                "the kinks of the terms averaged numerically",
            )?,
            split_slopes: plant.compile(
                &slopes,
                &inputs,
                "the slopes of the kinks of the terms averaged numerically",
            )?,
            split_monotone,
            finder: KinkFinder::default(),
            breaks: Vec::new(),
            last: Estimate::rounding(0.0),
            piecewise,
            closed,
            numeric,
            transformed,
            dim,
            nodes: vocesc_core::average::chebyshev_nodes(FALLBACK_NODES),
            inputs: vec![0.0; dim + 1],
            out: vec![0.0; dim],
        })
    }
}

impl ExactField {
    /// [`AveragedField::field`] with the error estimate of the terms averaged numerically
    /// (absolute, the largest over the components; a rounding bound when every term is closed).
    pub fn field_with_error(&mut self, x: &[f64], dx: &mut [f64]) -> Estimate {
        self.field(x, dx);
        self.last
    }

    /// ⟨numeric terms⟩ at the state in `self.inputs[..dim]`, added to `dx`.
    fn numeric_mean(&mut self, dx: &mut [f64]) -> Estimate {
        use std::f64::consts::{FRAC_PI_2, PI};
        let Some(tape) = &mut self.numeric else {
            return Estimate::rounding(0.0);
        };
        let dim = self.dim;
        let inputs = std::cell::RefCell::new(&mut self.inputs);
        let (args, slopes) = (&mut self.splits, &mut self.split_slopes);
        self.breaks.clear();
        self.breaks.push(-FRAC_PI_2);
        let resolved = self.finder.find(
            vocesc_core::quadrature::KINK_BUDGET,
            &self.split_monotone,
            &mut |phi, out| {
                let mut x = inputs.borrow_mut();
                x[dim] = phi.sin();
                args.eval(&x[..], out);
            },
            &mut |phi, out| {
                let mut x = inputs.borrow_mut();
                x[dim] = phi.sin();
                slopes.eval(&x[..], out);
                let c = phi.cos();
                out.iter_mut().for_each(|o| *o *= c);
            },
            &mut self.breaks,
        );
        self.breaks.push(FRAC_PI_2);
        self.breaks.sort_by(f64::total_cmp);
        let mut mean = vec![0.0; dim];
        let x = inputs.into_inner();
        let mut est = gauss_kronrod(
            &self.breaks,
            dim,
            |phi, o| {
                x[dim] = phi.sin();
                tape.eval(&x[..], o);
            },
            &mut mean,
        );
        for (d, m) in dx.iter_mut().zip(&mean) {
            *d += m / PI;
        }
        est.error /= PI;
        est.tolerance /= PI;
        if !resolved {
            est.error = f64::INFINITY;
            est.resolved = false;
        }
        est
    }
}

impl AveragedField for ExactField {
    fn describe(&self) -> String {
        match self.numeric {
            None => "exact first-order average in closed form".into(),
            Some(_) => format!(
                "exact first-order average in closed form, some terms by adaptive Gauss–Kronrod \
                 (G7/K15) quadrature over the dither phase (tolerance {:e})",
                vocesc_core::quadrature::REL_TOL
            ),
        }
    }
    fn dim(&self) -> usize {
        self.dim
    }
    fn piecewise_smooth(&self) -> bool {
        self.piecewise
    }
    fn field(&mut self, x: &[f64], dx: &mut [f64]) {
        self.closed.eval(x, dx);
        let w = 1.0 / self.nodes.len() as f64;
        self.inputs[..self.dim].copy_from_slice(x);
        let closed = dx.iter().map(|v| v.abs()).fold(0.0, f64::max);
        self.last = Estimate::rounding(16.0 * f64::EPSILON * closed).max(self.numeric_mean(dx));
        if dx.iter().any(|v| v.is_nan()) && x.iter().all(|v| v.is_finite()) {
            let mut mean = vec![0.0; self.dim];
            for &s in &self.nodes {
                self.inputs[self.dim] = s;
                self.transformed.eval(&self.inputs, &mut self.out);
                for (m, v) in mean.iter_mut().zip(&self.out) {
                    *m += w * v;
                }
            }
            for (d, m) in dx.iter_mut().zip(mean) {
                if d.is_nan() {
                    *d = m;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// A one-coordinate model with dither amplitude `a` and acceleration `f`.
    fn model(f: &str, a: f64) -> Model {
        let src = format!(
            "[plant]\ncoordinates = [\"x\"]\nf = [\"{f}\"]\nJ = \"(x - 1)^2\"\n\
             [esc]\nc = [1]\na = [{a}]\nk = 1\nomega = 50\n[initial]\nq = [0]\n[simulation]\nt_end = 1\n"
        );
        Model::parse(&src, "t.toml", "t").unwrap()
    }

    /// F is formed only when the flow of Ŷ is x + sŶ: a component of Ŷ that depends on a
    /// state the dither moves is refused, naming both. Ŷ = (0, a, k(x − 1)²) of eq. (3) is
    /// accepted; Ŷ = (0, a·ẋ, …) or (0, a, k·û) is not, and the (unmoved) x may appear anywhere.
    #[test]
    fn a_dither_field_that_moves_its_own_argument_is_refused() {
        let m = model("-x", 0.5);
        let paper = Fields::of(&m).unwrap();
        assert_eq!(paper.state, ["x", "x_dot", "u_hat"]);
        assert!(transformed_field(&paper).is_ok());
        for (i, arg, on) in [
            (1, "x_dot", "x_dot"),
            (2, "u_hat", "u_hat"),
            (1, "u_hat", "u_hat"),
        ] {
            let mut f = paper.clone();
            f.y[i] = mul(f.y[i].clone(), Expr::sym(arg));
            match transformed_field(&f) {
                Err(ExactError::NotTranslation { component, on: o }) => {
                    assert_eq!(
                        (component.as_str(), o.as_str()),
                        (paper.state[i].as_str(), on)
                    );
                }
                other => panic!("Ŷ_{i}·{arg}: {other:?}"),
            }
        }
        let mut f = paper.clone();
        f.y[1] = mul(f.y[1].clone(), Expr::sym("x"));
        assert!(transformed_field(&f).is_ok());
    }

    /// Why each term averaged by quadrature has no closed form, in term order.
    fn quadrature_reasons(avg: &ExactAverage) -> Vec<&str> {
        avg.terms
            .iter()
            .filter_map(|t| match &t.method {
                Method::Quadrature { reason } => Some(reason.as_str()),
                _ => None,
            })
            .collect()
    }

    /// ⟨F⟩ of the x_dot component at (x, v, û = 0), and the average plus its terms.
    fn exact(f: &str, a: f64) -> (ExactAverage, ExactField) {
        let m = model(f, a);
        let avg = derive(&Fields::of(&m).unwrap()).unwrap();
        let field = ExactField::new(&m, &avg).unwrap();
        (avg, field)
    }

    fn mean_accel(field: &mut ExactField, x: f64, v: f64) -> f64 {
        let mut dx = [0.0; 3];
        field.field(&[x, v, 0.0], &mut dx);
        dx[1]
    }

    /// (1/N)Σ g(sin θ_j) at N midpoints: spectral for smooth g, O(N⁻²) at a kink.
    fn midpoint(n: usize, g: impl Fn(f64) -> f64) -> f64 {
        (0..n)
            .map(|j| g((TAU * (j as f64 + 0.5) / n as f64).sin()))
            .sum::<f64>()
            / n as f64
    }

    /// The closed form ⟨|v + A sin θ|⟩ = (2/π)(v·asin(v/A) + √(A² − v²)) for |v| ≤ A,
    /// |v| otherwise, and ⟨sign(v + A sin θ)⟩ = (2/π)·asin(v/A).
    /// The exact field of a plant with a kink in a velocity is only piecewise smooth (asin and √
    /// of v at |v| = A, and sign itself beyond), which the simulator integrates with fixed steps;
    /// a smooth plant's is smooth. cargo-mutants: `piecewise_smooth` → `false` handed the
    /// friction field to the adaptive integrator, and no test looked.
    #[test]
    fn a_kink_in_a_velocity_makes_the_exact_field_piecewise_smooth() {
        for (f, piecewise) in [
            ("-sign(x_dot) - x", true),
            ("-x_dot*abs(x_dot)", true),
            ("-2*x - x_dot", false),
            ("sin(x_dot) - x", false),
        ] {
            let (_, field) = exact(f, 0.5);
            assert_eq!(field.piecewise_smooth(), piecewise, "{f}");
        }
    }

    /// What the reports print (`printed`: the normal form of each component) is the closed
    /// average itself: one expression per state component, with the same value at states on
    /// both sides of the kinks and beyond the dither's reach. cargo-mutants: `printed` → `vec![]`
    /// left every report without the exact average, and no test looked.
    #[test]
    fn the_printed_average_is_the_closed_average() {
        for f in [
            "-abs(x_dot) - 2*x",
            "x_dot^3*sign(x_dot) - x*abs(x_dot)",
            "sin(x_dot) + x*cos(2*x_dot + x)",
        ] {
            let m = model(f, 0.5);
            let avg = derive(&Fields::of(&m).unwrap()).unwrap();
            let printed = avg.printed();
            assert_eq!(printed.len(), 3, "{f}: {printed:?}");
            assert_eq!(avg.closed.len(), 3, "{f}");
            for (x, v, u) in [(0.3, -0.2, 1.5), (-1.1, 0.45, -0.4), (2.0, 0.9, 0.0)] {
                let env = |name: &str| match name {
                    "x" => Some(x),
                    "x_dot" => Some(v),
                    "u_hat" => Some(u),
                    _ => None,
                };
                for (i, (p, c)) in printed.iter().zip(&avg.closed).enumerate() {
                    let (pv, cv) = (p.eval(&env).unwrap(), c.eval(&env).unwrap());
                    assert!(
                        (pv - cv).abs() <= 1e-12 * cv.abs().max(1.0),
                        "{f} [{i}] at ({x}, {v}, {u}): printed {pv} ({p}) vs closed {cv} ({c})"
                    );
                }
            }
        }
    }

    #[test]
    fn abs_and_sign_match_the_closed_forms() {
        let a = 0.5;
        let (avg, mut abs_field) = exact("-abs(x_dot)", a);
        assert!(avg.is_closed());
        assert_eq!(avg.counts().1, 2, "{:?}", avg.terms);
        let (_, mut sign_field) = exact("-sign(x_dot)", a);
        for v in [-0.9f64, -0.5, -0.3, 0.0, 0.1, 0.49, 0.5, 0.8] {
            let want = if v.abs() <= a {
                2.0 / PI * (v * (v / a).asin() + (a * a - v * v).sqrt())
            } else {
                v.abs()
            };
            let got = -mean_accel(&mut abs_field, 0.0, v);
            assert!((got - want).abs() < 1e-15, "v = {v}: {got} vs {want}");
            let want = 2.0 / PI * (v / a).clamp(-1.0, 1.0).asin();
            let got = -mean_accel(&mut sign_field, 0.0, v);
            assert!((got - want).abs() < 1e-15, "sign, v = {v}: {got} vs {want}");
        }
    }

    /// Smooth powers of a dithered velocity by the moments of sin θ, ⟨s²⟩ = 1/2, ⟨s⁴⟩ = 3/8,
    /// ⟨s⁶⟩ = 5/16 (odd ones 0), against the binomial expansion by hand:
    /// ⟨(v + As)⁴⟩ = v⁴ + 3v²A² + (3/8)A⁴ and
    /// ⟨(v + As)⁶⟩ = v⁶ + (15/2)v⁴A² + (45/8)v²A⁴ + (5/16)A⁶. cargo-mutants: `2·i − 1` → `2/i − 1`
    /// in `moment` made ⟨s⁴⟩ = ⟨s⁶⟩ = 0 and no test looked (the shipped models have no power
    /// of a dithered state above the third).
    #[test]
    fn smooth_powers_by_the_moments_of_sin() {
        for a in [0.7, -1.3] {
            let (avg, mut field) = exact("x_dot^4 - 2*x_dot^6", a);
            assert!(avg.is_closed());
            for v in [-0.4f64, 0.0, 0.9] {
                let (a2, v2) = (a * a, v * v);
                let four = v2 * v2 + 3.0 * v2 * a2 + 0.375 * a2 * a2;
                let six = v2 * v2 * v2
                    + 7.5 * v2 * v2 * a2
                    + 5.625 * v2 * a2 * a2
                    + 0.3125 * a2 * a2 * a2;
                let want = four - 2.0 * six;
                let got = mean_accel(&mut field, 0.0, v);
                assert!(
                    (got - want).abs() <= 1e-14 * want.abs().max(1.0),
                    "a = {a}, v = {v}: {got} vs {want}"
                );
            }
        }
    }

    /// The tally of terms per method (what check 2 reports) counts every term once, by its
    /// method: on a smooth plant all go by moments; with a kink and a Bessel term beside them,
    /// each method's count is the number of its terms. cargo-mutants: `c.0 += 1` → `*= 1`
    /// reported no term by moments, and `c.3 += 1` → `*= 1` none by quadrature.
    #[test]
    fn the_terms_are_counted_by_method() {
        for f in [
            "x_dot^4 - 2*x_dot^6",
            "-abs(x_dot) + sin(x_dot) - x*x_dot^2",
        ] {
            let (avg, _) = exact(f, 0.5);
            let by = |k: usize| {
                avg.terms
                    .iter()
                    .filter(|t| {
                        k == match t.method {
                            Method::Moments => 0,
                            Method::Kink { .. } => 1,
                            Method::Bessel => 2,
                            Method::Quadrature { .. } => 3,
                        }
                    })
                    .count()
            };
            let c = avg.counts();
            assert_eq!(c, (by(0), by(1), by(2), by(3)), "{f}");
            assert!(c.0 > 0, "{f}: {c:?}");
        }
        let (smooth, _) = exact("x_dot^4 - 2*x_dot^6", 0.5);
        assert_eq!(smooth.counts(), (smooth.terms.len(), 0, 0, 0));
        let (mixed, _) = exact("-abs(x_dot) + sin(x_dot) - x*x_dot^2", 0.5);
        let (_, kinks, bessel, quadrature) = mixed.counts();
        assert!(
            kinks > 0 && bessel > 0 && quadrature == 0,
            "{:?}",
            mixed.counts()
        );
        // Three terms without a closed form (exp, and the two monomials of |u|·sign(u − 0.1)
        // with their two different kinks; see the next test), and x_dot² by moments.
        let (fallback, _) = exact("exp(x_dot) - abs(x_dot)*sign(x_dot - 0.1) + x_dot^2", 0.6);
        let (moments, kinks, bessel, quadrature) = fallback.counts();
        assert!(
            moments > 0 && kinks == 0 && bessel == 0 && quadrature == 3,
            "{:?}",
            fallback.terms
        );
    }

    /// Higher powers next to a kink (K_n for n up to 5) and a negative amplitude, against the
    /// midpoint rule: v⁵·sign and v⁴·|v| are C⁴ at the kink, so 20 000 points give ~1e-13.
    #[test]
    fn kink_moments_of_high_order_and_negative_amplitude() {
        for a in [0.7, -0.7] {
            let (_, mut field) = exact(
                "x_dot^5*sign(x_dot) + x_dot^4*abs(x_dot) - x_dot^3*abs(x_dot)",
                a,
            );
            for v in [-1.0f64, -0.3, 0.0, 0.2, 0.69] {
                let got = mean_accel(&mut field, 0.0, v);
                let want = midpoint(20_000, |s| {
                    let u = v + a * s;
                    u.powi(5) * u.signum() + u.powi(4) * u.abs() - u.powi(3) * u.abs()
                });
                assert!(
                    (got - want).abs() < 1e-12,
                    "a = {a}, v = {v}: {got} vs {want}"
                );
            }
        }
    }

    /// A kink whose slope in sin θ is a parameter of unknown sign: ⟨s^n·sign(α + β s)⟩ carries
    /// sign(β) for odd n, with β = p·A symbolic. Against the midpoint rule at p = ±2 (20 000
    /// points; u·|pu − 0.3| is C⁰ at its kink, so ~1e-8).
    #[test]
    fn a_kink_with_a_parameter_slope_carries_its_sign() {
        for p in [2.0, -2.0] {
            let src = format!(
                "[plant]\ncoordinates = [\"x\"]\nf = [\"x_dot*abs(p*x_dot - 0.3)\"]\n\
                 J = \"(x - 1)^2\"\n[parameters]\np = {p}\n[esc]\nc = [1]\na = [0.7]\nk = 1\n\
                 omega = 50\n[initial]\nq = [0]\n[simulation]\nt_end = 1\n"
            );
            let m = Model::parse(&src, "t.toml", "t").unwrap();
            let avg = derive(&Fields::of(&m).unwrap()).unwrap();
            assert!(avg.is_closed(), "{:?}", avg.terms);
            assert!(avg.counts().1 > 0, "{:?}", avg.terms);
            let mut field = ExactField::new(&m, &avg).unwrap();
            for v in [-0.9, -0.2, 0.0, 0.1, 0.5] {
                let got = mean_accel(&mut field, 0.0, v);
                let want = midpoint(20_000, |s| {
                    let u = v + 0.7 * s;
                    u * (p * u - 0.3).abs()
                });
                assert!(
                    (got - want).abs() < 1e-7,
                    "p = {p}, v = {v}: {got} vs {want}"
                );
            }
        }
    }

    /// A kink or sin/cos whose argument holds another function of the dithered velocity is not
    /// affine in sin θ: averaged by quadrature, with that reason, and still right (midpoint rule).
    /// The fallback's 64 nodes put a jump of 2 at most one node of weight 1/64 off at each of
    /// the sign's two crossings in θ (≤ 1/16); the cos is analytic (spectral, ~1e-15).
    #[test]
    fn arguments_not_affine_in_the_phase_go_to_quadrature() {
        let a = 0.6;
        for (f, why, g, tol) in [
            (
                "sign(x_dot + 0.5*sin(x_dot))",
                "a kink whose argument is not affine in sin θ",
                (|u: f64| (u + 0.5 * u.sin()).signum()) as fn(f64) -> f64,
                1.0 / 16.0,
            ),
            (
                "cos(x_dot + 0.5*sin(x_dot))",
                "sin/cos of an argument not affine in sin θ",
                |u: f64| (u + 0.5 * u.sin()).cos(),
                1e-13,
            ),
        ] {
            let (avg, mut field) = exact(f, a);
            let reasons = quadrature_reasons(&avg);
            assert_eq!(reasons, [why], "{f}: {:?}", avg.terms);
            for v in [-0.4, 0.05, 0.8] {
                let got = mean_accel(&mut field, 0.0, v);
                let want = midpoint(20_000, |s| g(v + a * s));
                assert!((got - want).abs() < tol, "{f}, v = {v}: {got} vs {want}");
            }
        }
    }

    /// ⟨s·sin(v + A s)⟩ = J₁(A)·cos v, the Bessel term for sin times sin θ, from u·sin u with
    /// u = v + A s (its other term, v·sin u, is J₀(A)·v·sin v); against the midpoint rule.
    #[test]
    fn sin_of_a_velocity_times_the_phase_by_bessel_functions() {
        let a = 1.3;
        let (avg, mut field) = exact("x_dot*sin(x_dot)", a);
        assert!(avg.is_closed());
        assert_eq!(avg.counts().2, 2, "{:?}", avg.terms);
        for v in [0.0, 0.4, -1.1, 3.0] {
            let got = mean_accel(&mut field, 0.0, v);
            let want = midpoint(256, |s| (v + a * s) * (v + a * s).sin());
            assert!((got - want).abs() < 1e-14, "v = {v}: {got} vs {want}");
        }
    }

    /// ⟨sin(v + A s)⟩ = J₀(A) sin v and ⟨s·cos(v + A s)⟩ = −J₁(A) sin v, against the midpoint rule
    /// (spectrally accurate for these analytic integrands).
    #[test]
    fn sin_and_cos_of_a_velocity_by_bessel_functions() {
        let a = 1.3;
        let (avg, mut field) = exact("sin(x_dot) + x*cos(2*x_dot + x)", a);
        assert!(avg.is_closed());
        assert_eq!(avg.counts().2, 2, "{:?}", avg.terms);
        for (x, v) in [(0.0, 0.4), (0.7, -1.1), (-2.0, 3.0)] {
            let got = mean_accel(&mut field, x, v);
            let want = midpoint(256, |s| {
                (v + a * s).sin() + x * (2.0 * (v + a * s) + x).cos()
            });
            assert!((got - want).abs() < 1e-14, "({x}, {v}): {got} vs {want}");
        }
        // The transformed field's û row carries s·(v + A s)·∇J: s¹ and s² moments only.
        let (_, mut field) = exact("-x", a);
        let mut dx = [0.0; 3];
        field.field(&[3.0, 0.2, 0.0], &mut dx);
        assert!(
            (dx[2] - (-0.5 * 2.0 * (3.0 - 1.0) * a)).abs() < 1e-14,
            "{dx:?}"
        );
    }

    /// Terms without a closed form are averaged by quadrature and labelled with a reason; a zero
    /// amplitude (0/0 in the closed form at v = 0) falls back to quadrature, not NaN.
    #[test]
    fn fallback_terms_are_labelled_and_averaged_numerically() {
        let a = 0.6;
        let (avg, mut field) = exact("exp(x_dot) - abs(x_dot)*sign(x_dot - 0.1) + x_dot^2", a);
        assert!(!avg.is_closed());
        let reasons = quadrature_reasons(&avg);
        // (v + A s)·sign(v + A s − 0.1)·sign(v + A s) expands into two monomials, plus exp.
        assert_eq!(reasons.len(), 3, "{:?}", avg.terms);
        assert!(
            reasons.iter().any(|r| r.contains("two different kinks")),
            "{reasons:?}"
        );
        assert!(reasons.iter().any(|r| r.contains("exp")), "{reasons:?}");
        let v = 0.25;
        let got = mean_accel(&mut field, 0.0, v);
        let want = midpoint(400_000, |s| {
            let u = v + a * s;
            u.exp() - u.abs() * (u - 0.1).signum() + u * u
        });
        // The two-kink term is averaged with 64 Chebyshev nodes: O(M⁻¹) at its jump.
        assert!((got - want).abs() < 5e-2, "{got} vs {want}");
        let (_, mut still) = exact("-abs(x_dot) - sign(x_dot)", 0.0);
        for v in [0.0, 0.3, -0.2] {
            let got = mean_accel(&mut still, 0.0, v);
            let want = -f64::abs(v) - if v == 0.0 { 0.0 } else { v.signum() };
            assert!(
                (got - want).abs() < 1e-15,
                "A = 0, v = {v}: {got} vs {want}"
            );
        }
    }

    /// The terms without a closed form go to the adaptive rule, split at their kinks and steep
    /// arguments, and come with an estimate that bounds the true error. By hand: with
    /// u = v + A sin φ, |u|·sign(u − 0.1) is u except on 0 < u < 0.1, where it is −u, so
    /// ⟨e^u − |u| sign(u − 0.1) + u²⟩ = e^v I₀(A) − v + (2/π)[v(φ₁ − φ₀) − A(cos φ₁ − cos φ₀)] +
    /// v² + A²/2, φ₀ = asin(−v/A), φ₁ = asin((0.1 − v)/A); and ⟨tanh(50 u)⟩ = 0 at v = 0,
    /// against the 40 000-point midpoint rule elsewhere (analytic, so spectrally accurate; summed
    /// with compensation).
    #[test]
    fn terms_without_a_closed_form_are_resolved_with_an_estimate() {
        let (a, v) = (0.6f64, 0.25f64);
        let (_, mut field) = exact("exp(x_dot) - abs(x_dot)*sign(x_dot - 0.1) + x_dot^2", a);
        let i0: f64 = (0..40)
            .map(|k| {
                let fact: f64 = (1..=k).map(f64::from).product();
                (a / 2.0).powi(2 * k) / (fact * fact)
            })
            .sum();
        let (p0, p1) = ((-v / a).asin(), ((0.1 - v) / a).asin());
        let want = v.exp() * i0 - v
            + 2.0 / PI * (v * (p1 - p0) - a * (p1.cos() - p0.cos()))
            + v * v
            + a * a / 2.0;
        let mut dx = [0.0; 3];
        let est = field.field_with_error(&[0.0, v, 0.0], &mut dx);
        let err = (dx[1] - want).abs();
        assert!(
            est.resolved && est.error >= err && est.error <= 1e-11,
            "{} vs {want} (error {err:e}), {est:?}",
            dx[1]
        );
        let (_, mut field) = exact("-0.3*tanh(50*x_dot) - x", 0.5);
        for (x, v) in [(0.0f64, 0.0f64), (0.4, 0.13), (-1.0, -0.45)] {
            // Neumaier-compensated, so the reference's own rounding stays near 1e-16.
            let (mut sum, mut c) = (0.0f64, 0.0f64);
            for j in 0..40_000 {
                let s = (TAU * (j as f64 + 0.5) / 40_000.0).sin();
                let t = -0.3 * (50.0 * (v + 0.5 * s)).tanh();
                let next = sum + t;
                c += if sum.abs() >= t.abs() {
                    (sum - next) + t
                } else {
                    (t - next) + sum
                };
                sum = next;
            }
            let want = (sum + c) / 40_000.0 - x;
            let est = field.field_with_error(&[x, v, 0.0], &mut dx);
            let err = (dx[1] - want).abs();
            assert!(
                est.resolved && est.error >= err && est.error <= 1e-11,
                "({x}, {v}): {} vs {want} (error {err:e}), {est:?}",
                dx[1]
            );
        }
    }

    /// sign² = 1 almost everywhere, and so is sign⁻²: ⟨sign(v + A sin θ)²·(v + A sin θ)⟩ = v and
    /// ⟨(v + A sin θ)/sign(v + A sin θ)²⟩ = v, neither a kink term (the sign is not averaged as
    /// ⟨|v + A sin θ|⟩).
    #[test]
    fn even_powers_of_sign_are_one_not_a_kink() {
        let a = 0.5;
        for f in ["sign(x_dot)^2*x_dot", "x_dot/sign(x_dot)^2"] {
            let (_, mut field) = exact(f, a);
            for v in [-0.9f64, -0.3, 0.1, 0.45, 0.8] {
                let got = mean_accel(&mut field, 0.0, v);
                assert!((got - v).abs() < 1e-12, "{f}, v = {v}: {got} vs {v}");
            }
        }
    }

    /// A term with no closed average (exp of the dithered velocity) goes to the quadrature
    /// fallback and is added to the closed part: ⟨−x − 0.1·e^(v + A sin θ)⟩ = −x − 0.1·e^v·I₀(A),
    /// I₀ by its power series; and the description says which route it took (the adaptive rule).
    #[test]
    fn the_quadrature_fallback_is_added_to_the_closed_part() {
        let a = 0.7;
        let i0: f64 = (0..30)
            .map(|k| {
                let fact: f64 = (1..=k).map(f64::from).product();
                (a / 2.0f64).powi(2 * k) / (fact * fact)
            })
            .sum();
        let (_, mut field) = exact("-x - 0.1*exp(x_dot)", a);
        for (x, v) in [(0.0, 0.0), (0.4, -0.3), (-1.2, 0.9)] {
            let got = mean_accel(&mut field, x, v);
            let want = -x - 0.1 * v.exp() * i0;
            assert!(
                (got - want).abs() < 1e-13,
                "x = {x}, v = {v}: {got} vs {want}"
            );
        }
        let d = field.describe();
        assert!(
            d.contains("closed form") && d.contains("Gauss–Kronrod") && d.contains("1e-12"),
            "{d}"
        );
        let (_, closed) = exact("-x - abs(x_dot)", a);
        let d = closed.describe();
        assert!(
            d.contains("closed form") && !d.contains("quadrature"),
            "{d}"
        );
    }

    /// A dither amplitude that is a parameter equal to 0: the closed form is 0/0 at v = 0 and
    /// that component falls back to quadrature of the pulled-back field, which at A = 0 is f
    /// itself: ⟨−|v| − sign(v)⟩ = −|v| − sign(v), 0 at v = 0.
    #[test]
    fn a_zero_parameter_amplitude_falls_back_where_the_closed_form_is_not_a_number() {
        let src = "[parameters]\nA0 = 0\n[plant]\ncoordinates = [\"x\"]\n\
                   f = [\"-abs(x_dot) - sign(x_dot) - x\"]\nJ = \"(x - 1)^2\"\n\
                   [esc]\nc = [1]\na = [\"A0\"]\nk = 1\nomega = 50\n[initial]\nq = [0]\n\
                   [simulation]\nt_end = 1\n";
        let m = Model::parse(src, "t.toml", "t").unwrap();
        let avg = derive(&Fields::of(&m).unwrap()).unwrap();
        let mut field = ExactField::new(&m, &avg).unwrap();
        let mut dx = [0.0; 3];
        field.closed.eval(&[0.5, 0.0, 0.0], &mut dx);
        assert!(
            dx[1].is_nan(),
            "the closed form at A = 0, v = 0 is {}",
            dx[1]
        );
        for (x, v) in [(0.5, 0.0), (0.0, 0.0), (-0.25, 0.3), (1.0, -0.2)] {
            let got = mean_accel(&mut field, x, v);
            let want = -f64::abs(v) - if v == 0.0 { 0.0 } else { v.signum() } - x;
            assert!(
                (got - want).abs() < 1e-15,
                "x = {x}, v = {v}: {got} vs {want}"
            );
        }
    }

    /// The exact average is an averaged system to integrate (`vocesc simulate --averaged
    /// exact`): on a smooth plant whose average has a cubic term, its trajectory and that of
    /// core's quadrature average (exact for this polynomial; an independent implementation)
    /// agree to the integrator's tolerance. cargo-mutants: `dim` → 0 made it a system of no
    /// state.
    #[test]
    fn the_exact_average_integrates_like_the_quadrature_average() {
        let f = "-x - x_dot - 0.2*x_dot^3";
        let (_, mut field) = exact(f, 0.3);
        assert_eq!(field.dim(), 3);
        let m = model(f, 0.3);
        let opts = vocesc_core::RunOptions::from_model(&m);
        let quad = vocesc_core::simulate(&m, &opts).unwrap();
        let ours = vocesc_core::simulate_with(&m, &opts, &mut field).unwrap();
        let (a, b) = (&quad.averaged.output, &ours.averaged.output);
        assert_eq!(a.len(), b.len());
        assert!(a.len() > 10);
        let worst =
            a.x.iter()
                .zip(&b.x)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
        assert!(
            worst <= 1e-8,
            "exact vs quadrature averaged trajectories: {worst}"
        );
    }
}
