//! What `vocesc simulate` and `vocesc compare` print, in the style of verify's default view: a
//! few lines of results and a verdict in plain words with its reason; the rest behind
//! `--verbose` (and always in `summary.json`).

use std::fmt::Write as _;

use vocesc_core::compare::Comparison;
use vocesc_core::Run;

pub use verify::report::short::Style;

fn paint(style: Style, word: &str, good: bool) -> String {
    if style.color {
        format!("\x1b[{}m{word}\x1b[0m", if good { "32" } else { "1;31" })
    } else {
        word.to_string()
    }
}

/// Whether the loop settles, in words: `settles at the target: yes — …` / `no — …`, or that the
/// model names no target.
pub fn settle_verdict(run: &Run, style: Style) -> String {
    let m = &run.metrics;
    let model = &run.model;
    let targets: Vec<String> = model
        .coordinates
        .iter()
        .zip(&m.target)
        .filter_map(|(name, t)| t.map(|t| format!("{name} = {t}")))
        .collect();
    match (m.settling_time, m.settling_band, m.final_error) {
        (_, None, _) | (_, _, None) => {
            "settles at the target: not asked (the model file names no minimizer)".into()
        }
        (Some(t), Some(b), Some(e)) => format!(
            "settles at the target ({}): {} — the period-mean stays within ±{} of it from \
             t = {t:.3} s to t_end = {} s (final error {e:.3e})",
            targets.join(", "),
            paint(style, "yes", true),
            g(b),
            run.options.t_end
        ),
        (None, Some(b), Some(e)) => format!(
            "settles at the target ({}): {} — the final period-mean error {e:.3e} is {} the \
             band ±{} by t_end = {} s",
            targets.join(", "),
            paint(style, "no", false),
            if e > b {
                "outside"
            } else {
                "inside, but it left"
            },
            g(b),
            run.options.t_end
        ),
    }
}

fn g(v: f64) -> String {
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

/// The summary of one run; `verbose` adds step counts, effort, deviation and the Lyapunov rate.
pub fn simulate_summary(run: &Run, verbose: bool, style: Style) -> String {
    let m = &run.metrics;
    let model = &run.model;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}: t = 0..{} s, ω = {} rad/s",
        model.name,
        run.options.t_end,
        g(run.options.omega)
    );
    let width = model
        .coordinates
        .iter()
        .map(|c| c.len())
        .max()
        .unwrap_or(0)
        .max(5);
    for i in 0..model.n() {
        let unit = model.units.coordinates[i]
            .as_deref()
            .map(|u| format!(" {u}"))
            .unwrap_or_default();
        let target = m.target[i].map_or_else(|| "free".to_string(), |t| format!("target {t}"));
        let _ = writeln!(
            out,
            "  {:<width$}  period-mean {:.6}{unit} ({target}; averaged {:.6}), ripple {:.3e}{unit}",
            model.coordinates[i], m.final_mean_q[i], m.final_q_averaged[i], m.ripple[i]
        );
    }
    let _ = writeln!(
        out,
        "  {:<width$}  period-mean {:.6}",
        "u_hat", m.final_mean_u_hat
    );
    if verbose {
        let _ = writeln!(
            out,
            "  closed loop {} steps in {:.2} s; averaged system {} steps in {:.2} s",
            run.full.stats.steps, run.full.seconds, run.averaged.stats.steps, run.averaged.seconds
        );
        match (m.settling_time, m.settling_band) {
            (Some(t), Some(b)) => {
                let _ = writeln!(out, "  settling time (band ±{b:.4}): {t:.3} s");
            }
            (None, Some(b)) => {
                let _ = writeln!(out, "  settling time (band ±{b:.4}): not settled by t_end");
            }
            _ => {}
        }
        let _ = writeln!(out, "  ∫‖u‖² dt = {:.6e}", m.control_effort);
        let _ = writeln!(out, "  max ‖q − q̄‖ over the run: {:.3e}", m.max_deviation);
        let _ = writeln!(
            out,
            "  Lyapunov rate ∇J(q̄)·q̄̇ along the average: max {:.3e}, min {:.3e}, ≤ 0 on {:.1}% \
             of the run",
            m.lyapunov.max,
            m.lyapunov.min,
            100.0 * m.lyapunov.fraction_nonpositive
        );
    }
    let _ = writeln!(out, "  verdict: {}", settle_verdict(run, style));
    out
}

/// Which controller settles first, in words.
pub fn compare_verdict(c: &Comparison, style: Style) -> String {
    let (p, b) = (&c.proposed, &c.baseline);
    let t_end = c.options.t_end;
    let when = |t: Option<f64>| {
        t.map_or(format!("does not settle by {t_end} s"), |t| {
            format!("settles at {t:.2} s")
        })
    };
    let (word, good, why) = match (p.metrics.settling_time, b.metrics.settling_time) {
        _ if p.failure.is_some() => (
            "no",
            false,
            format!(
                "it stops early: {}",
                p.failure
                    .as_ref()
                    .map(|f| f.error.to_string())
                    .unwrap_or_default()
            ),
        ),
        _ if b.failure.is_some() => (
            "yes",
            true,
            format!(
                "{} stops early: {}",
                b.short,
                b.failure
                    .as_ref()
                    .map(|f| f.error.to_string())
                    .unwrap_or_default()
            ),
        ),
        (Some(tp), Some(tb)) => (
            if tp <= tb { "yes" } else { "no" },
            tp <= tb,
            format!("{} settles at {tp:.2} s, {} at {tb:.2} s", p.short, b.short),
        ),
        (Some(_), None) => (
            "yes",
            true,
            format!(
                "{} {}, {} {}",
                p.short,
                when(p.metrics.settling_time),
                b.short,
                when(None)
            ),
        ),
        (None, Some(_)) => (
            "no",
            false,
            format!(
                "{} {}, {} {}",
                p.short,
                when(None),
                b.short,
                when(b.metrics.settling_time)
            ),
        ),
        (None, None) => ("no", false, format!("neither settles by {t_end} s")),
    };
    format!(
        "{} settles first: {} — {why} (5% band)",
        p.short,
        paint(style, word, good)
    )
}

/// The comparison table and its verdict.
pub fn compare_summary(c: &Comparison, style: Style) -> String {
    let mut out = vocesc_core::output::comparison_table(c);
    let _ = writeln!(out, "  verdict: {}", compare_verdict(c, style));
    out
}
