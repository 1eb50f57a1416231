//! Reports of a verification: plain text (stdout), LaTeX (`--latex`) and JSON (`--json FILE`).

pub mod ci;
pub mod latex;
pub mod short;
pub mod validity;

use std::fmt::Write;

use serde_json::{json, Value};
use vocesc_core::expr::Expr;

use crate::ad::Zero;
use crate::bracket::Derivation;
use crate::canon::Printer;
use crate::checks::{g, Verdict};
use crate::lang::RunInfo;
use crate::{averaged_label, Verification};

/// The name of a term of the exact average averaged numerically, `avg_theta(g)`, in every
/// report (text, JSON, LaTeX as ⟨g⟩_θ).
pub const AVG_THETA: &str = "avg_theta";

/// What [`AVG_THETA`] means, for reports.
pub const AVG_THETA_DEFINITION: &str = "avg_theta(g) = (1/2π)·∫₀^2π g dθ: the phase mean over \
    the dither of g, written over sin(theta), computed by Gauss–Chebyshev quadrature (64 nodes in \
    sin θ; exact for a polynomial in sin θ of degree < 128)";

/// The exact average ⟨F⟩ per component as complete text: the closed part in the canonical form
/// of `p`, plus `avg_theta(term)` for each term averaged numerically.
pub fn exact_components(p: &Printer, e: &crate::exact::ExactAverage) -> Vec<String> {
    let mut out: Vec<(String, bool)> = e
        .printed()
        .iter()
        .map(|c| {
            let zero = matches!(c, Expr::Num(v) if *v == 0.0);
            (if zero { String::new() } else { p.text(c) }, zero)
        })
        .collect();
    for t in &e.terms {
        if let crate::exact::Method::Quadrature { .. } = t.method {
            let (text, _) = &mut out[t.component];
            let term = format!("{AVG_THETA}({})", p.text(&t.term));
            *text = if text.is_empty() {
                term
            } else {
                format!("{text} + {term}")
            };
        }
    }
    out.into_iter()
        .map(|(t, _)| if t.is_empty() { "0".into() } else { t })
        .collect()
}

/// `name = text` lines, aligned.
pub(crate) fn text_components(out: &mut String, names: &[String], texts: &[String], suffix: &str) {
    let width = names.iter().map(|n| n.len()).max().unwrap_or(0) + suffix.len();
    for (name, t) in names.iter().zip(texts) {
        let label = format!("{name}{suffix}");
        let _ = writeln!(out, "    {label:<width$} = {t}");
    }
}

/// How "identically zero" is decided, for reports.
pub const ZERO_TEST: &str = "canonical polynomial normal form with exact rational coefficients \
    over atoms (symbols, f(P) for built-in f, 1/P, P^E), independent of the e-graph";

pub(crate) fn vanishing_text(d: &Derivation) -> String {
    match d.vanishing {
        Some(j) => format!(
            "ad^{j} Z ≡ 0{}: the bracket series ends after order {}{}",
            if d.almost_everywhere {
                " almost everywhere (d|u| = sign(u)·u', d sign = 0)"
            } else {
                ""
            },
            j - 1,
            if j <= 3 {
                " (A2-type: the paper's Z + ¼[Ŷ,[Ŷ,Z]] is the whole average)"
            } else {
                ""
            }
        ),
        None => format!(
            "FLAG: ad^j Z did not vanish up to the maximum order {} (the closed form is truncated)",
            d.max_order
        ),
    }
}

/// The series verdict in one line ([`crate::series`]).
pub(crate) fn series_text(d: &Derivation) -> String {
    use crate::series::Series;
    match &d.series {
        Series::Ends { vanishing } => {
            format!("ends at order {} (ad^{vanishing} Z ≡ 0)", vanishing - 1)
        }
        Series::Converges {
            cut,
            nearest,
            remainder,
        } => format!(
            "converges at the cut (order {cut}): estimated remainder {}{}",
            g(*remainder),
            nearest.as_ref().map_or(String::new(), |s| format!(
                "; nearest singularity: {} has radius {} in {}, the dither sweeps ±{}",
                s.factor,
                g(s.radius),
                s.velocity.as_deref().unwrap_or("s"),
                g(s.reach)
            ))
        ),
        other => format!(
            "{}; the averaged system is the exact average ⟨F⟩, not the Taylor form",
            other.problem().unwrap_or_default()
        ),
    }
}

fn egg_text(info: &RunInfo) -> String {
    format!(
        "egg: {}, {} iterations, {} e-nodes, {:.1} ms",
        info.stop,
        info.iterations,
        info.nodes,
        info.seconds * 1e3
    )
}

