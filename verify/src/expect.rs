//! Expectations declared in a model file's `[verify]` table, and the outcome of each check
//! against them.
//!
//! ```toml
//! [verify.expect.closed_form]          # a check id: brackets, closed_form, trajectories,
//! verdict = "fail"                     #   equilibrium, assumptions; only "fail" is accepted
//! reason = "why this is a real finding"
//! at_least = { max_rel_diff = 0.5 }    # numbers that must stay at or beyond these bounds
//! at_most = { order_1w_2w = 0.3 }
//! ```
//!
//! A declared failure is accepted only while the check still fails and every bound holds; if the
//! check passes (the failure disappeared) or a number moves past its bound, verify fails.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;
use vocesc_core::{Model, SourceLocation};

use crate::checks::{CheckResult, Verdict, CHECK_IDS};

/// A located problem in the `[verify]` table.
#[derive(Debug, thiserror::Error)]
#[error("{location}: {message}")]
pub struct ExpectError {
    /// Where.
    pub location: SourceLocation,
    /// What.
    pub message: String,
}

#[derive(Deserialize)]
struct RawFile {
    #[serde(default)]
    verify: Option<RawVerify>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVerify {
    #[serde(default)]
    expect: BTreeMap<String, Spanned<RawExpect>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExpect {
    verdict: Spanned<String>,
    reason: Spanned<String>,
    #[serde(default)]
    at_least: BTreeMap<String, Spanned<f64>>,
    #[serde(default)]
    at_most: BTreeMap<String, Spanned<f64>>,
}

/// A bound on one named number of a check.
#[derive(Clone, Debug)]
pub struct Bound {
    /// The number's name.
    pub name: String,
    /// The bound.
    pub value: f64,
    /// `true`: the number must be ≥ value; `false`: ≤ value.
    pub at_least: bool,
    span: (usize, usize),
}

/// A declared expected failure of one check.
#[derive(Clone, Debug)]
pub struct Expectation {
    /// Check id.
    pub check: String,
    /// Why the failure is expected.
    pub reason: String,
    /// Bounds the numbers must stay beyond.
    pub bounds: Vec<Bound>,
    span: (usize, usize),
}

/// Every expectation of a model file.
#[derive(Clone, Debug, Default)]
pub struct Expectations {
    /// By check.
    pub list: Vec<Expectation>,
    file: String,
    source: String,
}

impl Expectations {
    /// Read the `[verify]` table of `model` (from its source text, so errors are located).
    pub fn of(model: &Model) -> Result<Expectations, ExpectError> {
        let mut out = Expectations {
            list: Vec::new(),
            file: model.file.clone(),
            source: model.source.clone(),
        };
        if model.verify.is_none() {
            return Ok(out);
        }
        let raw: RawFile = toml::from_str(&model.source).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            out.error(
                (span.start, span.end),
                e.message().trim().replace('\n', "; "),
            )
        })?;
        let Some(verify) = raw.verify else {
            return Ok(out);
        };
        for (check, spanned) in verify.expect {
            let span = (spanned.span().start, spanned.span().end);
            let raw = spanned.into_inner();
            if !CHECK_IDS.contains(&check.as_str()) {
                return Err(out.error(
                    span,
                    format!(
                        "unknown check `{check}` in [verify.expect]; the checks are {}",
                        CHECK_IDS.join(", ")
                    ),
                ));
            }
            if raw.verdict.get_ref() != "fail" {
                let s = raw.verdict.span();
                return Err(out.error(
                    (s.start, s.end),
                    format!(
                        "verdict must be \"fail\" (only failures are declared), got {:?}",
                        raw.verdict.get_ref()
                    ),
                ));
            }
            if raw.reason.get_ref().trim().is_empty() {
                let s = raw.reason.span();
                return Err(out.error((s.start, s.end), "reason must not be empty".into()));
            }
            let mut bounds = Vec::new();
            for (map, at_least) in [(raw.at_least, true), (raw.at_most, false)] {
                for (name, v) in map {
                    let s = v.span();
                    bounds.push(Bound {
                        name,
                        value: *v.get_ref(),
                        at_least,
                        span: (s.start, s.end),
                    });
                }
            }
            if bounds.is_empty() {
                return Err(out.error(
                    span,
                    "an expected failure needs at least one bound (at_least or at_most) on the \
                     measured numbers"
                        .into(),
                ));
            }
            out.list.push(Expectation {
                check,
                reason: raw.reason.into_inner(),
                bounds,
                span,
            });
        }
        Ok(out)
    }

    fn error(&self, span: (usize, usize), message: String) -> ExpectError {
        ExpectError {
            location: SourceLocation::from_span(&self.file, &self.source, span.0, span.1),
            message,
        }
    }

    /// The expectation for a check.
    pub fn for_check(&self, id: &str) -> Option<&Expectation> {
        self.list.iter().find(|e| e.check == id)
    }

    /// Refuse bounds on numbers a check does not report.
    pub fn validate(&self, results: &[CheckResult]) -> Result<(), ExpectError> {
        for e in &self.list {
            let Some(r) = results.iter().find(|r| r.id == e.check) else {
                continue;
            };
            for b in &e.bounds {
                if r.number(&b.name).is_none() {
                    return Err(self.error(
                        b.span,
                        format!(
                            "check `{}` reports no number `{}`; it reports {}",
                            e.check,
                            b.name,
                            r.numbers
                                .iter()
                                .map(|(n, _)| n.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ));
                }
            }
            let _ = e.span;
        }
        Ok(())
    }
}

/// The outcome of a check after expectations.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Passed, nothing declared.
    Pass,
    /// Failed, nothing declared.
    Fail,
    /// Failed as declared, every bound holds.
    ExpectedFail,
    /// Declared to fail but passed.
    FailureDisappeared,
    /// Failed as declared but a number moved past its bound (description).
    BoundCrossed(String),
}

impl Outcome {
    /// Whether this outcome lets verify exit 0.
    pub fn ok(&self) -> bool {
        matches!(self, Outcome::Pass | Outcome::ExpectedFail)
    }

    /// Short label.
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Pass => "PASS",
            Outcome::Fail => "FAIL",
            Outcome::ExpectedFail => "EXPECTED FAIL",
            Outcome::FailureDisappeared => "FAIL (expected failure disappeared)",
            Outcome::BoundCrossed(_) => "FAIL (moved past declared bound)",
        }
    }
}

/// Apply the expectation (if any) to a result.
pub fn outcome(result: &CheckResult, expect: Option<&Expectation>) -> Outcome {
    match (result.verdict, expect) {
        (Verdict::Pass, None) => Outcome::Pass,
        (Verdict::Fail, None) => Outcome::Fail,
        (Verdict::Pass, Some(_)) => Outcome::FailureDisappeared,
        (Verdict::Fail, Some(e)) => {
            for b in &e.bounds {
                let v = result.number(&b.name).unwrap_or(f64::NAN);
                let holds = if b.at_least {
                    v >= b.value
                } else {
                    v <= b.value
                };
                if !holds {
                    return Outcome::BoundCrossed(format!(
                        "{} = {v:e}, declared {} {:e}",
                        b.name,
                        if b.at_least { "≥" } else { "≤" },
                        b.value
                    ));
                }
            }
            Outcome::ExpectedFail
        }
    }
}
