//! Light algebraic simplification through smart constructors.
//!
//! The constructors fold numbers and the 0/1 identities as nodes are built,
//! so the derivative code (which uses them directly) produces small trees
//! without a separate pass. They are public (re-exported from [`crate::expr`])
//! so that other crates building expressions (verify's Lie brackets) get the
//! same trees as core's derivatives.

use crate::expr::ast::{BinOp, Expr, Func};

fn num_of(e: &Expr) -> Option<f64> {
    match e {
        Expr::Num(v) => Some(*v),
        _ => None,
    }
}

fn is_num(e: &Expr, v: f64) -> bool {
    num_of(e) == Some(v)
}

/// Keep a folded constant only if it is finite, so simplification never
/// turns readable source into `(1/0)`-style literals.
fn folded(v: f64) -> Option<Expr> {
    v.is_finite().then_some(Expr::Num(v))
}

/// `-a`, folding numbers and double negation: `-(3)` is the number `-3`, `--x` is `x`.
pub fn neg(a: Expr) -> Expr {
    match a {
        Expr::Num(v) => Expr::Num(-v),
        Expr::Neg(inner) => *inner,
        other => Expr::Neg(Box::new(other)),
    }
}

/// `f(a)`, folding a numeric argument when the result is finite (`sin(0)` is `0`,
/// `ln(0)` stays as written).
pub fn call(f: Func, a: Expr) -> Expr {
    if let Some(v) = num_of(&a).and_then(|v| folded(f.apply(v))) {
        return v;
    }
    Expr::Call(f, Box::new(a))
}

/// `a op b` with numeric folding (when the result is finite) and the 0/1 identities
/// x+0, 0+x, x−0, 0−x → −x, x·0, 0·x → 0, x·1, 1·x, x/1, x^1, x^0 → 1; otherwise the node as given.
/// Sound for finite values (see [`Expr::simplify`]).
pub fn bin(op: BinOp, a: Expr, b: Expr) -> Expr {
    if let (Some(x), Some(y)) = (num_of(&a), num_of(&b)) {
        if let Some(v) = folded(op.apply(x, y)) {
            return v;
        }
    }
    match op {
        BinOp::Add if is_num(&b, 0.0) => a,
        BinOp::Add if is_num(&a, 0.0) => b,
        BinOp::Sub if is_num(&b, 0.0) => a,
        BinOp::Sub if is_num(&a, 0.0) => neg(b),
        BinOp::Mul if is_num(&a, 0.0) || is_num(&b, 0.0) => Expr::Num(0.0),
        BinOp::Mul if is_num(&b, 1.0) => a,
        BinOp::Mul if is_num(&a, 1.0) => b,
        BinOp::Div if is_num(&b, 1.0) => a,
        BinOp::Pow if is_num(&b, 1.0) => a,
        BinOp::Pow if is_num(&b, 0.0) => Expr::Num(1.0),
        _ => Expr::Bin(op, Box::new(a), Box::new(b)),
    }
}

/// `a + b`, through [`bin`] (numbers folded, 0/1 identities applied).
pub fn add(a: Expr, b: Expr) -> Expr {
    bin(BinOp::Add, a, b)
}

/// `a - b`, through [`bin`] (numbers folded, 0/1 identities applied).
pub fn sub(a: Expr, b: Expr) -> Expr {
    bin(BinOp::Sub, a, b)
}

/// `a * b`, through [`bin`] (numbers folded, 0/1 identities applied).
pub fn mul(a: Expr, b: Expr) -> Expr {
    bin(BinOp::Mul, a, b)
}

/// `a / b`, through [`bin`] (numbers folded, 0/1 identities applied).
pub fn div(a: Expr, b: Expr) -> Expr {
    bin(BinOp::Div, a, b)
}

/// `a ^ b`, through [`bin`] (numbers folded, 0/1 identities applied).
pub fn pow(a: Expr, b: Expr) -> Expr {
    bin(BinOp::Pow, a, b)
}

impl Expr {
    /// Constant-fold pure-number subtrees and apply x+0, 0+x, x*1, 1*x,
    /// x*0 -> 0, 0*x -> 0, x^1, x^0 -> 1, --x -> x, x-0, 0-x -> -x, x/1.
    ///
    /// Sound for finite values (`x*0 -> 0` is wrong for infinite or NaN `x`,
    /// and `x+0 -> x` may change the sign of a zero). Folds whose result is
    /// not finite (`1/0`) are left unevaluated.
    pub fn simplify(&self) -> Expr {
        match self {
            Expr::Num(v) => Expr::Num(*v),
            Expr::Sym(s) => Expr::Sym(s.clone()),
            Expr::Neg(a) => neg(a.simplify()),
            Expr::Bin(op, a, b) => bin(*op, a.simplify(), b.simplify()),
            Expr::Call(f, a) => call(*f, a.simplify()),
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::expr::parse::parse;

    fn simp(src: &str) -> String {
        parse(src).unwrap().expr.simplify().to_string()
    }

    #[test]
    fn identities() {
        let cases = [
            ("x + 0", "x"),
            ("0 + x", "x"),
            ("x*1", "x"),
            ("1*x", "x"),
            ("x*0", "0"),
            ("0*sin(x)", "0"),
            ("x^1", "x"),
            ("x^0", "1"),
            ("--x", "x"),
            ("---x", "-x"),
            ("x - 0", "x"),
            ("0 - x", "-x"),
            ("0 - -x", "x"),
            ("x/1", "x"),
            ("(2 + 3)*x", "5*x"),
            ("x*(4 - 6)", "x*(-2)"),
            ("(1 - 3)^x", "(-2)^x"),
            ("x^(1 - 3)", "x^-2"),
            ("sin(0) + y", "y"),
            ("-(2*3)", "-6"),
            ("2^3^2", "512"),
            ("(x*1 + 0)*(y^0)", "x"),
            ("x/0", "x/0"),
            ("1/0", "1/0"),
            ("ln(0)", "ln(0)"),
            ("pi*2", "pi*2"),
        ];
        for (src, want) in cases {
            assert_eq!(simp(src), want, "{src}");
        }
    }

    #[test]
    fn simplify_preserves_values() {
        for src in [
            "-(alpha/m)*x - (beta/m)*x_dot",
            "(g/L)*sin(theta) - beta/(m*L)*theta_dot^3",
            "(1 + 0*x)*x^(3 - 2) + 0 - (0 - y)",
        ] {
            let e = parse(src).unwrap().expr;
            let env = |s: &str| Some(s.len() as f64 * 0.37 + 0.1);
            let a = e.eval(&env).unwrap();
            let b = e.simplify().eval(&env).unwrap();
            assert!(
                (a - b).abs() <= 1e-14 * a.abs().max(1.0),
                "{src}: {a} vs {b}"
            );
        }
    }
}
