//! `sweep.csv`: one row per case, written (and flushed) as each case finishes, read back to
//! resume. Numbers are written as `summary.json` writes them (shortest text that reads back to the
//! same bits). Its columns are listed in docs/sweep.md.

use std::io::Write;
use std::path::Path;

use serde_json::Value as Json;
use vocesc_core::metrics::{Lyapunov, Metrics};
use vocesc_core::Model;

use super::error::{Result, SweepError};
use super::Sweep;

/// Columns before the varied names.
pub const CASE: &str = "case";
/// Columns between the varied names and the metrics.
pub const STATUS_COLUMNS: [&str; 3] = ["status", "failed_system", "stop_time"];
/// Columns after the metrics.
/// `settles` is the settling verdict of `vocesc simulate` (src/settle.rs): yes, no,
/// undetermined or not_asked, empty for a case that did not run to t_end.
pub const TAIL_COLUMNS: [&str; 4] = ["settles", "steps_closed_loop", "steps_averaged", "message"];

/// A number as `summary.json` writes it; null (NaN, ±∞) as an empty cell.
pub fn cell(v: f64) -> String {
    if v.is_finite() {
        Json::from(v).to_string()
    } else {
        String::new()
    }
}

/// Text for a CSV cell: commas, quotes and line breaks replaced, so every row is one line of
/// plain fields.
pub fn text_cell(s: &str) -> String {
    s.chars()
        .map(|c| match c {
            ',' => ';',
            '"' => '\'',
            '\n' | '\r' => ' ',
            c => c,
        })
        .collect()
}

/// The metrics of a run as (column, cell) pairs, in `summary.json`'s order.
pub fn metric_cells(model: &Model, metrics: &Metrics) -> Vec<(String, String)> {
    let json = serde_json::to_value(metrics).unwrap_or(Json::Null);
    let mut out = Vec::new();
    flatten("", &json, &model.coordinates, &mut out);
    out
}

fn flatten(prefix: &str, v: &Json, coordinates: &[String], out: &mut Vec<(String, String)>) {
    match v {
        Json::Object(map) => {
            for (k, v) in map {
                let name = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(&name, v, coordinates, out);
            }
        }
        Json::Array(items) => {
            for (i, v) in items.iter().enumerate() {
                let label = if items.len() == coordinates.len() {
                    coordinates[i].clone()
                } else {
                    (i + 1).to_string()
                };
                flatten(&format!("{prefix}[{label}]"), v, coordinates, out);
            }
        }
        Json::Null => out.push((prefix.to_string(), String::new())),
        Json::Number(n) => out.push((prefix.to_string(), n.to_string())),
        Json::Bool(b) => out.push((prefix.to_string(), b.to_string())),
        Json::String(s) => out.push((prefix.to_string(), text_cell(s))),
    }
}

/// The metric columns of `model` (those of a run's `summary.json`).
pub fn metric_columns(model: &Model) -> Vec<String> {
    let n = model.n();
    let nan = vec![f64::NAN; n];
    // Every field set, so every column appears; a new metric must be added here, and then
    // shows up in the CSV by itself.
    let template = Metrics {
        final_mean_q: nan.clone(),
        final_q_averaged: nan.clone(),
        target: vec![Some(0.0); n],
        final_error: Some(0.0),
        settling_band: Some(0.0),
        settling_time: Some(0.0),
        ripple: nan.clone(),
        predicted_ripple: nan,
        final_mean_u_hat: 0.0,
        control_effort: 0.0,
        max_deviation: 0.0,
        lyapunov: Lyapunov {
            max: 0.0,
            min: 0.0,
            last: 0.0,
            fraction_nonpositive: 0.0,
        },
    };
    metric_cells(model, &template)
        .into_iter()
        .map(|(c, _)| c)
        .collect()
}

/// The header of a sweep's CSV.
pub fn header(sweep: &Sweep) -> Vec<String> {
    let mut h = vec![CASE.to_string()];
    h.extend(sweep.vary.iter().map(|v| v.name.clone()));
    h.extend(STATUS_COLUMNS.iter().map(|s| s.to_string()));
    h.extend(metric_columns(&sweep.model));
    h.extend(TAIL_COLUMNS.iter().map(|s| s.to_string()));
    h
}

/// The rows of a sweep's CSV that are complete, by case, and the byte length they end at (a
/// line cut off by a kill, without its line break, is not counted, so it is run again).
pub struct Existing {
    /// (case, the row's line without its line break), in file order.
    pub rows: Vec<(usize, String)>,
    /// Bytes of the header and the complete rows.
    pub valid_len: u64,
}

