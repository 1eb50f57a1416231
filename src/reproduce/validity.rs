//! The flapper's validity map in REPORT.md: a coarse `vocesc map` of the flapper (a few ω
//! multipliers at k ×1/2 and ×1, short and on RK4, so that it is cheap; its cost is in
//! docs/map.md) and the sentences REPORT.md writes from its table: from which ω the first-order
//! average describes the loop, and what the loop does there.

use std::path::{Path, PathBuf};

use crate::map::case::Averaged;
use crate::map::onset::{fmt, onset, Onset};
use crate::map::{self, Map, Settings};

/// Model name whose scenario gets the map.
pub const MODEL: &str = "flapper";
/// Horizon of the report's map (s), as in the measurements.
pub const T_END: f64 = 5.0;
/// ω multipliers ×1/4 … ×256 (six points: factors of 4).
pub const OMEGA_RANGE: (f64, f64) = (0.25, 256.0);
/// Points along ω and k.
pub const POINTS: (usize, usize) = (6, 2);
/// k multipliers.
pub const K_RANGE: (f64, f64) = (0.5, 1.0);
/// Tolerance (m for z, rad for φ).
pub const TOLERANCE: f64 = 0.1;
/// The map's folder under the scenario's.
pub const DIR: &str = "map";

/// The map's numbers as the report reads them.
#[derive(Clone, Debug)]
pub struct Validity {
    /// The map's folder, relative to the report.
    pub dir: PathBuf,
    /// The onset of each averaged model (k ×1).
    pub onsets: Vec<Onset>,
    /// Wall time of the map (s).
    pub seconds: f64,
    /// The unit of each coordinate (" m", or empty), for the sentences.
    pub units: Vec<String>,
}

