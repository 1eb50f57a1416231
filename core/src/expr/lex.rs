//! Lexer: turns source text into tokens on demand.
//!
//! Lazy (one token per call) so that the parser can stop at the first error
//! without scanning the rest of a hostile input.

use crate::expr::ast::Span;
use crate::expr::error::{ParseError, ParseErrorKind};

/// Kind of a token; identifiers borrow from the source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Tok<'a> {
    Num(f64),
    Ident(&'a str),
    Plus,
    Minus,
    Star,
    Slash,
    Caret,
    LParen,
    RParen,
    Comma,
    End,
}

/// A token with its source span.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Token<'a> {
    pub tok: Tok<'a>,
    pub span: Span,
}

/// On-demand tokenizer over a source string.
pub(crate) struct Lexer<'a> {
    src: &'a str,
    pos: usize,
}

fn is_ident_start(b: u8) -> bool {
    b.is_ascii_alphabetic() || b == b'_'
}

fn is_ident_char(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

impl<'a> Lexer<'a> {
    pub fn new(src: &'a str) -> Lexer<'a> {
        Lexer { src, pos: 0 }
    }

    fn peek_byte(&self) -> Option<u8> {
        self.src.as_bytes().get(self.pos).copied()
    }

    fn skip_ws(&mut self) {
        while self.peek_byte().is_some_and(|b| b.is_ascii_whitespace()) {
            self.pos += 1;
        }
    }

    fn eat_while(&mut self, pred: impl Fn(u8) -> bool) {
        while self.peek_byte().is_some_and(&pred) {
            self.pos += 1;
        }
    }

    /// Consume a `(` after optional whitespace; used to tell calls from symbols.
    pub fn eat_lparen(&mut self) -> Option<Span> {
        let save = self.pos;
        self.skip_ws();
        if self.peek_byte() == Some(b'(') {
            self.pos += 1;
            Some(Span::new(self.pos - 1, self.pos))
        } else {
            self.pos = save;
            None
        }
    }

    /// The next token, or a lexical error.
    pub fn next_token(&mut self) -> Result<Token<'a>, ParseError> {
        self.skip_ws();
        let start = self.pos;
        let Some(b) = self.peek_byte() else {
            return Ok(Token {
                tok: Tok::End,
                span: Span::new(start, start),
            });
        };
        let single = |tok| {
            Ok(Token {
                tok,
                span: Span::new(start, start + 1),
            })
        };
        match b {
            b'+' | b'-' | b'*' | b'/' | b'^' | b'(' | b')' | b',' => {
                self.pos += 1;
                single(match b {
                    b'+' => Tok::Plus,
                    b'-' => Tok::Minus,
                    b'*' => Tok::Star,
                    b'/' => Tok::Slash,
                    b'^' => Tok::Caret,
                    b'(' => Tok::LParen,
                    b',' => Tok::Comma,
                    _ => Tok::RParen,
                })
            }
            b'0'..=b'9' | b'.' => self.number(start),
            _ if is_ident_start(b) => {
                self.eat_while(is_ident_char);
                Ok(Token {
                    tok: Tok::Ident(&self.src[start..self.pos]),
                    span: Span::new(start, self.pos),
                })
            }
            _ => {
                // `pos` is always on a char boundary: only ASCII is skipped.
                let c = self.src[start..].chars().next().unwrap_or('\u{fffd}');
                Err(ParseError {
                    kind: ParseErrorKind::UnexpectedChar(c),
                    span: Span::new(start, start + c.len_utf8()),
                })
            }
        }
    }

    /// Lex a number. Takes the longest run that could belong to a malformed
    /// literal (`1.2.3`, `1e`, `2x`) so that it is reported as one bad number
    /// rather than as a confusing follow-up token.
    fn number(&mut self, start: usize) -> Result<Token<'a>, ParseError> {
        self.eat_while(|b| b.is_ascii_digit() || b == b'.');
        if matches!(self.peek_byte(), Some(b'e' | b'E')) {
            self.pos += 1;
            if matches!(self.peek_byte(), Some(b'+' | b'-')) {
                self.pos += 1;
            }
        }
        self.eat_while(|b| is_ident_char(b) || b == b'.');
        let text = &self.src[start..self.pos];
        let span = Span::new(start, self.pos);
        let value = if well_formed(text.as_bytes()) {
            text.parse::<f64>().ok()
        } else {
            None
        };
        match value {
            Some(v) => Ok(Token {
                tok: Tok::Num(v),
                span,
            }),
            None => Err(ParseError {
                kind: ParseErrorKind::BadNumber(text.to_string()),
                span,
            }),
        }
    }
}

