//! The default view of a verification: the model, the derived averaged system, one line per
//! check with the number that decides it, and a verdict in plain words with its reason. The
//! full report (egg statistics, every number, sampled states, declarations) is
//! [`super::text`], shown with `--verbose` and kept in the JSON report.

use std::fmt::Write;

use crate::checks::{CheckResult, Verdict};
use crate::expect::Outcome;
use crate::validity::Reading;
use crate::{averaged_label, Verification};

/// ANSI colours, or none (not a terminal, or `NO_COLOR` set).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Style {
    /// Whether to colour the verdict labels.
    pub color: bool,
}

impl Style {
    /// Colours exactly when `stdout` is a terminal and `NO_COLOR` is unset or empty
    /// (<https://no-color.org>).
    pub fn detect() -> Style {
        use std::io::IsTerminal;
        let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
        Style {
            color: !no_color && std::io::stdout().is_terminal(),
        }
    }

    /// Plain text.
    pub const PLAIN: Style = Style { color: false };

    fn paint(&self, label: &str, code: &str) -> String {
        if self.color {
            format!("\x1b[{code}m{label}\x1b[0m")
        } else {
            label.to_string()
        }
    }

    fn outcome(&self, o: &Outcome) -> String {
        let (label, code) = match o {
            Outcome::Pass => ("PASS", "32"),
            Outcome::ExpectedFail => ("EXPECTED FAIL", "33"),
            _ => ("FAIL", "1;31"),
        };
        self.paint(label, code)
    }
}

/// The sub-criterion whose text decides the check's line: the first that fails, or, when all
/// hold, the one nearest its bound where that is known (the lower of two observed orders),
/// else the last recorded (the strictest: ad², the second doubling).
fn deciding(r: &CheckResult) -> Option<String> {
    if let Some(c) = r.criteria.iter().find(|c| !c.holds) {
        return Some(c.text.clone());
    }
    let lower = |a: &str, b: &str| match (r.number(a), r.number(b)) {
        (Some(x), Some(y)) if y < x => Some(b.to_string()),
        (Some(_), Some(_)) => Some(a.to_string()),
        _ => None,
    };
    let preferred = match r.id {
        "trajectories" => lower("order_1w_2w", "order_2w_4w"),
        "higher_order" => lower("lift2_order_1w_2w", "lift2_order_2w_4w"),
        "equilibrium" => Some("eigenvalues_stable".to_string()),
        "assumptions" => {
            return Some("A2: third q̇-derivatives of f ≡ 0; A3: ∇J ≠ 0 away from q*".into())
        }
        _ => None,
    };
    let by_id = preferred.and_then(|id| r.criteria.iter().find(|c| c.id == id));
    by_id.or_else(|| r.criteria.last()).map(|c| c.text.clone())
}

/// One line per check.
fn check_line(out: &mut String, r: &CheckResult, o: &Outcome, style: Style, width: usize) {
    let label = style.outcome(o);
    // Pad on the visible label, not the escape codes.
    let visible = match o {
        Outcome::Pass => 4,
        Outcome::ExpectedFail => 13,
        _ => 4,
    };
    let pad = " ".repeat(13 - visible);
    let why = match o {
        Outcome::FailureDisappeared(d) => format!(
            "expected failure disappeared: {}",
            d.split("; ").next().unwrap_or_default()
        ),
        Outcome::BoundCrossed(d) => format!(
            "differs from the declared expected failure: {}",
            d.split("; ").next().unwrap_or_default()
        ),
        _ => deciding(r).unwrap_or_default(),
    };
    let _ = writeln!(
        out,
        "  {}. {:<width$}  {label}{pad}  {why}",
        r.number,
        short_title(r.id),
    );
}

/// A check's name in the one-line view.
pub fn short_title(id: &str) -> &'static str {
    match id {
        "brackets" => "brackets",
        "closed_form" => "exact average",
        "trajectories" => "trajectories",
        "equilibrium" => "equilibrium",
        "assumptions" => "assumptions",
        "higher_order" => "higher order",
        "periodic_orbit" => "periodic orbit",
        _ => "check",
    }
}

/// The first sentence of a note.
fn first_sentence(s: &str) -> &str {
    match s.find(". ") {
        Some(i) => &s[..=i],
        None => s,
    }
}