/// Run the report's map of `model_file` into `out` (the scenario's folder).
pub fn run(model_file: &Path, out: &Path, stem: &str) -> Result<Validity, String> {
    let start = std::time::Instant::now();
    let settings = Settings {
        omega_range: OMEGA_RANGE,
        k_range: K_RANGE,
        points: POINTS,
        t_end: Some(T_END),
        ..Settings::default()
    };
    let m = Map::new(model_file, settings).map_err(|e| e.to_string())?;
    let dir = out.join(stem).join(DIR);
    let report = map::run(&m, &dir, None, TOLERANCE, &|_, _| {}).map_err(|e| e.to_string())?;
    if let Some(Err(e)) = report.figures.iter().find(|f| f.is_err()) {
        return Err(format!("a figure was not drawn: {e}"));
    }
    let text = std::fs::read_to_string(dir.join(map::TABLE)).map_err(|e| e.to_string())?;
    let mut lines = text.lines();
    let header: Vec<String> = lines
        .next()
        .unwrap_or_default()
        .split(',')
        .map(String::from)
        .collect();
    let rows: Vec<(usize, String)> = lines
        .filter_map(|l| Some((l.split(',').next()?.parse().ok()?, l.to_string())))
        .collect();
    let onsets = Averaged::ALL
        .iter()
        .filter_map(|&a| onset(a, &header, &rows, POINTS.1, TOLERANCE))
        .collect();
    let model = &m.sweep.model;
    let units = (0..model.n())
        .map(|i| {
            model
                .units
                .coordinates
                .get(i)
                .cloned()
                .flatten()
                .map_or(String::new(), |u| format!(" {u}"))
        })
        .collect();
    Ok(Validity {
        units,
        dir: PathBuf::from(stem).join(DIR),
        onsets,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The report's section: the figure, the row at k ×1, and what it shows.
pub fn markdown(v: &Validity) -> String {
    let mut md = String::new();
    let push = |md: &mut String, s: String| {
        md.push_str(&s);
        md.push('\n');
    };
    push(
        &mut md,
        format!(
            "#### Where first-order averaging describes the loop\n\n`vocesc map` over ω ×{} … ×{} \
             ({} points) and k ×{} … ×{} ({} points), 0 … {} s, RK4 at {} steps per dither \
             period, other gains as in the paper (a coarse map, so `vocesc reproduce` stays quick; \
             `vocesc map models/flapper.toml --t-end 5` draws the 16 × 16 one). Error: the largest \
             |q − q_model| of the loop itself over the output samples; tolerance {} (m for z, \
             rad for φ). Table: `{}`.\n",
            fmt(OMEGA_RANGE.0),
            fmt(OMEGA_RANGE.1),
            POINTS.0,
            fmt(K_RANGE.0),
            fmt(K_RANGE.1),
            POINTS.1,
            T_END,
            map::DEFAULT_STEPS_PER_PERIOD,
            TOLERANCE,
            v.dir.join(map::TABLE).display(),
        ),
    );
    push(
        &mut md,
        format!(
            "![flapper validity map]({})\n",
            v.dir
                .join(crate::map::figure::file_name(Averaged::Exact))
                .display()
        ),
    );
    let Some(exact) = v.onsets.iter().find(|o| o.model == Averaged::Exact) else {
        push(&mut md, "The map has no exact-average columns.\n".into());
        return md;
    };
    let lifted = v.onsets.iter().find(|o| o.model == Averaged::Lifted);
    let coords: Vec<&str> = exact.coordinates.iter().map(|(q, _)| q.as_str()).collect();
    // Rows start "|x", not "| x": tests/core/reproduce.rs counts the claims table's rows by
    // their "| " start.
    let mut head = String::from("|ω × | loop |");
    let mut rule = String::from("|---|---|");
    for q in &coords {
        head.push_str(&format!(
            " max \\|{q} − {q}_avg\\| (exact) | max \\|{q} − {q}_lift\\| |"
        ));
        rule.push_str("---|---|");
    }
    for q in &coords {
        head.push_str(&format!(" loop {q}(T) | average {q}_avg(T) |"));
        rule.push_str("---|---|");
    }
    push(&mut md, format!("At k ×{}:\n", fmt(exact.k_factor)));
    push(&mut md, head);
    push(&mut md, rule);
    for (i, p) in exact.row.iter().enumerate() {
        let mut line = format!("|×{} | {} |", fmt(p.omega_factor), p.status);
        for (c, _) in coords.iter().enumerate() {
            let l = lifted
                .and_then(|o| o.row.get(i))
                .map_or(f64::NAN, |lp| lp.max_error[c]);
            line.push_str(&format!(" {} | {} |", fmt(p.max_error[c]), fmt(l)));
        }
        for (c, _) in coords.iter().enumerate() {
            line.push_str(&format!(
                " {} | {} |",
                fmt(p.final_mean_q[c]),
                fmt(p.final_q_averaged[c])
            ));
        }
        push(&mut md, line);
    }
    md.push('\n');
    for o in &v.onsets {
        push(&mut md, format!("- {}: {}.", o.model.name(), o.sentence()));
    }
    md.push('\n');
    push(&mut md, conclusion(exact, &v.units));
    md
}

/// What the row says about the height seeking, from its numbers: if the first-order average
/// misses the loop at the paper's ω, and where it does describe the loop the loop ends farther
/// from the target than at the paper's ω, then the seeking at the paper's gains is not
/// first-order averaging's.
pub fn conclusion(exact: &Onset, units: &[String]) -> String {
    let judged = exact.coordinates.iter().position(|(_, j)| *j).unwrap_or(0);
    let q = &exact.coordinates[judged].0;
    let unit = units.get(judged).map_or("", String::as_str);
    let Some(paper) = exact
        .row
        .iter()
        .filter(|p| p.status == "ok")
        .min_by(|a, b| {
            a.omega_factor
                .ln()
                .abs()
                .total_cmp(&b.omega_factor.ln().abs())
        })
    else {
        return "The loop failed at every ω of the map's row; nothing to conclude.\n".into();
    };
    let (there, found) = match exact.onset {
        Some(i) => (&exact.row[i], true),
        None => match exact.row.last() {
            Some(p) => (p, false),
            None => return String::new(),
        },
    };
    let mut s = format!(
        "At the paper's gains (ω ×{}) the loop's {q} departs from the first-order average's by up \
         to {}{unit} and ends at {q}(T) = {}{unit} (final error {}{unit}), the average at {}{unit}. ",
        fmt(paper.omega_factor),
        fmt(paper.max_error[judged]),
        fmt(paper.final_mean_q[judged]),
        fmt(paper.final_error),
        fmt(paper.final_q_averaged[judged]),
    );
    if found {
        s.push_str(&format!(
            "First-order averaging starts to describe the loop (within {}{unit} in {q}) at \
             ω ×{}: there the loop ends at {q}(T) = {}{unit} beside the average's {}{unit} \
             (final error {}{unit}). ",
            exact.tolerance,
            fmt(there.omega_factor),
            fmt(there.final_mean_q[judged]),
            fmt(there.final_q_averaged[judged]),
            fmt(there.final_error),
        ));
    } else {
        s.push_str(&format!(
            "First-order averaging does not describe the loop within {} at any ω of the map \
             (up to ×{}, where the error is {}{unit}). ",
            exact.tolerance,
            fmt(there.omega_factor),
            fmt(there.max_error[judged]),
        ));
    }
    let misses_at_paper = paper.max_error[judged] >= exact.tolerance;
    let worse_where_valid = there.final_error > paper.final_error;
    if misses_at_paper && worse_where_valid {
        s.push_str(&format!(
            "Where the average holds, the loop no longer heads for its target but follows the \
             average away from it, so at the paper's gains the height seeking rests on effects \
             beyond first-order averaging (measured: final error {} at ×{} against {} at ×{}).\n",
            fmt(there.final_error),
            fmt(there.omega_factor),
            fmt(paper.final_error),
            fmt(paper.omega_factor),
        ));
    } else if misses_at_paper {
        s.push_str(
            "First-order averaging does not describe the loop at the paper's gains; where it \
             does, the loop ends at least as close to its target.\n",
        );
    } else {
        s.push_str("First-order averaging describes the loop at the paper's gains.\n");
    }
    s
}
