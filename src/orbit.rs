//! What `vocesc orbit` reports: the exact orbit beside averaging's predictions at the same gains,
//! and the files it leaves (orbit.csv, orbit.json, continuation.csv and its figure).
//!
//! Averaging predicts the orbit's mean (the averaged equilibrium x̄*), its ripple (2|A|/ω, and
//! the lifted trajectory's) and its decay rate (−Re of the averaged linearization's slowest
//! eigenvalue); each is set beside the orbit's own.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde_json::{json, Value};
use vocesc_core::orbit::{Branch, BranchEnd, Orbit, Parameter};
use vocesc_core::Model;

use crate::linear;
use crate::plot::{render, Figure, Panel, Series, Style};

/// Version of orbit.json's layout (docs/orbit.md); bumped when a field is renamed or removed.
pub const SCHEMA_VERSION: u32 = 1;

/// Averaging's predictions for one loop.
#[derive(Clone, Debug)]
pub struct Prediction {
    /// The averaged equilibrium x̄* (NaN entries where Newton found none).
    pub equilibrium: Vec<f64>,
    /// max |F̄(x̄*)|.
    pub residual: f64,
    /// 2|A_i|/ω per coordinate.
    pub ripple_leading: Vec<f64>,
    /// The lifted trajectory's ripple of q at x̄* per coordinate (NaN when it cannot be built).
    pub ripple_lifted: Vec<f64>,
    /// −Re of the slowest eigenvalue of the averaged linearization (positive: decays).
    pub decay_rate: f64,
}

/// Newton's residual below which the averaged equilibrium counts as found.
const FOUND: f64 = 1e-8;

/// The model at another ω or k.
pub fn with_parameter(model: &Model, parameter: Parameter, value: f64) -> Model {
    match parameter {
        Parameter::Omega => vocesc_core::simulate::with_omega(model, value),
        Parameter::K => {
            let mut m = model.clone();
            m.gains.k = vocesc_core::model::Value {
                expr: vocesc_core::expr::Expr::Num(value),
                value,
            };
            m
        }
    }
}

impl Prediction {
    /// The predicted ripple of coordinate `i`: the lifted trajectory's where it could be built,
    /// 2|A_i|/ω otherwise.
    pub fn ripple(&self, i: usize) -> f64 {
        if self.ripple_lifted[i].is_finite() {
            self.ripple_lifted[i]
        } else {
            self.ripple_leading[i]
        }
    }

    /// Averaging's predictions for `model` (its own ω and k).
    pub fn of(model: &Model) -> Prediction {
        let n = model.n();
        let omega = model.gains.omega.value;
        let ripple_leading = model
            .gains
            .a_values()
            .iter()
            .map(|a| 2.0 * a.abs() / omega)
            .collect();
        let nan = |k: usize| vec![f64::NAN; k];
        let Ok(lin) = linear::linearize(model, model.simulation.average_nodes) else {
            return Prediction {
                equilibrium: nan(2 * n + 1),
                residual: f64::NAN,
                ripple_leading,
                ripple_lifted: nan(n),
                decay_rate: f64::NAN,
            };
        };
        let found = lin.residual.is_finite() && lin.residual <= FOUND;
        let ripple_lifted = if found {
            vocesc_core::lifted::Lift::from_model(model, vocesc_core::lifted::DEFAULT_PHASES)
                .map(|mut lift| lift.predicted_ripple(&lin.equilibrium))
                .unwrap_or_else(|_| nan(n))
        } else {
            nan(n)
        };
        Prediction {
            equilibrium: if found {
                lin.equilibrium.clone()
            } else {
                nan(2 * n + 1)
            },
            residual: lin.residual,
            ripple_leading,
            ripple_lifted,
            decay_rate: if found { -lin.slowest.re } else { f64::NAN },
        }
    }
}

/// Number formatting for the tables: 6 significant digits, "—" for NaN.
fn num(v: f64) -> String {
    if v.is_nan() {
        "—".into()
    } else if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{:.6}", v)
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    } else {
        format!("{v:.5e}")
    }
}

fn signed(v: f64) -> String {
    if v.is_nan() {
        "—".into()
    } else if v >= 0.0 {
        format!("+{}", num(v))
    } else {
        num(v)
    }
}