/// The verdict in plain words: whether the paper's averaged system describes this plant
/// (checks 3 and 4, the paper's Corollary 1 and its equilibrium), and why; a defect found by
/// another check is named first.
pub fn verdict(v: &Verification) -> String {
    let find = |id: &str| v.results.iter().find(|(r, _)| r.id == id);
    // A structural zero first: no check can make ESC seek where the dither does not reach J.
    if let Some(u) = &v.derivation.unreached {
        return u.text();
    }
    if v.results.is_empty() {
        return "derived only (--derive-only): no numerical check was run".into();
    }
    // Outside the averaging regime (the validity indicators read "does not hold"), a "no" names
    // the regime.
    let outside = v
        .validity
        .as_ref()
        .is_some_and(|val| matches!(val.reading, Reading::DoesNotHold { .. }));
    let defects: Vec<&CheckResult> = v
        .results
        .iter()
        .filter(|(r, o)| !o.ok() && !r.undetermined && is_derivation(r.id))
        .map(|(r, _)| r)
        .collect();
    // A loop that does not run leaves nothing to compare: say so rather than blame the checks
    // that needed its trajectory (check 1 samples a box of its own and still finds defects).
    if let Some(why) = &v.base_failure {
        if defects.first().is_none_or(|r| r.id != "brackets") {
            return format!(
                "the paper's averaged system cannot be judged for this plant: the full loop does \
                 not run at these gains ({why}), so there is no trajectory to compare it with"
            );
        }
    }
    if let Some(r) = defects.first() {
        return format!(
            "verify found a defect: check {} ({}) fails ({}), so the derivation itself is in doubt",
            r.number,
            short_title(r.id),
            deciding(r).unwrap_or_default()
        );
    }
    let traj = find("trajectories").map(|(r, _)| r);
    let equi = find("equilibrium").map(|(r, _)| r);
    // The paper's claims: the closed form's convergence (not the lifted trajectory, which goes
    // beyond the paper) and a stable equilibrium.
    let all = |r: &CheckResult, ids: &[&str]| {
        ids.iter()
            .all(|id| r.criteria.iter().any(|c| c.id == *id && c.holds))
    };
    let t_holds = traj.map(|r| all(r, &["order_1w_2w", "order_2w_4w"]));
    let e_holds = equi.map(|r| all(r, &["equilibrium_found", "eigenvalues_stable"]));
    let head = "the paper's averaged system holds for this plant:";
    match (t_holds, e_holds) {
        (Some(true), Some(true)) => {
            let (t, e) = (traj.unwrap(), equi.unwrap());
            let g = |n: Option<f64>| n.map(crate::number::g).unwrap_or_default();
            let mut s = format!(
                "{head} yes — the loop approaches it as O(1/ω) (observed orders {}, {}) and its \
                 equilibrium is stable (largest Re λ = {})",
                g(t.number("order_1w_2w")),
                g(t.number("order_2w_4w")),
                g(e.number("max_real_eigenvalue"))
            );
            s.push_str(&beyond(v, &[]));
            s
        }
        (Some(t), Some(e)) => {
            let mut why = Vec::new();
            for (r, h) in [(traj.unwrap(), t), (equi.unwrap(), e)] {
                if !h {
                    why.push(match &r.note {
                        Some(n) => lowercase_first(first_sentence(n).trim_end_matches('.')),
                        None => deciding(r).unwrap_or_default(),
                    });
                }
            }
            let declared = v
                .results
                .iter()
                .filter(|(r, _)| matches!(r.id, "trajectories" | "equilibrium"))
                .any(|(_, o)| matches!(o, Outcome::ExpectedFail));
            let regime = match (&v.validity, declared) {
                (Some(val), false) if outside => {
                    format!("; the validity indicators read: averaging {}", val.reading)
                }
                _ => String::new(),
            };
            format!(
                "{head} no — {}{}{regime}{}",
                why.join("; and "),
                if declared {
                    " (declared in the model file)"
                } else {
                    ""
                },
                beyond(v, &["trajectories", "equilibrium"])
            )
        }
        _ => format!("{head} not decided (checks 3 and 4 did not both run)"),
    }
}

