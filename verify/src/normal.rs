//! A canonical polynomial normal form, used to decide "identically zero".
//!
//! An expression is expanded into a sum of monomials with exact rational coefficients over
//! *atoms*: symbols, `f(P)` for each built-in function `f` of a normalized argument `P`, the
//! reciprocal `1/P` of a non-monomial `P`, and `P^E` for exponents that are not integers. Atoms
//! are compared structurally after normalization, so the form is canonical for the polynomial
//! identities it encodes (commutativity, associativity, distributivity, integer powers, monomial
//! division, `|u| = u·sign(u)`, and parity: `sin(−u) = −sin(u)`, `cos(−u) = cos(u)`, …).
//!
//! **Soundness.** Treating atoms as independent indeterminates only ever *misses* identities
//! (`sin²u + cos²u − 1` is not recognized), never invents one; the only domain change is that a
//! monomial cancels against its reciprocal (`x·x⁻¹ = 1`), so "zero" means "zero wherever the
//! expression is defined". Nothing about `sign` is assumed beyond `sign(c·u) = sign(c)·sign(u)`
//! (no `sign(u)² = 1`). A number is read as the decimal it prints as (`0.3` is 3/10); numbers with
//! no decimal form that fits `i128` are opaque atoms. Coefficients are exact; on overflow or when
//! an expansion would exceed [`MAX_TERMS`], the answer is [`Undecided`] and callers must treat the
//! expression as possibly non-zero.

use std::collections::BTreeMap;
use std::fmt;

use vocesc_core::expr::{BinOp, Expr, Func};

use crate::rational::Rational;

/// Largest number of terms any intermediate polynomial may have.
pub const MAX_TERMS: usize = 20_000;

/// Largest integer power that is expanded.
pub const MAX_EXPANDED_POWER: i128 = 64;

/// Why the normal form could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Undecided {
    /// A rational coefficient overflowed `i128`.
    Overflow,
    /// An expansion would exceed [`MAX_TERMS`] terms.
    TooLarge,
    /// A division by an expression that is identically zero.
    DivisionByZero,
}

impl fmt::Display for Undecided {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Undecided::Overflow => "a coefficient overflowed 128-bit integers",
            Undecided::TooLarge => "the expansion exceeded the term limit",
            Undecided::DivisionByZero => "division by an identically zero expression",
        })
    }
}

/// An indeterminate of the normal form.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Atom {
    /// A named symbol (parameter, state variable, `pi`).
    Sym(String),
    /// A number without an exact decimal form that fits, by its bit pattern.
    Float(u64),
    /// A built-in function of a normalized argument.
    Call(Func, Poly),
    /// `1/P` for a `P` that is not a monomial (normalized to leading coefficient 1).
    Recip(Poly),
    /// `P^E` for an exponent `E` that is not an integer constant.
    Pow(Poly, Poly),
}

/// A product of atoms with non-zero integer exponents.
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Mono(BTreeMap<Atom, i64>);

/// A sum of monomials with non-zero exact coefficients; the empty sum is zero.
#[derive(Clone, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Poly(BTreeMap<Mono, Rational>);

type R<T> = Result<T, Undecided>;

fn checked(r: Option<Rational>) -> R<Rational> {
    r.ok_or(Undecided::Overflow)
}

impl Mono {
    fn mul(&self, o: &Mono) -> R<Mono> {
        let mut out = self.0.clone();
        for (a, e) in &o.0 {
            let slot = out.entry(a.clone()).or_insert(0);
            *slot = slot.checked_add(*e).ok_or(Undecided::Overflow)?;
            if *slot == 0 {
                out.remove(a);
            }
        }
        let mut m = Mono(out);
        m.reduce_sign_squares();
        Ok(m)
    }

