//! Writing results: CSV trajectories and the JSON summary.

use std::io::Write;
use std::path::Path;

use serde_json::{json, Value as Json};

use crate::error::{Error, Result};
use crate::integrate::{Stats, Trajectory};
use crate::model::IntegratorChoice;
use crate::simulate::{Run, RunFailure, RunOptions, Sampled};

/// Format a number for CSV: shortest round-trip text, exponent form for very small or large
/// magnitudes so columns stay readable.
pub fn number(v: f64) -> String {
    let mut s = Vec::new();
    push_number(&mut s, v);
    String::from_utf8(s).unwrap_or_default()
}

/// Whether [`number`] writes `v` in exponent form.
fn exponent_form(v: f64) -> bool {
    !(v == 0.0 || (1e-4..1e15).contains(&v.abs()) || !v.is_finite())
}

/// Whether two shortest decimals may be equally close to `v`, where zmij and std break the tie
/// differently: only when `v`'s exact decimal expansion has at most 18 significant digits (the
/// midpoint of two 17-digit decimals), or `v` is an integer of 2^53 or more.
fn may_tie(v: f64) -> bool {
    let a = v.abs();
    if a >= 2f64.powi(53) {
        return true;
    }
    let bits = a.to_bits();
    let (biased, fraction) = ((bits >> 52) as i32, bits & ((1 << 52) - 1));
    let (m, e) = if biased == 0 {
        (fraction, -1074)
    } else {
        (fraction | (1 << 52), biased - 1075)
    };
    let tz = m.trailing_zeros() as i32;
    // v = odd · 2^-k; with k ≤ 0 an integer below 2^53, written exactly.
    let k = -(e + tz);
    if k <= 0 {
        return false;
    }
    // Exactly odd · 5^k / 10^k: that many digits, at least 5^k's.
    k <= 27 && u128::from(m >> tz) * 5u128.pow(k as u32) < 10u128.pow(18)
}

/// Appends [`number`]`(v)`: the text of `format!("{v}")`, or of `format!("{v:e}")` in exponent
/// form, from zmij's shortest digits (the digits std finds, about ten times slower, but for how
/// a tie is broken: there std writes it).
pub fn push_number(out: &mut Vec<u8>, v: f64) {
    let by_std = |out: &mut Vec<u8>| {
        let text = if exponent_form(v) {
            format!("{v:e}")
        } else {
            format!("{v}")
        };
        out.extend_from_slice(text.as_bytes());
    };
    if !v.is_finite() || v == 0.0 || may_tie(v) {
        return by_std(out);
    }
    let mut buffer = zmij::Buffer::new();
    let text = buffer.format_finite(v).as_bytes();
    if !exponent_form(v) {
        // zmij writes this range as std does, but for the ".0" of an integer.
        out.extend_from_slice(text.strip_suffix(b".0").unwrap_or(text));
        return;
    }
    // std's d.ddde±x from zmij's text (fixed, as 0.0000123, or with an exponent): its digits,
    // and the decimal exponent of the first nonzero one.
    let (negative, body) = match text.split_first() {
        Some((b'-', rest)) => (true, rest),
        _ => (false, text),
    };
    let (mantissa, exponent) = match body.iter().position(|&b| b == b'e' || b == b'E') {
        Some(i) => (
            &body[..i],
            std::str::from_utf8(&body[i + 1..])
                .ok()
                .and_then(|e| e.parse::<i32>().ok()),
        ),
        None => (body, Some(0)),
    };
    let mut digits = [0u8; 32];
    let (Some(exponent), true) = (exponent, mantissa.len() <= digits.len()) else {
        return by_std(out);
    };
    let mut len = 0;
    let mut point = mantissa.len() as i32;
    for &b in mantissa {
        if b == b'.' {
            point = len as i32;
        } else {
            digits[len] = b;
            len += 1;
        }
    }
    let lead = digits[..len].iter().take_while(|&&d| d == b'0').count();
    let trail = digits[lead..len]
        .iter()
        .rev()
        .take_while(|&&d| d == b'0')
        .count();
    let digits = &digits[lead..len - trail];
    if negative {
        out.push(b'-');
    }
    out.push(digits[0]);
    if digits.len() > 1 {
        out.push(b'.');
        out.extend_from_slice(&digits[1..]);
    }
    out.push(b'e');
    let power = point - lead as i32 + exponent - 1;
    out.extend_from_slice(power.to_string().as_bytes());
}

