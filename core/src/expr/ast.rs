//! Expression tree, the built-in functions, and tree-walking evaluation.

use std::collections::BTreeSet;

/// A half-open range of byte offsets `start..end` into the expression source.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    /// Offset of the first byte.
    pub start: usize,
    /// Offset one past the last byte.
    pub end: usize,
}

impl Span {
    /// Span covering `start..end`.
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    /// `a + b`
    Add,
    /// `a - b`
    Sub,
    /// `a * b`
    Mul,
    /// `a / b`
    Div,
    /// `a ^ b` (right-associative)
    Pow,
}

impl BinOp {
    /// Apply the operator to two numbers, exactly as every evaluator in this
    /// module does (so folding, `Expr::eval` and the tape agree bit for bit).
    #[inline]
    pub fn apply(self, a: f64, b: f64) -> f64 {
        match self {
            BinOp::Add => a + b,
            BinOp::Sub => a - b,
            BinOp::Mul => a * b,
            BinOp::Div => a / b,
            BinOp::Pow => pow(a, b),
        }
    }

    /// The operator's source symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::Pow => "^",
        }
    }
}

/// Largest integer exponent evaluated by repeated multiplication (`powi`);
/// beyond it the accumulated rounding of `powi` would exceed `powf`'s.
pub const POWI_MAX: i32 = 64;

/// `a ^ b` as used everywhere in this module: small integer exponents go
/// through `powi` (fast, and what the tape uses), everything else `powf`.
#[inline]
pub(crate) fn pow(a: f64, b: f64) -> f64 {
    match small_int(b) {
        Some(n) => a.powi(n),
        None => a.powf(b),
    }
}

/// `Some(n)` when `b` is an integer with `|n| <= POWI_MAX`.
#[inline]
pub(crate) fn small_int(b: f64) -> Option<i32> {
    if b.abs() <= f64::from(POWI_MAX) {
        // In range, so the cast is exact for integers; a fraction is truncated
        // and then fails the equality test.
        let n = b as i32;
        if f64::from(n) == b {
            return Some(n);
        }
    }
    None
}

/// The one-argument built-in functions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Func {
    /// Sine.
    Sin,
    /// Cosine.
    Cos,
    /// Tangent.
    Tan,
    /// Exponential.
    Exp,
    /// Natural logarithm.
    Ln,
    /// Square root.
    Sqrt,
    /// Absolute value.
    Abs,
    /// Sign as in MATLAB: -1, 0 or 1 (0 for both zeros), NaN for NaN.
    Sign,
    /// Hyperbolic tangent.
    Tanh,
    /// Hyperbolic cosine.
    Cosh,
    /// Hyperbolic sine.
    Sinh,
    /// Arctangent.
    Atan,
    /// Arcsine (NaN outside [−1, 1]).
    Asin,
    /// Saturation: the argument clamped to [−1, 1] (`sat(x) = max(−1, min(1, x))`); NaN stays NaN.
    Sat,
    /// Bessel function of the first kind of order 0, J₀ (⟨cos(A sin θ)⟩_θ = J₀(A)).
    BesselJ0,
    /// Bessel function of the first kind of order 1, J₁ (⟨sin θ·sin(A sin θ)⟩_θ = J₁(A)).
    BesselJ1,
}

impl Func {
    /// Every function, in a fixed order.
    pub const ALL: [Func; 16] = [
        Func::Sin,
        Func::Cos,
        Func::Tan,
        Func::Exp,
        Func::Ln,
        Func::Sqrt,
        Func::Abs,
        Func::Sign,
        Func::Tanh,
        Func::Cosh,
        Func::Sinh,
        Func::Atan,
        Func::Asin,
        Func::Sat,
        Func::BesselJ0,
        Func::BesselJ1,
    ];

    /// The name used in source text.
    pub fn name(self) -> &'static str {
        match self {
            Func::Sin => "sin",
            Func::Cos => "cos",
            Func::Tan => "tan",
            Func::Exp => "exp",
            Func::Ln => "ln",
            Func::Sqrt => "sqrt",
            Func::Abs => "abs",
            Func::Sign => "sign",
            Func::Tanh => "tanh",
            Func::Cosh => "cosh",
            Func::Sinh => "sinh",
            Func::Atan => "atan",
            Func::Asin => "asin",
            Func::Sat => "sat",
            Func::BesselJ0 => "besselj0",
            Func::BesselJ1 => "besselj1",
        }
    }

    /// Look a function up by its source name (case-sensitive).
    pub fn from_name(s: &str) -> Option<Func> {
        Func::ALL.iter().copied().find(|f| f.name() == s)
    }

    /// Evaluate the function at `x`.
    #[inline]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Func::Sin => x.sin(),
            Func::Cos => x.cos(),
            Func::Tan => x.tan(),
            Func::Exp => x.exp(),
            Func::Ln => x.ln(),
            Func::Sqrt => x.sqrt(),
            Func::Abs => x.abs(),
            Func::Sign => sign(x),
            Func::Tanh => x.tanh(),
            Func::Cosh => x.cosh(),
            Func::Sinh => x.sinh(),
            Func::Atan => x.atan(),
            Func::Asin => x.asin(),
            Func::Sat => sat(x),
            Func::BesselJ0 => libm::j0(x),
            Func::BesselJ1 => libm::j1(x),
        }
    }
}

