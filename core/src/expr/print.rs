//! Printing expressions back in source syntax with minimal parentheses.
//!
//! The output re-parses to a tree that evaluates bit-identically: every
//! parenthesis the tree structure needs is kept (floating-point `+` and `*`
//! are not associative, so `a + (b + c)` keeps its parentheses), and numbers
//! use the shortest representation that round-trips.

use std::fmt;

use crate::expr::ast::{BinOp, Expr};

/// Printing precedence levels, loosest first.
const SUM: u8 = 1;
const PRODUCT: u8 = 2;
/// Unary minus and negative number literals.
const PREFIX: u8 = 3;
const POWER: u8 = 4;
const ATOM: u8 = 5;

fn precedence(e: &Expr) -> u8 {
    match e {
        Expr::Num(v) if v.is_finite() && v.is_sign_negative() => PREFIX,
        Expr::Num(_) | Expr::Sym(_) | Expr::Call(..) => ATOM,
        Expr::Neg(_) => PREFIX,
        Expr::Bin(BinOp::Add | BinOp::Sub, ..) => SUM,
        Expr::Bin(BinOp::Mul | BinOp::Div, ..) => PRODUCT,
        Expr::Bin(BinOp::Pow, ..) => POWER,
    }
}

/// Whether the left operand of `op` needs parentheses.
fn left_parens(op: BinOp, child: &Expr) -> bool {
    let c = precedence(child);
    match op {
        // `-a^b` parses as `-(a^b)` and `a^b^c` as `a^(b^c)`.
        BinOp::Pow => c < ATOM,
        BinOp::Add | BinOp::Sub => c < SUM,
        BinOp::Mul | BinOp::Div => c < PRODUCT,
    }
}

/// Whether the right operand of `op` needs parentheses.
fn right_parens(op: BinOp, child: &Expr) -> bool {
    let c = precedence(child);
    match op {
        // `x^-2` and `x^y^z` read naturally; sums and products need grouping.
        BinOp::Pow => c < PREFIX,
        // Left-associative: an equal-precedence right operand must be grouped;
        // a leading minus is grouped too for legibility (`a - (-b)`).
        BinOp::Add | BinOp::Sub => c <= SUM || c == PREFIX,
        BinOp::Mul | BinOp::Div => c <= PRODUCT || c == PREFIX,
    }
}

fn write_num(v: f64, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    if v.is_nan() {
        return f.write_str("(0/0)");
    }
    if v.is_infinite() {
        return f.write_str(if v > 0.0 { "(1/0)" } else { "(-1/0)" });
    }
    if v.is_sign_negative() {
        f.write_str("-")?;
    }
    // `{:?}` is the shortest round-trip form (`1e-7`, `0.3`, `20.0`).
    let text = format!("{:?}", v.abs());
    f.write_str(text.strip_suffix(".0").unwrap_or(&text))
}

fn write_grouped(e: &Expr, parens: bool, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    if parens {
        f.write_str("(")?;
        write_expr(e, f)?;
        f.write_str(")")
    } else {
        write_expr(e, f)
    }
}

fn write_expr(e: &Expr, f: &mut fmt::Formatter<'_>) -> fmt::Result {
    match e {
        Expr::Num(v) => write_num(*v, f),
        Expr::Sym(s) => f.write_str(s),
        Expr::Neg(a) => {
            f.write_str("-")?;
            // Only powers and atoms bind tighter than the minus.
            write_grouped(a, precedence(a) <= PREFIX, f)
        }
        Expr::Bin(op, a, b) => {
            write_grouped(a, left_parens(*op, a), f)?;
            f.write_str(match op {
                BinOp::Add => " + ",
                BinOp::Sub => " - ",
                BinOp::Mul => "*",
                BinOp::Div => "/",
                BinOp::Pow => "^",
            })?;
            write_grouped(b, right_parens(*op, b), f)
        }
        Expr::Call(func, a) => {
            f.write_str(func.name())?;
            write_grouped(a, true, f)
        }
    }
}