/// Whether a failure of check `id` puts the derivation itself in doubt: checks 1 and 2 set the
/// derivation against independent numerics. The others judge the plant (the paper's assumptions,
/// the loop against the averaged system, the O(1/ω²) theory at these gains).
fn is_derivation(id: &str) -> bool {
    matches!(id, "brackets" | "closed_form")
}

/// "; beyond that, check k (…) fails: …" for every failing check not in `skip` (empty: none).
fn beyond(v: &Verification, skip: &[&str]) -> String {
    let parts: Vec<String> = v
        .results
        .iter()
        .filter(|(r, _)| r.verdict == Verdict::Fail && !skip.contains(&r.id))
        .map(|(r, o)| {
            format!(
                "check {} ({}) {}: {}",
                r.number,
                short_title(r.id),
                if o.ok() { "fails as declared" } else { "fails" },
                deciding(r).unwrap_or_default()
            )
        })
        .collect();
    if parts.is_empty() {
        String::new()
    } else {
        format!("; beyond that, {}", parts.join("; "))
    }
}

/// `s` with its first letter in lower case (a sentence continued after a dash).
fn lowercase_first(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_lowercase().chain(c).collect(),
        None => String::new(),
    }
}

/// The default view.
pub fn summary(v: &Verification, style: Style) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "verify {} ({})", v.model.file, v.model.name);
    let d = &v.derivation;
    if let Some(u) = &d.unreached {
        let _ = writeln!(out, "  {}", u.text());
    }
    let printer = crate::canon::Printer::of(&v.model);
    match (&d.exact, d.series.problem()) {
        (Ok(e), Some(problem)) => {
            let _ = writeln!(
                out,
                "  {problem}: the averaged system is the exact first-order \
                 average ⟨F⟩, not the Taylor form (which is in --verbose):"
            );
            let texts = super::exact_components(&printer, e);
            super::text_components(&mut out, &d.fields.state, &texts, "'");
            if !e.is_closed() {
                let _ = writeln!(out, "    where {}", super::AVG_THETA_DEFINITION);
            }
        }
        (exact, problem) => {
            let _ = writeln!(out, "  averaged system, {}:", averaged_label(d));
            super::components(&mut out, &printer, &d.fields.state, &d.averaged, "'");
            if d.vanishing.is_none() {
                let _ = writeln!(out, "  {}", super::vanishing_text(d));
            }
            if let (Err(e), Some(problem)) = (exact, problem) {
                let _ = writeln!(
                    out,
                    "  {problem}, and the exact average was not formed: {e}"
                );
            }
        }
    }
    let defects: Vec<String> = d
        .orders
        .iter()
        .filter(|o| !o.mismatched.is_empty())
        .map(|o| format!("ad^{} Z {:?}", o.j, o.mismatched))
        .chain(
            (!d.averaged_mismatched.is_empty())
                .then(|| format!("averaged system {:?}", d.averaged_mismatched)),
        )
        .collect();
    if !defects.is_empty() {
        let _ = writeln!(
            out,
            "  DEFECT: simplified components differ from the raw normal form: {}",
            defects.join(", ")
        );
    }
    if d.exact.is_ok() && d.almost_everywhere {
        let _ = writeln!(
            out,
            "  (f has kinks: the exact first-order average, which check 2 uses, is in --verbose)"
        );
    }
    if !v.results.is_empty() {
        let _ = writeln!(out, "  checks:");
        let width = v
            .results
            .iter()
            .map(|(r, _)| short_title(r.id).len())
            .max()
            .unwrap_or(0);
        for (r, o) in &v.results {
            check_line(&mut out, r, o, style, width);
        }
    }
    out.push_str(&pins_lines(v));
    let _ = writeln!(out, "  verdict: {}", verdict(v));
    let _ = writeln!(out, "  {}", super::result_line(v));
    out
}

/// "  pinned equations: 3 of 3 agree with the derivation", and each one that does not.
pub fn pins_lines(v: &Verification) -> String {
    if v.pins.is_empty() {
        return String::new();
    }
    let agree = v.pins.iter().filter(|p| p.ok()).count();
    let mut out = format!(
        "  pinned equations: {agree} of {} agree with the derivation (exact normal form)\n",
        v.pins.len()
    );
    for p in v.pins.iter().filter_map(|p| p.failure()) {
        let _ = writeln!(out, "    {p}");
    }
    out
}
