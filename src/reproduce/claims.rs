//! The paper's claims, each judged on the measured numbers of the scenario it is about.
//! Scenarios are looked up by the model's `name` (the `name` key of its model file), so a claim
//! follows its model whatever the file is called.

use crate::settle;
use vocesc_core::compare::Comparison;
use vocesc_core::metrics::ControllerMetrics;
use vocesc_core::output;
use vocesc_core::simulate::Run;

use super::{Claim, Scenario};

/// "Far lower" ripple, as a factor: the claim holds when the baseline's ripple is at least this
/// many times the proposed ESC's.
pub const FAR_LOWER_RIPPLE: f64 = 5.0;

/// "Average control near 0": the period-mean control force on z stays below this fraction of g.
pub const NEAR_ZERO_CONTROL: f64 = 0.05;

/// Every claim, in the order of the paper.
pub(super) fn evaluate(s: &[Scenario]) -> Vec<Claim> {
    vec![
        settle_claim(s, "mass_spring", "III.A", "mass-spring: x → 1"),
        sign_claim(
            s,
            "mass_spring",
            "III.A",
            "mass-spring: û* > 0 (stabilizing drift)",
            true,
        ),
        settle_claim(s, "inverted_pendulum", "III.B", "inverted pendulum: θ → 2"),
        sign_claim(
            s,
            "inverted_pendulum",
            "III.B",
            "inverted pendulum: û* < 0 (destabilizing drift)",
            false,
        ),
        settle_claim(
            s,
            "inverted_pendulum_cubic",
            "III.C",
            "inverted pendulum with cubic damping: θ → 2",
        ),
        settle_claim(
            s,
            "compare_mass_spring_cubic",
            "III.C",
            "mass-spring with cubic damping: x → 1",
        ),
        faster_claim(
            s,
            "compare_mass_spring",
            "proposed ESC settles faster than GE2021 (linear damping)",
        ),
        faster_claim(
            s,
            "compare_mass_spring_cubic",
            "proposed ESC settles faster than GE2021 (cubic damping)",
        ),
        ripple_claim(
            s,
            "compare_pendulum",
            "proposed ESC has far lower ripple than Suttner 2022, overall",
            false,
        ),
        ripple_claim(
            s,
            "compare_pendulum",
            "proposed ESC has far lower ripple than Suttner 2022, near the equilibrium",
            true,
        ),
        settle_claim(
            s,
            "flapper",
            "III.D",
            "flapper (paper text): seeks z = 1 and then hovers",
        ),
        hover_control_claim(s, "flapper"),
        settle_claim(
            s,
            "flapper_authors",
            "III.D",
            "flapper (authors' model): seeks z = 1 and then hovers",
        ),
        hover_control_claim(s, "flapper_authors"),
    ]
}

// ---------------------------------------------------------------------------------------------
// Finding the numbers a claim is judged on.

/// The first scenario (in file-name order) whose model is called `name`.
fn by_name<'a>(scenarios: &'a [Scenario], name: &str) -> Result<&'a Scenario, String> {
    scenarios
        .iter()
        .find(|s| s.name() == Some(name))
        .ok_or_else(|| missing(scenarios, name))
}

/// Why no scenario is called `name`. A model file that did not load has no name, so those are
/// listed: one of them may be the model sought.
fn missing(scenarios: &[Scenario], name: &str) -> String {
    let unloaded: Vec<String> = scenarios
        .iter()
        .filter(|s| s.model.is_none())
        .map(|s| format!("{}.toml", s.stem))
        .collect();
    if unloaded.is_empty() {
        format!("no model named `{name}`")
    } else {
        format!(
            "no model named `{name}` (not loaded: {})",
            unloaded.join(", ")
        )
    }
}

fn run_of<'a>(scenarios: &'a [Scenario], name: &str) -> Result<&'a Run, String> {
    let s = by_name(scenarios, name)?;
    s.run.as_ref().map_err(|e| format!("{name}: {e}"))
}

/// The comparison used for a claim: the paper-text variant unless it failed, then the authors'.
/// Also returns a note saying which variant was used and why.
fn comparison_of<'a>(
    scenarios: &'a [Scenario],
    name: &str,
) -> Result<(&'a Comparison, String), String> {
    let s = by_name(scenarios, name)?;
    let mut notes = Vec::new();
    for (variant, c) in &s.comparisons {
        match c {
            Ok(c) if c.baseline.failure.is_none() => {
                let note = if notes.is_empty() {
                    format!("{} variant", variant.name())
                } else {
                    format!(
                        "{}; evaluated on the {} variant",
                        notes.join("; "),
                        variant.name()
                    )
                };
                return Ok((c, note));
            }
            Ok(c) => notes.push(format!(
                "the {} variant {}",
                variant.name(),
                c.baseline
                    .failure
                    .as_ref()
                    .map_or_else(|| "failed".into(), ToString::to_string)
            )),
            Err(e) => notes.push(format!("the {} variant failed: {e}", variant.name())),
        }
    }
    Err(format!("{name}: {}", notes.join("; ")))
}