/// Prints in the parser's syntax with minimal parentheses.
///
/// For trees shallower than [`crate::expr::MAX_DEPTH`] whose symbols are
/// valid identifiers, `parse(&e.to_string())` evaluates exactly like `e`
/// (bit-equal for finite values). Negative literals print like a unary minus
/// and are parenthesised wherever one would be (`a*(-2)`, `(-2)^x`); non-finite
/// constants print as `(1/0)`, `(-1/0)` and `(0/0)`.
impl fmt::Display for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write_expr(self, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::ast::Func;
    use crate::expr::parse::parse;

    fn b(e: Expr) -> Box<Expr> {
        Box::new(e)
    }

    fn bin(op: BinOp, l: Expr, r: Expr) -> Expr {
        Expr::Bin(op, b(l), b(r))
    }

    fn s(n: &str) -> Expr {
        Expr::sym(n)
    }

    fn n(v: f64) -> Expr {
        Expr::Num(v)
    }

    /// Print, re-parse, and require the identical tree back.
    fn round_trip(src: &str) -> String {
        let e = parse(src).unwrap().expr;
        let printed = e.to_string();
        let again = parse(&printed).unwrap().expr;
        assert_eq!(again, e, "{src} -> {printed}");
        printed
    }

    #[test]
    fn prints_minimal_parentheses() {
        let cases = [
            ("a-(b-c)", "a - (b - c)"),
            ("(a-b)-c", "a - b - c"),
            ("a+(b+c)", "a + (b + c)"),
            ("a+b*c", "a + b*c"),
            ("(a+b)*c", "(a + b)*c"),
            ("a/(b/c)", "a/(b/c)"),
            ("a/b/c", "a/b/c"),
            ("a*(b*c)", "a*(b*c)"),
            ("a*(b/c)", "a*(b/c)"),
            ("(a^b)^c", "(a^b)^c"),
            ("a^b^c", "a^b^c"),
            ("a^(b*c)", "a^(b*c)"),
            ("-(x^2)", "-x^2"),
            ("(-x)^2", "(-x)^2"),
            ("-(x*y)", "-(x*y)"),
            ("(-x)*y", "-x*y"),
            ("-(-x)", "-(-x)"),
            ("2^-1", "2^-1"),
            ("x^-2", "x^-2"),
            ("x^(-2)", "x^-2"),
            ("x - -y", "x - (-y)"),
            ("x * -y", "x*(-y)"),
            ("sin(x)^2", "sin(x)^2"),
            ("sqrt((x))", "sqrt(x)"),
            ("20.0 * x", "20*x"),
            ("1e-7", "1e-7"),
            ("0.3", "0.3"),
            ("2.575E-05", "2.575e-5"),
            ("1e20", "1e20"),
            // `(b/m)*x` is `b/m*x`: same precedence, left-associative.
            (
                "-(alpha/m)*x - (beta/m)*x_dot",
                "-(alpha/m)*x - beta/m*x_dot",
            ),
            (
                "(g/L)*sin(theta) - beta/(m*L)*theta_dot^3",
                "g/L*sin(theta) - beta/(m*L)*theta_dot^3",
            ),
            (
                "-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
                "-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
            ),
        ];
        for (src, want) in cases {
            assert_eq!(round_trip(src), want, "{src}");
        }
    }

    #[test]
    fn all_functions_round_trip() {
        for f in Func::ALL {
            let src = format!("{}(x*y - 1)^2", f.name());
            assert_eq!(round_trip(&src), src);
        }
    }

    #[test]
    fn negative_and_special_numbers() {
        let cases = [
            (n(-2.0), "-2"),
            (bin(BinOp::Mul, s("a"), n(-2.0)), "a*(-2)"),
            (bin(BinOp::Mul, n(-2.0), s("a")), "-2*a"),
            (bin(BinOp::Pow, n(-2.0), s("a")), "(-2)^a"),
            (bin(BinOp::Pow, s("a"), n(-0.5)), "a^-0.5"),
            (bin(BinOp::Sub, s("a"), n(-1e-7)), "a - (-1e-7)"),
            (Expr::Neg(b(n(-3.0))), "-(-3)"),
            (n(-0.0), "-0"),
            (n(f64::INFINITY), "(1/0)"),
            (n(f64::NEG_INFINITY), "(-1/0)"),
            (n(f64::NAN), "(0/0)"),
            (bin(BinOp::Pow, n(f64::NEG_INFINITY), n(2.0)), "(-1/0)^2"),
        ];
        for (e, want) in cases {
            let printed = e.to_string();
            assert_eq!(printed, want);
            let back = parse(&printed).unwrap().expr.eval(&|_| Some(1.5)).unwrap();
            let orig = e.eval(&|_| Some(1.5)).unwrap();
            assert!(
                back.to_bits() == orig.to_bits() || (back.is_nan() && orig.is_nan()),
                "{printed}: {back} vs {orig}"
            );
        }
    }

    #[test]
    fn numbers_round_trip_bit_exact() {
        let mut x = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..2000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            if !v.is_finite() {
                continue;
            }
            let printed = Expr::Num(v).to_string();
            let back = parse(&printed).unwrap().expr.eval(&|_| None).unwrap();
            assert_eq!(back.to_bits(), v.to_bits(), "{printed}");
        }
    }

    use crate::test_rng::Rng;

    fn random_tree(rng: &mut Rng, depth: usize, negative_literals: bool) -> Expr {
        const NUMS: [f64; 8] = [0.0, 1.0, 2.0, 3.0, 0.3, 1e-7, 2.575e-5, 12.5];
        const SYMS: [&str; 4] = ["x", "y", "z", "pi"];
        const OPS: [BinOp; 5] = [BinOp::Add, BinOp::Sub, BinOp::Mul, BinOp::Div, BinOp::Pow];
        if depth == 0 || rng.below(4) == 0 {
            return if rng.below(2) == 0 {
                let v = NUMS[rng.below(NUMS.len())];
                n(if negative_literals && rng.below(3) == 0 {
                    -v
                } else {
                    v
                })
            } else {
                s(SYMS[rng.below(SYMS.len())])
            };
        }
        match rng.below(8) {
            0 => Expr::Neg(b(random_tree(rng, depth - 1, negative_literals))),
            1 => Expr::Call(
                Func::ALL[rng.below(Func::ALL.len())],
                b(random_tree(rng, depth - 1, negative_literals)),
            ),
            _ => bin(
                OPS[rng.below(OPS.len())],
                random_tree(rng, depth - 1, negative_literals),
                random_tree(rng, depth - 1, negative_literals),
            ),
        }
    }

    #[test]
    fn random_trees_round_trip_structurally() {
        // With non-negative literals the printed form parses to the same tree.
        let mut rng = Rng::new(0x1234_5678_9abc_def1);
        for _ in 0..2000 {
            let e = random_tree(&mut rng, 7, false);
            let printed = e.to_string();
            let back = parse(&printed).unwrap_or_else(|err| panic!("{printed}: {err}"));
            assert_eq!(back.expr, e, "{printed}");
        }
    }

    #[test]
    fn random_trees_round_trip_by_value() {
        // Negative literals come back as unary minus: compare values instead.
        let mut rng = Rng::new(0xdead_beef_cafe_f00d);
        for _ in 0..2000 {
            let e = random_tree(&mut rng, 7, true);
            let printed = e.to_string();
            let back = parse(&printed)
                .unwrap_or_else(|err| panic!("{printed}: {err}"))
                .expr;
            for _ in 0..3 {
                let (x, y, z) = (
                    rng.unit() * 4.0 - 2.0,
                    rng.unit() * 4.0 - 2.0,
                    rng.unit() * 4.0,
                );
                let env = |name: &str| match name {
                    "x" => Some(x),
                    "y" => Some(y),
                    "z" => Some(z),
                    _ => None,
                };
                let a = e.eval(&env).unwrap();
                let c = back.eval(&env).unwrap();
                assert!(
                    a.to_bits() == c.to_bits() || (a.is_nan() && c.is_nan()),
                    "{printed}: {a} vs {c}"
                );
            }
        }
    }

    #[test]
    fn simplified_trees_round_trip_by_value() {
        let mut rng = Rng::new(42);
        for _ in 0..1000 {
            let e = random_tree(&mut rng, 6, false).simplify();
            let printed = e.to_string();
            let back = parse(&printed)
                .unwrap_or_else(|err| panic!("{printed}: {err}"))
                .expr;
            let env = |name: &str| match name {
                "x" => Some(0.7),
                "y" => Some(-1.3),
                "z" => Some(2.2),
                _ => None,
            };
            let a = e.eval(&env).unwrap();
            let c = back.eval(&env).unwrap();
            assert!(
                a.to_bits() == c.to_bits() || (a.is_nan() && c.is_nan()),
                "{printed}: {a} vs {c}"
            );
        }
    }
}