/// MATLAB-style sign; `f64::signum` would give 1 for +0.
#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else if x == 0.0 {
        0.0
    } else {
        x // NaN propagates
    }
}

/// `x` clamped to [−1, 1]; NaN propagates.
#[inline]
fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// An expression tree.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    /// A numeric constant.
    Num(f64),
    /// A named symbol: parameter, variable or `pi`.
    Sym(String),
    /// Unary minus.
    Neg(Box<Expr>),
    /// Binary operation.
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// Call of a built-in function.
    Call(Func, Box<Expr>),
}

impl Expr {
    /// A number.
    pub fn num(v: f64) -> Expr {
        Expr::Num(v)
    }

    /// A symbol.
    pub fn sym(s: &str) -> Expr {
        Expr::Sym(s.to_string())
    }

    /// Height of the tree: 1 for a leaf.
    pub fn depth(&self) -> usize {
        match self {
            Expr::Num(_) | Expr::Sym(_) => 1,
            Expr::Neg(a) | Expr::Call(_, a) => 1 + a.depth(),
            Expr::Bin(_, a, b) => 1 + a.depth().max(b.depth()),
        }
    }

    /// Number of nodes in the tree.
    pub fn node_count(&self) -> usize {
        match self {
            Expr::Num(_) | Expr::Sym(_) => 1,
            Expr::Neg(a) | Expr::Call(_, a) => 1 + a.node_count(),
            Expr::Bin(_, a, b) => 1 + a.node_count() + b.node_count(),
        }
    }

    /// Names of all symbols in the tree (function names are not symbols).
    pub fn symbols(&self) -> BTreeSet<String> {
        let mut out = BTreeSet::new();
        self.collect_symbols(&mut out);
        out
    }

    fn collect_symbols(&self, out: &mut BTreeSet<String>) {
        match self {
            Expr::Num(_) => {}
            Expr::Sym(s) => {
                // Avoid allocating for names already seen.
                if !out.contains(s.as_str()) {
                    out.insert(s.clone());
                }
            }
            Expr::Neg(a) | Expr::Call(_, a) => a.collect_symbols(out),
            Expr::Bin(_, a, b) => {
                a.collect_symbols(out);
                b.collect_symbols(out);
            }
        }
    }

    /// Whether the symbol `name` occurs in the tree.
    pub fn depends_on(&self, name: &str) -> bool {
        match self {
            Expr::Num(_) => false,
            Expr::Sym(s) => s == name,
            Expr::Neg(a) | Expr::Call(_, a) => a.depends_on(name),
            Expr::Bin(_, a, b) => a.depends_on(name) || b.depends_on(name),
        }
    }

    /// Tree-walking evaluation; `env` returns values of symbols; `pi` is π
    /// unless env gives it a value; unknown symbol -> `Err(name)`.
    ///
    /// `a ^ b` uses `powi` when `b` is an integer of magnitude at most
    /// [`POWI_MAX`] and `powf` otherwise, matching [`crate::expr::Tape`].
    pub fn eval(&self, env: &dyn Fn(&str) -> Option<f64>) -> Result<f64, String> {
        Ok(match self {
            Expr::Num(v) => *v,
            Expr::Sym(s) => match env(s) {
                Some(v) => v,
                None if s == "pi" => std::f64::consts::PI,
                None => return Err(s.clone()),
            },
            Expr::Neg(a) => -a.eval(env)?,
            Expr::Bin(op, a, b) => op.apply(a.eval(env)?, b.eval(env)?),
            Expr::Call(f, a) => f.apply(a.eval(env)?),
        })
    }