fn not_evaluated(source: &'static str, text: String, criterion: String, why: String) -> Claim {
    Claim {
        source,
        text,
        measured: why,
        criterion,
        holds: None,
        bands: None,
        undetermined: false,
    }
}

/// û* predicted by the averaged system's equilibrium: C·û* = −⟨f(q*, A sin θ)⟩ (n = 1).
fn predicted_u_hat(run: &Run) -> Option<f64> {
    let model = &run.model;
    if model.n() != 1 {
        return None;
    }
    let q = model.minimizer[0]?;
    let mut avg =
        vocesc_core::average::QuadratureAverage::new(model, run.options.average_nodes).ok()?;
    let mut f = [0.0];
    avg.mean_f(&[q], &[0.0], &mut f);
    Some(-f[0] / model.gains.c[0].value)
}

// ---------------------------------------------------------------------------------------------
// The kinds of claim.

/// The bands a band-judged claim is also shown at (fractions; 0.05 is the one its verdict uses).
pub const BANDS: [f64; 3] = [0.02, 0.05, 0.10];

/// The run settles at its minimizer.
fn settle_claim(scenarios: &[Scenario], name: &str, source: &'static str, text: &str) -> Claim {
    let criterion = format!(
        "the period-mean of q enters the 5% band around q* and stays to t_end for the longest of \
         {} dither periods, {}% of the run and {} time constants of the averaged loop's slowest \
         mode (an unstable averaged equilibrium, or none found, leaves it undetermined)",
        settle::MIN_PERIODS,
        100.0 * settle::MIN_FRACTION,
        settle::TIME_CONSTANTS
    );
    match run_of(scenarios, name) {
        Err(why) => not_evaluated(source, text.into(), criterion, why),
        Ok(run) => {
            let m = &run.metrics;
            let q: Vec<String> = m.final_mean_q.iter().map(|v| format!("{v:.4}")).collect();
            let n = run.model.n();
            let times = vocesc_core::metrics::settling_times(
                &run.full.fine,
                n,
                &run.model.initial.q,
                &run.model.minimizer,
                &BANDS,
            );
            let by_band: Vec<String> = BANDS
                .iter()
                .zip(&times)
                .map(|(b, t)| format!("±{:.0}%: {}", 100.0 * b, output::opt_time(*t)))
                .collect();
            let (verdict, slowest) = settle::judge(run);
            let period = std::f64::consts::TAU / run.options.omega;
            // The same rule at each band: entered in time to stay what the rule asks.
            let at_band = |t: Option<f64>| {
                settle::rule(t, 0.0, 0.0, run.options.t_end, period, &slowest).settles()
            };
            let why = match &verdict {
                settle::Settle::Undetermined { why, run_to, .. } => format!(
                    "; undetermined: {why}{}",
                    if run_to.is_finite() {
                        format!(" (a run to t = {run_to:.1} s would decide)")
                    } else {
                        String::new()
                    }
                ),
                settle::Settle::Yes { required, .. } => {
                    format!("; stayed at least the {required:.2} s the rule asks")
                }
                _ => settle::slowest_words(&slowest),
            };
            Claim {
                source,
                text: text.into(),
                measured: format!(
                    "{name}: period-mean of ({}) at t = {} s is ({}); settling time {} (band ±{:.3}); \
                     settling {}{why}",
                    run.model.coordinates.join(", "),
                    run.options.t_end,
                    q.join(", "),
                    output::opt_time(m.settling_time),
                    m.settling_band.unwrap_or(f64::NAN),
                    by_band.join(", ")
                ),
                criterion,
                holds: match verdict {
                    settle::Settle::Yes { .. } => Some(true),
                    settle::Settle::No { .. } => Some(false),
                    _ => None,
                },
                bands: Some([at_band(times[0]), at_band(times[1]), at_band(times[2])]),
                undetermined: matches!(verdict, settle::Settle::Undetermined { .. }),
            }
        }
    }
}

