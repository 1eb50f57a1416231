//! The canonical printed form of an expression, shared by the text, LaTeX and JSON reports.
//!
//! The one idea: an expression is brought to the polynomial normal form of [`crate::normal`] and
//! written back as a sum of products in a fixed order (numbers, `pi`, parameters and gains in
//! model order, state-free factors, factored sums, states, functions of the state; signs in front,
//! u·sign(u) as |u|, common factors pulled out), so the same field always prints the same way and
//! reads like the paper. The printed text re-parses to the normal form it came from
//! (`verify/tests/it/canon.rs`); where the normal form cannot be computed the expression is
//! printed as it is.

use std::collections::BTreeMap;

use vocesc_core::expr::{BinOp, Expr, Func};

use crate::normal::{Atom, Poly};
use crate::rational::Rational;

/// A canonical sum of terms (the empty sum is 0).
#[derive(Clone, Debug, PartialEq)]
pub struct Sum(pub Vec<Term>);

/// One signed product: `±coef·Π factor^exponent` (negative exponents are a denominator).
#[derive(Clone, Debug, PartialEq)]
pub struct Term {
    /// Whether the term is subtracted (or, first in a sum, carries a leading minus).
    pub negative: bool,
    /// The numeric coefficient, positive.
    pub coef: Rational,
    /// The factors in canonical order with their non-zero integer exponents.
    pub factors: Vec<(Factor, i64)>,
    /// How many of the leading factors depend on no state.
    pub constants: usize,
}

/// A factor of a [`Term`].
#[derive(Clone, Debug, PartialEq)]
pub enum Factor {
    /// A parameter, state or `pi`.
    Sym(String),
    /// A number with no exact decimal form.
    Float(f64),
    /// A built-in function of a canonical argument.
    Call(Func, Sum),
    /// A power with an exponent that is not an integer.
    Pow(Sum, Sum),
    /// A parenthesized sum (a common factor pulled out, or a denominator).
    Group(Sum),
}

/// Where a factor goes in a product: (class, index in model or state order).
type Rank = (u8, usize);

/// Terms of a normal form beyond which [`Printer::canonical`] prints the expression as derived.
pub const MAX_TERMS: usize = 400;
/// Tree nodes of an expression beyond which [`Printer::canonical`] prints it as derived.
pub const MAX_NODES: usize = 20_000;
/// Factoring steps (calls of the recursive build) after which [`Printer::canonical`] gives up
/// and the expression is printed as derived (the 8th bracket of atan(100·v) took minutes).
pub const MAX_WORK: usize = 20_000;

/// The ordering context: the model's parameters and the state names.
#[derive(Clone, Debug, Default)]
pub struct Printer {
    parameters: Vec<String>,
    states: Vec<String>,
    /// Steps of the current [`Printer::canonical`] (factoring can take exponentially many).
    work: std::cell::Cell<usize>,
}

#[derive(Clone, Debug)]
struct Raw {
    coef: Rational,
    mono: BTreeMap<Atom, i64>,
}

type Key = (bool, Vec<(u8, usize, i64, String)>);

/// Characters a partial factoring must save to be used.
const MIN_SAVING: usize = 8;

impl Printer {
    /// A printer ordering parameters as in `parameters` and states as in `states`.
    pub fn new(parameters: &[String], states: &[String]) -> Printer {
        Printer {
            parameters: parameters.to_vec(),
            states: states.to_vec(),
            work: std::cell::Cell::new(0),
        }
    }

    /// The printer for a model (its parameters, including verify's named gains, and its state).
    pub fn of(model: &vocesc_core::Model) -> Printer {
        let params: Vec<String> = model.parameters.iter().map(|p| p.name.clone()).collect();
        Printer::new(&params, &model.state_names())
    }

    /// The state names, in order.
    pub fn states(&self) -> &[String] {
        &self.states
    }