pub(crate) fn components(
    out: &mut String,
    p: &Printer,
    names: &[String],
    exprs: &[Expr],
    suffix: &str,
) {
    let width = names.iter().map(|n| n.len()).max().unwrap_or(0) + suffix.len();
    for (name, e) in names.iter().zip(exprs) {
        let label = format!("{name}{suffix}");
        let _ = writeln!(out, "    {label:<width$} = {}", p.text(e));
    }
}

/// The derivation as text, expressions in the canonical form of `p`.
pub fn derivation_text(d: &Derivation, p: &Printer) -> String {
    let mut out = String::new();
    let names = &d.fields.state;
    let _ = writeln!(out, "  drift Z:");
    components(&mut out, p, names, &d.fields.z, "");
    let _ = writeln!(out, "  dither field Ŷ (times ω·cos ωt):");
    components(&mut out, p, names, &d.fields.y, "");
    for o in &d.orders {
        if o.vanishes() {
            // Reported once, by the summary line below.
            continue;
        }
        let _ = writeln!(
            out,
            "  ad^{} Z ({}):",
            o.j,
            o.egg.as_ref().map(egg_text).unwrap_or_default()
        );
        components(&mut out, p, names, &o.exprs, "");
        for (i, z) in o.zero.iter().enumerate() {
            if let Zero::Undecided(u) = z {
                let _ = writeln!(out, "    ({}: zero test undecided: {u})", names[i]);
            }
        }
        if !o.mismatched.is_empty() {
            let _ = writeln!(
                out,
                "    DEFECT: simplified components {:?} differ from the raw normal form",
                o.mismatched
            );
        }
    }
    let _ = writeln!(out, "  {}", vanishing_text(d));
    let _ = writeln!(out, "  zero test: {ZERO_TEST}");
    let _ = writeln!(
        out,
        "  averaged system, {} ({}):",
        averaged_label(d),
        egg_text(&d.averaged_egg)
    );
    components(&mut out, p, names, &d.averaged, "'");
    if !d.averaged_mismatched.is_empty() {
        let _ = writeln!(
            out,
            "    DEFECT: simplified components {:?} differ from the raw normal form",
            d.averaged_mismatched
        );
    }
    if d.truncated() {
        let _ = writeln!(out, "  series: {}", series_text(d));
    }
    match &d.exact {
        Ok(e) => {
            let (_, kinks, bessel, numeric) = e.counts();
            let _ = writeln!(
                out,
                "  exact first-order average ⟨F⟩ (F = Z(x + sŶ) − s·∂Ŷ/∂x·Z(x + sŶ), s = sin θ; \
                 {kinks} terms split at a kink, {bessel} by Bessel functions, {numeric} by \
                 quadrature; sat(x) clamps x to [−1, 1]):"
            );
            text_components(&mut out, names, &exact_components(p, e), "'");
            if !e.is_closed() {
                let _ = writeln!(out, "    where {AVG_THETA_DEFINITION}");
            }
            for t in &e.terms {
                if let crate::exact::Method::Quadrature { reason } = &t.method {
                    let _ = writeln!(
                        out,
                        "    ({AVG_THETA}({}) in {}': no closed form, {reason})",
                        p.text(&t.term),
                        names[t.component]
                    );
                }
            }
        }
        Err(e) => {
            let _ = writeln!(out, "  exact first-order average: not formed ({e})");
        }
    }
    out
}

/// The last line of every view: `result: ok` or `result: FAILED (the checks that failed)`.
pub fn result_line(v: &Verification) -> String {
    let mut failed: Vec<String> = v
        .results
        .iter()
        .filter(|(_, o)| !o.ok())
        .map(|(r, _)| r.id.to_string())
        .collect();
    if v.pins.iter().any(|p| !p.ok()) {
        failed.push("pinned equations".into());
    }
    format!(
        "result: {}",
        if v.ok() {
            "ok".to_string()
        } else if failed.is_empty() {
            "FAILED (derivation defect)".to_string()
        } else {
            format!("FAILED ({})", failed.join(", "))
        }
    )
}