    /// sign(a)²·a^k = a^k for k ≥ 1 (both sides vanish at a = 0), so an even power of sign(a)
    /// next to a positive power of the atom a drops by two. Only this exact identity is used;
    /// sign(a)² alone stays (it is 0, not 1, at a = 0).
    fn reduce_sign_squares(&mut self) {
        let reducible: Vec<(Atom, i64)> = self
            .0
            .iter()
            .filter_map(|(atom, &e)| match atom {
                Atom::Call(Func::Sign, p) if e >= 2 => {
                    let (m, c) = p.as_monomial()?;
                    let mut it = m.0.iter();
                    let (inner, &k) = it.next()?;
                    let single = it.next().is_none() && k == 1 && c == Rational::ONE;
                    (single && self.0.get(inner).is_some_and(|&x| x >= 1))
                        .then(|| (atom.clone(), e % 2))
                }
                _ => None,
            })
            .collect();
        for (atom, e) in reducible {
            if e == 0 {
                self.0.remove(&atom);
            } else {
                self.0.insert(atom, e);
            }
        }
    }

    fn inverse(&self) -> Mono {
        Mono(self.0.iter().map(|(a, e)| (a.clone(), -e)).collect())
    }
}

impl Mono {
    /// The atoms and their (non-zero) exponents, in canonical order.
    pub fn factors(&self) -> impl Iterator<Item = (&Atom, i64)> {
        self.0.iter().map(|(a, e)| (a, *e))
    }
}

impl Atom {
    /// The atom as an expression (arguments in factored form).
    pub fn to_expr(&self) -> Expr {
        atom_factored(self)
    }
}

/// A rational number as an expression (`p/q`, or an integer).
pub fn rational_to_expr(c: Rational) -> Expr {
    rational_expr(c)
}

impl Poly {
    /// The monomials and their coefficients, in canonical order.
    pub fn terms(&self) -> impl Iterator<Item = (&Mono, Rational)> {
        self.0.iter().map(|(m, c)| (m, *c))
    }

    /// The zero polynomial.
    pub fn zero() -> Poly {
        Poly::default()
    }

    /// A constant.
    pub fn constant(c: Rational) -> Poly {
        let mut p = Poly::zero();
        if !c.is_zero() {
            p.0.insert(Mono::default(), c);
        }
        p
    }

    fn atom(a: Atom) -> Poly {
        let mut m = BTreeMap::new();
        m.insert(a, 1);
        let mut p = Poly::zero();
        p.0.insert(Mono(m), Rational::ONE);
        p
    }

