//! `vocesc sweep --merge DIR... --out OUT`: join the tables of a sweep's shards into the table
//! the whole sweep would have written (rows sorted by case), after checking that they are
//! shards of one sweep (same definition) and that every case is there exactly once.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value as Json;

use super::case::Status;
use super::error::{Result, SweepError};
use super::figure::{draw_axes, Axis};
use super::{definition, run::count_statuses, table, DEFINITION, FIGURE, TABLE};

/// What a merge did.
#[derive(Debug)]
pub struct Merged {
    /// Cases of the whole sweep.
    pub cases: usize,
    /// By status.
    pub statuses: BTreeMap<Status, usize>,
    /// The figure, or why it was not drawn.
    pub figure: std::result::Result<(), String>,
}

/// The axes of a definition (for the figure).
fn axes_of(def: &Json) -> Vec<Axis> {
    def["vary"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|v| Axis {
                    name: v["name"].as_str().unwrap_or("?").to_string(),
                    values: v["values"]
                        .as_array()
                        .map(|x| {
                            x.iter()
                                .map(|s| {
                                    s.as_str().and_then(|s| s.parse().ok()).unwrap_or(f64::NAN)
                                })
                                .collect()
                        })
                        .unwrap_or_default(),
                    log: v["range"].as_str().is_some_and(|r| r.contains(":log:")),
                    own: v["model_value"]
                        .as_str()
                        .and_then(|s| s.parse().ok())
                        .unwrap_or(f64::NAN),
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The varied values of `case` as the table writes them, from a definition.
fn value_cells(def: &Json, case: usize) -> Vec<String> {
    let vary = def["vary"].as_array().cloned().unwrap_or_default();
    let mut rest = case;
    let mut out = vec![String::new(); vary.len()];
    for (i, v) in vary.iter().enumerate().rev() {
        let values = v["values"].as_array().cloned().unwrap_or_default();
        if values.is_empty() {
            continue;
        }
        out[i] = values[rest % values.len()]
            .as_str()
            .unwrap_or_default()
            .to_string();
        rest /= values.len();
    }
    out
}

/// Merge the sweeps in `dirs` into `out`.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged> {
    let merr = |m: String| SweepError::Merge(m);
    let Some(first) = dirs.first() else {
        return Err(merr("no folders to merge".into()));
    };
    let reference = definition::read(&first.join(DEFINITION))?;
    let header: Vec<String> = reference["columns"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|c| c.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let cases = reference["cases"].as_u64().unwrap_or(0) as usize;
    let nvary = reference["vary"].as_array().map_or(0, Vec::len);
    let mut found: BTreeMap<usize, (String, &Path)> = BTreeMap::new();
    for dir in dirs {
        let def = definition::read(&dir.join(DEFINITION))?;
        if let Some(what) = definition::difference(&def, &reference, true) {
            return Err(merr(format!(
                "{} is not a shard of the sweep in {}: {what}",
                dir.display(),
                first.display()
            )));
        }
        let csv = dir.join(TABLE);
        let text = std::fs::read_to_string(&csv).map_err(SweepError::io("read", &csv))?;
        let bad = |line: usize, reason: String| SweepError::BadTable {
            path: csv.clone(),
            line,
            reason,
        };
        if !text.is_empty() && !text.ends_with('\n') {
            let line = text.lines().count();
            return Err(bad(
                line,
                "the last row is cut off (the sweep was interrupted): resume this shard before merging".into(),
            ));
        }
        let mut lines = text.lines();
        if lines.next() != Some(header.join(",").as_str()) {
            return Err(bad(1, "the header is not the sweep's".into()));
        }
        for (i, line) in lines.enumerate() {
            let cells = table::cells(line);
            if cells.len() != header.len() {
                return Err(bad(
                    i + 2,
                    format!("{} cells, expected {}", cells.len(), header.len()),
                ));
            }
            let case = cells[0]
                .parse::<usize>()
                .ok()
                .filter(|&c| c < cases)
                .ok_or_else(|| {
                    bad(
                        i + 2,
                        format!("case {:?} is not one of 0..{cases}", cells[0]),
                    )
                })?;
            if cells[1..1 + nvary] != value_cells(&reference, case)[..] {
                return Err(bad(
                    i + 2,
                    format!("case {case} has other varied values than the sweep's"),
                ));
            }
            if let Some((_, other)) = found.get(&case) {
                return Err(merr(format!(
                    "case {case} is in both {} and {}",
                    other.display(),
                    dir.display()
                )));
            }
            found.insert(case, (line.to_string(), dir));
        }
    }
    let missing: Vec<usize> = (0..cases).filter(|c| !found.contains_key(c)).collect();
    if let Some(&m) = missing.first() {
        let names: Vec<String> = reference["vary"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|v| v["name"].as_str().unwrap_or("?").to_string())
                    .collect()
            })
            .unwrap_or_default();
        let values = value_cells(&reference, m);
        let example: Vec<String> = names
            .iter()
            .zip(&values)
            .map(|(n, v)| format!("{n} = {v}"))
            .collect();
        return Err(merr(format!(
            "{} of {cases} cases are missing (the first: case {m}, {}); run or resume the shards that hold them",
            missing.len(),
            example.join(", ")
        )));
    }
    std::fs::create_dir_all(out).map_err(SweepError::io("write", out))?;
    let mut whole = reference.clone();
    whole["shard"] = Json::Null;
    let out_def = out.join(DEFINITION);
    if out_def.exists() {
        let there = definition::read(&out_def)?;
        if let Some(what) = definition::difference(&there, &whole, false) {
            return Err(SweepError::DifferentSweep {
                path: out_def,
                what,
            });
        }
    }
    let mut rows: Vec<(usize, String)> = found.into_iter().map(|(c, (l, _))| (c, l)).collect();
    table::write_sorted(&out.join(TABLE), &header, &mut rows)?;
    definition::write(&out_def, &whole)?;
    let model = reference["model"].as_str().unwrap_or("model");
    let figure = draw_axes(
        &axes_of(&reference),
        model,
        &header,
        &rows,
        &out.join(FIGURE),
    );
    Ok(Merged {
        cases,
        statuses: count_statuses(&rows, nvary),
        figure,
    })
}