/// Read `path`, checking its header against `header` and every row's case index and varied
/// values against `sweep`.
pub fn read(path: &Path, header: &[String], sweep: &Sweep) -> Result<Existing> {
    let text = std::fs::read_to_string(path).map_err(SweepError::io("read", path))?;
    let bad = |line: usize, reason: String| SweepError::BadTable {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let mut rows = Vec::new();
    let mut seen = std::collections::HashSet::new();
    let mut valid_len = 0u64;
    let expected_header = header.join(",");
    for (i, piece) in text.split_inclusive('\n').enumerate() {
        let Some(line) = piece.strip_suffix('\n') else {
            // Cut off mid-write: dropped, and the case runs again.
            break;
        };
        if i == 0 {
            if line != expected_header {
                return Err(bad(
                    1,
                    format!("the header is not this sweep's:\n  found    {line}\n  expected {expected_header}"),
                ));
            }
        } else {
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != header.len() {
                return Err(bad(
                    i + 1,
                    format!("{} cells, expected {}", cells.len(), header.len()),
                ));
            }
            let case: usize = cells[0]
                .parse()
                .ok()
                .filter(|&c| c < sweep.cases())
                .ok_or_else(|| {
                    bad(
                        i + 1,
                        format!("case {:?} is not one of 0..{}", cells[0], sweep.cases()),
                    )
                })?;
            if !sweep.in_shard(case) {
                return Err(bad(i + 1, format!("case {case} is not in this shard")));
            }
            let values = sweep.values(case);
            for (k, v) in values.iter().enumerate() {
                if cells[1 + k] != cell(*v) {
                    return Err(bad(
                        i + 1,
                        format!(
                            "case {case} has {} = {}, expected {}",
                            sweep.vary[k].name,
                            cells[1 + k],
                            cell(*v)
                        ),
                    ));
                }
            }
            if !seen.insert(case) {
                return Err(bad(i + 1, format!("case {case} appears twice")));
            }
            rows.push((case, line.to_string()));
        }
        valid_len += piece.len() as u64;
    }
    Ok(Existing { rows, valid_len })
}

/// Held while a row is written: a process that must end at once (a second Ctrl-C) takes it
/// first, so it never ends in the middle of a row.
pub static ROW_WRITE: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Appends rows to a sweep's CSV, one `write` per row so a kill leaves at most one cut-off line.
pub struct Writer {
    file: std::fs::File,
    path: std::path::PathBuf,
}

impl Writer {
    /// Start a new table with `header`.
    pub fn create(path: &Path, header: &[String]) -> Result<Writer> {
        let mut file = std::fs::File::create(path).map_err(SweepError::io("write", path))?;
        file.write_all(format!("{}\n", header.join(",")).as_bytes())
            .map_err(SweepError::io("write", path))?;
        Ok(Writer {
            file,
            path: path.to_path_buf(),
        })
    }

    /// Continue a table after its first `valid_len` bytes (a cut-off last line is removed).
    pub fn resume(path: &Path, valid_len: u64) -> Result<Writer> {
        let file = std::fs::OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(SweepError::io("write", path))?;
        file.set_len(valid_len)
            .map_err(SweepError::io("write", path))?;
        let mut w = Writer {
            file,
            path: path.to_path_buf(),
        };
        use std::io::Seek;
        w.file
            .seek(std::io::SeekFrom::End(0))
            .map_err(SweepError::io("write", path))?;
        Ok(w)
    }

    /// Append one row (a line without its line break), holding [`ROW_WRITE`] meanwhile.
    pub fn row(&mut self, line: &str) -> Result<()> {
        let mut bytes = Vec::with_capacity(line.len() + 1);
        bytes.extend_from_slice(line.as_bytes());
        bytes.push(b'\n');
        let _writing = ROW_WRITE.lock().unwrap_or_else(|p| p.into_inner());
        self.file
            .write_all(&bytes)
            .map_err(SweepError::io("write", &self.path))
    }
}

/// Write a complete table: the header, then `rows` sorted by case, replacing `path` at once
/// (through a temporary file beside it), so a finished sweep's table is the same whatever
/// order its cases finished in.
pub fn write_sorted(path: &Path, header: &[String], rows: &mut [(usize, String)]) -> Result<()> {
    rows.sort_by_key(|(c, _)| *c);
    let mut text = header.join(",");
    text.push('\n');
    for (_, line) in rows.iter() {
        text.push_str(line);
        text.push('\n');
    }
    let tmp = path.with_extension("csv.tmp");
    std::fs::write(&tmp, text).map_err(SweepError::io("write", &tmp))?;
    std::fs::rename(&tmp, path).map_err(SweepError::io("write", path))
}

/// Split a row into its cells.
pub fn cells(line: &str) -> Vec<&str> {
    line.split(',').collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A resumed table loses the cut-off line before the first new row, so a second
    /// interruption still leaves a readable table.
    #[test]
    fn resuming_drops_the_cut_off_line_before_appending() {
        let dir = std::env::temp_dir().join(format!("vocesc-table-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("sweep.csv");
        std::fs::write(&path, "case,k\n0,1.0\n1,2.").unwrap();
        let mut w = Writer::resume(&path, "case,k\n0,1.0\n".len() as u64).unwrap();
        w.row("1,2.0").unwrap();
        drop(w);
        let text = std::fs::read_to_string(&path).unwrap();
        std::fs::remove_dir_all(&dir).ok();
        assert_eq!(text, "case,k\n0,1.0\n1,2.0\n");
    }

    #[test]
    fn cells_are_summary_json_numbers_and_plain_text() {
        assert_eq!(cell(1.0), "1.0");
        assert_eq!(cell(0.1 + 0.2), "0.30000000000000004");
        assert_eq!(cell(f64::NAN), "");
        assert_eq!(text_cell("a, \"b\"\nc"), "a; 'b' c");
    }
}
