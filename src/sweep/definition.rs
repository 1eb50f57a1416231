//! `sweep.json`: what a sweep is (the model file's text by hash, the varied names and values,
//! the horizon, the columns, the shard). A rerun into the same folder resumes only the same
//! sweep; a merge joins only shards of one sweep.

use std::path::Path;

use serde_json::{json, Value as Json};

use super::error::{Result, SweepError};
use super::table::{cell, header};
use super::{Shard, Sweep};

/// Version of the definition's layout.
const FORMAT: u64 = 1;

/// FNV-1a, 64 bit: enough to notice an edited model file.
fn fnv1a(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The definition of `sweep` as JSON (`shard` null for a whole sweep).
pub fn of(sweep: &Sweep) -> Json {
    json!({
        "format": FORMAT,
        "model": sweep.model.name,
        "model_file": sweep.model_file.display().to_string(),
        "model_fnv1a64": format!("{:016x}", fnv1a(&sweep.text)),
        "t_end": sweep.t_end.map(cell),
        // null: the model file's (a definition written before the flags existed has none).
        "integrator": sweep.integrator.map(|i| crate::integrator::flags_of(i).join(" ")),
        "cases": sweep.cases(),
        "vary": sweep.vary.iter().map(|v| json!({
            "name": v.name,
            "range": v.range,
            "values": v.values.iter().map(|&x| cell(x)).collect::<Vec<_>>(),
            "model_value": cell(v.own),
        })).collect::<Vec<_>>(),
        "columns": header(sweep),
        "shard": sweep.shard.map(|s| s.to_string()),
    })
}

/// Read a `sweep.json`.
pub fn read(path: &Path) -> Result<Json> {
    let text = std::fs::read_to_string(path).map_err(SweepError::io("read", path))?;
    serde_json::from_str(&text).map_err(|e| SweepError::BadDefinition {
        path: path.to_path_buf(),
        reason: format!("not a sweep definition: {e}"),
    })
}

/// Write a `sweep.json`.
pub fn write(path: &Path, def: &Json) -> Result<()> {
    let text = serde_json::to_string_pretty(def).unwrap_or_default() + "\n";
    std::fs::write(path, text).map_err(SweepError::io("write", path))
}

/// How `found` differs from `wanted`, in words (`None`: the same sweep). With `ignore_shard`,
/// shards of one sweep count as the same.
pub fn difference(found: &Json, wanted: &Json, ignore_shard: bool) -> Option<String> {
    let vary = |d: &Json| -> String {
        d["vary"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|v| {
                        format!(
                            "--vary {}={}",
                            v["name"].as_str().unwrap_or("?"),
                            v["range"].as_str().unwrap_or("?")
                        )
                    })
                    .collect::<Vec<_>>()
                    .join(" ")
            })
            .unwrap_or_default()
    };
    let t_end = |d: &Json| -> String {
        d["t_end"]
            .as_str()
            .map_or("the model's t_end".into(), |t| format!("--t-end {t}"))
    };
    if found["format"] != wanted["format"] {
        return Some("written by another version of vocesc".into());
    }
    if found["model_fnv1a64"] != wanted["model_fnv1a64"] {
        return Some(format!(
            "the model file {} has changed (or is another file) since the sweep began",
            found["model_file"].as_str().unwrap_or("?")
        ));
    }
    if found["vary"] != wanted["vary"] {
        return Some(format!(
            "it varies `{}`, not `{}`",
            vary(found),
            vary(wanted)
        ));
    }
    if found["t_end"] != wanted["t_end"] {
        return Some(format!(
            "it ran with {}, not {}",
            t_end(found),
            t_end(wanted)
        ));
    }
    if found["integrator"] != wanted["integrator"] {
        let integrator = |d: &Json| {
            d["integrator"]
                .as_str()
                .map_or("the model file's integrator".into(), String::from)
        };
        return Some(format!(
            "it ran with {}, not {}",
            integrator(found),
            integrator(wanted)
        ));
    }
    if found["columns"] != wanted["columns"] {
        return Some("its table has other columns (another version of vocesc)".into());
    }
    if !ignore_shard && found["shard"] != wanted["shard"] {
        let shard = |d: &Json| {
            d["shard"]
                .as_str()
                .map_or("the whole sweep".into(), |s| format!("shard {s}"))
        };
        return Some(format!("it is {}, not {}", shard(found), shard(wanted)));
    }
    None
}

/// The shard a definition names (`None`: the whole sweep).
pub fn shard_of(def: &Json) -> Option<Shard> {
    def["shard"].as_str().and_then(|s| Shard::parse(s).ok())
}