/// Write a trajectory as CSV with header `t,<names...>`.
pub fn write_csv(path: &Path, names: &[String], traj: &Trajectory) -> Result<()> {
    let err = |source| Error::Write {
        path: path.display().to_string(),
        source,
    };
    let file = std::fs::File::create(path).map_err(err)?;
    let mut w = std::io::BufWriter::new(file);
    let mut line = String::from("t");
    for n in names {
        line.push(',');
        line.push_str(n);
    }
    writeln!(w, "{line}").map_err(err)?;
    let mut row = Vec::new();
    for k in 0..traj.len() {
        row.clear();
        push_number(&mut row, traj.t[k]);
        for &v in traj.row(k) {
            row.push(b',');
            push_number(&mut row, v);
        }
        row.push(b'\n');
        w.write_all(&row).map_err(err)?;
    }
    w.flush().map_err(err)
}

/// Write JSON, pretty-printed.
pub fn write_json(path: &Path, value: &Json) -> Result<()> {
    let text = serde_json::to_string_pretty(value).unwrap_or_else(|_| "{}".into());
    std::fs::write(path, text + "\n").map_err(|source| Error::Write {
        path: path.display().to_string(),
        source,
    })
}

/// Non-finite numbers become JSON null (JSON has no NaN).
fn finite(v: f64) -> Json {
    if v.is_finite() {
        json!(v)
    } else {
        Json::Null
    }
}

/// The settings of a run as JSON.
pub fn settings_json(o: &RunOptions) -> Json {
    let mut s = json!({
        "t_end": o.t_end,
        "omega": o.omega,
        "period": o.period(),
        "samples": o.samples,
        "integrator": o.integrator_name(),
        "bound": o.bound,
        "average_nodes": o.average_nodes,
    });
    match o.integrator {
        IntegratorChoice::Rk4 { .. } => {
            s["h"] = finite(o.rk4_step().unwrap_or(f64::NAN));
            s["steps_per_period"] = json!(o.steps_per_period());
        }
        IntegratorChoice::Dp5 { rtol, atol } | IntegratorChoice::Dop853 { rtol, atol } => {
            s["rtol"] = json!(rtol);
            s["atol"] = json!(atol);
        }
    }
    s
}

fn stats_json(stats: &Stats, seconds: f64) -> Json {
    json!({
        "steps": stats.steps,
        "rejected": stats.rejected,
        "rhs_evals": stats.rhs_evals,
        "seconds": seconds,
    })
}

fn sampled_stats(s: &Sampled) -> Json {
    stats_json(&s.stats, s.seconds)
}

/// The summary of a completed run.
pub fn summary_json(run: &Run) -> Json {
    let metrics = serde_json::to_value(&run.metrics).unwrap_or(Json::Null);
    json!({
        "model": run.model.name,
        "file": run.model.file,
        "status": "ok",
        "coordinates": run.model.coordinates,
        "settings": settings_json(&run.options),
        "averaged_method": run.averaged_method,
        "metrics": metrics,
        "stats": {
            "closed_loop": sampled_stats(&run.full),
            "averaged": sampled_stats(&run.averaged),
        },
    })
}

/// The summary of a failed run (what failed, where, and how far it got).
pub fn failure_json(f: &RunFailure) -> Json {
    let reached = f.partial.t.last().copied().unwrap_or(0.0);
    json!({
        "model": f.model.name,
        "file": f.model.file,
        "status": "failed",
        "error": f.to_string(),
        "failed_system": f.system,
        "last_sample_time": reached,
        "full_loop_completed": f.full_loop.is_some(),
        "coordinates": f.model.coordinates,
        "settings": settings_json(&f.options),
    })
}

/// One controller of a comparison as JSON.
pub fn controller_json(r: &crate::compare::ControllerRun) -> Json {
    json!({
        "label": r.label,
        "dither_period": r.period,
        "status": if r.failure.is_some() { "failed" } else { "ok" },
        "failure": r.failure.as_ref().map(ToString::to_string),
        "metrics": serde_json::to_value(&r.metrics).unwrap_or(Json::Null),
        "seconds": r.seconds,
    })
}

/// The summary of a comparison.
pub fn comparison_json(c: &crate::compare::Comparison) -> Json {
    json!({
        "model": c.model.name,
        "file": c.model.file,
        "settings": settings_json(&c.options),
        "baseline": {
            "kind": c.spec.short(),
            "variant": c.spec.variant().name(),
            "omega": c.spec.omega(),
        },
        "controllers": {
            "proposed": controller_json(&c.proposed),
            "baseline": controller_json(&c.baseline),
        },
    })
}