    /// Whether this is the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.0.is_empty()
    }

    /// Number of terms.
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether there are no terms (zero).
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// The value, if this is a constant.
    pub fn as_constant(&self) -> Option<Rational> {
        match self.0.len() {
            0 => Some(Rational::ZERO),
            1 => self
                .0
                .iter()
                .next()
                .and_then(|(m, c)| m.0.is_empty().then_some(*c)),
            _ => None,
        }
    }

    fn as_monomial(&self) -> Option<(&Mono, Rational)> {
        if self.0.len() == 1 {
            self.0.iter().next().map(|(m, c)| (m, *c))
        } else {
            None
        }
    }

    fn add_term(&mut self, m: Mono, c: Rational) -> R<()> {
        if c.is_zero() {
            return Ok(());
        }
        match self.0.get_mut(&m) {
            Some(slot) => {
                *slot = checked(slot.checked_add(c))?;
                if slot.is_zero() {
                    self.0.remove(&m);
                }
            }
            None => {
                self.0.insert(m, c);
            }
        }
        if self.0.len() > MAX_TERMS {
            return Err(Undecided::TooLarge);
        }
        Ok(())
    }

    fn add(&self, o: &Poly) -> R<Poly> {
        let mut out = self.clone();
        for (m, c) in &o.0 {
            out.add_term(m.clone(), *c)?;
        }
        Ok(out)
    }

    fn scale(&self, k: Rational) -> R<Poly> {
        let mut out = Poly::zero();
        if k.is_zero() {
            return Ok(out);
        }
        for (m, c) in &self.0 {
            out.0.insert(m.clone(), checked(c.checked_mul(k))?);
        }
        Ok(out)
    }

    fn neg(&self) -> R<Poly> {
        self.scale(Rational::int(-1))
    }

    fn mul(&self, o: &Poly) -> R<Poly> {
        if self.0.len().saturating_mul(o.0.len()) > MAX_TERMS * 4 {
            return Err(Undecided::TooLarge);
        }
        let mut out = Poly::zero();
        for (ma, ca) in &self.0 {
            for (mb, cb) in &o.0 {
                out.add_term(ma.mul(mb)?, checked(ca.checked_mul(*cb))?)?;
            }
        }
        Ok(out)
    }

    fn pow_nonneg(&self, n: i128) -> R<Poly> {
        let mut out = Poly::constant(Rational::ONE);
        for _ in 0..n {
            out = out.mul(self)?;
        }
        Ok(out)
    }

    /// `(c, P/c)` with `c` the coefficient of the first term, so `P/c` has leading coefficient 1
    /// (the zero polynomial gives `(1, 0)`).
    fn primitive(&self) -> R<(Rational, Poly)> {
        match self.0.values().next() {
            Some(&c) => Ok((c, self.scale(checked(c.recip())?)?)),
            None => Ok((Rational::ONE, Poly::zero())),
        }
    }

    fn leading_negative(&self) -> bool {
        self.0.values().next().is_some_and(|c| c.numer() < 0)
    }

    /// `1/self`.
    fn recip(&self) -> R<Poly> {
        if self.is_zero() {
            return Err(Undecided::DivisionByZero);
        }
        if let Some((m, c)) = self.as_monomial() {
            let mut out = Poly::zero();
            out.0.insert(m.inverse(), checked(c.recip())?);
            return Ok(out);
        }
        let (c, p) = self.primitive()?;
        Poly::atom(Atom::Recip(p)).scale(checked(c.recip())?)
    }

    /// The normal form of `e`. Recursion depth is the depth of `e`.
    pub fn from_expr(e: &Expr) -> R<Poly> {
        match e {
            Expr::Num(v) => Ok(match Rational::from_f64_decimal(*v) {
                Some(r) => Poly::constant(r),
                None => Poly::atom(Atom::Float(v.to_bits())),
            }),
            Expr::Sym(s) => Ok(Poly::atom(Atom::Sym(s.clone()))),
            Expr::Neg(a) => Poly::from_expr(a)?.neg(),
            Expr::Bin(op, a, b) => {
                let pa = Poly::from_expr(a)?;
                let pb = Poly::from_expr(b)?;
                match op {
                    BinOp::Add => pa.add(&pb),
                    BinOp::Sub => pa.add(&pb.neg()?),
                    BinOp::Mul => pa.mul(&pb),
                    BinOp::Div => pa.mul(&pb.recip()?),
                    BinOp::Pow => power(&pa, &pb),
                }
            }
            Expr::Call(f, a) => call(*f, Poly::from_expr(a)?),
        }
    }

    /// The normal form written back as an expression (a sum of products), for inspection.
    pub fn to_expr(&self) -> Expr {
        let mut terms = self.0.iter().map(|(m, c)| {
            let mut factors: Vec<Expr> = Vec::new();
            if c.denom() != 1 || c.numer() != 1 || m.0.is_empty() {
                factors.push(rational_expr(*c));
            }
            for (a, e) in &m.0 {
                let base = atom_expr(a);
                factors.push(if *e == 1 {
                    base
                } else {
                    Expr::Bin(BinOp::Pow, Box::new(base), Box::new(Expr::Num(*e as f64)))
                });
            }
            let mut it = factors.into_iter();
            let first = it.next().unwrap_or(Expr::Num(1.0));
            it.fold(first, |acc, f| {
                Expr::Bin(BinOp::Mul, Box::new(acc), Box::new(f))
            })
        });
        let first = terms.next().unwrap_or(Expr::Num(0.0));
        terms.fold(first, |acc, t| {
            Expr::Bin(BinOp::Add, Box::new(acc), Box::new(t))
        })
    }
}

fn gcd_i(mut a: i128, mut b: i128) -> i128 {
    a = a.abs();
    b = b.abs();
    while b != 0 {
        let t = a % b;
        a = b;
        b = t;
    }
    a
}

fn product(factors: Vec<Expr>) -> Expr {
    let mut it = factors.into_iter();
    let first = it.next().unwrap_or(Expr::Num(1.0));
    it.fold(first, |acc, f| {
        Expr::Bin(BinOp::Mul, Box::new(acc), Box::new(f))
    })
}