    /// `e` in canonical form (or `None` when its normal form cannot be computed, or is too large
    /// to order and factor in reasonable time: more than [`MAX_TERMS`] terms, as the high
    /// brackets of a steep friction term reach, where the form as derived is printed instead).
    pub fn canonical(&self, e: &Expr) -> Option<Sum> {
        if e.node_count() > MAX_NODES {
            return None;
        }
        self.work.set(0);
        let sum = Poly::from_expr(e)
            .ok()
            .filter(|p| p.len() <= MAX_TERMS)
            .map(|p| self.sum(&p))?;
        // Out of its budget the factoring stopped part way: print the form as derived.
        (self.work.get() <= MAX_WORK).then_some(sum)
    }

    /// `e` in canonical form as an expression (`e` itself when the normal form fails).
    pub fn expr(&self, e: &Expr) -> Expr {
        self.canonical(e).map_or_else(|| e.clone(), |s| s.to_expr())
    }

    /// `e` in canonical form as model-syntax text (re-parses with core's parser).
    pub fn text(&self, e: &Expr) -> String {
        self.expr(e).to_string()
    }

    fn sum(&self, p: &Poly) -> Sum {
        let raws: Vec<Raw> = p
            .terms()
            .map(|(m, c)| Raw {
                coef: c,
                mono: m.factors().map(|(a, e)| (a.clone(), e)).collect(),
            })
            .collect();
        Sum(self.build(&raws).into_iter().map(|(_, t)| t).collect())
    }

    fn is_state(&self, s: &str) -> Option<usize> {
        self.states.iter().position(|n| n == s)
    }

    fn rank(&self, f: &Factor) -> Rank {
        match f {
            Factor::Float(_) => (0, 0),
            Factor::Sym(s) if s == "pi" => (0, 1),
            Factor::Sym(s) => match (
                self.parameters.iter().position(|p| p == s),
                self.is_state(s),
            ) {
                (_, Some(i)) => (4, i),
                (Some(i), None) => (1, i),
                // Neither (the phase symbol of the pulled-back field, say): with the states.
                (None, None) => (4, self.states.len()),
            },
            _ => {
                let first = f
                    .to_expr()
                    .symbols()
                    .iter()
                    .filter_map(|s| self.is_state(s))
                    .min();
                match (first, f) {
                    (None, _) => (2, 0),
                    (Some(i), Factor::Group(_)) => (3, i),
                    (Some(i), _) => (5, i),
                }
            }
        }
    }

    fn term(&self, negative: bool, coef: Rational, mut factors: Vec<(Factor, i64)>) -> Term {
        factors.sort_by_cached_key(|(f, e)| (self.rank(f), f.to_expr().to_string(), *e));
        let constants = factors.iter().filter(|(f, _)| self.rank(f).0 < 3).count();
        Term {
            negative,
            coef,
            factors,
            constants,
        }
    }

    fn factor(&self, a: &Atom) -> (Factor, i64) {
        match a {
            Atom::Sym(s) => (Factor::Sym(s.clone()), 1),
            Atom::Float(bits) => (Factor::Float(f64::from_bits(*bits)), 1),
            Atom::Call(f, p) => (Factor::Call(*f, self.sum(p)), 1),
            Atom::Recip(p) => (Factor::Group(self.sum(p)), -1),
            Atom::Pow(b, e) => (Factor::Pow(self.sum(b), self.sum(e)), 1),
        }
    }

    /// One monomial as a term, with u·sign(u) written |u|.
    fn single(&self, r: &Raw) -> Term {
        let mut mono = r.mono.clone();
        let mut factors = Vec::new();
        let signs: Vec<(Atom, String)> = mono
            .iter()
            .filter_map(|(a, &e)| match a {
                Atom::Call(Func::Sign, p) if e == 1 => single_symbol(p).map(|s| (a.clone(), s)),
                _ => None,
            })
            .collect();
        for (sign, u) in signs {
            let key = Atom::Sym(u.clone());
            if let Some(n) = mono.get(&key).copied().filter(|&n| n >= 1) {
                mono.remove(&sign);
                if n == 1 {
                    mono.remove(&key);
                } else {
                    mono.insert(key, n - 1);
                }
                let arg = Sum(vec![self.term(
                    false,
                    Rational::ONE,
                    vec![(Factor::Sym(u), 1)],
                )]);
                factors.push((Factor::Call(Func::Abs, arg), 1));
            }
        }
        for (a, &e) in &mono {
            let (f, s) = self.factor(a);
            factors.push((f, s * e));
        }
        self.term(r.coef.numer() < 0, abs(r.coef), factors)
    }