/// `digits [. digits] [e [+-] digits]` with at least one mantissa digit;
/// checked here because `str::parse` also accepts `inf`, `nan`, etc.
fn well_formed(s: &[u8]) -> bool {
    let digits = |i: &mut usize| {
        let from = *i;
        while s.get(*i).is_some_and(u8::is_ascii_digit) {
            *i += 1;
        }
        *i - from
    };
    let mut i = 0;
    let mut mantissa = digits(&mut i);
    if s.get(i) == Some(&b'.') {
        i += 1;
        mantissa += digits(&mut i);
    }
    if mantissa == 0 {
        return false;
    }
    if matches!(s.get(i), Some(b'e' | b'E')) {
        i += 1;
        if matches!(s.get(i), Some(b'+' | b'-')) {
            i += 1;
        }
        if digits(&mut i) == 0 {
            return false;
        }
    }
    i == s.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all(src: &str) -> Result<Vec<Tok<'_>>, ParseError> {
        let mut lx = Lexer::new(src);
        let mut out = Vec::new();
        loop {
            let t = lx.next_token()?;
            if t.tok == Tok::End {
                return Ok(out);
            }
            out.push(t.tok);
        }
    }

    #[test]
    fn numbers_match_std_parse() {
        for s in [
            "3",
            "0.3",
            ".5",
            "1e-7",
            "2.575E-05",
            "5.322e-13",
            "1.",
            "1E+5",
            "1.e5",
            "123456789012345678901234567890",
            "0.1000000000000000055511151231257827",
            "1e400",
            "4.9e-324",
        ] {
            let expect: f64 = s.parse().unwrap();
            match all(s).unwrap().as_slice() {
                [Tok::Num(v)] => assert_eq!(v.to_bits(), expect.to_bits(), "{s}"),
                other => panic!("{s}: {other:?}"),
            }
        }
    }

    #[test]
    fn bad_numbers() {
        for s in ["1e", "1.2.3", ".", "1e+", "2x", "1e5e5", "..5", "3_0"] {
            let err = all(s).unwrap_err();
            assert_eq!(err.kind, ParseErrorKind::BadNumber(s.to_string()), "{s}");
            assert_eq!(err.span, Span::new(0, s.len()));
        }
    }

    #[test]
    fn tokens_and_spans() {
        let src = " x_dot1*(2-\tb)^c/+\n";
        let toks = all(src).unwrap();
        assert_eq!(
            toks,
            vec![
                Tok::Ident("x_dot1"),
                Tok::Star,
                Tok::LParen,
                Tok::Num(2.0),
                Tok::Minus,
                Tok::Ident("b"),
                Tok::RParen,
                Tok::Caret,
                Tok::Ident("c"),
                Tok::Slash,
                Tok::Plus,
            ]
        );
        let mut lx = Lexer::new("  abc ");
        assert_eq!(lx.next_token().unwrap().span, Span::new(2, 5));
        assert_eq!(lx.next_token().unwrap().span, Span::new(6, 6));
    }

    #[test]
    fn exponent_sign_not_swallowed_without_e() {
        assert_eq!(
            all("2-1").unwrap(),
            vec![Tok::Num(2.0), Tok::Minus, Tok::Num(1.0)]
        );
        assert_eq!(
            all("2e3-1").unwrap(),
            vec![Tok::Num(2000.0), Tok::Minus, Tok::Num(1.0)]
        );
    }

    #[test]
    fn unexpected_chars_have_char_spans() {
        let err = all("x $").unwrap_err();
        assert_eq!(err.kind, ParseErrorKind::UnexpectedChar('$'));
        assert_eq!(err.span, Span::new(2, 3));
        let err = all("é").unwrap_err();
        assert_eq!(err.kind, ParseErrorKind::UnexpectedChar('é'));
        assert_eq!(err.span, Span::new(0, 2));
    }

    #[test]
    fn eat_lparen_restores_position() {
        let mut lx = Lexer::new("sin  (x");
        assert_eq!(lx.next_token().unwrap().tok, Tok::Ident("sin"));
        assert_eq!(lx.eat_lparen(), Some(Span::new(5, 6)));
        let mut lx = Lexer::new("a  + b");
        lx.next_token().unwrap();
        assert_eq!(lx.eat_lparen(), None);
        assert_eq!(lx.next_token().unwrap().span, Span::new(3, 4));
    }
}