/// The whole verification as text (`--verbose`).
pub fn text(v: &Verification) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "verify {} ({})", v.model.file, v.model.name);
    out.push_str(&derivation_text(&v.derivation, &Printer::of(&v.model)));
    if let Some(val) = &v.validity {
        out.push_str(&validity::text(val));
    }
    if !v.results.is_empty() {
        let _ = writeln!(out, "  checks:");
    }
    for (r, o) in &v.results {
        let numbers = r
            .numbers
            .iter()
            .map(|(n, x)| format!("{n} = {}", g(*x)))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(out, "  {}. {} — {}", r.number, r.title, o.label());
        let _ = writeln!(out, "       {numbers}");
        let _ = writeln!(out, "       criterion: {}", r.criterion);
        for d in &r.details {
            let _ = writeln!(out, "       {d}");
        }
        if let Some(n) = &r.note {
            let _ = writeln!(out, "       note: {n}");
        }
        if let Some(e) = v.expectations.for_check(r.id) {
            let _ = writeln!(out, "       declared expected failure: {}", e.reason);
            for line in e.declared_text(&r.numbers) {
                let _ = writeln!(out, "       {line}");
            }
        }
        if let crate::expect::Outcome::BoundCrossed(why) = o {
            let _ = writeln!(out, "       {why}");
        }
    }
    let t = &v.timings;
    if t.checks.is_empty() {
        let _ = writeln!(
            out,
            "  time: derivation {:.1} ms, total {:.0} ms",
            t.derive * 1e3,
            t.total * 1e3
        );
    } else {
        let _ = writeln!(
            out,
            "  time: derivation {:.1} ms, base run {:.0} ms, checks {} ms, total {:.0} ms",
            t.derive * 1e3,
            t.base_run * 1e3,
            t.checks
                .iter()
                .map(|(id, s)| format!("{id} {:.0}", s * 1e3))
                .collect::<Vec<_>>()
                .join(", "),
            t.total * 1e3
        );
    }
    out.push_str(&short::pins_lines(v));
    let _ = writeln!(out, "  {}", result_line(v));
    out
}

fn named(p: &Printer, names: &[String], exprs: &[Expr]) -> Value {
    Value::Array(
        names
            .iter()
            .zip(exprs)
            .map(|(n, e)| json!({ "state": n, "expr": p.text(e) }))
            .collect(),
    )
}

fn egg_json(info: &RunInfo) -> Value {
    json!({
        "stop": info.stop,
        "iterations": info.iterations,
        "nodes": info.nodes,
        "seconds": info.seconds,
    })
}

fn exact_json(d: &Derivation, p: &Printer, names: &[String]) -> Value {
    use crate::exact::Method;
    match &d.exact {
        Ok(e) => json!({
            "components": names.iter().zip(exact_components(p, e)).map(|(n, t)| json!({ "state": n, "expr": t })).collect::<Vec<_>>(),
            "numerical_terms": if e.is_closed() { json!({}) } else { json!({ AVG_THETA: AVG_THETA_DEFINITION }) },
            "transformed_field": named(p, names, &e.transformed),
            "phase_symbol": crate::exact::PHASE,
            "closed": e.is_closed(),
            "terms": e.terms.iter().map(|t| {
                let (method, detail) = match &t.method {
                    Method::Moments => ("moments", Value::Null),
                    Method::Kink { argument } => ("kink", json!(p.text(argument))),
                    Method::Bessel => ("bessel", Value::Null),
                    Method::Quadrature { reason } => ("quadrature", json!(reason)),
                };
                json!({
                    "state": names[t.component],
                    "term": p.text(&t.term),
                    "method": method,
                    "detail": detail,
                })
            }).collect::<Vec<_>>(),
        }),
        Err(e) => json!({ "error": e.to_string() }),
    }
}

fn series_json(d: &Derivation) -> Value {
    use crate::series::Series;
    let singular = |s: &Option<crate::series::Singular>| {
        s.as_ref().map(|s| {
            json!({
                "factor": s.factor,
                "velocity": s.velocity,
                "radius": s.radius,
                "reach": s.reach,
                "why": s.why,
            })
        })
    };
    let (verdict, nearest, ratio, remainder) = match &d.series {
        Series::Ends { .. } => ("ends", None, None, None),
        Series::Converges {
            nearest, remainder, ..
        } => ("converges", singular(nearest), None, Some(*remainder)),
        Series::Diverges {
            singular: s, ratio, ..
        } => ("diverges", singular(s), Some(*ratio), None),
        Series::NotConverged {
            remainder, ratio, ..
        } => ("not_converged", None, Some(*ratio), Some(*remainder)),
        Series::Unknown { .. } => ("unknown", None, None, None),
    };
    json!({
        "verdict": verdict,
        "text": series_text(d),
        "problem": d.series.problem(),
        "singular": nearest,
        "term_ratio": ratio,
        "remainder": remainder,
    })
}

/// Version of the JSON report's layout (see verify/ARCHITECTURE.md); bumped on any change
/// that renames or removes a field.
pub const SCHEMA_VERSION: u32 = 1;

/// The value of every symbol that can appear in the report's expressions other than the state
/// names and the phase symbol: every parameter of the model as verify ran it (including the
/// gains it renamed c1…, a1…, k), `pi`, and the dither frequency `omega`.
fn symbols_json(v: &Verification) -> Value {
    let mut table = serde_json::Map::new();
    for p in &v.model.parameters {
        table.insert(p.name.clone(), json!(p.value));
    }
    table.insert("pi".into(), json!(std::f64::consts::PI));
    table
        .entry("omega")
        .or_insert(json!(v.model.gains.omega.value));
    Value::Object(table)
}