    fn key_of(&self, t: &Term) -> Key {
        let mut state = Vec::new();
        let mut rest = Vec::new();
        for (f, e) in &t.factors {
            let (class, i) = self.rank(f);
            let item = (class, i, *e, f.to_expr().to_string());
            if class >= 3 {
                state.push(item);
            } else {
                rest.push(item);
            }
        }
        let constant = state.is_empty();
        state.extend(rest);
        (constant, state)
    }

    /// The terms of a sum of monomials, factored and in canonical order, with their sort keys.
    fn build(&self, raws: &[Raw]) -> Vec<(Key, Term)> {
        self.work.set(self.work.get() + 1);
        let out_of_budget = self.work.get() > MAX_WORK;
        let mut out: Vec<(Key, Term)> = if raws.len() <= 1 || out_of_budget {
            raws.iter()
                .map(|r| {
                    let t = self.single(r);
                    (self.key_of(&t), t)
                })
                .collect()
        } else if let Some(t) = self.square(raws) {
            vec![t]
        } else if let Some(t) = self.grouped(raws) {
            vec![t]
        } else {
            self.partly_grouped(raws)
        };
        out.sort_by(|a, b| a.0.cmp(&b.0));
        // `1 - s^2`, `x_desired - x` rather than `-s^2 + 1`, `-x + x_desired`.
        if out.len() == 2 && out[0].1.negative && !out[1].1.negative {
            out.swap(0, 1);
        }
        out
    }

    /// `±(u ± v)^2` when the three terms are `±(u^2 ± 2uv + v^2)` (J = (q − q_d)^2 expanded).
    fn square(&self, raws: &[Raw]) -> Option<(Key, Term)> {
        if raws.len() != 3 {
            return None;
        }
        if let Some(t) = self.positive_square(raws) {
            return Some(t);
        }
        let negated: Vec<Raw> = raws
            .iter()
            .map(|r| {
                Some(Raw {
                    coef: r.coef.checked_neg()?,
                    mono: r.mono.clone(),
                })
            })
            .collect::<Option<_>>()?;
        let (key, mut t) = self.positive_square(&negated)?;
        t.negative = true;
        Some((key, t))
    }

    fn positive_square(&self, raws: &[Raw]) -> Option<(Key, Term)> {
        for (i, j, m) in [(0, 1, 2), (0, 2, 1), (1, 2, 0)] {
            let (Some(u), Some(v)) = (sqrt_raw(&raws[i]), sqrt_raw(&raws[j])) else {
                continue;
            };
            let mut uv = u.mono.clone();
            for (a, e) in &v.mono {
                let slot = uv.entry(a.clone()).or_insert(0);
                *slot += e;
                if *slot == 0 {
                    uv.remove(a);
                }
            }
            let two_uv = u.coef.checked_mul(v.coef)?.checked_mul(Rational::int(2))?;
            let mid = &raws[m];
            if mid.mono != uv || abs(mid.coef) != two_uv {
                continue;
            }
            let v = Raw {
                coef: if mid.coef.numer() < 0 {
                    v.coef.checked_neg()?
                } else {
                    v.coef
                },
                mono: v.mono,
            };
            // Not `build`: its `1 - x` turn would fight the orientation chosen here.
            let mut terms: Vec<(Key, Term)> = [u, v]
                .iter()
                .map(|r| {
                    let t = self.single(r);
                    (self.key_of(&t), t)
                })
                .collect();
            terms.sort_by(|a, b| a.0.cmp(&b.0));
            let mut terms: Vec<Term> = terms.into_iter().map(|(_, t)| t).collect();
            if terms.first().is_some_and(|t| t.negative) {
                for t in &mut terms {
                    t.negative = !t.negative;
                }
            }
            let t = self.term(false, Rational::ONE, vec![(Factor::Group(Sum(terms)), 2)]);
            let key = raws
                .iter()
                .map(|r| self.key_of(&self.single(r)))
                .min()
                .unwrap_or_default();
            return Some((key, t));
        }
        None
    }

