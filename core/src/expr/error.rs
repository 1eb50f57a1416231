//! Parse errors, shared by the lexer and the parser.

use std::fmt;

use crate::expr::ast::{Func, Span};

/// A parse failure with the source span it refers to.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseError {
    /// What went wrong.
    pub kind: ParseErrorKind,
    /// Where, in bytes of the source.
    pub span: Span,
}

/// The kinds of parse failure.
#[derive(Clone, Debug, PartialEq)]
pub enum ParseErrorKind {
    /// The source is empty or only whitespace.
    Empty,
    /// A character that starts no token.
    UnexpectedChar(char),
    /// A token where something else was required.
    UnexpectedToken {
        /// Source text of the offending token.
        found: String,
        /// Description of what would have been accepted.
        expected: &'static str,
    },
    /// The source ended where something else was required.
    UnexpectedEnd {
        /// Description of what would have been accepted.
        expected: &'static str,
    },
    /// An identifier followed by `(` that names no built-in function.
    UnknownFunction(String),
    /// A malformed numeric literal (its source text).
    BadNumber(String),
    /// Nesting deeper than [`crate::expr::MAX_DEPTH`].
    TooDeep {
        /// The limit that was exceeded.
        limit: usize,
    },
    /// Source longer than [`crate::expr::MAX_LEN`] bytes.
    TooLong {
        /// Length of the source in bytes.
        len: usize,
        /// The limit that was exceeded.
        limit: usize,
    },
}

/// A human message naming what was expected; the position is left to the
/// caller, who knows the file and line.
impl fmt::Display for ParseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.kind {
            ParseErrorKind::Empty => write!(f, "empty expression"),
            ParseErrorKind::UnexpectedChar(c) => {
                write!(f, "unexpected character `{}`", c.escape_debug())
            }
            ParseErrorKind::UnexpectedToken { found, expected } => {
                write!(f, "expected {expected}, found `{found}`")
            }
            ParseErrorKind::UnexpectedEnd { expected } => {
                write!(f, "expected {expected}, found end of input")
            }
            ParseErrorKind::UnknownFunction(name) => {
                write!(f, "unknown function `{name}` (known: ")?;
                for (i, func) in Func::ALL.iter().enumerate() {
                    if i > 0 {
                        f.write_str(", ")?;
                    }
                    f.write_str(func.name())?;
                }
                f.write_str(", min, max)")
            }
            ParseErrorKind::BadNumber(text) => write!(f, "invalid number `{text}`"),
            ParseErrorKind::TooDeep { limit } => {
                write!(f, "expression nested too deeply (limit {limit} levels)")
            }
            ParseErrorKind::TooLong { len, limit } => {
                write!(f, "expression too long ({len} bytes, limit {limit})")
            }
        }
    }
}

impl std::error::Error for ParseError {}
