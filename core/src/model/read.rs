//! Reading one value of a raw model file: [`Cx`] turns a TOML span into file, line and column, so
//! every check here (a scalar evaluated from parameters, a count in range, a name in scope) fails
//! with an error pointing at the value.

use std::ops::Range;

use toml::Spanned;

use super::schema::{RawScalar, SScalar, SVec};
use super::{Expr, Located, Parameter, Value};
use crate::error::{Error, ModelError, Result, SourceLocation};
use crate::expr::{self, Func};

/// Where the raw file came from: every error is located through it.
pub(super) struct Cx<'a> {
    /// The file's name, for messages.
    pub(super) file: &'a str,
    /// The file's text.
    pub(super) src: &'a str,
    /// Coordinate and velocity names as written, so constants that use them get a clear message.
    pub(super) vars: Vec<String>,
}

impl Cx<'_> {
    pub(super) fn location(&self, span: Range<usize>) -> SourceLocation {
        SourceLocation::from_span(self.file, self.src, span.start, span.end)
    }

    pub(super) fn err(&self, span: Range<usize>, message: impl Into<String>) -> Error {
        ModelError {
            location: self.location(span),
            message: message.into(),
        }
        .into()
    }

    /// Byte offset where the text of a TOML string value starts, if offsets inside the string map
    /// one-to-one to the file (no escapes); otherwise `None` and errors point at the value.
    fn string_body(&self, span: &Range<usize>) -> Option<usize> {
        let raw = self.src.get(span.clone())?;
        let (open, basic) = if raw.starts_with("\"\"\"") {
            (3, true)
        } else if raw.starts_with("'''") {
            (3, false)
        } else if raw.starts_with('"') {
            (1, true)
        } else if raw.starts_with('\'') {
            (1, false)
        } else {
            return None;
        };
        if basic && raw.contains('\\') {
            return None;
        }
        let mut start = span.start + open;
        // TOML drops a newline right after the opening delimiter of a multi-line string.
        if open == 3 {
            if self.src[start..].starts_with("\r\n") {
                start += 2;
            } else if self.src[start..].starts_with('\n') {
                start += 1;
            }
        }
        Some(start)
    }

    /// Parse the expression in a spanned string; errors point inside the string.
    pub(super) fn parse_expr(&self, s: &Spanned<String>, what: &str) -> Result<expr::Parsed> {
        let span = s.span();
        expr::parse(s.get_ref()).map_err(|e| {
            let inner = self.inner_span(&span, e.span.start, e.span.end);
            self.err(inner, format!("{what}: {e}"))
        })
    }

    fn inner_span(&self, span: &Range<usize>, start: usize, end: usize) -> Range<usize> {
        match self.string_body(span) {
            Some(body) => (body + start)..(body + end.max(start + 1)),
            None => span.clone(),
        }
    }
}

/// What names an expression may use, for messages and checks.
pub(super) struct Scope<'a> {
    /// The parameters defined so far.
    pub(super) parameters: &'a [Parameter],
    /// Coordinate names.
    pub(super) positions: &'a [String],
    /// Velocity names (`<q>_dot`).
    pub(super) velocities: Vec<String>,
    /// Whether velocities are allowed (f) or not (J).
    pub(super) allow_velocities: bool,
    /// Whether coordinates are allowed at all (not in gains or parameters).
    pub(super) allow_positions: bool,
}

impl Scope<'_> {
    fn known(&self, name: &str) -> bool {
        name == "pi"
            || self.parameters.iter().any(|p| p.name == name)
            || (self.allow_positions && self.positions.iter().any(|q| q == name))
            || (self.allow_velocities && self.velocities.iter().any(|v| v == name))
    }

    fn describe(&self) -> String {
        let mut parts = Vec::new();
        let params: Vec<&str> = self.parameters.iter().map(|p| p.name.as_str()).collect();
        parts.push(if params.is_empty() {
            "no parameters".to_string()
        } else {
            format!("parameters {}", list(&params))
        });
        if self.allow_positions {
            let mut vars: Vec<&str> = self.positions.iter().map(String::as_str).collect();
            if self.allow_velocities {
                vars.extend(self.velocities.iter().map(String::as_str));
            }
            parts.push(format!("variables {}", list(&vars)));
        }
        parts.push("`pi`".into());
        parts.join("; ")
    }
}

/// Names as a short, quoted list for messages (the first 12, then how many more).
pub(super) fn list(names: &[&str]) -> String {
    const SHOWN: usize = 12;
    let mut s: Vec<String> = names.iter().take(SHOWN).map(|n| format!("`{n}`")).collect();
    if names.len() > SHOWN {
        s.push(format!("… ({} more)", names.len() - SHOWN));
    }
    s.join(", ")
}