    /// All of `raws` as one product with their common factor pulled out (`None` when they have
    /// none).
    fn grouped(&self, raws: &[Raw]) -> Option<(Key, Term)> {
        let (content, common) = common_factor(raws)?;
        let inner: Vec<Raw> = raws
            .iter()
            .map(|r| {
                let mut mono = r.mono.clone();
                for (a, e) in &common {
                    let slot = mono.entry(a.clone()).or_insert(0);
                    *slot -= e;
                    if *slot == 0 {
                        mono.remove(a);
                    }
                }
                Raw {
                    coef: r.coef.checked_div(content).unwrap_or(r.coef),
                    mono,
                }
            })
            .collect();
        let mut terms: Vec<Term> = self.build(&inner).into_iter().map(|(_, t)| t).collect();
        let flip = terms.first().is_some_and(|t| t.negative);
        if flip {
            for t in &mut terms {
                t.negative = !t.negative;
            }
        }
        let mut factors = self
            .single(&Raw {
                coef: content,
                mono: common,
            })
            .factors;
        let (mut coef, mut negative) = (content, flip);
        if terms.len() == 1 {
            // A product inside (a square): its factors join the outer ones.
            let t = terms.pop().expect("one term");
            coef = coef.checked_mul(t.coef)?;
            negative ^= t.negative;
            factors.extend(t.factors);
        } else {
            factors.push((Factor::Group(Sum(terms)), 1));
        }
        let outer = self.term(negative, coef, factors);
        let key = raws
            .iter()
            .map(|r| self.key_of(&self.single(r)))
            .min()
            .unwrap_or_default();
        Some((key, outer))
    }

    /// Pull a factor out of the group of terms that share it, greedily, while the text gets
    /// shorter.
    fn partly_grouped(&self, raws: &[Raw]) -> Vec<(Key, Term)> {
        let plain = || {
            raws.iter()
                .map(|r| {
                    let t = self.single(r);
                    (self.key_of(&t), t)
                })
                .collect()
        };
        // Bounded work: the greedy search is quadratic in the terms and recursive.
        if raws.len() > 24 {
            return plain();
        }
        let mut candidates: Vec<(Atom, bool)> = Vec::new();
        for r in raws {
            for (a, e) in &r.mono {
                let c = (a.clone(), *e > 0);
                if !candidates.contains(&c) {
                    candidates.push(c);
                }
            }
        }
        let mut best: Option<(usize, Vec<usize>, (Key, Term))> = None;
        for (atom, positive) in candidates {
            let members: Vec<usize> = (0..raws.len())
                .filter(|&i| {
                    raws[i]
                        .mono
                        .get(&atom)
                        .is_some_and(|e| (*e > 0) == positive)
                })
                .collect();
            if members.len() < 2 || members.len() == raws.len() {
                continue;
            }
            let group: Vec<Raw> = members.iter().map(|&i| raws[i].clone()).collect();
            let Some(grouped) = self.grouped(&group) else {
                continue;
            };
            let before = text_len(&group.iter().map(|r| self.single(r)).collect::<Vec<_>>());
            let after = text_len(std::slice::from_ref(&grouped.1));
            // A clear gain only: flat sums read better than nested ones of the same length.
            let saving = before.saturating_sub(after);
            let better = match &best {
                None => true,
                Some((s, ..)) => saving > *s,
            };
            if saving >= MIN_SAVING && better {
                best = Some((saving, members, grouped));
            }
        }
        match best {
            None => plain(),
            Some((_, members, grouped)) => {
                let rest: Vec<Raw> = (0..raws.len())
                    .filter(|i| !members.contains(i))
                    .map(|i| raws[i].clone())
                    .collect();
                let mut out = self.build(&rest);
                out.push(grouped);
                out
            }
        }
    }
}

