//! Where an averaged model starts to describe the loop: along the map's row of k nearest the
//! model's own (×1), the smallest ω multiplier from which on every case's largest error, in
//! each coordinate with a target (all coordinates when none has one), is below the tolerance;
//! and what the loop does there (its final period mean, final error, settling time). Read
//! from a map's table, so `vocesc map` and REPORT.md print the map's own numbers.

use super::case::Averaged;

/// One case of the row, as the onset reads it.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    /// ω multiplier.
    pub omega_factor: f64,
    /// The loop's status.
    pub status: String,
    /// Largest error per coordinate (NaN: the model or the loop failed).
    pub max_error: Vec<f64>,
    /// The loop's period mean of each q over its last period.
    pub final_mean_q: Vec<f64>,
    /// The averaged system's q̄ at t_end.
    pub final_q_averaged: Vec<f64>,
    /// The loop's final error (‖mean q − q*‖ over the coordinates with a target).
    pub final_error: f64,
    /// The loop's settling time (NaN: not settled).
    pub settling_time: f64,
    /// The settling verdict of the row (`settles`: yes, no, undetermined; empty in older maps).
    pub settles: String,
}

/// The onset of one averaged model.
#[derive(Clone, Debug, PartialEq)]
pub struct Onset {
    /// The model.
    pub model: Averaged,
    /// The k multiplier of the row.
    pub k_factor: f64,
    /// The coordinates, and whether each is judged (has a target).
    pub coordinates: Vec<(String, bool)>,
    /// The row, by ω.
    pub row: Vec<Point>,
    /// Index in `row` of the onset (`None`: not below the tolerance at the largest ω).
    pub onset: Option<usize>,
    /// The tolerance.
    pub tolerance: f64,
}

