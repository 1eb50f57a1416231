//! Parser: operator-precedence (shunting-yard) over the lazy lexer.
//!
//! The parser keeps its pending operators and operands on heap stacks and
//! never recurses, so hostile nesting cannot overflow the call stack; nesting
//! limits are enforced as the stacks grow, so a too-deep input fails at the
//! first offending token without reading the rest.

use crate::expr::ast::{BinOp, Expr, Func, Span};
use crate::expr::error::{ParseError, ParseErrorKind};
use crate::expr::lex::{Lexer, Tok, Token};

/// Longest accepted source, in bytes; checked before any other work.
pub const MAX_LEN: usize = 100_000;

/// Deepest accepted nesting: both the height of the resulting tree and the
/// nesting of parentheses (including call parentheses) are limited to it.
pub const MAX_DEPTH: usize = 200;

/// What to expect where an operand is missing.
const OPERAND: &str = "an operand (number, name, `(` or `-`)";
/// What to expect after an operand at top level.
const OPERATOR_OR_END: &str = "an operator (`+`, `-`, `*`, `/`, `^`) or end of input";
/// What to expect after an operand inside parentheses.
const OPERATOR_OR_CLOSE: &str = "an operator (`+`, `-`, `*`, `/`, `^`) or `)`";

/// Result of a successful parse.
#[derive(Clone, Debug, PartialEq)]
pub struct Parsed {
    /// The expression tree; its depth is at most [`MAX_DEPTH`].
    pub expr: Expr,
    /// Every symbol occurrence (including `pi`, excluding function names), in
    /// source order, with its span.
    pub symbols: Vec<(String, Span)>,
}

/// Something waiting on the operator stack for its right-hand side.
#[derive(Clone, Copy, Debug)]
enum Pending {
    Bin(BinOp),
    Neg,
    /// An open `(`.
    Paren,
    /// `name(`, closed by the matching `)`.
    Call(Func),
    /// `min(` or `max(`; `true` once the `,` between the two arguments was read.
    Pair(Pair, bool),
}

/// The two-argument functions, written with `abs` when parsed:
/// min(a, b) = (a + b − |a − b|)/2, max(a, b) = (a + b + |a − b|)/2.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Pair {
    Min,
    Max,
}

impl Pair {
    fn from_name(s: &str) -> Option<Pair> {
        match s {
            "min" => Some(Pair::Min),
            "max" => Some(Pair::Max),
            _ => None,
        }
    }

    /// The tree of `self(a, b)` in terms of `abs`.
    fn build(self, a: Expr, b: Expr) -> Expr {
        let spread = Expr::Call(
            Func::Abs,
            Box::new(Expr::Bin(
                BinOp::Sub,
                Box::new(a.clone()),
                Box::new(b.clone()),
            )),
        );
        let sum = Expr::Bin(BinOp::Add, Box::new(a), Box::new(b));
        let op = match self {
            Pair::Min => BinOp::Sub,
            Pair::Max => BinOp::Add,
        };
        Expr::Bin(
            BinOp::Div,
            Box::new(Expr::Bin(op, Box::new(sum), Box::new(spread))),
            Box::new(Expr::Num(2.0)),
        )
    }
}

/// Names of the two-argument functions, for messages and reserved names.
pub const PAIR_FUNCTIONS: [&str; 2] = ["min", "max"];

impl Pending {
    /// Binding power of an operator waiting for reduction; markers have none
    /// because reductions never cross them.
    fn power(self) -> Option<u8> {
        match self {
            Pending::Bin(op) => Some(bin_power(op)),
            Pending::Neg => Some(NEG_POWER),
            Pending::Paren | Pending::Call(_) | Pending::Pair(..) => None,
        }
    }
}

/// Unary minus binds tighter than `*` and looser than `^`.
const NEG_POWER: u8 = 3;

fn bin_power(op: BinOp) -> u8 {
    match op {
        BinOp::Add | BinOp::Sub => 1,
        BinOp::Mul | BinOp::Div => 2,
        BinOp::Pow => 4,
    }
}

