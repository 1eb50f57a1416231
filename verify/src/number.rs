//! How verify prints a number in its messages and reports: four decimals between 10⁻³ and 10⁵,
//! else four significant digits in exponent form.

/// Format a number for reports.
pub(crate) fn g(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}