/// The multipliers in words: "0.99963 ± 0.00557i, 0.87148".
pub fn multipliers_text(orbit: &Orbit) -> String {
    let mut out = Vec::new();
    let mut skip_conjugate = false;
    for m in &orbit.multipliers {
        if skip_conjugate {
            skip_conjugate = false;
            continue;
        }
        if m.im.abs() > 1e-12 {
            out.push(format!(
                "{:.6} ± {:.6}i (|μ| {:.6})",
                m.re,
                m.im.abs(),
                m.norm()
            ));
            skip_conjugate = true;
        } else {
            out.push(format!("{:.6}", m.re));
        }
    }
    out.join(", ")
}

/// The printed report of one orbit.
pub fn summary(model: &Model, orbit: &Orbit, prediction: &Prediction) -> String {
    let n = model.n();
    let names = model.state_names();
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: periodic orbit found at ω = {} rad/s, k = {} (T = {} s)",
        model.name,
        num(orbit.omega),
        num(model.gains.k.value),
        num(orbit.period)
    );
    let _ = writeln!(
        s,
        "  residual {:.2e} (max |P(x) − x|/(1 + |x|)) after {} Newton iterations; DOP853 at rtol {:.0e}, atol {:.0e}; DP by {}",
        orbit.residual,
        orbit.iterations,
        orbit.settings.rtol,
        orbit.settings.atol,
        orbit.jacobian.words()
    );
    for (i, drift) in orbit.drift.iter().enumerate() {
        if let Some(dr) = drift {
            let _ = writeln!(
                s,
                "  relative periodic orbit: {} is cyclic and advances {} per period ({} per unit time)",
                model.coordinates[i],
                num(*dr),
                num(dr / orbit.period)
            );
        }
    }
    let _ = writeln!(
        s,
        "\n  {:<12} {:>14} {:>14} {:>14} {:>14} {:>14}",
        "", "orbit mean", "offset from q*", "averaged x̄*", "ripple (p-p)", "predicted"
    );
    for (c, name) in names.iter().enumerate() {
        let cyclic_pos = c < n && orbit.drift[c].is_some();
        let (mean, avg, offset) = if cyclic_pos {
            ("drifts".to_string(), "—".to_string(), "—".to_string())
        } else {
            let avg = prediction.equilibrium.get(c).copied().unwrap_or(f64::NAN);
            let target = if c < n { model.minimizer[c] } else { None };
            let offset = target.map_or("—".into(), |q| signed(orbit.mean[c] - q));
            (num(orbit.mean[c]), num(avg), offset)
        };
        let ripple = if cyclic_pos {
            "—".into()
        } else {
            num(orbit.max[c] - orbit.min[c])
        };
        let predicted = if c < n {
            num(prediction.ripple(c))
        } else {
            "".into()
        };
        let _ = writeln!(
            s,
            "  {:<12} {:>14} {:>14} {:>14} {:>14} {:>14}",
            name, mean, offset, avg, ripple, predicted
        );
    }
    let _ = writeln!(
        s,
        "  (predicted ripple: the lifted trajectory's at x̄*, ≈ 2|A|/ω; ripple of the positions and velocities over one period)"
    );
    let trivial: Vec<&str> = orbit
        .trivial
        .iter()
        .map(|&i| model.coordinates[i].as_str())
        .collect();
    let _ = writeln!(
        s,
        "\n  Floquet multipliers: {}{}",
        multipliers_text(orbit),
        if trivial.is_empty() {
            String::new()
        } else {
            format!(
                " (the trivial multiplier 1 of cyclic {} set aside)",
                trivial.join(", ")
            )
        }
    );
    let tau = 1.0 / orbit.decay_rate;
    let _ = writeln!(
        s,
        "  stability: {} (max |μ| = {:.8}); decay rate {} 1/s{}",
        orbit.stability.words(),
        orbit.max_multiplier,
        num(orbit.decay_rate),
        if orbit.decay_rate > 0.0 {
            format!(
                " (time constant {} s, {} periods)",
                num(tau),
                num(tau / orbit.period)
            )
        } else {
            String::new()
        }
    );
    let _ = writeln!(
        s,
        "  averaging predicts decay rate {} 1/s (−Re of the averaged linearization's slowest eigenvalue)",
        num(prediction.decay_rate)
    );
    s
}

/// orbit.csv: one period, t, the dither phase ωt/2π and every state.
pub fn write_csv(model: &Model, orbit: &Orbit, path: &Path) -> anyhow::Result<()> {
    let d = 2 * model.n() + 1;
    let mut out = String::from("t,phase");
    for name in model.state_names() {
        let _ = write!(out, ",{name}");
    }
    out.push('\n');
    for (t, row) in orbit.period_samples.iter() {
        let _ = write!(out, "{t:.17e},{:.17e}", t / orbit.period);
        for v in &row[..d] {
            let _ = write!(out, ",{v:.17e}");
        }
        out.push('\n');
    }
    std::fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}