/// The square root of a positive term whose coefficient is a rational square and whose
/// exponents are all even.
fn sqrt_raw(r: &Raw) -> Option<Raw> {
    let root = |n: i128| {
        let s = (n as f64).sqrt().round() as i128;
        (s * s == n).then_some(s)
    };
    if r.coef.numer() <= 0 || r.mono.values().any(|e| e % 2 != 0) {
        return None;
    }
    Some(Raw {
        coef: Rational::new(root(r.coef.numer())?, root(r.coef.denom())?)?,
        mono: r.mono.iter().map(|(a, e)| (a.clone(), e / 2)).collect(),
    })
}

fn abs(r: Rational) -> Rational {
    if r.numer() < 0 {
        r.checked_neg().unwrap_or(r)
    } else {
        r
    }
}

/// `u` when `p` is exactly the symbol `u`.
fn single_symbol(p: &Poly) -> Option<String> {
    let mut terms = p.terms();
    let (m, c) = terms.next()?;
    if terms.next().is_some() || c != Rational::ONE {
        return None;
    }
    let mut f = m.factors();
    match (f.next(), f.next()) {
        (Some((Atom::Sym(s), 1)), None) => Some(s.clone()),
        _ => None,
    }
}

fn gcd(mut a: i128, mut b: i128) -> i128 {
    a = a.abs();
    b = b.abs();
    while b != 0 {
        (a, b) = (b, a % b);
    }
    a
}

/// The positive rational content and the monomial common to every term (an atom that appears
/// in all with exponents of one sign, at the exponent closest to zero); `None` when both are
/// trivial.
fn common_factor(raws: &[Raw]) -> Option<(Rational, BTreeMap<Atom, i64>)> {
    let mut g = 0i128;
    let mut l = 1i128;
    for r in raws {
        g = gcd(g, r.coef.numer());
        l = l.checked_mul(r.coef.denom() / gcd(l, r.coef.denom()))?;
    }
    let content = Rational::new(g, l)?;
    let mut common = BTreeMap::new();
    if let Some(first) = raws.first() {
        for (a, &e) in &first.mono {
            let mut x = e;
            let shared = raws[1..].iter().all(|r| match r.mono.get(a) {
                Some(&f) if (f > 0) == (e > 0) => {
                    if f.abs() < x.abs() {
                        x = f;
                    }
                    true
                }
                _ => false,
            });
            if shared {
                common.insert(a.clone(), x);
            }
        }
    }
    // A bare 1/n is left on the terms: `x/2 - y/2 + z` keeps the terms' own form, and the
    // shared parameters of some of them can still come out.
    let bare_fraction = common.is_empty() && content.numer() == 1;
    (content != Rational::ONE && !bare_fraction || !common.is_empty()).then_some((content, common))
}

fn text_len(terms: &[Term]) -> usize {
    Sum(terms.to_vec()).to_expr().to_string().len()
}

fn product(factors: Vec<Expr>) -> Option<Expr> {
    factors
        .into_iter()
        .reduce(|a, b| Expr::Bin(BinOp::Mul, Box::new(a), Box::new(b)))
}

fn power(base: Expr, e: i64) -> Expr {
    if e == 1 {
        base
    } else {
        Expr::Bin(BinOp::Pow, Box::new(base), Box::new(Expr::Num(e as f64)))
    }
}

