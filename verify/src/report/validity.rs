//! The validity indicators ([`crate::validity`]) in the text and JSON reports.

use std::fmt::Write;

use serde_json::{json, Value};

use crate::number::g;
use crate::validity::{Reading, Validity, FAILS_FROM, HOLDS_BELOW};

/// The text block, printed after the derivation and before the checks.
pub fn text(v: &Validity) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "  validity of first-order averaging at ω = {} (T = 2π/ω = {} s; period × rate of the \
         field pulled back along the dither; < {HOLDS_BELOW}: holds, ≥ {FAILS_FROM}: does not \
         hold):",
        g(v.omega),
        g(v.period)
    );
    let width = v
        .terms
        .iter()
        .map(|t| t.name.chars().count())
        .max()
        .unwrap_or(0);
    for (i, t) in v.terms.iter().enumerate() {
        let pad = width - t.name.chars().count();
        let _ = writeln!(
            out,
            "    {}{} = {}  ({}){}",
            t.name,
            " ".repeat(pad),
            g(t.value),
            t.at,
            if i == v.largest { "  ← largest" } else { "" }
        );
    }
    let _ = writeln!(out, "    reading: {}", v.reading);
    out
}

/// The `"validity"` object of the JSON report.
pub fn json(v: &Validity) -> Value {
    let (reading, term, also) = match &v.reading {
        Reading::Holds => ("holds", None, Vec::new()),
        Reading::Marginal { term } => ("marginal", Some(*term), Vec::new()),
        Reading::DoesNotHold { term, also } => ("does_not_hold", Some(*term), also.clone()),
    };
    json!({
        "omega": v.omega,
        "period": v.period,
        "terms": v.terms.iter().map(|t| json!({
            "id": t.id,
            "name": t.name,
            "value": t.value,
            "at": t.at,
        })).collect::<Vec<_>>(),
        "largest": v.terms[v.largest].id,
        "largest_value": v.largest_value(),
        "reading": reading,
        "because": term,
        "also": also,
        "text": v.reading.to_string(),
        "thresholds": { "holds_below": HOLDS_BELOW, "fails_from": FAILS_FROM },
    })
}
