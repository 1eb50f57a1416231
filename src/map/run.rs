//! Running a map into a folder and merging shards: the sweep's machinery (definition, table,
//! resume, shards) with the map's columns. `map.json` is the sweep's definition with the map's
//! columns and integrator; `map.csv` is appended to (one write per row) as cases finish, so a
//! rerun after an interruption runs only the missing cases.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use serde_json::Value as Json;

use super::case::{self, Derived};
use super::figure;
use super::{Map, MapError, DEFINITION, TABLE};
use crate::sweep::case::Status;
use crate::sweep::run::count_statuses;
use crate::sweep::table::{self, Writer};
use crate::sweep::{definition, SweepError};

/// What a map run (or a merge) did.
#[derive(Debug)]
pub struct Report {
    /// Cases of this shard (or of the whole map).
    pub total: usize,
    /// Cases found finished in `map.csv` and not run again.
    pub already_done: usize,
    /// Cases run now.
    pub ran: usize,
    /// Finished cases by status.
    pub statuses: BTreeMap<Status, usize>,
    /// The figures written, or why each was not drawn.
    pub figures: Vec<std::result::Result<PathBuf, String>>,
}

/// The definition of `map`: the sweep's, with the map's columns, integrator and kind.
pub fn definition_of(map: &Map) -> Json {
    let mut def = definition::of(&map.sweep);
    def["columns"] = Json::from(map.header());
    def["kind"] = Json::from("map");
    def["integrator"] = Json::from(map.integrator_flags().join(" "));
    def["horizon"] = Json::from(map.t_end());
    let model = &map.sweep.model;
    def["units"] = model
        .coordinates
        .iter()
        .zip(&model.units.coordinates)
        .filter_map(|(q, u)| u.clone().map(|u| (q.clone(), Json::from(u))))
        .collect::<serde_json::Map<String, Json>>()
        .into();
    def
}

/// How `found` differs from `wanted` (`None`: the same map).
fn difference(found: &Json, wanted: &Json, ignore_shard: bool) -> Option<String> {
    if found["kind"] != wanted["kind"] {
        return Some("it is not a map (a sweep's folder?)".into());
    }
    if found["integrator"] != wanted["integrator"] {
        return Some(format!(
            "it ran with {}, not {}",
            found["integrator"].as_str().unwrap_or("?"),
            wanted["integrator"].as_str().unwrap_or("?")
        ));
    }
    definition::difference(found, wanted, ignore_shard).map(|w| {
        w.replace("--vary", "the ω and k values of")
            .replace("sweep", "map")
    })
}

/// What the figures need of a map, read from its definition (so a merge can draw them too).
pub fn axes_of(def: &Json) -> Option<figure::Axes> {
    let vary = def["vary"].as_array()?;
    let get = |i: usize| -> Option<(Vec<f64>, f64)> {
        let v = vary.get(i)?;
        let values = v["values"]
            .as_array()?
            .iter()
            .map(|x| x.as_str().and_then(|s| s.parse().ok()))
            .collect::<Option<Vec<f64>>>()?;
        let own = v["model_value"].as_str()?.parse().ok()?;
        Some((values, own))
    };
    let (omega, omega_own) = get(0)?;
    let (k, k_own) = get(1)?;
    Some(figure::Axes {
        model: def["model"].as_str().unwrap_or("model").to_string(),
        omega: omega.iter().map(|w| w / omega_own).collect(),
        k: k.iter().map(|x| x / k_own).collect(),
        t_end: def["horizon"].as_f64().unwrap_or(f64::NAN),
        units: def["units"]
            .as_object()
            .map(|o| {
                o.iter()
                    .filter_map(|(q, u)| u.as_str().map(|u| (q.clone(), u.to_string())))
                    .collect()
            })
            .unwrap_or_default(),
    })
}