    /// Replace symbols for which `f` returns `Some`.
    pub fn substitute(&self, f: &dyn Fn(&str) -> Option<Expr>) -> Expr {
        match self {
            Expr::Num(v) => Expr::Num(*v),
            Expr::Sym(s) => f(s).unwrap_or_else(|| Expr::Sym(s.clone())),
            Expr::Neg(a) => Expr::Neg(Box::new(a.substitute(f))),
            Expr::Bin(op, a, b) => {
                Expr::Bin(*op, Box::new(a.substitute(f)), Box::new(b.substitute(f)))
            }
            Expr::Call(func, a) => Expr::Call(*func, Box::new(a.substitute(f))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env(s: &str) -> Option<f64> {
        match s {
            "x" => Some(2.0),
            "y" => Some(-3.0),
            _ => None,
        }
    }

    #[test]
    fn func_names_round_trip() {
        for f in Func::ALL {
            assert_eq!(Func::from_name(f.name()), Some(f));
        }
        assert_eq!(Func::from_name("sinn"), None);
        assert_eq!(Func::from_name("SIN"), None);
    }

    #[test]
    fn sign_matches_matlab() {
        assert_eq!(Func::Sign.apply(0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(Func::Sign.apply(-0.0).to_bits(), 0.0f64.to_bits());
        assert_eq!(Func::Sign.apply(3.5), 1.0);
        assert_eq!(Func::Sign.apply(-1e-300), -1.0);
        assert!(Func::Sign.apply(f64::NAN).is_nan());
        assert_eq!(Func::Sign.apply(f64::NEG_INFINITY), -1.0);
    }

    #[test]
    fn func_apply_values() {
        let x = 0.7f64;
        let expect = [
            x.sin(),
            x.cos(),
            x.tan(),
            x.exp(),
            x.ln(),
            x.sqrt(),
            x.abs(),
            1.0,
            x.tanh(),
            x.cosh(),
            x.sinh(),
            x.atan(),
            x.asin(),
            x,
            libm::j0(x),
            libm::j1(x),
        ];
        for (f, e) in Func::ALL.iter().zip(expect) {
            assert_eq!(f.apply(x), e, "{}", f.name());
        }
    }

    /// J₀ and J₁ against tabulated values (Abramowitz & Stegun, Table 9.1) and sat at its corners.
    #[test]
    fn bessel_and_sat_values() {
        assert!((Func::BesselJ0.apply(1.0) - 0.765_197_686_557_966_6).abs() < 1e-15);
        assert!((Func::BesselJ1.apply(1.0) - 0.440_050_585_744_933_5).abs() < 1e-15);
        assert!((Func::BesselJ0.apply(2.404_825_557_695_773)).abs() < 1e-15);
        assert_eq!(Func::BesselJ0.apply(-3.0), Func::BesselJ0.apply(3.0));
        assert_eq!(Func::BesselJ1.apply(-3.0), -Func::BesselJ1.apply(3.0));
        assert_eq!(Func::Sat.apply(2.5), 1.0);
        assert_eq!(Func::Sat.apply(-7.0), -1.0);
        assert_eq!(Func::Sat.apply(0.25), 0.25);
        assert!(Func::Sat.apply(f64::NAN).is_nan());
    }

    #[test]
    fn small_int_detects_integers() {
        assert_eq!(small_int(2.0), Some(2));
        assert_eq!(small_int(-64.0), Some(-64));
        assert_eq!(small_int(65.0), None);
        assert_eq!(small_int(0.5), None);
        assert_eq!(small_int(f64::NAN), None);
        assert_eq!(small_int(f64::INFINITY), None);
        assert_eq!(pow(3.0, 2.0), 9.0);
        assert_eq!(pow(4.0, 0.5), 2.0);
    }

    #[test]
    fn tree_queries() {
        let e = Expr::Bin(
            BinOp::Add,
            Box::new(Expr::Neg(Box::new(Expr::sym("x")))),
            Box::new(Expr::Call(Func::Sin, Box::new(Expr::sym("y")))),
        );
        assert_eq!(e.depth(), 3);
        assert_eq!(e.node_count(), 5);
        let syms: Vec<String> = e.symbols().into_iter().collect();
        assert_eq!(syms, vec!["x".to_string(), "y".to_string()]);
        assert!(e.depends_on("y"));
        assert!(!e.depends_on("z"));
        assert!(!e.depends_on("sin"));
        assert_eq!(e.eval(&env), Ok(-2.0 + (-3.0f64).sin()));
    }

    #[test]
    fn eval_pi_and_unknown() {
        assert_eq!(Expr::sym("pi").eval(&env), Ok(std::f64::consts::PI));
        assert_eq!(Expr::sym("pi").eval(&|_| Some(3.0)), Ok(3.0));
        let e = Expr::Bin(
            BinOp::Mul,
            Box::new(Expr::sym("x")),
            Box::new(Expr::sym("q")),
        );
        assert_eq!(e.eval(&env), Err("q".to_string()));
    }

    #[test]
    fn substitute_replaces_only_matching() {
        let e = Expr::Bin(
            BinOp::Mul,
            Box::new(Expr::sym("x")),
            Box::new(Expr::sym("y")),
        );
        let s = e.substitute(&|n| (n == "x").then(|| Expr::num(5.0)));
        assert_eq!(
            s,
            Expr::Bin(
                BinOp::Mul,
                Box::new(Expr::num(5.0)),
                Box::new(Expr::sym("y"))
            )
        );
    }
}
