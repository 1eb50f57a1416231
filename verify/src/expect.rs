//! Expectations declared in a model file's `[verify]` table, and the outcome of each check
//! against them.
//!
//! The one idea: a declared failure is two-sided. It is accepted only while the check fails in
//! exactly the declared way — the sub-criteria listed in `failing` fail, every other one holds,
//! and every declared number lies within value ± max(`abs`, `rel`·|value|) — so a fix shows up as
//! well as a regression. Names the check does not report are located errors (exit status 2). The
//! format, with an example, is in `docs/verify.md` and `models/README.md`.

use vocesc_core::model::verify::ExpectEntry;
use vocesc_core::{Model, SourceLocation};

use crate::checks::{g, CheckResult, Verdict, CHECK_IDS};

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
    /// No `numbers`.
    #[error(
        "an expected failure declares the measured numbers that show it, each with a tolerance: \
         numbers = {{ name = {{ value = <measured>, rel = 0.05 }} }}"
    )]
    NoNumbers,
    /// A number with neither `rel` nor `abs`.
    #[error(
        "number `{name}` needs a tolerance: rel = <fraction of |value|> and/or abs = <amount>"
    )]
    NoTolerance {
        /// The number.
        name: String,
    },
    /// A negative or non-finite tolerance.
    #[error("the tolerance of `{name}` must be a finite number ≥ 0, got {value}")]
    BadTolerance {
        /// The number.
        name: String,
        /// The tolerance given.
        value: f64,
    },
    /// `failing` absent or empty.
    #[error(
        "an expected failure lists the sub-criteria that fail: failing = [...]; check `{check}` \
         reports {}", criteria.join(", ")
    )]
    NoFailing {
        /// The check.
        check: String,
        /// The sub-criteria the check reports.
        criteria: Vec<String>,
    },
    /// A sub-criterion the check does not report.
    #[error("check `{check}` has no sub-criterion `{name}`; it reports {}", reported.join(", "))]
    UnknownCriterion {
        /// The check.
        check: String,
        /// The name given.
        name: String,
        /// The sub-criteria the check reports.
        reported: Vec<String>,
    },
    /// A number the check does not report.
    #[error("check `{check}` reports no number `{name}`; it reports {}", reported.join(", "))]
    UnknownNumber {
        /// The check.
        check: String,
        /// The number named.
        name: String,
        /// The numbers the check reports.
        reported: Vec<String>,
    },
}

/// One declared number: its measured value and a two-sided tolerance.
#[derive(Clone, Debug, PartialEq)]
pub struct ExpectedNumber {
    /// The number's name.
    pub name: String,
    /// The measured value.
    pub value: f64,
    /// Relative tolerance (fraction of |value|), 0 if not given.
    pub rel: f64,
    /// Absolute tolerance, 0 if not given.
    pub abs: f64,
    /// Where the number is declared.
    pub location: SourceLocation,
}

impl ExpectedNumber {
    /// The half-width of the interval: max(abs, rel·|value|).
    pub fn tolerance(&self) -> f64 {
        self.abs.max(self.rel * self.value.abs())
    }

    /// The interval [value − tolerance, value + tolerance].
    pub fn interval(&self) -> (f64, f64) {
        let t = self.tolerance();
        (self.value - t, self.value + t)
    }

    /// Whether a measured value agrees with the declaration. NaN agrees only with a declared
    /// NaN, ±∞ only with the same infinity.
    pub fn contains(&self, measured: f64) -> bool {
        if self.value.is_nan() {
            measured.is_nan()
        } else if self.value.is_infinite() {
            measured == self.value
        } else {
            (measured - self.value).abs() <= self.tolerance()
        }
    }
}

/// One side of a declared number's interval, as the reports print it: `value − tolerance` as
/// a lower bound (`at_least`), `value + tolerance` as an upper bound.
#[derive(Clone, Debug)]
pub struct Bound {
    /// The number's name.
    pub name: String,
    /// The bound.
    pub value: f64,
    /// `true`: the number must be ≥ value; `false`: ≤ value.
    pub at_least: bool,
    /// Where the number is declared.
    pub location: SourceLocation,
}

/// A declared expected failure of one check.
#[derive(Clone, Debug)]
pub struct Expectation {
    /// Check id.
    pub check: String,
    /// Why the failure is expected.
    pub reason: String,
    /// The sub-criteria declared to fail, with where each is written.
    pub failing: Vec<(String, SourceLocation)>,
    /// Where `failing = [...]` is (the table, if it is absent).
    pub failing_location: SourceLocation,
    /// The declared numbers, in file order.
    pub numbers: Vec<ExpectedNumber>,
    /// The same intervals as pairs of bounds (lower, upper), for reports.
    pub bounds: Vec<Bound>,
    /// Where the table is.
    pub location: SourceLocation,
}