fn power_expr(base: Expr, e: i64) -> Expr {
    if e == 1 {
        base
    } else {
        Expr::Bin(BinOp::Pow, Box::new(base), Box::new(Expr::Num(e as f64)))
    }
}

/// `|c|·m` with negative exponents (and the denominator of `c`) as a division.
fn term_expr(m: &Mono, c: Rational) -> Expr {
    let mut num = Vec::new();
    let mut den = Vec::new();
    if c.numer().abs() != 1 {
        num.push(Expr::Num(c.numer().abs() as f64));
    }
    if c.denom() != 1 {
        den.push(Expr::Num(c.denom() as f64));
    }
    for (a, e) in &m.0 {
        let base = atom_factored(a);
        if *e > 0 {
            num.push(power_expr(base, *e));
        } else {
            den.push(power_expr(base, -*e));
        }
    }
    let top = product(num);
    if den.is_empty() {
        top
    } else {
        Expr::Bin(BinOp::Div, Box::new(top), Box::new(product(den)))
    }
}

fn atom_factored(a: &Atom) -> Expr {
    match a {
        Atom::Sym(s) => Expr::Sym(s.clone()),
        Atom::Float(bits) => Expr::Num(f64::from_bits(*bits)),
        Atom::Call(f, p) => Expr::Call(*f, Box::new(p.to_factored_expr())),
        Atom::Recip(p) => Expr::Bin(
            BinOp::Div,
            Box::new(Expr::Num(1.0)),
            Box::new(p.to_factored_expr()),
        ),
        Atom::Pow(b, e) => Expr::Bin(
            BinOp::Pow,
            Box::new(b.to_factored_expr()),
            Box::new(e.to_factored_expr()),
        ),
    }
}

impl Poly {
    /// A readable expression of the normal form: the common rational content and common
    /// monomial factor pulled out, negative powers written as divisions.
    pub fn to_factored_expr(&self) -> Expr {
        if self.is_zero() {
            return Expr::Num(0.0);
        }
        // Content: gcd of numerators over lcm of denominators, negative when most terms are.
        let mut g = 0i128;
        let mut l = 1i128;
        let mut negatives = 0usize;
        for c in self.0.values() {
            g = gcd_i(g, c.numer());
            l = match l.checked_mul(c.denom() / gcd_i(l, c.denom())) {
                Some(v) => v,
                None => return self.to_expr(),
            };
            negatives += usize::from(c.numer() < 0);
        }
        if 2 * negatives > self.0.len() {
            g = -g;
        }
        let content = Rational::new(g, l).unwrap_or(Rational::ONE);
        // Common monomial: the atoms present in every term, at their smallest exponent.
        let mut common: BTreeMap<Atom, i64> = BTreeMap::new();
        if let Some(first) = self.0.keys().next() {
            for (a, e) in &first.0 {
                let min = self
                    .0
                    .keys()
                    .map(|m| m.0.get(a).copied())
                    .try_fold(*e, |acc, x| x.map(|x| acc.min(x)));
                if let Some(min) = min {
                    common.insert(a.clone(), min);
                }
            }
            common.retain(|_, e| *e != 0);
        }
        let common = Mono(common);
        let inv = common.inverse();
        let mut rest: Vec<(Mono, Rational)> = Vec::new();
        for (m, c) in &self.0 {
            let (Ok(m2), Some(c2)) = (m.mul(&inv), c.checked_div(content)) else {
                return self.to_expr();
            };
            rest.push((m2, c2));
        }
        // Positive terms first.
        rest.sort_by_key(|(_, c)| c.numer() < 0);
        let mut sum: Option<Expr> = None;
        for (m, c) in &rest {
            let t = term_expr(m, *c);
            sum = Some(match sum {
                None if c.numer() < 0 => Expr::Neg(Box::new(t)),
                None => t,
                Some(acc) if c.numer() < 0 => Expr::Bin(BinOp::Sub, Box::new(acc), Box::new(t)),
                Some(acc) => Expr::Bin(BinOp::Add, Box::new(acc), Box::new(t)),
            });
        }
        let sum = sum.unwrap_or(Expr::Num(0.0));
        let outer = term_expr(&common, content);
        let one = |e: &Expr| matches!(e, Expr::Num(v) if *v == 1.0);
        let body = if one(&outer) {
            sum
        } else if one(&sum) {
            outer
        } else {
            // Put the sum into the numerator: c·num·(sum)/den.
            match outer {
                Expr::Bin(BinOp::Div, top, den) => {
                    let top = if one(&top) {
                        sum
                    } else {
                        Expr::Bin(BinOp::Mul, top, Box::new(sum))
                    };
                    Expr::Bin(BinOp::Div, Box::new(top), den)
                }
                o => Expr::Bin(BinOp::Mul, Box::new(o), Box::new(sum)),
            }
        };
        if content.numer() < 0 {
            Expr::Neg(Box::new(body))
        } else {
            body
        }
    }
}

