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
        "integrator": o.integrator.name(),
        "bound": o.bound,
        "average_nodes": o.average_nodes,
    });
    match o.integrator {
        IntegratorChoice::Rk4 { .. } => {
            s["h"] = finite(o.rk4_step().unwrap_or(f64::NAN));
            s["steps_per_period"] = json!(o.steps_per_period());
        }
        IntegratorChoice::Dp5 { rtol, atol } => {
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
        "coordinates": f.model.coordinates,
        "settings": settings_json(&f.options),
    })
}