/// An operand with its tree height, kept to enforce [`MAX_DEPTH`] cheaply.
struct Operand {
    expr: Expr,
    depth: usize,
}

struct Parser<'a> {
    lexer: Lexer<'a>,
    ops: Vec<(Pending, Span)>,
    operands: Vec<Operand>,
    symbols: Vec<(String, Span)>,
    /// Open parentheses (plain and call) on `ops`.
    parens: usize,
    /// Operators (binary, unary, call) on `ops`; each becomes an ancestor of
    /// the operand being read, so the final tree is deeper than this.
    pending: usize,
}

fn too_deep(span: Span) -> ParseError {
    ParseError {
        kind: ParseErrorKind::TooDeep { limit: MAX_DEPTH },
        span,
    }
}

/// Source text of a token for error messages.
fn token_text(src: &str, t: &Token<'_>) -> String {
    src.get(t.span.start..t.span.end).unwrap_or("").to_string()
}

/// Parse an expression.
///
/// Never panics and never recurses on the input; it fails with
/// [`ParseErrorKind::TooLong`] before looking at sources over [`MAX_LEN`]
/// bytes and with [`ParseErrorKind::TooDeep`] as soon as nesting exceeds
/// [`MAX_DEPTH`], so every tree it returns is safe to walk recursively.
pub fn parse(src: &str) -> Result<Parsed, ParseError> {
    if src.len() > MAX_LEN {
        return Err(ParseError {
            kind: ParseErrorKind::TooLong {
                len: src.len(),
                limit: MAX_LEN,
            },
            span: Span::new(0, src.len()),
        });
    }
    if src.bytes().all(|b| b.is_ascii_whitespace()) {
        return Err(ParseError {
            kind: ParseErrorKind::Empty,
            span: Span::new(0, src.len()),
        });
    }
    let mut p = Parser {
        lexer: Lexer::new(src),
        ops: Vec::new(),
        operands: Vec::new(),
        symbols: Vec::new(),
        parens: 0,
        pending: 0,
    };
    p.run(src)?;
    let expr = match (p.operands.pop(), p.operands.is_empty()) {
        (Some(op), true) => op.expr,
        // The state machine always leaves exactly one operand; this arm is a
        // defensive fallback rather than a panic.
        _ => {
            return Err(ParseError {
                kind: ParseErrorKind::UnexpectedEnd { expected: OPERAND },
                span: Span::new(src.len(), src.len()),
            })
        }
    };
    Ok(Parsed {
        expr,
        symbols: p.symbols,
    })
}

