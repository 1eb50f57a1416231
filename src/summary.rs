//! What `vocesc simulate` and `vocesc compare` print, in the style of verify's default view: a
//! few lines of results and a verdict in plain words with its reason; the rest behind
//! `--verbose` (and always in `summary.json`).

use std::fmt::Write as _;

use vocesc_core::compare::Comparison;
use vocesc_core::Run;

use crate::settle::{Settle, Slowest};

pub use verify::report::short::Style;

fn paint(style: Style, word: &str, good: bool) -> String {
    if style.color {
        format!("\x1b[{}m{word}\x1b[0m", if good { "32" } else { "1;31" })
    } else {
        word.to_string()
    }
}

/// Whether the loop settles, in words, from its verdict ([`crate::settle::judge`]): `settles at
/// the target: yes — …`, `undetermined — …` or `no — …`, or that the model names no target.
pub fn settle_words(run: &Run, verdict: &Settle, slowest: &Slowest, style: Style) -> String {
    let m = &run.metrics;
    let model = &run.model;
    let targets: Vec<String> = model
        .coordinates
        .iter()
        .zip(&m.target)
        .filter_map(|(name, t)| t.map(|t| format!("{name} = {t}")))
        .collect();
    let t_end = run.options.t_end;
    let band = m.settling_band.unwrap_or(f64::NAN);
    let orbit = match verdict {
        Settle::Undetermined { .. } | Settle::No { .. } => crate::settle::orbit_words(run, slowest),
        _ => String::new(),
    };
    let tail = crate::settle::slowest_words(slowest) + &orbit;
    match verdict {
        Settle::NotAsked => {
            "settles at the target: not asked (the model file names no minimizer)".into()
        }
        Settle::Yes { entered, required } => format!(
            "settles at the target ({}): {} — the period-mean stays within ±{} of it from \
             t = {entered:.3} s to t_end = {t_end} s, at least the {} s the rule asks (final \
             error {:.3e})",
            targets.join(", "),
            paint(style, "yes", true),
            g(band),
            g(*required),
            m.final_error.unwrap_or(f64::NAN)
        ),
        Settle::Undetermined {
            entered,
            run_to,
            why,
        } => format!(
            "settles at the target ({}): {} — entered the band ±{} at t = {entered:.3} s, but {why}{}{orbit}",
            targets.join(", "),
            paint(style, "undetermined", false),
            g(band),
            if run_to.is_finite() {
                format!("; run to at least t = {} s (--t-end) to decide", g(*run_to))
            } else {
                String::new()
            }
        ),
        Settle::No { error, band } => format!(
            "settles at the target ({}): {} — the final period-mean error {error:.3e} is {} the \
             band ±{} by t_end = {t_end} s{tail}",
            targets.join(", "),
            paint(style, "no", false),
            if error > band {
                "outside"
            } else {
                "inside, but it left"
            },
            g(*band),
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

/// The summary of one run, with its settling verdict as judged ([`crate::settle::judge`]);
/// `verbose` adds step counts, effort, deviation and the Lyapunov rate.
pub fn simulate_summary(
    run: &Run,
    (verdict, slowest): &(Settle, Slowest),
    verbose: bool,
    style: Style,
) -> String {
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
    let _ = writeln!(
        out,
        "  verdict: {}",
        settle_words(run, verdict, slowest, style)
    );
    out
}

/// Which controller settles first, in words.
pub fn compare_verdict(c: &Comparison, style: Style) -> String {
    let (p, b) = (&c.proposed, &c.baseline);
    let t_end = c.options.t_end;
    let (tp, tb) = compared_settling(c);
    let when = |t: Option<f64>| {
        t.map_or(format!("does not settle by {t_end} s"), |t| {
            format!("settles at {t:.2} s")
        })
    };
    let (word, good, why) = match (tp, tb) {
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
            format!("{} {}, {} {}", p.short, when(tp), b.short, when(None)),
        ),
        (None, Some(_)) => (
            "no",
            false,
            format!("{} {}, {} {}", p.short, when(None), b.short, when(tb)),
        ),
        (None, None) => ("no", false, format!("neither settles by {t_end} s")),
    };
    format!(
        "{} settles first: {} — {why} (5% band; a settling time counts when the stay after it \
         is what the settling rule asks: the proposed ESC's averaged loop sets its time \
         constants, the baseline has only the ten periods and a fifth of the run)",
        p.short,
        paint(style, word, good)
    )
}

/// The settling times of a comparison's two controllers that [`crate::settle`]'s rule accepts
/// (`None`: not settled, or a stay too short to show it).
pub fn compared_settling(c: &Comparison) -> (Option<f64>, Option<f64>) {
    let t_end = c.options.t_end;
    let slowest = Slowest::of(&c.model, c.options.average_nodes);
    (
        crate::settle::proven(
            c.proposed.metrics.settling_time,
            t_end,
            c.proposed.period,
            &slowest,
        ),
        crate::settle::proven(
            c.baseline.metrics.settling_time,
            t_end,
            c.baseline.period,
            &crate::settle::NO_AVERAGE,
        ),
    )
}

/// The comparison table and its verdict.
pub fn compare_summary(c: &Comparison, style: Style) -> String {
    let mut out = vocesc_core::output::comparison_table(c);
    let _ = writeln!(out, "  verdict: {}", compare_verdict(c, style));
    out
}
