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
    let a = v.abs();
    if v == 0.0 || (1e-4..1e15).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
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
    for k in 0..traj.len() {
        line.clear();
        line.push_str(&number(traj.t[k]));
        for &v in traj.row(k) {
            line.push(',');
            line.push_str(&number(v));
        }
        writeln!(w, "{line}").map_err(err)?;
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