/// Format an optional time for tables.
pub fn opt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "not settled".into(), |t| format!("{t:.2} s"))
}

/// The comparison as a plain-text table (one row per metric, one column per controller).
pub fn comparison_table(c: &crate::compare::Comparison) -> String {
    use std::fmt::Write as _;
    let (p, b) = (&c.proposed.metrics, &c.baseline.metrics);
    let first = |v: &[f64]| v.first().copied().unwrap_or(f64::NAN);
    let rows: Vec<(&str, String, String)> = vec![
        (
            "settling time (5% band)",
            opt_time(p.settling_time),
            opt_time(b.settling_time),
        ),
        (
            "final error of period-mean",
            format!("{:.3e}", p.final_error.unwrap_or(f64::NAN)),
            format!("{:.3e}", b.final_error.unwrap_or(f64::NAN)),
        ),
        (
            "ripple, last 10 periods",
            format!("{:.3e}", first(&p.ripple_last_10_periods)),
            format!("{:.3e}", first(&b.ripple_last_10_periods)),
        ),
        (
            "ripple, second half",
            format!("{:.3e}", first(&p.ripple_second_half)),
            format!("{:.3e}", first(&b.ripple_second_half)),
        ),
        (
            "control effort ∫u² dt",
            format!("{:.3e}", p.control_effort),
            format!("{:.3e}", b.control_effort),
        ),
        (
            "peak |u|",
            format!("{:.3e}", p.peak_force),
            format!("{:.3e}", b.peak_force),
        ),
    ];
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:<28} {:>18} {:>18}",
        c.model.name, c.proposed.short, c.baseline.short
    );
    for (name, a, bb) in rows {
        let _ = writeln!(out, "  {name:<26} {a:>18} {bb:>18}");
    }
    if let Some(f) = &c.baseline.failure {
        let _ = writeln!(out, "  note: {f}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What [`number`] has always meant, by std's formatter.
    fn by_std(v: f64) -> String {
        if exponent_form(v) {
            format!("{v:e}")
        } else {
            format!("{v}")
        }
    }

    /// The CSV text is std's text, byte for byte: over random bit patterns (every exponent,
    /// subnormals included), random decimals near the form boundaries, and the edge values.
    #[test]
    fn numbers_are_written_as_std_writes_them() {
        let mut rng = crate::test_rng::Rng::new(7);
        let mut values = vec![
            0.0,
            -0.0,
            1.0,
            -1.0,
            0.1 + 0.2,
            1e-4,
            1e-4 - 1e-20,
            1e15,
            1e15 - 0.125,
            123456789012345.6,
            f64::MAX,
            f64::MIN_POSITIVE,
            5e-324,
            -2.5e-310,
            9.999999999999999e14,
            100.0,
            1e22,
            1e23,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            // Ties, which zmij breaks the other way: 23418405720187.5625 and its like.
            f64::from_bits(0x42b5_4c85_c110_7b90),
            f64::from_bits(0xc2d9_464a_a139_1748),
            9.136620021500723e14,
        ];
        for _ in 0..200_000 {
            let bits = (rng.unit() * 2f64.powi(52)) as u64 | ((rng.below(1 << 12) as u64) << 52);
            values.push(f64::from_bits(bits));
        }
        for _ in 0..100_000 {
            let e = rng.range(-8.0, 18.0);
            let digits = 1 + rng.below(17) as i32;
            let m = (rng.unit() * 10f64.powi(digits)).round();
            values.push(m * 10f64.powf(e.floor() - f64::from(digits)));
        }
        let mut wrong = 0;
        for &v in &values {
            let (got, want) = (number(v), by_std(v));
            if got != want {
                wrong += 1;
                if wrong <= 5 {
                    eprintln!("{:e} ({:#018x}): {got} vs std's {want}", v, v.to_bits());
                }
            }
        }
        assert_eq!(
            wrong,
            0,
            "{wrong} of {} numbers differ from std's",
            values.len()
        );
        // A trajectory's numbers take the fast path: of those between 1e-6 and 1e12 in size that
        // are not integers, few go through std.
        let typical: Vec<f64> = values
            .iter()
            .copied()
            .filter(|v| (1e-6..1e12).contains(&v.abs()) && v.fract() != 0.0)
            .collect();
        let slow = typical.iter().filter(|&&v| may_tie(v)).count();
        eprintln!("{slow} of {} typical numbers through std", typical.len());
        assert!(
            slow * 100 <= typical.len(),
            "{slow} of {} through std",
            typical.len()
        );
    }
}