fn finite(v: f64) -> Value {
    if v.is_finite() {
        json!(v)
    } else {
        Value::Null
    }
}

/// The orbit and the predictions as JSON (docs/orbit.md).
pub fn orbit_json(model: &Model, orbit: &Orbit, prediction: &Prediction) -> Value {
    let n = model.n();
    let names = model.state_names();
    let states: Vec<Value> = names
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let cyclic = c < n && orbit.drift[c].is_some();
            json!({
                "name": name,
                "start": finite(orbit.start[c]),
                "mean": if cyclic { Value::Null } else { finite(orbit.mean[c]) },
                "min": finite(orbit.min[c]),
                "max": finite(orbit.max[c]),
                "ripple": if cyclic { Value::Null } else { finite(orbit.max[c] - orbit.min[c]) },
                "averaged": if cyclic { Value::Null } else { finite(prediction.equilibrium[c]) },
                "drift": if c < n { orbit.drift[c].map_or(Value::Null, finite) } else { Value::Null },
                "predicted_ripple": if c < n {
                    json!({"leading": finite(prediction.ripple_leading[c]), "lifted": finite(prediction.ripple_lifted[c])})
                } else { Value::Null },
            })
        })
        .collect();
    json!({
        "schema_version": SCHEMA_VERSION,
        "model": model.name,
        "file": model.file,
        "omega": orbit.omega,
        "k": model.gains.k.value,
        "period": orbit.period,
        "found": true,
        "residual": orbit.residual,
        "iterations": orbit.iterations,
        "integrator": {"method": "dop853", "rtol": orbit.settings.rtol, "atol": orbit.settings.atol},
        "jacobian": orbit.jacobian.words(),
        "states": states,
        "multipliers": orbit.multipliers.iter().map(|m| json!({"re": m.re, "im": m.im, "abs": m.norm()})).collect::<Vec<_>>(),
        "trivial": orbit.trivial.iter().map(|&i| model.coordinates[i].clone()).collect::<Vec<_>>(),
        "max_multiplier": finite(orbit.max_multiplier),
        "stability": match orbit.stability {
            vocesc_core::orbit::Stability::Stable => "stable",
            vocesc_core::orbit::Stability::Unstable => "unstable",
            vocesc_core::orbit::Stability::Undetermined => "undetermined",
        },
        "decay_rate": finite(orbit.decay_rate),
        "averaged_decay_rate": finite(prediction.decay_rate),
        "averaged_residual": finite(prediction.residual),
    })
}

/// continuation.csv: one row per orbit along the branch.
pub fn write_branch_csv(
    model: &Model,
    branch: &Branch,
    predictions: &[Prediction],
    path: &Path,
) -> anyhow::Result<()> {
    let n = model.n();
    let mut out = format!("{},arclength,residual", branch.parameter.name());
    for q in &model.coordinates {
        let _ = write!(
            out,
            ",mean_{q},averaged_{q},offset_{q},ripple_{q},predicted_ripple_{q},drift_{q}"
        );
    }
    out.push_str(",mean_u_hat,max_multiplier,decay_rate,averaged_decay_rate,stability\n");
    for (p, pred) in branch.points.iter().zip(predictions) {
        let o = &p.orbit;
        let _ = write!(out, "{},{},{:.3e}", p.value, p.arclength, o.residual);
        for i in 0..n {
            let cyc = o.drift[i].is_some();
            let cell = |v: f64| {
                if v.is_finite() {
                    format!("{v:.12e}")
                } else {
                    String::new()
                }
            };
            let mean = if cyc { f64::NAN } else { o.mean[i] };
            let avg = if cyc { f64::NAN } else { pred.equilibrium[i] };
            let predicted = pred.ripple(i);
            let _ = write!(
                out,
                ",{},{},{},{},{},{}",
                cell(mean),
                cell(avg),
                cell(mean - avg),
                cell(if cyc { f64::NAN } else { o.max[i] - o.min[i] }),
                cell(predicted),
                cell(o.drift[i].unwrap_or(f64::NAN))
            );
        }
        let _ = writeln!(
            out,
            ",{:.12e},{:.12e},{:.12e},{},{}",
            o.mean[2 * n],
            o.max_multiplier,
            o.decay_rate,
            if pred.decay_rate.is_finite() {
                format!("{:.12e}", pred.decay_rate)
            } else {
                String::new()
            },
            o.stability.words().split(' ').next().unwrap_or("")
        );
    }
    std::fs::write(path, out).with_context(|| format!("cannot write {}", path.display()))
}