/// The final period-mean of û has the sign the paper derives (`positive` or negative).
fn sign_claim(
    scenarios: &[Scenario],
    name: &str,
    source: &'static str,
    text: &str,
    positive: bool,
) -> Claim {
    let criterion = format!(
        "final period-mean of û is {} 0",
        if positive { ">" } else { "<" }
    );
    match run_of(scenarios, name) {
        Err(why) => not_evaluated(source, text.into(), criterion, why),
        Ok(run) => {
            let u = run.metrics.final_mean_u_hat;
            let predicted = predicted_u_hat(run)
                .map(|p| format!(" (averaged equilibrium −f(q*, 0)/c1 = {p:.4})"))
                .unwrap_or_default();
            Claim {
                source,
                text: text.into(),
                measured: format!(
                    "{name}: û = {u:.4} at t = {} s{predicted}",
                    run.options.t_end
                ),
                criterion,
                holds: Some(if positive { u > 0.0 } else { u < 0.0 }),
                bands: None,
                undetermined: false,
            }
        }
    }
}

/// The proposed ESC settles before the baseline does.
fn faster_claim(scenarios: &[Scenario], name: &str, text: &str) -> Claim {
    let criterion =
        "proposed ESC's settling time < baseline's, each counted when the settling rule accepts it (a baseline that never settles counts as slower)"
            .to_string();
    match comparison_of(scenarios, name) {
        Err(why) => not_evaluated("III.C", text.into(), criterion, why),
        Ok((c, note)) => {
            let (p, b) = crate::summary::compared_settling(c);
            let holds = match (p, b) {
                (Some(p), Some(b)) => p < b,
                (Some(_), None) => true,
                (None, _) => false,
            };
            Claim {
                source: "III.C",
                text: text.into(),
                measured: format!(
                    "{name} ({note}): settling proposed {}, {} {}; final period-mean error {:.3e} vs {:.3e}",
                    output::opt_time(p),
                    c.baseline.short,
                    output::opt_time(b),
                    c.proposed.metrics.final_error.unwrap_or(f64::NAN),
                    c.baseline.metrics.final_error.unwrap_or(f64::NAN)
                ),
                criterion,
                holds: Some(holds),
                bands: None,
                undetermined: false,
            }
        }
    }
}

/// The proposed ESC's ripple is [`FAR_LOWER_RIPPLE`] times below the baseline's, over the
/// second half of the run or (`near_equilibrium`) the last 10 dither periods.
fn ripple_claim(scenarios: &[Scenario], name: &str, text: &str, near_equilibrium: bool) -> Claim {
    let window = if near_equilibrium {
        "the last 10 dither periods"
    } else {
        "the second half of the run"
    };
    let criterion = format!(
        "baseline's peak-to-peak of q over {window} ≥ {FAR_LOWER_RIPPLE}× the proposed ESC's"
    );
    match comparison_of(scenarios, name) {
        Err(why) => not_evaluated("III.C", text.into(), criterion, why),
        Ok((c, note)) => {
            let pick = |m: &ControllerMetrics| {
                let v = if near_equilibrium {
                    &m.ripple_last_10_periods
                } else {
                    &m.ripple_second_half
                };
                v.first().copied().unwrap_or(f64::NAN)
            };
            let (p, b) = (pick(&c.proposed.metrics), pick(&c.baseline.metrics));
            Claim {
                source: "III.C",
                text: text.into(),
                measured: format!(
                    "{name} ({note}): ripple over {window}: proposed {p:.3e}, {} {b:.3e} (ratio {:.1})",
                    c.baseline.short,
                    b / p
                ),
                criterion,
                holds: Some(b >= FAR_LOWER_RIPPLE * p),
                bands: None,
                undetermined: false,
            }
        }
    }
}

/// Once hovering, the flapper's period-mean control force is near 0 (within
/// [`NEAR_ZERO_CONTROL`] of its weight).
fn hover_control_claim(scenarios: &[Scenario], name: &str) -> Claim {
    let text = format!("{name}: average control near 0 after reaching z = 1");
    let criterion = format!(
        "|c1·û| (period-mean force on z at t_end) ≤ {NEAR_ZERO_CONTROL}·g, the weight per unit mass"
    );
    match run_of(scenarios, name) {
        Err(why) => not_evaluated("III.D", text, criterion, why),
        Ok(run) => {
            let g = run.model.parameter("g").unwrap_or(9.81);
            let u = run.metrics.final_mean_u_hat;
            let force = run.model.gains.c[0].value * u;
            Claim {
                source: "III.D",
                text,
                measured: format!(
                    "û = {u:.4}, force on z c1·û = {force:.4} ({:.1}% of g = {g}); z period-mean {:.4}",
                    100.0 * force.abs() / g,
                    run.metrics.final_mean_q[0]
                ),
                criterion,
                holds: Some(force.abs() <= NEAR_ZERO_CONTROL * g),
                bands: Some(BANDS.map(|b| force.abs() <= b * g)),
                undetermined: false,
            }
        }
    }
}