/// The onset of `m` in a map's table (`header`, `rows` sorted by case), along the row of k
/// nearest ×1. `None` if the table lacks the columns or the row.
pub fn onset(
    m: Averaged,
    header: &[String],
    rows: &[(usize, String)],
    k_points: usize,
    tolerance: f64,
) -> Option<Onset> {
    let col = |name: &str| header.iter().position(|h| h == name);
    let coords = super::figure::coordinates(header);
    let kx = col("k_factor")?;
    let wx = col("omega_factor")?;
    let status = col("status")?;
    let parse = |line: &str| -> Vec<String> { line.split(',').map(String::from).collect() };
    let num = |c: &[String], i: Option<usize>| {
        i.and_then(|i| c.get(i))
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    // The k index nearest ×1 (by log distance), from the first ω's row.
    let first: Vec<Vec<String>> = rows
        .iter()
        .filter(|(c, _)| *c < k_points)
        .map(|(_, l)| parse(l))
        .collect();
    let j = first
        .iter()
        .enumerate()
        .min_by(|a, b| {
            num(a.1, Some(kx))
                .ln()
                .abs()
                .total_cmp(&num(b.1, Some(kx)).ln().abs())
        })
        .map(|(j, _)| j)?;
    let k_factor = num(&first[j], Some(kx));
    // Targets from a case that ran (a failed case has no metric cells).
    let ran: Option<Vec<String>> = rows
        .iter()
        .map(|(_, l)| parse(l))
        .find(|c| c.get(status).map(String::as_str) == Some("ok"));
    let targeted: Vec<bool> = coords
        .iter()
        .map(|q| {
            let Some(c) = &ran else { return false };
            col(&format!("target[{q}]"))
                .and_then(|i| c.get(i))
                .is_some_and(|s| !s.is_empty())
        })
        .collect();
    let judged: Vec<bool> = if targeted.iter().any(|&t| t) {
        targeted
    } else {
        vec![true; coords.len()]
    };
    let row: Vec<Point> = rows
        .iter()
        .filter(|(c, _)| c % k_points == j)
        .map(|(_, l)| {
            let c = parse(l);
            let model_ok = col(&m.status_column())
                .and_then(|i| c.get(i))
                .map(String::as_str)
                == Some("ok");
            Point {
                omega_factor: num(&c, Some(wx)),
                status: c.get(status).cloned().unwrap_or_default(),
                max_error: coords
                    .iter()
                    .map(|q| {
                        if model_ok {
                            num(&c, col(&m.max_column(q)))
                        } else {
                            f64::NAN
                        }
                    })
                    .collect(),
                final_mean_q: coords
                    .iter()
                    .map(|q| num(&c, col(&format!("final_mean_q[{q}]"))))
                    .collect(),
                final_q_averaged: coords
                    .iter()
                    .map(|q| num(&c, col(&format!("final_q_averaged[{q}]"))))
                    .collect(),
                final_error: num(&c, col("final_error")),
                settling_time: num(&c, col("settling_time")),
                settles: col("settles")
                    .and_then(|i| c.get(i))
                    .map(|v| v.to_string())
                    .unwrap_or_default(),
            }
        })
        .collect();
    let below = |p: &Point| {
        p.status == "ok"
            && p.max_error
                .iter()
                .zip(&judged)
                .all(|(e, &judge)| !judge || *e < tolerance)
    };
    // The first ω from which on every case is below.
    let mut onset = None;
    for i in (0..row.len()).rev() {
        if below(&row[i]) {
            onset = Some(i);
        } else {
            break;
        }
    }
    Some(Onset {
        model: m,
        k_factor,
        coordinates: coords.into_iter().zip(judged).collect(),
        row,
        onset,
        tolerance,
    })
}

impl Onset {
    /// One sentence: from which ω× the model describes the loop, and what the loop does there.
    pub fn sentence(&self) -> String {
        let judged: Vec<&str> = self
            .coordinates
            .iter()
            .filter(|(_, j)| *j)
            .map(|(q, _)| q.as_str())
            .collect();
        // Cases not compared: the loop failed, or the model did (a NaN error).
        let failed: Vec<String> = self
            .row
            .iter()
            .filter(|p| {
                p.status != "ok"
                    || p.max_error
                        .iter()
                        .zip(&self.coordinates)
                        .any(|(e, (_, j))| *j && !e.is_finite())
            })
            .map(|p| {
                let what = if p.status == "diverged" {
                    "the loop diverged".to_string()
                } else if p.status != "ok" {
                    format!("the loop stopped ({})", p.status.replace('_', " "))
                } else {
                    format!("the {} failed", self.model.title())
                };
                format!("ω ×{}: {what}", fmt(p.omega_factor))
            })
            .collect();
        match self.onset {
            None if failed.len() == self.row.len() => format!(
                "the {} cannot be compared with the loop at k ×{}: no case of that row ran ({})",
                self.model.title(),
                fmt(self.k_factor),
                failed.join("; ")
            ),
            None => format!(
                "the {} stays {} or more from the loop in {} at every ω up to ×{} (k ×{}){}",
                self.model.title(),
                self.tolerance,
                judged.join(", "),
                fmt(self.row.last().map_or(f64::NAN, |p| p.omega_factor)),
                fmt(self.k_factor),
                if failed.is_empty() {
                    String::new()
                } else {
                    format!(
                        ", where both ran; {} of {} cases not compared ({})",
                        failed.len(),
                        self.row.len(),
                        failed.join("; ")
                    )
                }
            ),
            Some(i) => {
                let p = &self.row[i];
                let means: Vec<String> = self
                    .coordinates
                    .iter()
                    .zip(&p.final_mean_q)
                    .zip(&p.final_q_averaged)
                    .map(|(((q, _), m), a)| format!("{q} → {} (average {})", fmt(*m), fmt(*a)))
                    .collect();
                format!(
                    "the {} describes the loop within {} in {} from ω ×{} on (k ×{}); there the loop ends at {}, final error {}, {}",
                    self.model.title(),
                    self.tolerance,
                    judged.join(", "),
                    fmt(p.omega_factor),
                    fmt(self.k_factor),
                    means.join(", "),
                    fmt(p.final_error),
                    match (p.settles.as_str(), p.settling_time.is_finite()) {
                        ("yes", true) => format!("settled at {} s", fmt(p.settling_time)),
                        ("undetermined", true) => format!(
                            "in the band from {} s, but too briefly for the settling rule \
                             (undetermined)",
                            fmt(p.settling_time)
                        ),
                        _ => "not settled".into(),
                    }
                )
            }
        }
    }
}

/// A number with four significant digits.
pub fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return "—".into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let digits = (3 - v.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{v:.digits$}");
    if v.abs() >= 1e5 || v.abs() < 1e-3 {
        format!("{v:.3e}")
    } else {
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A two-coordinate table by hand: z has a target, phi none, so only z is judged.
    fn table(z_errors: &[&str], statuses: &[&str]) -> (Vec<String>, Vec<(usize, String)>) {
        let header: Vec<String> = [
            "case",
            "omega",
            "k",
            "status",
            "omega_factor",
            "k_factor",
            "target[z]",
            "target[phi]",
            "final_mean_q[z]",
            "final_q_averaged[z]",
            "final_error",
            "exact.status",
            "exact.max_error[z]",
            "exact.max_error[phi]",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let mut rows = Vec::new();
        for (i, (e, st)) in z_errors.iter().zip(statuses).enumerate() {
            for (j, k) in ["0.5", "1.0"].iter().enumerate() {
                let case = 2 * i + j;
                let w = 2f64.powi(i as i32);
                rows.push((
                    case,
                    format!("{case},1,1,{st},{w:?},{k},1.0,,0.5,0.4,0.5,ok,{e},99"),
                ));
            }
        }
        (header, rows)
    }

    #[test]
    fn the_onset_is_the_first_omega_from_which_every_case_is_within() {
        // Within at ×2, out at ×4, within from ×8 on: the onset is ×8, not ×2.
        let (h, r) = table(&["1", "0.05", "0.2", "0.05", "0.01"], &["ok"; 5]);
        let o = onset(Averaged::Exact, &h, &r, 2, 0.1).unwrap();
        assert_eq!(o.k_factor, 1.0);
        assert_eq!(
            o.coordinates,
            vec![("z".into(), true), ("phi".into(), false)]
        );
        assert_eq!(o.onset, Some(3));
        assert_eq!(o.row[3].omega_factor, 8.0);
        // phi's error of 99 is not judged: it has no target.
        assert!(
            o.sentence().contains("from ω ×8.000 on"),
            "{}",
            o.sentence()
        );
    }

    #[test]
    fn no_onset_when_the_largest_omega_is_out_or_failed() {
        let (h, r) = table(&["1", "0.05", "0.05", "0.05", "0.5"], &["ok"; 5]);
        assert_eq!(onset(Averaged::Exact, &h, &r, 2, 0.1).unwrap().onset, None);
        let (h, r) = table(
            &["1", "0.05", "0.05", "0.05", "0.05"],
            &["ok", "ok", "ok", "ok", "diverged"],
        );
        let o = onset(Averaged::Exact, &h, &r, 2, 0.1).unwrap();
        assert_eq!(o.onset, None);
        assert!(
            o.sentence().contains(
                "stays 0.1 or more from the loop in z at every ω up to ×16.00 (k ×1.000), where \
                 both ran; 1 of 5 cases not compared (ω ×16.00: the loop diverged)"
            ),
            "{}",
            o.sentence()
        );
    }

    #[test]
    fn a_row_in_which_nothing_ran_is_not_called_far_from_the_loop() {
        let (h, r) = table(&["", "", ""], &["diverged", "diverged", "too_many_steps"]);
        let o = onset(Averaged::Exact, &h, &r, 2, 0.1).unwrap();
        assert_eq!(o.onset, None);
        assert_eq!(
            o.sentence(),
            "the exact first-order average cannot be compared with the loop at k ×1.000: no case \
             of that row ran (ω ×1.000: the loop diverged; ω ×2.000: the loop diverged; ω ×4.000: \
             the loop stopped (too many steps))"
        );
        // The loop ran but the model failed everywhere (empty error cells).
        let (h, r) = table(&["", ""], &["ok", "ok"]);
        let o = onset(Averaged::Exact, &h, &r, 2, 0.1).unwrap();
        assert!(
            o.sentence().contains(
                "no case of that row ran (ω ×1.000: the exact first-order \
                 average failed"
            ),
            "{}",
            o.sentence()
        );
    }
}