/// continuation.png: per coordinate the mean offset from q* and the ripple against the
/// parameter, then max |μ|, each with averaging's prediction overlaid.
pub fn branch_figure(
    model: &Model,
    traced: &Traced,
    predictions: &[Prediction],
    path: &Path,
) -> anyhow::Result<()> {
    let branch = &traced.branch;
    let n = model.n();
    let p = branch.parameter.name();
    let xs: Vec<f64> = branch.points.iter().map(|b| b.value).collect();
    let mut fig = Figure::new(
        &format!(
            "{}: the exact periodic orbit against averaging along {p}",
            model.name
        ),
        &format!(
            "{p} ({})",
            if p == "omega" {
                "rad/s"
            } else {
                "learning rate"
            }
        ),
    );
    let line = |label: &str, y: Vec<f64>, style: Style| Series {
        label: label.into(),
        t: xs.clone(),
        y,
        style,
    };
    for i in 0..n {
        let q = &model.coordinates[i];
        if branch.points.iter().any(|b| b.orbit.drift[i].is_some()) {
            fig.panels.push(Panel {
                y_label: format!("{q} drift / period"),
                series: vec![line(
                    "orbit",
                    branch
                        .points
                        .iter()
                        .map(|b| b.orbit.drift[i].unwrap_or(f64::NAN))
                        .collect(),
                    Style::Primary,
                )],
                reference: None,
            });
            continue;
        }
        let target = model.minimizer[i];
        let (label, reference) = match target {
            Some(t) => (format!("mean {q} − {q}*"), t),
            None => (format!("mean {q}"), 0.0),
        };
        fig.panels.push(Panel {
            y_label: label,
            series: vec![
                line(
                    "orbit",
                    branch
                        .points
                        .iter()
                        .map(|b| b.orbit.mean[i] - reference)
                        .collect(),
                    Style::Primary,
                ),
                line(
                    "averaged equilibrium",
                    predictions
                        .iter()
                        .map(|pr| pr.equilibrium[i] - reference)
                        .collect(),
                    Style::Secondary,
                ),
            ],
            reference: Some((0.0, "0".into())),
        });
        fig.panels.push(Panel {
            y_label: format!("ripple {q} (p-p)"),
            series: vec![
                line(
                    "orbit",
                    branch
                        .points
                        .iter()
                        .map(|b| b.orbit.max[i] - b.orbit.min[i])
                        .collect(),
                    Style::Primary,
                ),
                line(
                    "averaging (lifted; ≈ 2|A|/ω)",
                    predictions.iter().map(|pr| pr.ripple(i)).collect(),
                    Style::Secondary,
                ),
            ],
            reference: None,
        });
    }
    fig.panels.push(Panel {
        y_label: "max |μ|".into(),
        series: vec![
            line(
                "orbit's largest Floquet multiplier",
                branch
                    .points
                    .iter()
                    .map(|b| b.orbit.max_multiplier)
                    .collect(),
                Style::Primary,
            ),
            line(
                "averaging: exp(−rate·T)",
                predictions
                    .iter()
                    .zip(&branch.points)
                    .map(|(pr, b)| (-pr.decay_rate * b.orbit.period).exp())
                    .collect(),
                Style::Secondary,
            ),
        ],
        reference: Some((1.0, "unit circle".into())),
    });
    render(&fig, path).with_context(|| format!("cannot draw {}", path.display()))
}

/// The branch's end and its points as JSON (continuation.json).
pub fn branch_json(model: &Model, traced: &Traced, predictions: &[Prediction]) -> Value {
    let branch = &traced.branch;
    let ends: Vec<Value> = traced
        .ends
        .iter()
        .map(|(toward, end)| {
            let mut e = end_json(end);
            e["toward"] = json!(toward);
            e["words"] = json!(end.words(branch.parameter));
            e
        })
        .collect();
    json!({
        "schema_version": SCHEMA_VERSION,
        "model": model.name,
        "parameter": branch.parameter.name(),
        "ends": ends,
        "points": branch.points.iter().zip(predictions).map(|(b, pr)| {
            let mut o = orbit_json(model, &b.orbit, pr);
            o["value"] = json!(b.value);
            o["arclength"] = json!(b.arclength);
            o
        }).collect::<Vec<_>>(),
    })
}