impl Factor {
    /// The factor as an expression.
    pub fn to_expr(&self) -> Expr {
        match self {
            Factor::Sym(s) => Expr::Sym(s.clone()),
            Factor::Float(v) => Expr::Num(*v),
            Factor::Call(f, a) => Expr::Call(*f, Box::new(a.to_expr())),
            Factor::Pow(b, e) => {
                Expr::Bin(BinOp::Pow, Box::new(b.to_expr()), Box::new(e.to_expr()))
            }
            Factor::Group(s) => s.to_expr(),
        }
    }

    /// Whether the factor depends on none of `states`.
    pub fn is_constant(&self, states: &[String]) -> bool {
        let syms = self.to_expr().symbols();
        !states.iter().any(|s| syms.contains(s))
    }
}

impl Term {
    /// The term without its sign as an expression: (constant numerator / constant
    /// denominator)·state factors / state denominators, so `alpha/m*x`, `a1*k/I_F*(z - z_d)`;
    /// with `negative`, the minus goes on the first factor (`-a1*k*x`, `-2*x`).
    pub fn magnitude_expr(&self, negative: bool) -> Expr {
        let mut num = Vec::new();
        let mut den = Vec::new();
        if self.coef.numer() != 1 || self.factors.iter().all(|(_, e)| *e < 0) {
            num.push(Expr::Num(self.coef.numer() as f64));
        }
        if self.coef.denom() != 1 {
            den.push(Expr::Num(self.coef.denom() as f64));
        }
        let (mut snum, mut sden) = (Vec::new(), Vec::new());
        for (k, (f, e)) in self.factors.iter().enumerate() {
            let x = power(f.to_expr(), e.abs());
            match (k < self.constants, *e > 0) {
                (true, true) => num.push(x),
                (true, false) => den.push(x),
                (false, true) => snum.push(x),
                (false, false) => sden.push(x),
            }
        }
        if num.is_empty() && !den.is_empty() {
            if snum.is_empty() {
                num.push(Expr::Num(1.0));
            } else {
                // `(a + b)/I_F`, `x/2` rather than `1/I_F*(a + b)`, `1/2*x`.
                sden.splice(0..0, den.drain(..));
            }
        }
        let mut parts: Vec<Expr> = Vec::new();
        if let Some(top) = product(num) {
            parts.push(match product(den) {
                None => top,
                Some(d) => Expr::Bin(BinOp::Div, Box::new(top), Box::new(d)),
            });
        }
        parts.extend(snum);
        if parts.is_empty() {
            parts.push(Expr::Num(1.0));
        }
        if negative {
            let first = parts.remove(0);
            parts.insert(0, negate_first(first));
        }
        let top = product(parts).unwrap_or(Expr::Num(1.0));
        match product(sden) {
            None => top,
            Some(d) => Expr::Bin(BinOp::Div, Box::new(top), Box::new(d)),
        }
    }
}

/// `-e` with the minus on the leftmost factor of a product or quotient.
fn negate_first(e: Expr) -> Expr {
    match e {
        Expr::Num(v) => Expr::Num(-v),
        Expr::Bin(op @ (BinOp::Mul | BinOp::Div), a, b) => {
            Expr::Bin(op, Box::new(negate_first(*a)), b)
        }
        other => Expr::Neg(Box::new(other)),
    }
}