/// Run `map` into `out` with `jobs` threads (`None`: one per core), drawing the figures with
/// `tolerance`. `progress(done, to_run)` is called as cases finish.
pub fn run(
    map: &Map,
    out: &Path,
    jobs: Option<usize>,
    tolerance: f64,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Report, MapError> {
    let sweep = &map.sweep;
    std::fs::create_dir_all(out).map_err(SweepError::io("write", out))?;
    let def = definition_of(map);
    let def_path = out.join(DEFINITION);
    let csv = out.join(TABLE);
    if def_path.exists() {
        let found = definition::read(&def_path)?;
        if let Some(what) = difference(&found, &def, false) {
            return Err(SweepError::DifferentSweep {
                path: def_path,
                what,
            }
            .into());
        }
    } else if csv.exists() {
        return Err(SweepError::DifferentSweep {
            path: def_path,
            what: format!("{} is there without it", csv.display()),
        }
        .into());
    } else {
        definition::write(&def_path, &def)?;
    }
    let header = map.header();
    let (existing, writer) = if csv.exists() {
        let e = table::read(&csv, &header, sweep)?;
        let w = Writer::resume(&csv, e.valid_len)?;
        (e.rows, w)
    } else {
        (Vec::new(), Writer::create(&csv, &header)?)
    };
    let done: HashSet<usize> = existing.iter().map(|(c, _)| *c).collect();
    let mine: Vec<usize> = (0..sweep.cases()).filter(|&c| sweep.in_shard(c)).collect();
    // The costliest cases (highest ω, last in the table) first, so the pool does not end on one.
    let todo: Vec<usize> = mine
        .iter()
        .rev()
        .copied()
        .filter(|c| !done.contains(c))
        .collect();
    let derived: Derived = if todo.is_empty() {
        Err("not needed".into())
    } else {
        case::derive(&sweep.model)
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs.unwrap_or(0))
        .build()
        .map_err(|e| SweepError::Threads {
            jobs: jobs.unwrap_or(0),
            message: e.to_string(),
        })?;
    let writer = Mutex::new(writer);
    let rows = Mutex::new(existing);
    let finished = std::sync::atomic::AtomicUsize::new(0);
    progress(0, todo.len());
    // One queue in `todo`'s order (costliest first) that every worker takes its next case from:
    // rayon's splitting of a list would hand one worker the cheap half at the start, and the
    // run could end on one long case.
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed: Mutex<Option<SweepError>> = Mutex::new(None);
    let worker = || loop {
        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let Some(&case) = todo.get(i) else { break };
        if failed.lock().unwrap_or_else(|p| p.into_inner()).is_some() {
            break;
        }
        let (_, line) = map.run_case(case, &derived);
        // A poisoned lock: another worker panicked while writing; the file is whole up to its
        // row, so carry on.
        let mut w = writer.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = w.row(&line) {
            failed
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .get_or_insert(e);
            break;
        }
        drop(w);
        rows.lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((case, line));
        let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        progress(n, todo.len());
    };
    pool.scope(|s| {
        for _ in 0..pool.current_num_threads().min(todo.len()) {
            s.spawn(|_| worker());
        }
    });
    if let Some(e) = failed.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e.into());
    }
    let mut rows = rows.into_inner().unwrap_or_else(|p| p.into_inner());
    if rows.len() == mine.len() {
        table::write_sorted(&csv, &header, &mut rows)?;
    } else {
        rows.sort_by_key(|(c, _)| *c);
    }
    let figures = match axes_of(&def) {
        Some(axes) => figure::draw_all(&axes, &header, &rows, tolerance, out),
        None => vec![Err("the definition has no ω and k axes".into())],
    };
    Ok(Report {
        total: mine.len(),
        already_done: done.len(),
        ran: todo.len(),
        statuses: count_statuses(&rows, 2),
        figures,
    })
}

/// Join the `map.csv` of shard folders `dirs` into `out` (they must be shards of one map, with
/// every case exactly once), and draw the figures with `tolerance`.
pub fn merge(dirs: &[PathBuf], out: &Path, tolerance: f64) -> Result<Report, MapError> {
    let merr = |m: String| MapError::Sweep(SweepError::Merge(m));
    let mut reference: Option<Json> = None;
    let mut found: BTreeMap<usize, (String, PathBuf)> = BTreeMap::new();
    for dir in dirs {
        let def = definition::read(&dir.join(DEFINITION))?;
        match &reference {
            None => reference = Some(def.clone()),
            Some(r) => {
                if let Some(what) = difference(&def, r, true) {
                    return Err(merr(format!(
                        "{} is not a shard of the same map as {} ({what})",
                        dir.display(),
                        dirs[0].display()
                    )));
                }
            }
        }
        let path = dir.join(TABLE);
        let text = std::fs::read_to_string(&path).map_err(SweepError::io("read", &path))?;
        let bad = |line: usize, reason: String| {
            MapError::Sweep(SweepError::BadTable {
                path: path.clone(),
                line,
                reason,
            })
        };
        if !text.is_empty() && !text.ends_with('\n') {
            return Err(bad(
                text.lines().count(),
                "the last row is cut off (the map was interrupted): resume this shard before merging".into(),
            ));
        }
        let header: Vec<String> = def["columns"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|c| c.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let cases = def["cases"].as_u64().unwrap_or(0) as usize;
        let mut lines = text.lines();
        if lines.next() != Some(header.join(",").as_str()) {
            return Err(bad(1, "the header is not the map's".into()));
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
            if let Some((_, other)) = found.get(&case) {
                return Err(merr(format!(
                    "case {case} is in both {} and {}",
                    other.display(),
                    dir.display()
                )));
            }
            found.insert(case, (line.to_string(), dir.clone()));
        }
    }
    let Some(reference) = reference else {
        return Err(merr("no folders to merge".into()));
    };
    let cases = reference["cases"].as_u64().unwrap_or(0) as usize;
    let missing: Vec<usize> = (0..cases).filter(|c| !found.contains_key(c)).collect();
    if let Some(&m) = missing.first() {
        return Err(merr(format!(
            "{} of {cases} cases are missing (the first: case {m}); run or resume the shards that hold them",
            missing.len()
        )));
    }
    std::fs::create_dir_all(out).map_err(SweepError::io("write", out))?;
    let mut whole = reference.clone();
    whole["shard"] = Json::Null;
    let header: Vec<String> = whole["columns"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|c| c.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    let mut rows: Vec<(usize, String)> = found.into_iter().map(|(c, (l, _))| (c, l)).collect();
    table::write_sorted(&out.join(TABLE), &header, &mut rows)?;
    definition::write(&out.join(DEFINITION), &whole)?;
    let figures = match axes_of(&whole) {
        Some(axes) => figure::draw_all(&axes, &header, &rows, tolerance, out),
        None => vec![Err("the definition has no ω and k axes".into())],
    };
    Ok(Report {
        total: cases,
        already_done: cases,
        ran: 0,
        statuses: count_statuses(&rows, 2),
        figures,
    })
}
