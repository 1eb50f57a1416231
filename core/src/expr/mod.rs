//! Expression engine: parsing, printing, simplification, symbolic
//! differentiation and compilation to a fast evaluation tape for the
//! accelerations f(q, q̇) and objectives J(q) of mechanical systems.
//!
//! Syntax: `+ - * / ^` with `^` right-associative and binding tighter than
//! unary minus (`-x^2 = -(x^2)`), parentheses, numbers (`3`, `.5`, `1e-7`),
//! identifiers `[A-Za-z_][A-Za-z0-9_]*` (with `pi` = π unless bound), and the
//! one-argument functions listed in [`Func::ALL`].
//!
//! Every tree returned by [`parse`] is at most [`MAX_DEPTH`] deep, which is
//! what makes the recursive tree walks here (printing, differentiation,
//! evaluation, compilation, drop) safe from stack overflow.

mod ast;
mod diff;
mod error;
#[cfg(all(target_arch = "x86_64", unix))]
mod jit;
mod lex;
mod parse;
mod print;
mod simplify;
mod tape;

pub use ast::{BinOp, Expr, Func, Span, POWI_MAX};
pub use error::{ParseError, ParseErrorKind};
pub use parse::{parse, Parsed, MAX_DEPTH, MAX_LEN, PAIR_FUNCTIONS};
/// Smart constructors: build `a + b`, `a * b`, … with numbers folded and the 0/1 identities
/// applied, as core's derivatives do (see [`Expr::simplify`] for the rules and their soundness).
pub use simplify::{add, bin, call, div, mul, neg, pow, sub};
pub use tape::{Tape, UnknownSymbol};