fn rational_expr(c: Rational) -> Expr {
    if c.denom() == 1 {
        Expr::Num(c.numer() as f64)
    } else {
        Expr::Bin(
            BinOp::Div,
            Box::new(Expr::Num(c.numer() as f64)),
            Box::new(Expr::Num(c.denom() as f64)),
        )
    }
}

fn atom_expr(a: &Atom) -> Expr {
    match a {
        Atom::Sym(s) => Expr::Sym(s.clone()),
        Atom::Float(bits) => Expr::Num(f64::from_bits(*bits)),
        Atom::Call(f, p) => Expr::Call(*f, Box::new(p.to_expr())),
        Atom::Recip(p) => Expr::Bin(BinOp::Div, Box::new(Expr::Num(1.0)), Box::new(p.to_expr())),
        Atom::Pow(b, e) => Expr::Bin(BinOp::Pow, Box::new(b.to_expr()), Box::new(e.to_expr())),
    }
}

fn power(base: &Poly, exp: &Poly) -> R<Poly> {
    if let Some(n) = exp.as_constant().and_then(Rational::as_integer) {
        if n.abs() <= MAX_EXPANDED_POWER {
            if n >= 0 {
                return base.pow_nonneg(n);
            }
            return base.recip()?.pow_nonneg(-n);
        }
    }
    if let Some(c) = base.as_constant() {
        if c == Rational::ONE {
            return Ok(Poly::constant(Rational::ONE));
        }
    }
    Ok(Poly::atom(Atom::Pow(base.clone(), exp.clone())))
}

/// Parity of a function: odd functions satisfy f(−u) = −f(u), even ones f(−u) = f(u).
enum Parity {
    Odd,
    Even,
    Neither,
}

fn parity(f: Func) -> Parity {
    match f {
        Func::Sin
        | Func::Tan
        | Func::Sign
        | Func::Tanh
        | Func::Sinh
        | Func::Atan
        | Func::Asin
        | Func::Sat
        | Func::BesselJ1 => Parity::Odd,
        Func::Cos | Func::Cosh | Func::Abs | Func::BesselJ0 => Parity::Even,
        Func::Exp | Func::Ln | Func::Sqrt => Parity::Neither,
    }
}

fn call(f: Func, arg: Poly) -> R<Poly> {
    match f {
        // |u| = u·sign(u) holds everywhere, including u = 0.
        Func::Abs => arg.mul(&call(Func::Sign, arg.clone())?),
        // sign(c·P) = sign(c)·sign(P) for a constant c ≠ 0.
        Func::Sign => {
            if let Some(c) = arg.as_constant() {
                return Ok(Poly::constant(Rational::int(c.numer().signum())));
            }
            let (c, p) = arg.primitive()?;
            Poly::atom(Atom::Call(Func::Sign, p)).scale(Rational::int(c.numer().signum()))
        }
        _ => match parity(f) {
            Parity::Odd if arg.leading_negative() => Poly::atom(Atom::Call(f, arg.neg()?)).neg(),
            Parity::Even if arg.leading_negative() => Ok(Poly::atom(Atom::Call(f, arg.neg()?))),
            _ => Ok(Poly::atom(Atom::Call(f, arg))),
        },
    }
}