/// Check every symbol of `parsed` against `scope`.
pub(super) fn check_names(
    cx: &Cx,
    s: &Spanned<String>,
    parsed: &expr::Parsed,
    scope: &Scope,
    what: &str,
) -> Result<()> {
    for (name, span) in &parsed.symbols {
        if scope.known(name) {
            continue;
        }
        let at = cx.inner_span(&s.span(), span.start, span.end);
        let message = if !scope.allow_velocities && scope.velocities.iter().any(|v| v == name) {
            format!("{what} must depend on positions and parameters only, but uses the velocity `{name}`")
        } else if !scope.allow_positions
            && (scope.positions.iter().any(|v| v == name)
                || scope.velocities.iter().any(|v| v == name))
        {
            format!("{what} must be a constant (numbers, parameters, `pi`), but uses the variable `{name}`")
        } else {
            format!(
                "unknown name `{name}` in {what}; expected one of: {}",
                scope.describe()
            )
        };
        return Err(cx.err(at, message));
    }
    Ok(())
}

/// Letters, digits and `_`, not starting with a digit.
fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// Check a name the file defines (a parameter or a coordinate): an identifier, not reserved, not
/// taken.
pub(super) fn check_new_name(
    cx: &Cx,
    name: &Spanned<String>,
    kind: &str,
    taken: &[&str],
) -> Result<()> {
    let n = name.get_ref();
    if !is_identifier(n) {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is not an identifier (letters, digits and `_`, not starting with a digit)"),
        ));
    }
    if n == "pi"
        || n == "t"
        || Func::from_name(n).is_some()
        || crate::expr::PAIR_FUNCTIONS.contains(&n.as_str())
    {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is reserved (`pi`, `t` and function names)"),
        ));
    }
    if taken.contains(&n.as_str()) {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is already used by a parameter, coordinate or velocity"),
        ));
    }
    Ok(())
}

/// Evaluate a scalar (number or expression of parameters) to a finite value.
pub(super) fn scalar(cx: &Cx, s: &SScalar, params: &[Parameter], what: &str) -> Result<Value> {
    let span = s.span();
    let (expr, value) = match s.get_ref() {
        RawScalar::Num(v) => (Expr::Num(*v), *v),
        RawScalar::Expr(text) => {
            let spanned = Spanned::new(span.clone(), text.clone());
            let parsed = cx.parse_expr(&spanned, what)?;
            let scope = Scope {
                parameters: params,
                positions: &cx.vars,
                velocities: Vec::new(),
                allow_velocities: false,
                allow_positions: false,
            };
            check_names(cx, &spanned, &parsed, &scope, what)?;
            let env = |n: &str| params.iter().find(|p| p.name == n).map(|p| p.value);
            let v = parsed
                .expr
                .eval(&env)
                .map_err(|name| cx.err(span.clone(), format!("{what}: unknown name `{name}`")))?;
            (parsed.expr, v)
        }
    };
    if !value.is_finite() {
        return Err(cx.err(
            span,
            format!("{what} must be a finite number, but evaluates to {value}"),
        ));
    }
    Ok(Value { expr, value })
}

/// One scalar per coordinate ([`scalar`] each), `what[i]` in messages.
pub(super) fn scalar_vec(
    cx: &Cx,
    v: &SVec<RawScalar>,
    n: usize,
    params: &[Parameter],
    what: &str,
) -> Result<Vec<Value>> {
    if v.get_ref().len() != n {
        return Err(cx.err(
            v.span(),
            format!(
                "{what} has {} entries, expected {n} (one per coordinate)",
                v.get_ref().len()
            ),
        ));
    }
    v.get_ref()
        .iter()
        .enumerate()
        .map(|(i, s)| scalar(cx, s, params, &format!("{what}[{}]", i + 1)))
        .collect()
}

/// An integer in `min..=max`.
pub(super) fn positive_int(
    cx: &Cx,
    v: &Spanned<i64>,
    what: &str,
    min: i64,
    max: i64,
) -> Result<u64> {
    let x = *v.get_ref();
    if x < min || x > max {
        return Err(cx.err(
            v.span(),
            format!("{what} must be an integer between {min} and {max}, got {x}"),
        ));
    }
    Ok(x as u64)
}

/// A finite positive number.
pub(super) fn positive_float(cx: &Cx, v: &Spanned<f64>, what: &str) -> Result<f64> {
    let x = *v.get_ref();
    if !(x.is_finite() && x > 0.0) {
        return Err(cx.err(
            v.span(),
            format!("{what} must be a finite positive number, got {x}"),
        ));
    }
    Ok(x)
}

/// Locate a spanned value.
pub(super) fn located<T: Clone>(cx: &Cx, s: &Spanned<T>) -> Located<T> {
    Located {
        value: s.get_ref().clone(),
        location: cx.location(s.span()),
    }
}