fn end_json(end: &BranchEnd) -> Value {
    match end {
        BranchEnd::Reached => json!({"kind": "reached"}),
        BranchEnd::Fold { at } => json!({"kind": "fold", "at": at}),
        BranchEnd::PeriodDoubling { at, multiplier } => {
            json!({"kind": "period_doubling", "at": at, "multiplier": {"re": multiplier.re, "im": multiplier.im}})
        }
        BranchEnd::NeimarkSacker { at, multiplier } => {
            json!({"kind": "neimark_sacker", "at": at, "multiplier": {"re": multiplier.re, "im": multiplier.im}})
        }
        BranchEnd::MultiplierAtOne { at, multiplier } => {
            json!({"kind": "multiplier_at_one", "at": at, "multiplier": {"re": multiplier.re, "im": multiplier.im}})
        }
        BranchEnd::Lost { at, reason } => json!({"kind": "lost", "at": at, "reason": reason}),
        BranchEnd::Budget { at } => json!({"kind": "budget", "at": at}),
    }
}

/// The printed table of a branch: one row per orbit, then how it ended.
pub fn branch_table(model: &Model, traced: &Traced, predictions: &[Prediction]) -> String {
    let branch = &traced.branch;
    let n = model.n();
    let p = branch.parameter.name();
    let mut s = String::new();
    let (first, last) = (
        branch.points.first().map_or(f64::NAN, |b| b.value),
        branch.points.last().map_or(f64::NAN, |b| b.value),
    );
    let _ = writeln!(
        s,
        "{}: the periodic orbit followed in {p} from {} to {} ({} orbits)",
        model.name,
        num(first),
        num(last),
        branch.points.len()
    );
    let mut head = format!("  {p:>12}");
    for i in 0..n {
        let q = &model.coordinates[i];
        if branch.points.iter().any(|b| b.orbit.drift[i].is_some()) {
            let _ = write!(head, " {:>14}", format!("{q} drift/T"));
        } else {
            let _ = write!(
                head,
                " {:>14} {:>12} {:>12}",
                format!("mean {q}"),
                "ripple",
                "predicted"
            );
        }
    }
    let _ = write!(
        head,
        " {:>12} {:>10} {:>10}",
        "max|μ|", "rate 1/s", "averaged"
    );
    let _ = writeln!(s, "{head}  stability");
    for (b, pr) in branch.points.iter().zip(predictions) {
        let o = &b.orbit;
        let mut row = format!("  {:>12}", num(b.value));
        for i in 0..n {
            if let Some(d) = o.drift[i] {
                let _ = write!(row, " {:>14}", num(d));
            } else if branch.points.iter().any(|b| b.orbit.drift[i].is_some()) {
                let _ = write!(row, " {:>14}", "—");
            } else {
                let predicted = pr.ripple(i);
                let _ = write!(
                    row,
                    " {:>14} {:>12} {:>12}",
                    num(o.mean[i]),
                    num(o.max[i] - o.min[i]),
                    num(predicted)
                );
            }
        }
        let _ = write!(
            row,
            " {:>12.8} {:>10} {:>10}",
            o.max_multiplier,
            num(o.decay_rate),
            num(pr.decay_rate)
        );
        let _ = writeln!(
            s,
            "{row}  {}{}",
            o.stability.words().split(' ').next().unwrap_or(""),
            if b.arclength { " (arclength step)" } else { "" }
        );
    }
    for (toward, end) in &traced.ends {
        let _ = writeln!(
            s,
            "  toward {} = {}: {}",
            branch.parameter.name(),
            num(*toward),
            end.words(branch.parameter)
        );
    }
    s
}

/// A traced branch: its points in increasing parameter order, and how it ended in each direction
/// followed (the value it was followed toward, the end).
#[derive(Clone, Debug)]
pub struct Traced {
    /// The points, sorted by the parameter.
    pub branch: Branch,
    /// (followed toward, end), one per direction.
    pub ends: Vec<(f64, BranchEnd)>,
}

impl Traced {
    /// Join branches followed from one orbit in different directions.
    pub fn join(branches: Vec<(f64, Branch)>) -> Traced {
        let mut ends = Vec::new();
        let mut points: Vec<vocesc_core::orbit::BranchPoint> = Vec::new();
        let mut parameter = Parameter::Omega;
        for (i, (toward, b)) in branches.into_iter().enumerate() {
            parameter = b.parameter;
            ends.push((toward, b.end.clone()));
            // Every branch starts at the same orbit: keep it once.
            points.extend(b.points.into_iter().skip(usize::from(i > 0)));
        }
        points.sort_by(|a, b| a.value.total_cmp(&b.value));
        let end = ends.first().map_or(BranchEnd::Reached, |e| e.1.clone());
        Traced {
            branch: Branch {
                parameter,
                points,
                end,
            },
            ends,
        }
    }
}
