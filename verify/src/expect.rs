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

use vocesc_core::model::verify::ExpectEntry;
use vocesc_core::{Model, SourceLocation};

use crate::checks::{CheckResult, Verdict, CHECK_IDS};

/// A located problem in the `[verify]` table. Core reads the table (so unknown fields and wrong
/// types are core's located errors); this is what verify refuses in a well-formed table.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{location}: {kind}")]
pub struct ExpectError {
    /// Where (boxed, like `kind`, so results carrying this error stay small).
    pub location: Box<SourceLocation>,
    /// What.
    pub kind: Box<ExpectErrorKind>,
}

/// What is wrong with a `[verify.expect.<check>]` table.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ExpectErrorKind {
    /// The table names no check.
    #[error("unknown check `{check}` in [verify.expect]; the checks are {}", CHECK_IDS.join(", "))]
    UnknownCheck {
        /// The name given.
        check: String,
    },
    /// A verdict other than "fail".
    #[error("verdict must be \"fail\" (only failures are declared), got {verdict:?}")]
    Verdict {
        /// The verdict given.
        verdict: String,
    },
    /// An empty reason.
    #[error("reason must not be empty")]
    EmptyReason,
    /// Neither `at_least` nor `at_most`.
    #[error(
        "an expected failure needs at least one bound (at_least or at_most) on the measured numbers"
    )]
    NoBounds,
    /// A bound on a number the check does not report.
    #[error("check `{check}` reports no number `{name}`; it reports {}", reported.join(", "))]
    UnknownNumber {
        /// The check.
        check: String,
        /// The number bounded.
        name: String,
        /// The numbers the check reports.
        reported: Vec<String>,
    },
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
    /// Where the bound is written.
    pub location: SourceLocation,
}

/// A declared expected failure of one check.
#[derive(Clone, Debug)]
pub struct Expectation {
    /// Check id.
    pub check: String,
    /// Why the failure is expected.
    pub reason: String,
    /// Bounds the numbers must stay beyond, by name (at_least before at_most).
    pub bounds: Vec<Bound>,
    /// Where the table is.
    pub location: SourceLocation,
}

/// Every expectation of a model file.
#[derive(Clone, Debug, Default)]
pub struct Expectations {
    /// By check id.
    pub list: Vec<Expectation>,
}

fn error(location: &SourceLocation, kind: ExpectErrorKind) -> ExpectError {
    ExpectError {
        location: Box::new(location.clone()),
        kind: Box::new(kind),
    }
}

impl Expectation {
    /// One `[verify.expect.<check>]` table as core read it.
    fn of(entry: &ExpectEntry) -> Result<Expectation, ExpectError> {
        let check = &entry.check.value;
        if !CHECK_IDS.contains(&check.as_str()) {
            return Err(error(
                &entry.location,
                ExpectErrorKind::UnknownCheck {
                    check: check.clone(),
                },
            ));
        }
        if entry.verdict.value != "fail" {
            return Err(error(
                &entry.verdict.location,
                ExpectErrorKind::Verdict {
                    verdict: entry.verdict.value.clone(),
                },
            ));
        }
        if entry.reason.value.trim().is_empty() {
            return Err(error(&entry.reason.location, ExpectErrorKind::EmptyReason));
        }
        let mut bounds = Vec::new();
        for (map, at_least) in [(&entry.at_least, true), (&entry.at_most, false)] {
            let mut sorted: Vec<_> = map.iter().collect();
            sorted.sort_by(|a, b| a.0.value.cmp(&b.0.value));
            for (name, v) in sorted {
                bounds.push(Bound {
                    name: name.value.clone(),
                    value: v.value,
                    at_least,
                    location: v.location.clone(),
                });
            }
        }
        if bounds.is_empty() {
            return Err(error(&entry.location, ExpectErrorKind::NoBounds));
        }
        Ok(Expectation {
            check: check.clone(),
            reason: entry.reason.value.clone(),
            bounds,
            location: entry.location.clone(),
        })
    }
}

impl Expectations {
    /// The expectations of `model`'s `[verify]` section (typed and located by core), in the
    /// order of their check ids.
    pub fn of(model: &Model) -> Result<Expectations, ExpectError> {
        let Some(section) = &model.verify else {
            return Ok(Expectations::default());
        };
        let mut entries: Vec<&ExpectEntry> = section.expect.iter().collect();
        entries.sort_by(|a, b| a.check.value.cmp(&b.check.value));
        let list = entries
            .into_iter()
            .map(Expectation::of)
            .collect::<Result<_, _>>()?;
        Ok(Expectations { list })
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
                    return Err(error(
                        &b.location,
                        ExpectErrorKind::UnknownNumber {
                            check: e.check.clone(),
                            name: b.name.clone(),
                            reported: r.numbers.iter().map(|(n, _)| n.clone()).collect(),
                        },
                    ));
                }
            }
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
