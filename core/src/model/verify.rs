//! The `[verify]` section of a model file: expectations that the verify tool checks against its
//! results (declared failures with pinned numbers, and pinned equations). Core only reads and
//! locates them, so a typo is reported at its line and column and no TOML type crosses into
//! other crates; what each check, sub-criterion and number means is verify's business. The
//! format is in models/README.md and docs/models.md.

use super::read::{located, Cx};
use super::schema::RawVerify;
use crate::error::{Result, SourceLocation};

/// A value with the place in the model file where it was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Located<T> {
    /// The value.
    pub value: T,
    /// Where it was written.
    pub location: SourceLocation,
}

/// One `numbers = { name = { value = .., rel = .., abs = .. } }` entry.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpectedNumber {
    /// The number's name (as the check reports it).
    pub name: Located<String>,
    /// The measured value.
    pub value: Located<f64>,
    /// Relative tolerance (a fraction of |value|), if given.
    pub rel: Option<Located<f64>>,
    /// Absolute tolerance, if given.
    pub abs: Option<Located<f64>>,
}

/// One `[verify.expect.<check>]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpectEntry {
    /// The check id (the table's key).
    pub check: Located<String>,
    /// Where the whole table is.
    pub location: SourceLocation,
    /// `verdict = "..."`.
    pub verdict: Located<String>,
    /// `reason = "..."`.
    pub reason: Located<String>,
    /// `failing = [...]`: the sub-criteria declared to fail, in file order (`None` if absent).
    pub failing: Option<Located<Vec<Located<String>>>>,
    /// `numbers = { ... }`, in file order.
    pub numbers: Vec<ExpectedNumber>,
}

/// One table of pinned equations: `[verify.expect.averaged]`, `[verify.expect.exact_average]`
/// or `[verify.expect.ad<j>]`, each line `state = "expression"` in the model syntax.
#[derive(Clone, Debug, PartialEq)]
pub struct PinTable {
    /// What is pinned: `averaged`, `exact_average` or `ad<j>` (the table's key).
    pub what: Located<String>,
    /// Where the whole table is.
    pub location: SourceLocation,
    /// (state name, expression as written), in file order.
    pub pins: Vec<(Located<String>, Located<String>)>,
}

/// Whether `[verify.expect.<name>]` pins equations rather than declaring a check's failure.
pub fn pins_equations(name: &str) -> bool {
    matches!(name, "averaged" | "exact_average")
        || name
            .strip_prefix("ad")
            .is_some_and(|j| !j.is_empty() && j.bytes().all(|b| b.is_ascii_digit()))
}

/// The `[verify]` section.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct VerifySection {
    /// The `[verify.expect.<check>]` tables, in file order.
    pub expect: Vec<ExpectEntry>,
    /// The pinned equations, in file order.
    pub pins: Vec<PinTable>,
}

/// The typed `[verify]` section. The removed one-sided bounds are refused with the form that
/// replaced them.
pub(super) fn build_verify(cx: &Cx, raw: &RawVerify) -> Result<VerifySection> {
    let mut expect = Vec::with_capacity(raw.expect.len());
    let mut pins = Vec::new();
    for (check, table) in &raw.expect {
        let t = table.get_ref();
        if pins_equations(check.get_ref()) {
            let fields = [
                ("verdict", t.verdict.as_ref().map(|v| v.span())),
                ("reason", t.reason.as_ref().map(|v| v.span())),
                ("failing", t.failing.as_ref().map(|v| v.span())),
                ("at_least", t.at_least.as_ref().map(|v| v.span())),
                ("at_most", t.at_most.as_ref().map(|v| v.span())),
            ];
            if let Some((key, Some(span))) = fields.into_iter().find(|(_, s)| s.is_some()) {
                return Err(cx.err(
                    span,
                    format!(
                        "[verify.expect.{}] pins equations, `state = \"expression\"`; `{key}` \
                         belongs to a check's table",
                        check.get_ref()
                    ),
                ));
            }
            if let Some((name, _)) = t.numbers.first() {
                return Err(cx.err(
                    name.span(),
                    "numbers belong to a check's table, not to pinned equations",
                ));
            }
            if t.pins.is_empty() {
                return Err(cx.err(
                    table.span(),
                    format!(
                        "[verify.expect.{}] pins no equation; expected lines `state = \"expression\"`",
                        check.get_ref()
                    ),
                ));
            }
            pins.push(PinTable {
                what: located(cx, check),
                location: cx.location(table.span()),
                pins: t
                    .pins
                    .iter()
                    .map(|(k, v)| (located(cx, k), located(cx, v)))
                    .collect(),
            });
            continue;
        }
        if let Some((key, _)) = t.pins.first() {
            return Err(cx.err(
                key.span(),
                format!(
                    "unknown field `{}`, expected `verdict`, `reason`, `failing` or `numbers` \
                     (pinned equations go in [verify.expect.averaged], \
                     [verify.expect.exact_average] or [verify.expect.ad<j>])",
                    key.get_ref()
                ),
            ));
        }
        let (Some(verdict), Some(reason)) = (&t.verdict, &t.reason) else {
            return Err(cx.err(
                table.span(),
                format!(
                    "missing field `{}` in [verify.expect.{}]",
                    if t.verdict.is_none() {
                        "verdict"
                    } else {
                        "reason"
                    },
                    check.get_ref()
                ),
            ));
        };
        for (key, old) in [("at_least", &t.at_least), ("at_most", &t.at_most)] {
            if let Some(old) = old {
                return Err(cx.err(
                    old.span(),
                    format!(
                        "`{key}` was removed: declare each number with its measured value and a \
                         two-sided tolerance, `numbers = {{ name = {{ value = <measured>, rel = \
                         0.05 }} }}` (or `abs = ..`), and list the failing sub-criteria, \
                         `failing = [\"..\"]`"
                    ),
                ));
            }
        }
        expect.push(ExpectEntry {
            check: located(cx, check),
            location: cx.location(table.span()),
            verdict: located(cx, verdict),
            reason: located(cx, reason),
            failing: t.failing.as_ref().map(|f| Located {
                value: f.get_ref().iter().map(|s| located(cx, s)).collect(),
                location: cx.location(f.span()),
            }),
            numbers: t
                .numbers
                .iter()
                .map(|(name, n)| {
                    let n = n.get_ref();
                    ExpectedNumber {
                        name: located(cx, name),
                        value: located(cx, &n.value),
                        rel: n.rel.as_ref().map(|v| located(cx, v)),
                        abs: n.abs.as_ref().map(|v| located(cx, v)),
                    }
                })
                .collect(),
        });
    }
    Ok(VerifySection { expect, pins })
}
