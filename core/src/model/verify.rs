//! The `[verify]` section of a model file: expectations that the verify tool checks against its
//! results. Core reads and locates it (so a typo is reported at its line and column, and no TOML
//! type crosses into other crates); what each check, sub-criterion and number means is verify's
//! business.
//!
//! ```toml
//! [verify.expect.trajectories]                 # a check id
//! verdict = "fail"
//! reason = "why this is a real finding, with the measured numbers"
//! failing = ["order_1w_2w", "order_2w_4w"]     # exactly the sub-criteria that fail
//! numbers = { max_q_error_4w = { value = 188.77, rel = 0.05 }, order_2w_4w = { value = -0.0024, abs = 0.05 } }
//! ```
//!
//! Pinned equations, which verify compares with its derivation by the exact normal form:
//!
//! ```toml
//! [verify.expect.averaged]                     # or exact_average, ad1, ad2, ...
//! u_hat = "k*a1*(x_desired - x)"               # state = expression, in the model syntax
//! ```
//!
//! Each number is its measured value with a two-sided tolerance (`rel`, relative to the value,
//! and/or `abs`). The one-sided `at_least` / `at_most` bounds of earlier versions are refused
//! with a located error that shows the form replacing them.

use crate::error::SourceLocation;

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