impl Sum {
    /// The sum as an expression in the model syntax (`a - b + c`, the first sign in front).
    pub fn to_expr(&self) -> Expr {
        let mut it = self.0.iter();
        let Some(first) = it.next() else {
            return Expr::Num(0.0);
        };
        let mut acc = first.magnitude_expr(first.negative);
        for t in it {
            let op = if t.negative { BinOp::Sub } else { BinOp::Add };
            acc = Expr::Bin(op, Box::new(acc), Box::new(t.magnitude_expr(false)));
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vocesc_core::expr::parse;

    fn printer() -> Printer {
        let p = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        Printer::new(
            &p(&[
                "alpha",
                "beta",
                "m",
                "x_desired",
                "I_F",
                "k_d1",
                "k_d2",
                "c1",
                "a1",
                "a2",
                "k",
            ]),
            &p(&["x", "phi", "x_dot", "phi_dot", "u_hat"]),
        )
    }

    fn canon(src: &str) -> String {
        let e = parse(src).unwrap().expr;
        let out = printer().text(&e);
        // Always the same expression.
        let back = parse(&out).unwrap().expr;
        assert_eq!(
            Poly::from_expr(&back).unwrap(),
            Poly::from_expr(&e).unwrap(),
            "{src} -> {out}"
        );
        out
    }

    #[test]
    fn numbers_then_parameters_in_model_order_then_the_state() {
        // The paper's 2k(x_d − x)·ẋ: the sum inside turned so that its first term is positive.
        assert_eq!(
            canon("x_dot*(k*(2*(x_desired - x)))"),
            "2*k*(x_desired - x)*x_dot"
        );
        assert_eq!(canon("-a1*((x_desired - x)*k)"), "a1*k*(x - x_desired)");
        assert_eq!(canon("k*(x - x_desired)^2"), "k*(x - x_desired)^2");
        assert_eq!(canon("(2*x + 3*x_desired)^2"), "(2*x + 3*x_desired)^2");
        assert_eq!(canon("-beta*(x_desired - x)^2"), "-beta*(x - x_desired)^2");
        assert_eq!(canon("u_hat*k*a1*3"), "3*a1*k*u_hat");
        assert_eq!(canon("x_dot*pi*beta*2"), "2*pi*beta*x_dot");
    }

    #[test]
    fn terms_in_state_order_with_constants_last() {
        assert_eq!(
            canon("c1*u_hat - (alpha/m*x + beta*(x_dot/m))"),
            "-alpha/m*x - beta/m*x_dot + c1*u_hat"
        );
        assert_eq!(canon("x_desired + x^2 + x"), "x + x^2 + x_desired");
    }

    #[test]
    fn signs_go_in_front_and_like_terms_collect() {
        assert_eq!(canon("-(-x)"), "x");
        assert_eq!(canon("x*(-beta)"), "-beta*x");
        assert_eq!(canon("x + x - 3*x"), "-x");
        assert_eq!(canon("x*x*beta*x"), "beta*x^3");
        assert_eq!(canon("x - x"), "0");
        assert_eq!(canon("-x - x_dot"), "-x - x_dot");
    }

    #[test]
    fn u_sign_u_is_abs_and_common_factors_come_out() {
        assert_eq!(canon("phi_dot*sign(phi_dot)*k_d2"), "k_d2*abs(phi_dot)");
        assert_eq!(
            canon("2*(-(abs(phi_dot)*k_d2))*phi_dot"),
            "-2*k_d2*phi_dot*abs(phi_dot)"
        );
        assert_eq!(
            canon("(x - x_desired)*(a1*(k*4/I_F))"),
            "4*a1*k/I_F*(x - x_desired)"
        );
        // A factor shared by some terms comes out only when that is shorter.
        assert_eq!(
            canon("a1*a2*k_d1*x/(m*I_F^2) + a2^2*k_d2*x_dot/(m*I_F^2) + u_hat"),
            "a2/(m*I_F^2)*(k_d1*a1*x + k_d2*a2*x_dot) + u_hat"
        );
        assert_eq!(
            canon("alpha*x/m + beta*x_dot/m + u_hat"),
            "alpha/m*x + beta/m*x_dot + u_hat"
        );
        assert_eq!(canon("x/2 + x_dot/2 + u_hat"), "x/2 + x_dot/2 + u_hat");
        assert_eq!(canon("x/I_F + x_dot/I_F"), "(x + x_dot)/I_F");
    }

    #[test]
    fn the_order_does_not_depend_on_how_the_input_was_written() {
        let a = canon("(sign(phi_dot)*(k_d1*a1) + k_d2*a2)*(-0.5*a2/(I_F*I_F))");
        let b = canon("-a2*k_d2*a2/(2*I_F^2) - a1*a2*k_d1*sign(phi_dot)/(2*I_F^2)");
        assert_eq!(a, b);
    }
}