/// Whether `e` is identically zero (wherever defined), by its normal form.
pub fn is_zero(e: &Expr) -> Result<bool, Undecided> {
    Ok(Poly::from_expr(e)?.is_zero())
}

/// Whether `a` and `b` have the same normal form.
pub fn same(a: &Expr, b: &Expr) -> Result<bool, Undecided> {
    Ok(Poly::from_expr(a)? == Poly::from_expr(b)?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use vocesc_core::expr::parse;

    fn zero(src: &str) -> bool {
        is_zero(&parse(src).unwrap().expr).unwrap()
    }

    #[test]
    fn recognises_polynomial_identities() {
        assert!(zero("(x + y)^2 - x^2 - 2*x*y - y^2"));
        assert!(zero("(a/m)*x - a*x/m"));
        assert!(zero("x^-2*x^3 - x"));
        assert!(zero("0.3*0.3 - 0.09"));
        assert!(zero("abs(x)*abs(x) - x^2"));
        assert!(zero("abs(x) - x*sign(x)"));
        assert!(zero("sin(-x) + sin(x)"));
        assert!(zero("cos(2*y - 2*x) - cos(2*(x - y))"));
        assert!(zero("sign(-3*x) + sign(x)"));
        assert!(zero("1/(x + y) - 2/(2*y + 2*x)"));
        assert!(zero("x/4 - 0.25*x"));
        assert!(zero("sign(x)^3*x^2 - sign(x)*x^2"));
    }

    #[test]
    fn makes_no_unsound_identification() {
        assert!(!zero("sign(x)^2 - 1"));
        assert!(!zero("sqrt(x^2) - x"));
        assert!(!zero("x^0.5*x^0.5 - x"));
        // Numbers are the decimals as written: 0.1 + 0.2 is 3/10 here (not f64 arithmetic).
        assert!(zero("0.1 + 0.2 - 0.3"));
        assert!(!zero("sign(x)^2*y - y"));
        assert!(!zero("abs(x) - x"));
        assert!(!zero("sin(x) - cos(x)"));
        // A true identity the form does not encode: conservative, reported non-zero.
        assert!(!zero("sin(x)^2 + cos(x)^2 - 1"));
    }

    #[test]
    fn undecided_is_reported() {
        let e = parse("x/(y - y)").unwrap().expr;
        assert_eq!(is_zero(&e), Err(Undecided::DivisionByZero));
        let e = parse("(x + y + z + w + v)^60").unwrap().expr;
        assert_eq!(is_zero(&e), Err(Undecided::TooLarge));
    }

    #[test]
    fn factored_form_pulls_out_common_factors() {
        let f = |src: &str| {
            Poly::from_expr(&parse(src).unwrap().expr)
                .unwrap()
                .to_factored_expr()
                .to_string()
        };
        assert_eq!(f("-6*a*z/I + 6*a*w/I"), "6*a*(w - z)/I");
        assert_eq!(f("2*x + 4*x^2"), "2*x*(1 + 2*x)");
        assert_eq!(f("-x/2 - y/2"), "-((x + y)/2)");
    }

    #[test]
    fn normal_form_evaluates_like_the_expression() {
        let srcs = [
            "(x - 1)^2*sin(-y) + abs(y)*x/(x + 2)",
            "-(alpha/m)*x - (beta/m)*x^3 + cos(-x)",
            "2^x*y^-2 - sign(2*y - x)",
        ];
        let env = |s: &str| match s {
            "x" => Some(0.7),
            "y" => Some(-1.3),
            "alpha" => Some(20.0),
            "beta" => Some(2.0),
            "m" => Some(1.5),
            _ => None,
        };
        for src in srcs {
            let e = parse(src).unwrap().expr;
            let p = Poly::from_expr(&e).unwrap();
            for n in [p.to_expr(), p.to_factored_expr()] {
                let (a, b) = (e.eval(&env).unwrap(), n.eval(&env).unwrap());
                assert!(
                    (a - b).abs() <= 1e-12 * a.abs().max(1.0),
                    "{src}: {a} vs {b} ({n})"
                );
            }
        }
    }
}
