//! The `[verify]` section of a model file: expectations that the verify tool checks against its
//! results. Core reads and locates it (so a typo is reported at its line and column, and no TOML
//! type crosses into other crates); what each check and number means is verify's business.
//!
//! ```toml
//! [verify.expect.closed_form]        # a check id
//! verdict = "fail"
//! reason = "why this is a real finding"
//! at_least = { max_rel_diff = 10 }   # numbers that must stay at or beyond these bounds
//! at_most = { order_1w_2w = 0.3 }
//! ```

use crate::error::SourceLocation;

/// A value with the place in the model file where it was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Located<T> {
    /// The value.
    pub value: T,
    /// Where it was written.
    pub location: SourceLocation,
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
    /// `at_least = { name = value, ... }`, in file order.
    pub at_least: Vec<(Located<String>, Located<f64>)>,
    /// `at_most = { name = value, ... }`, in file order.
    pub at_most: Vec<(Located<String>, Located<f64>)>,
}

/// The `[verify]` section.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct VerifySection {
    /// The `[verify.expect.*]` tables, in file order.
    pub expect: Vec<ExpectEntry>,
}