/// The JSON report.
pub fn json(v: &Verification) -> Value {
    let d = &v.derivation;
    let p = Printer::of(&v.model);
    let p = &p;
    let names = &d.fields.state;
    let orders: Vec<Value> = d
        .orders
        .iter()
        .map(|o| {
            json!({
                "j": o.j,
                "vanishes": o.vanishes(),
                "components": named(p, names, &o.exprs),
                "zero_test": o.zero.iter().map(|z| match z {
                    Zero::Yes => "zero".to_string(),
                    Zero::No => "nonzero".to_string(),
                    Zero::Undecided(u) => format!("undecided: {u}"),
                }).collect::<Vec<_>>(),
                "tree_nodes": o.exprs.iter().map(Expr::node_count).collect::<Vec<_>>(),
                "egg": o.egg.as_ref().map(egg_json),
                "mismatched": o.mismatched,
            })
        })
        .collect();
    let checks: Vec<Value> = v
        .results
        .iter()
        .map(|(r, o)| {
            let numbers: serde_json::Map<String, Value> = r
                .numbers
                .iter()
                .map(|(n, x)| (n.clone(), json!(x)))
                .collect();
            json!({
                "number": r.number,
                "id": r.id,
                "title": r.title,
                "verdict": if r.verdict == Verdict::Pass { "pass" } else { "fail" },
                "outcome": o.label(),
                "ok": o.ok(),
                "numbers": numbers,
                "criterion": r.criterion,
                "details": r.details,
                "note": r.note,
                "criteria": r.criteria.iter().map(|c| json!({
                    "id": c.id,
                    "holds": c.holds,
                    "text": c.text,
                })).collect::<Vec<_>>(),
                "expected_failure": v.expectations.for_check(r.id).map(|e| json!({
                    "reason": e.reason,
                    "failing": e.failing.iter().map(|(id, _)| id).collect::<Vec<_>>(),
                    "numbers": e.numbers.iter().map(|n| json!({
                        "number": n.name,
                        "value": n.value,
                        "rel": n.rel,
                        "abs": n.abs,
                        "tolerance": n.tolerance(),
                        "location": n.location.to_string(),
                    })).collect::<Vec<_>>(),
                })),
            })
        })
        .collect();
    let t = &v.timings;
    let pins: Vec<Value> = v
        .pins
        .iter()
        .map(|pin| {
            json!({
                "what": pin.what,
                "state": pin.state,
                "line": pin.location.line,
                "expected": pin.expected,
                "derived": pin.derived,
                "agrees": pin.ok(),
                "difference": match &pin.verdict {
                    crate::pins::PinVerdict::Differs { difference } => Some(difference.clone()),
                    _ => None,
                },
                "undecided": match &pin.verdict {
                    crate::pins::PinVerdict::Undecided(why) => Some(why.clone()),
                    _ => None,
                },
            })
        })
        .collect();
    json!({
        "schema_version": SCHEMA_VERSION,
        "symbols": symbols_json(v),
        "pins": pins,
        "model": v.model.name,
        "file": v.model.file,
        "state": names,
        "fields": { "Z": named(p, names, &d.fields.z), "Y": named(p, names, &d.fields.y) },
        "brackets": orders,
        "vanishing_order": d.vanishing,
        "max_order": d.max_order,
        "almost_everywhere": d.almost_everywhere,
        "zero_test": ZERO_TEST,
        "averaged": {
            "label": averaged_label(d),
            "weights": d.weights.iter().map(|(j, w)| json!({"j": j, "weight": w.to_string()})).collect::<Vec<_>>(),
            "truncated": d.truncated(),
            "components": named(p, names, &d.averaged),
            "tree_nodes": d.averaged.iter().map(Expr::node_count).collect::<Vec<_>>(),
            "egg": egg_json(&d.averaged_egg),
            "mismatched": d.averaged_mismatched,
        },
        "exact_average": exact_json(d, p, names),
        "series": series_json(d),
        "dither_reaches_j": d.unreached.is_none(),
        "undithered_j_coordinates": d.unreached.as_ref().map(|u| u.coordinates.clone()),
        "averaged_system": if d.taylor_is_average() { "averaged" } else { "exact_average" },
        "validity": v.validity.as_ref().map(validity::json),
        "checks": checks,
        "timings": {
            "derive_s": t.derive,
            "base_run_s": t.base_run,
            "checks_s": t.checks.iter().map(|(id, s)| (id.to_string(), json!(s))).collect::<serde_json::Map<_, _>>(),
            "total_s": t.total,
        },
        "verdict": short::verdict(v),
        "ok": v.ok(),
    })
}