impl Parser<'_> {
    fn run(&mut self, src: &str) -> Result<(), ParseError> {
        loop {
            self.operand(src)?;
            // After an operand: an operator, `)`, or the end.
            loop {
                let t = self.lexer.next_token()?;
                let op = match t.tok {
                    Tok::Plus => BinOp::Add,
                    Tok::Minus => BinOp::Sub,
                    Tok::Star => BinOp::Mul,
                    Tok::Slash => BinOp::Div,
                    Tok::Caret => BinOp::Pow,
                    Tok::RParen => {
                        self.close_paren(src, t)?;
                        continue;
                    }
                    Tok::End => return self.finish(t.span),
                    Tok::Comma => {
                        self.comma(src, t)?;
                        break;
                    }
                    Tok::Num(_) | Tok::Ident(_) | Tok::LParen => {
                        let expected = if self.parens > 0 {
                            OPERATOR_OR_CLOSE
                        } else {
                            OPERATOR_OR_END
                        };
                        return Err(ParseError {
                            kind: ParseErrorKind::UnexpectedToken {
                                found: token_text(src, &t),
                                expected,
                            },
                            span: t.span,
                        });
                    }
                };
                let power = bin_power(op);
                let right_assoc = op == BinOp::Pow;
                while let Some(&(top, top_span)) = self.ops.last() {
                    match top.power() {
                        Some(tp) if tp > power || (tp == power && !right_assoc) => {
                            self.ops.pop();
                            self.reduce(top, top_span)?;
                        }
                        _ => break,
                    }
                }
                self.push(Pending::Bin(op), t.span)?;
                break;
            }
        }
    }

    /// Read prefix operators and open parentheses up to and including one
    /// primary operand.
    fn operand(&mut self, src: &str) -> Result<(), ParseError> {
        loop {
            let t = self.lexer.next_token()?;
            match t.tok {
                Tok::Num(v) => {
                    self.operands.push(Operand {
                        expr: Expr::Num(v),
                        depth: 1,
                    });
                    return Ok(());
                }
                Tok::Ident(name) => {
                    if let Some(paren) = self.lexer.eat_lparen() {
                        let span = Span::new(t.span.start, paren.end);
                        if let Some(pair) = Pair::from_name(name) {
                            self.push(Pending::Pair(pair, false), span)?;
                            continue;
                        }
                        let Some(func) = Func::from_name(name) else {
                            return Err(ParseError {
                                kind: ParseErrorKind::UnknownFunction(name.to_string()),
                                span: t.span,
                            });
                        };
                        self.push(Pending::Call(func), Span::new(t.span.start, paren.end))?;
                    } else {
                        self.symbols.push((name.to_string(), t.span));
                        self.operands.push(Operand {
                            expr: Expr::Sym(name.to_string()),
                            depth: 1,
                        });
                        return Ok(());
                    }
                }
                Tok::LParen => self.push(Pending::Paren, t.span)?,
                Tok::Minus => self.push(Pending::Neg, t.span)?,
                // Unary plus is the identity; accepting it builds nothing.
                Tok::Plus => {}
                Tok::End => {
                    return Err(ParseError {
                        kind: ParseErrorKind::UnexpectedEnd { expected: OPERAND },
                        span: t.span,
                    })
                }
                Tok::Star | Tok::Slash | Tok::Caret | Tok::RParen | Tok::Comma => {
                    return Err(ParseError {
                        kind: ParseErrorKind::UnexpectedToken {
                            found: token_text(src, &t),
                            expected: OPERAND,
                        },
                        span: t.span,
                    })
                }
            }
        }
    }

    fn push(&mut self, item: Pending, span: Span) -> Result<(), ParseError> {
        let is_paren = matches!(item, Pending::Paren | Pending::Call(_) | Pending::Pair(..));
        let is_node = !matches!(item, Pending::Paren);
        if (is_paren && self.parens >= MAX_DEPTH) || (is_node && self.pending >= MAX_DEPTH) {
            return Err(too_deep(span));
        }
        self.parens += usize::from(is_paren);
        self.pending += usize::from(is_node);
        self.ops.push((item, span));
        Ok(())
    }

    /// Build the node for operator `item` (already popped) from the operand stack.
    fn reduce(&mut self, item: Pending, span: Span) -> Result<(), ParseError> {
        let missing = || ParseError {
            kind: ParseErrorKind::UnexpectedEnd { expected: OPERAND },
            span,
        };
        let node = match item {
            Pending::Bin(op) => {
                let rhs = self.operands.pop().ok_or_else(missing)?;
                let lhs = self.operands.pop().ok_or_else(missing)?;
                Operand {
                    depth: 1 + lhs.depth.max(rhs.depth),
                    expr: Expr::Bin(op, Box::new(lhs.expr), Box::new(rhs.expr)),
                }
            }
            Pending::Neg | Pending::Call(_) => {
                let arg = self.operands.pop().ok_or_else(missing)?;
                let expr = match item {
                    Pending::Call(f) => Expr::Call(f, Box::new(arg.expr)),
                    _ => Expr::Neg(Box::new(arg.expr)),
                };
                Operand {
                    depth: 1 + arg.depth,
                    expr,
                }
            }
            Pending::Pair(pair, _) => {
                let b = self.operands.pop().ok_or_else(missing)?;
                let a = self.operands.pop().ok_or_else(missing)?;
                Operand {
                    // (a + b ∓ |a − b|)/2: three levels above the deeper argument.
                    depth: 4 + a.depth.max(b.depth),
                    expr: pair.build(a.expr, b.expr),
                }
            }
            Pending::Paren => return Ok(()),
        };
        self.pending = self.pending.saturating_sub(1);
        if matches!(item, Pending::Call(_) | Pending::Pair(..)) {
            self.parens = self.parens.saturating_sub(1);
        }
        if node.depth > MAX_DEPTH {
            return Err(too_deep(span));
        }
        self.operands.push(node);
        Ok(())
    }

    /// Reduce operators down to the innermost open parenthesis and close it.
    fn close_paren(&mut self, src: &str, t: Token<'_>) -> Result<(), ParseError> {
        while let Some((top, top_span)) = self.ops.pop() {
            match top {
                Pending::Paren => {
                    self.parens = self.parens.saturating_sub(1);
                    return Ok(());
                }
                Pending::Call(_) | Pending::Pair(_, true) => return self.reduce(top, top_span),
                Pending::Pair(_, false) => {
                    return Err(ParseError {
                        kind: ParseErrorKind::UnexpectedToken {
                            found: token_text(src, &t),
                            expected: "`,` and a second argument (min and max take two)",
                        },
                        span: t.span,
                    })
                }
                Pending::Bin(_) | Pending::Neg => self.reduce(top, top_span)?,
            }
        }
        Err(ParseError {
            kind: ParseErrorKind::UnexpectedToken {
                found: token_text(src, &t),
                expected: OPERATOR_OR_END,
            },
            span: t.span,
        })
    }

    /// The `,` of `min(a, b)` / `max(a, b)`: reduce the first argument and expect the second.
    fn comma(&mut self, src: &str, t: Token<'_>) -> Result<(), ParseError> {
        while let Some(&(top, top_span)) = self.ops.last() {
            match top {
                Pending::Bin(_) | Pending::Neg => {
                    self.ops.pop();
                    self.reduce(top, top_span)?;
                }
                Pending::Pair(pair, false) => {
                    if let Some(last) = self.ops.last_mut() {
                        last.0 = Pending::Pair(pair, true);
                    }
                    return Ok(());
                }
                Pending::Paren | Pending::Call(_) | Pending::Pair(_, true) => break,
            }
        }
        Err(ParseError {
            kind: ParseErrorKind::UnexpectedToken {
                found: token_text(src, &t),
                expected: if self.parens > 0 {
                    OPERATOR_OR_CLOSE
                } else {
                    OPERATOR_OR_END
                },
            },
            span: t.span,
        })
    }

    /// Reduce everything at end of input; any open parenthesis is an error.
    fn finish(&mut self, end: Span) -> Result<(), ParseError> {
        while let Some((top, top_span)) = self.ops.pop() {
            if matches!(top, Pending::Paren | Pending::Call(_) | Pending::Pair(..)) {
                return Err(ParseError {
                    kind: ParseErrorKind::UnexpectedEnd { expected: "`)`" },
                    span: end,
                });
            }
            self.reduce(top, top_span)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn p(src: &str) -> Expr {
        match parse(src) {
            Ok(parsed) => parsed.expr,
            Err(e) => panic!("{src}: {e}"),
        }
    }

    fn err(src: &str) -> ParseError {
        match parse(src) {
            Ok(parsed) => panic!("{src}: parsed as {:?}", parsed.expr),
            Err(e) => e,
        }
    }

    fn val(src: &str) -> f64 {
        p(src)
            .eval(&|s| match s {
                "x" => Some(3.0),
                "y" => Some(0.5),
                _ => None,
            })
            .unwrap()
    }

    fn b(e: Expr) -> Box<Expr> {
        Box::new(e)
    }

    fn bin(op: BinOp, l: Expr, r: Expr) -> Expr {
        Expr::Bin(op, b(l), b(r))
    }

    fn s(n: &str) -> Expr {
        Expr::sym(n)
    }

    #[test]
    fn precedence_values() {
        assert_eq!(val("-2^2"), -4.0);
        assert_eq!(val("2^3^2"), 512.0);
        assert_eq!(val("(2^3)^2"), 64.0);
        assert_eq!(val("2^-1"), 0.5);
        assert_eq!(val("x^-2"), 1.0 / 9.0);
        assert_eq!(val("1 + 2 * 3"), 7.0);
        assert_eq!(val("(1 + 2) * 3"), 9.0);
        assert_eq!(val("10 - 4 - 3"), 3.0);
        assert_eq!(val("10 - (4 - 3)"), 9.0);
        assert_eq!(val("12 / 3 / 2"), 2.0);
        assert_eq!(val("12 / (3 / 2)"), 8.0);
        assert_eq!(val("-x * 2"), -6.0);
        assert_eq!(val("2 * -x"), -6.0);
        assert_eq!(val("--x"), 3.0);
        assert_eq!(val("+x - +1"), 2.0);
        assert_eq!(val("1e-7"), 1e-7);
        assert_eq!(val("2.575E-05 + 0"), 2.575e-5);
        assert_eq!(val("sign(0)"), 0.0);
        assert_eq!(val("sign(-x)"), -1.0);
        assert_eq!(val("sqrt(x^2 + 7)"), 4.0);
        assert_eq!(val("abs(-x)*ln(exp(2))"), 6.0);
        assert_eq!(val("2^-x^2"), 2f64.powi(-9));
        assert_eq!(val("-x^y"), -(3f64.powf(0.5)));
        assert_eq!(val(" \t\n2\n*\tx "), 6.0);
        assert_eq!(val("sin (0)"), 0.0);
        assert!((val("cos(pi)") + 1.0).abs() < 1e-15);
    }

    #[test]
    fn tree_shapes() {
        assert_eq!(
            p("-x^2"),
            Expr::Neg(b(bin(BinOp::Pow, s("x"), Expr::Num(2.0))))
        );
        assert_eq!(
            p("(-x)^2"),
            bin(BinOp::Pow, Expr::Neg(b(s("x"))), Expr::Num(2.0))
        );
        assert_eq!(
            p("a^b^c"),
            bin(BinOp::Pow, s("a"), bin(BinOp::Pow, s("b"), s("c")))
        );
        assert_eq!(
            p("a-b-c"),
            bin(BinOp::Sub, bin(BinOp::Sub, s("a"), s("b")), s("c"))
        );
        assert_eq!(
            p("a*-b^c"),
            bin(
                BinOp::Mul,
                s("a"),
                Expr::Neg(b(bin(BinOp::Pow, s("b"), s("c"))))
            )
        );
        assert_eq!(
            p("a^-b*c"),
            bin(
                BinOp::Mul,
                bin(BinOp::Pow, s("a"), Expr::Neg(b(s("b")))),
                s("c")
            )
        );
        assert_eq!(p("-a*b"), bin(BinOp::Mul, Expr::Neg(b(s("a"))), s("b")));
        assert_eq!(
            p("tanh(atan(x))"),
            Expr::Call(Func::Tanh, b(Expr::Call(Func::Atan, b(s("x")))))
        );
        assert_eq!(p("((x))"), s("x"));
        assert_eq!(p("sin"), s("sin"));
    }

    #[test]
    fn all_functions_parse() {
        for f in Func::ALL {
            let src = format!("{}(x + 1)", f.name());
            assert_eq!(
                p(&src),
                Expr::Call(f, b(bin(BinOp::Add, s("x"), Expr::Num(1.0))))
            );
        }
    }

    #[test]
    fn symbol_occurrences_in_order() {
        let parsed = parse("k*sin(theta) + k_d1*theta_dot^2 - pi").unwrap();
        let got: Vec<(&str, usize, usize)> = parsed
            .symbols
            .iter()
            .map(|(n, sp)| (n.as_str(), sp.start, sp.end))
            .collect();
        assert_eq!(
            got,
            vec![
                ("k", 0, 1),
                ("theta", 6, 11),
                ("k_d1", 15, 19),
                ("theta_dot", 20, 29),
                ("pi", 34, 36)
            ]
        );
    }

    #[test]
    fn example_expressions_parse() {
        for src in [
            "-(alpha/m)*x - (beta/m)*x_dot",
            "(g/L)*sin(theta) - beta/(m*L)*theta_dot^3",
            "-k_d1*abs(phi_dot)*z_dot + g - k_L*phi_dot^2",
        ] {
            assert!(parse(src).is_ok(), "{src}");
        }
    }

    #[test]
    fn error_unexpected_token() {
        let e = err("x + * y");
        assert_eq!(
            e.kind,
            ParseErrorKind::UnexpectedToken {
                found: "*".into(),
                expected: OPERAND
            }
        );
        assert_eq!(e.span, Span::new(4, 5));
        assert_eq!(
            e.to_string(),
            "expected an operand (number, name, `(` or `-`), found `*`"
        );

        let e = err("x y");
        assert_eq!(
            e.kind,
            ParseErrorKind::UnexpectedToken {
                found: "y".into(),
                expected: OPERATOR_OR_END
            }
        );
        assert_eq!(e.span, Span::new(2, 3));

        let e = err("(x 2.5)");
        assert_eq!(
            e.kind,
            ParseErrorKind::UnexpectedToken {
                found: "2.5".into(),
                expected: OPERATOR_OR_CLOSE
            }
        );
        assert_eq!(e.span, Span::new(3, 6));

        let e = err("x + 1)");
        assert_eq!(
            e.kind,
            ParseErrorKind::UnexpectedToken {
                found: ")".into(),
                expected: OPERATOR_OR_END
            }
        );
        assert_eq!(e.span, Span::new(5, 6));

        let e = err("()");
        assert_eq!(e.span, Span::new(1, 2));
        assert!(matches!(e.kind, ParseErrorKind::UnexpectedToken { .. }));

        let e = err("sin(x)(y)");
        assert_eq!(e.span, Span::new(6, 7));
    }

    /// min and max take two arguments and are written with abs: their values match f64::min and
    /// f64::max, they nest, and every malformed call is a located error.
    #[test]
    fn min_and_max_of_two_arguments() {
        let env = |x: f64, y: f64| {
            move |n: &str| match n {
                "x" => Some(x),
                "y" => Some(y),
                _ => None,
            }
        };
        for (x, y) in [(1.0, 2.0), (-3.0, 0.5), (2.5, 2.5), (0.0, -0.0)] {
            let min = p("min(x, y)").eval(&env(x, y)).unwrap();
            let max = p("max(x, 2*y - 1)").eval(&env(x, y)).unwrap();
            assert_eq!(min, x.min(y), "min({x}, {y})");
            assert_eq!(max, x.max(2.0 * y - 1.0), "max({x}, 2y − 1)");
            let clamp = p("max(-1, min(1, x + y))").eval(&env(x, y)).unwrap();
            assert_eq!(clamp, (x + y).clamp(-1.0, 1.0));
        }
        assert_eq!(p("2*min(x,y)^2").symbols().len(), 2);
        for (src, span) in [
            ("min(x)", Span::new(5, 6)),
            ("min(x, y, z)", Span::new(8, 9)),
            ("x, y", Span::new(1, 2)),
            ("(x, y)", Span::new(2, 3)),
            ("sin(x, y)", Span::new(5, 6)),
            ("max(, y)", Span::new(4, 5)),
            ("min(x, y", Span::new(8, 8)),
        ] {
            let e = err(src);
            assert_eq!(e.span, span, "{src}: {e}");
        }
        assert!(
            err("min(x)").to_string().contains("two"),
            "{}",
            err("min(x)")
        );
    }

    #[test]
    fn error_unknown_function() {
        let e = err("2 * sinn(x)");
        assert_eq!(e.kind, ParseErrorKind::UnknownFunction("sinn".into()));
        assert_eq!(e.span, Span::new(4, 8));
        let e = err("sinn(x)");
        assert_eq!(e.span, Span::new(0, 4));
        assert_eq!(
            e.to_string(),
            "unknown function `sinn` (known: sin, cos, tan, exp, ln, sqrt, abs, sign, tanh, cosh, sinh, atan, asin, sat, besselj0, besselj1, min, max)"
        );
        let e = err("x (y)");
        assert_eq!(e.kind, ParseErrorKind::UnknownFunction("x".into()));
    }

    #[test]
    fn error_unexpected_end() {
        let e = err("(x + 1");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedEnd { expected: "`)`" });
        assert_eq!(e.span, Span::new(6, 6));
        assert_eq!(e.to_string(), "expected `)`, found end of input");

        let e = err("x + ");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedEnd { expected: OPERAND });
        assert_eq!(e.span, Span::new(4, 4));

        let e = err("sin(x");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedEnd { expected: "`)`" });
        let e = err("-");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedEnd { expected: OPERAND });
    }

    #[test]
    fn error_unexpected_char() {
        let e = err("x $ y");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedChar('$'));
        assert_eq!(e.span, Span::new(2, 3));
        assert_eq!(e.to_string(), "unexpected character `$`");
        let e = err("x\u{0}");
        assert_eq!(e.to_string(), "unexpected character `\\0`");
        let e = err("x\u{a0}+ 1");
        assert_eq!(e.kind, ParseErrorKind::UnexpectedChar('\u{a0}'));
        assert_eq!(e.span, Span::new(1, 3));
    }

    #[test]
    fn error_bad_number() {
        let e = err("1e");
        assert_eq!(e.kind, ParseErrorKind::BadNumber("1e".into()));
        assert_eq!(e.span, Span::new(0, 2));
        let e = err("x + 1.2.3");
        assert_eq!(e.kind, ParseErrorKind::BadNumber("1.2.3".into()));
        assert_eq!(e.span, Span::new(4, 9));
        assert_eq!(e.to_string(), "invalid number `1.2.3`");
    }

    #[test]
    fn error_empty() {
        for src in ["", "   ", "\t\n "] {
            let e = err(src);
            assert_eq!(e.kind, ParseErrorKind::Empty);
            assert_eq!(e.span, Span::new(0, src.len()));
        }
        assert_eq!(err("").to_string(), "empty expression");
    }

    fn assert_fast(start: Instant) {
        assert!(
            start.elapsed() < Duration::from_millis(500),
            "{:?}",
            start.elapsed()
        );
    }

    #[test]
    fn hostile_nested_parens() {
        let src = format!("{}x{}", "(".repeat(100_000), ")".repeat(100_000));
        let t = Instant::now();
        // 200 000 bytes also exceeds MAX_LEN; test the nesting path separately.
        assert!(matches!(err(&src).kind, ParseErrorKind::TooLong { .. }));
        let src = "(".repeat(100_000);
        let e = err(&src);
        assert_eq!(e.kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        assert_eq!(e.span, Span::new(MAX_DEPTH, MAX_DEPTH + 1));
        assert_eq!(
            e.to_string(),
            "expression nested too deeply (limit 200 levels)"
        );
        let src = "sin(".repeat(20_000);
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        assert_fast(t);
    }

    #[test]
    fn nesting_at_the_limit_is_accepted() {
        let src = format!("{}x{}", "(".repeat(MAX_DEPTH), ")".repeat(MAX_DEPTH));
        assert_eq!(p(&src), s("x"));
        let src = format!(
            "{}x{}",
            "(".repeat(MAX_DEPTH + 1),
            ")".repeat(MAX_DEPTH + 1)
        );
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        // A tree of exactly MAX_DEPTH levels parses; one more level does not.
        let src = format!("{}x", "-".repeat(MAX_DEPTH - 1));
        assert_eq!(p(&src).depth(), MAX_DEPTH);
        let src = format!("{}x", "-".repeat(MAX_DEPTH));
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        let src = vec!["1"; MAX_DEPTH].join("+");
        assert_eq!(p(&src).depth(), MAX_DEPTH);
        let src = vec!["1"; MAX_DEPTH + 1].join("+");
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        let src = vec!["2"; MAX_DEPTH].join("^");
        assert_eq!(p(&src).depth(), MAX_DEPTH);
        let src = vec!["2"; MAX_DEPTH + 1].join("^");
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
    }

    #[test]
    fn hostile_long_sum() {
        let t = Instant::now();
        // 60 000 terms are 119 999 bytes, over MAX_LEN; the longest sum that
        // fits (50 000 terms) exercises the depth limit.
        let src = vec!["1"; 60_000].join("+");
        assert!(matches!(err(&src).kind, ParseErrorKind::TooLong { .. }));
        let src = vec!["1"; 50_000].join("+");
        assert!(src.len() <= MAX_LEN);
        let e = err(&src);
        assert_eq!(e.kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        // Reported at the `+` that makes the tree one level too deep.
        assert_eq!(e.span.start, 2 * MAX_DEPTH - 1);
        let src = vec!["2"; 40_000].join("^");
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        assert_fast(t);
    }

    #[test]
    fn hostile_minus_chain() {
        let src = format!("{}x", "-".repeat(100_000));
        let t = Instant::now();
        // 100 001 bytes: over MAX_LEN; use the largest accepted length too.
        assert!(matches!(err(&src).kind, ParseErrorKind::TooLong { .. }));
        let src = format!("{}x", "-".repeat(MAX_LEN - 1));
        assert_eq!(err(&src).kind, ParseErrorKind::TooDeep { limit: MAX_DEPTH });
        // Unary plus builds nothing, so a long chain of it is fine.
        let src = format!("{}x", "+".repeat(MAX_LEN - 1));
        assert_eq!(p(&src), s("x"));
        assert_fast(t);
    }

    #[test]
    fn hostile_too_long() {
        let src = "1+".repeat(5_000_000);
        let t = Instant::now();
        let e = err(&src);
        assert_eq!(
            e.kind,
            ParseErrorKind::TooLong {
                len: 10_000_000,
                limit: MAX_LEN
            }
        );
        assert_eq!(
            e.to_string(),
            "expression too long (10000000 bytes, limit 100000)"
        );
        assert_fast(t);
        let src = format!("{}1", " ".repeat(MAX_LEN - 1));
        assert_eq!(p(&src), Expr::Num(1.0));
    }

    #[test]
    fn hostile_random_soup_never_panics() {
        // Seeded random token soups must give Ok or Err.
        let alphabet: Vec<&str> = vec![
            "x", "1", ".", "e", "(", ")", "+", "-", "*", "/", "^", " ", "sin", "2.5e-3", "é", "$",
            "ln(", "pi", "1e", "_",
        ];
        let mut rng = crate::test_rng::Rng::new(0x9e37_79b9_7f4a_7c15);
        let mut ok = 0;
        for _ in 0..3000 {
            let mut src = String::new();
            let n = rng.below(24);
            for _ in 0..n {
                src.push_str(alphabet[rng.below(alphabet.len())]);
            }
            match parse(&src) {
                Ok(parsed) => {
                    ok += 1;
                    assert!(parsed.expr.depth() <= MAX_DEPTH);
                }
                Err(e) => {
                    let sp = e.span;
                    assert!(sp.start <= sp.end && sp.end <= src.len(), "{src:?}");
                    assert!(src.is_char_boundary(sp.start) && src.is_char_boundary(sp.end));
                    assert!(!e.to_string().is_empty());
                }
            }
        }
        assert!(
            ok > 10,
            "soup too hostile to exercise the success path: {ok}"
        );
    }
}