impl Expectation {
    /// The declaration against what the check measured, for the text report: the sub-criteria
    /// declared to fail, then each declared number with its interval, the measured value and
    /// whether it lies inside, with the line where it is written.
    pub fn declared_text(&self, measured: &[(String, f64)]) -> Vec<String> {
        let failing = self
            .failing
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", ");
        let mut out = vec![format!(
            "declared failing (line {}): {failing}",
            self.failing_location.line
        )];
        for n in &self.numbers {
            let m = measured.iter().find(|(k, _)| *k == n.name).map(|(_, v)| *v);
            out.push(format!(
                "declared {} = {} ± {} (line {}): measured {}",
                n.name,
                g(n.value),
                g(n.tolerance()),
                n.location.line,
                match m {
                    Some(v) if n.contains(v) => format!("{}, inside", g(v)),
                    Some(v) => format!("{}, OUTSIDE", g(v)),
                    None => "nothing (the check did not report it)".into(),
                }
            ));
        }
        out
    }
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
        if entry.numbers.is_empty() {
            return Err(error(&entry.location, ExpectErrorKind::NoNumbers));
        }
        let mut numbers = Vec::new();
        for n in &entry.numbers {
            let name = &n.name.value;
            if n.rel.is_none() && n.abs.is_none() {
                return Err(error(
                    &n.name.location,
                    ExpectErrorKind::NoTolerance { name: name.clone() },
                ));
            }
            for t in [&n.rel, &n.abs].into_iter().flatten() {
                if !(t.value.is_finite() && t.value >= 0.0) {
                    return Err(error(
                        &t.location,
                        ExpectErrorKind::BadTolerance {
                            name: name.clone(),
                            value: t.value,
                        },
                    ));
                }
            }
            numbers.push(ExpectedNumber {
                name: name.clone(),
                value: n.value.value,
                rel: n.rel.as_ref().map_or(0.0, |v| v.value),
                abs: n.abs.as_ref().map_or(0.0, |v| v.value),
                location: n.name.location.clone(),
            });
        }
        let bounds = numbers
            .iter()
            .flat_map(|n| {
                let (lo, hi) = n.interval();
                [(lo, true), (hi, false)].map(|(value, at_least)| Bound {
                    name: n.name.clone(),
                    value,
                    at_least,
                    location: n.location.clone(),
                })
            })
            .collect();
        let (failing, failing_location) = match &entry.failing {
            Some(f) => (
                f.value
                    .iter()
                    .map(|s| (s.value.clone(), s.location.clone()))
                    .collect(),
                f.location.clone(),
            ),
            None => (Vec::new(), entry.location.clone()),
        };
        Ok(Expectation {
            check: check.clone(),
            reason: entry.reason.value.clone(),
            failing,
            failing_location,
            numbers,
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

    /// Refuse names a check does not report: sub-criteria in `failing`, numbers in `numbers`
    /// (and an empty `failing`). A check that could not be carried out reports neither, so its
    /// names are not judged here: [`outcome`] then fails, naming what is missing.
    pub fn validate(&self, results: &[CheckResult]) -> Result<(), ExpectError> {
        for e in &self.list {
            let Some(r) = results.iter().find(|r| r.id == e.check) else {
                continue;
            };
            if !r.carried_out() {
                continue;
            }
            let criteria: Vec<String> = r.criteria.iter().map(|c| c.id.to_string()).collect();
            if e.failing.is_empty() {
                return Err(error(
                    &e.failing_location,
                    ExpectErrorKind::NoFailing {
                        check: e.check.clone(),
                        criteria,
                    },
                ));
            }
            for (name, location) in &e.failing {
                if r.criterion_named(name).is_none() {
                    return Err(error(
                        location,
                        ExpectErrorKind::UnknownCriterion {
                            check: e.check.clone(),
                            name: name.clone(),
                            reported: criteria,
                        },
                    ));
                }
            }
            for n in &e.numbers {
                if r.number(&n.name).is_none() {
                    return Err(error(
                        &n.location,
                        ExpectErrorKind::UnknownNumber {
                            check: e.check.clone(),
                            name: n.name.clone(),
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
    /// Failed exactly as declared: the declared sub-criteria fail, the others hold, every
    /// number within its tolerance.
    ExpectedFail,
    /// Declared to fail but passed (description, located at the table).
    FailureDisappeared(String),
    /// Failed, but not as declared: each sub-criterion whose verdict differs from `failing`
    /// and each number outside its interval, located in the model file ("; "-separated).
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
            Outcome::FailureDisappeared(_) => "FAIL (expected failure disappeared)",
            Outcome::BoundCrossed(_) => "FAIL (differs from the declared expected failure)",
        }
    }

    /// What differs from the declaration, located (for the two failures of a declaration).
    pub fn description(&self) -> Option<&str> {
        match self {
            Outcome::FailureDisappeared(d) | Outcome::BoundCrossed(d) => Some(d),
            _ => None,
        }
    }
}

/// Every way `result` differs from `e`, each located in the model file.
pub fn differences(result: &CheckResult, e: &Expectation) -> Vec<String> {
    let mut out = Vec::new();
    for c in &result.criteria {
        match e.failing.iter().find(|(name, _)| name == c.id) {
            Some((_, at)) if c.holds => out.push(format!(
                "{at}: sub-criterion `{}` holds but is declared failing ({})",
                c.id, c.text
            )),
            None if !c.holds => out.push(format!(
                "{}: sub-criterion `{}` fails but is not declared in `failing` ({})",
                e.failing_location, c.id, c.text
            )),
            _ => {}
        }
    }
    for (name, at) in &e.failing {
        if result.criterion_named(name).is_none() {
            out.push(format!(
                "{at}: sub-criterion `{name}` was not evaluated (the check reports {})",
                result
                    .criteria
                    .iter()
                    .map(|c| c.id)
                    .collect::<Vec<_>>()
                    .join(", ")
            ));
        }
    }
    for n in &e.numbers {
        match result.number(&n.name) {
            Some(v) if n.contains(v) => {}
            Some(v) => {
                let (lo, hi) = n.interval();
                out.push(format!(
                    "{}: number `{}` = {} is {} the declared {} ± {} [{}, {}]",
                    n.location,
                    n.name,
                    g(v),
                    if v > hi {
                        "above"
                    } else if v < lo {
                        "below"
                    } else {
                        "outside"
                    },
                    g(n.value),
                    g(n.tolerance()),
                    g(lo),
                    g(hi)
                ));
            }
            None => out.push(format!(
                "{}: number `{}` was not reported",
                n.location, n.name
            )),
        }
    }
    out
}

/// Apply the expectation (if any) to a result.
pub fn outcome(result: &CheckResult, expect: Option<&Expectation>) -> Outcome {
    match (result.verdict, expect) {
        (Verdict::Pass, None) => Outcome::Pass,
        (Verdict::Fail, None) => Outcome::Fail,
        (Verdict::Pass, Some(e)) => {
            let mut d = vec![format!(
                "{}: check `{}` passes, declared to fail",
                e.location, e.check
            )];
            d.extend(differences(result, e));
            Outcome::FailureDisappeared(d.join("; "))
        }
        (Verdict::Fail, Some(e)) => {
            let d = differences(result, e);
            if d.is_empty() {
                Outcome::ExpectedFail
            } else {
                Outcome::BoundCrossed(d.join("; "))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn number(value: f64, rel: f64, abs: f64) -> ExpectedNumber {
        ExpectedNumber {
            name: "x".into(),
            value,
            rel,
            abs,
            location: SourceLocation::from_span("m.toml", "x", 0, 1),
        }
    }

    #[test]
    fn the_interval_is_two_sided_and_the_wider_tolerance_counts() {
        let n = number(100.0, 0.05, 1.0);
        assert_eq!(n.tolerance(), 5.0);
        assert!(n.contains(95.0) && n.contains(105.0) && n.contains(100.0));
        assert!(!n.contains(94.9) && !n.contains(105.1) && !n.contains(f64::NAN));
        let n = number(-0.002, 0.05, 0.05);
        assert_eq!(n.tolerance(), 0.05);
        assert!(n.contains(0.04) && !n.contains(0.06) && !n.contains(-0.06));
    }

    #[test]
    fn nan_and_infinity_agree_only_with_themselves() {
        assert!(number(f64::NAN, 0.0, 1.0).contains(f64::NAN));
        assert!(!number(f64::NAN, 0.0, 1.0).contains(0.0));
        assert!(number(f64::INFINITY, 0.05, 0.0).contains(f64::INFINITY));
        assert!(!number(f64::INFINITY, 0.05, 0.0).contains(1e300));
        assert!(!number(1.0, 0.05, 0.0).contains(f64::INFINITY));
    }

    #[test]
    fn the_text_shows_each_declared_number_against_the_measured_one() {
        let at = |line: usize| SourceLocation {
            line,
            ..SourceLocation::from_span("m.toml", "x", 0, 1)
        };
        let e = Expectation {
            check: "trajectories".into(),
            reason: "r".into(),
            failing: vec![("order_1w_2w".into(), at(7)), ("order_2w_4w".into(), at(7))],
            failing_location: at(7),
            numbers: vec![
                ExpectedNumber {
                    location: at(8),
                    ..number(100.0, 0.05, 0.0)
                },
                ExpectedNumber {
                    name: "y".into(),
                    location: at(9),
                    ..number(2.0, 0.0, 0.1)
                },
                ExpectedNumber {
                    name: "w".into(),
                    location: at(10),
                    ..number(1.0, 0.1, 0.0)
                },
            ],
            bounds: vec![],
            location: at(6),
        };
        let t = e.declared_text(&[("x".into(), 103.0), ("y".into(), 2.5)]);
        assert_eq!(
            t,
            [
                "declared failing (line 7): order_1w_2w, order_2w_4w",
                "declared x = 100.0000 ± 5.0000 (line 8): measured 103.0000, inside",
                "declared y = 2.0000 ± 0.1000 (line 9): measured 2.5000, OUTSIDE",
                "declared w = 1.0000 ± 0.1000 (line 10): measured nothing (the check did not report it)",
            ]
        );
    }
}
