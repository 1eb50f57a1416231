//! Whether a run settles, as a claim with its evidence: the period mean must stay in the band for
//! the longest of ten dither periods, a fifth of the run and three time constants of the averaged
//! loop's slowest mode; a stay too short to show that is "undetermined", and an unstable averaged
//! equilibrium is said with its doubling time. Every command that says "settles" asks [`judge`].

use vocesc_core::{Model, Run};

use crate::linear;

/// Dither periods the period mean must stay in the band.
pub const MIN_PERIODS: f64 = 10.0;
/// Fraction of the run the period mean must stay in the band.
pub const MIN_FRACTION: f64 = 0.2;
/// Time constants of the averaged loop's slowest mode the period mean must stay in the band.
pub const TIME_CONSTANTS: f64 = 3.0;
/// Doubling times a run must cover, after entering the band, to tell a transient stay near an
/// unstable averaged equilibrium from a loop that averaging does not describe.
pub const DOUBLINGS: f64 = 5.0;
/// Newton residual below which the averaged equilibrium counts as found.
pub const FOUND: f64 = 1e-6;

/// What the averaged loop's linearization says about how fast it settles.
#[derive(Clone, Debug, PartialEq)]
pub enum Slowest {
    /// The slowest eigenvalue has real part `re` < 0: time constant −1/re.
    Decays {
        /// Its real part (1/s).
        re: f64,
    },
    /// The slowest eigenvalue has real part ≥ 0 to rounding: no time constant (a quartic J).
    Marginal {
        /// Its real part (1/s).
        re: f64,
    },
    /// The averaged equilibrium is unstable: Re λ = `re` > 0.
    Unstable {
        /// The largest real part (1/s).
        re: f64,
    },
    /// Newton found no averaged equilibrium (`residual`), or the model names no target.
    Unknown {
        /// Why, in words.
        why: String,
    },
}

impl Slowest {
    /// The averaged loop of `model` linearized at its equilibrium (core's exact first-order
    /// average, `nodes` quadrature nodes).
    pub fn of(model: &Model, nodes: usize) -> Slowest {
        let lin = match linear::linearize(model, nodes) {
            Ok(lin) => lin,
            Err(e) => {
                return Slowest::Unknown {
                    why: format!("the averaged system could not be built ({e})"),
                }
            }
        };
        if lin.residual.is_nan() || lin.residual > FOUND {
            return Slowest::Unknown {
                why: format!(
                    "Newton found no equilibrium of the averaged system (residual {:.1e})",
                    lin.residual
                ),
            };
        }
        Slowest::classify(lin.slowest.re, lin.eigenvalues.iter().map(|l| l.norm()))
    }

    /// The class of a slowest real part `re` among eigenvalues of sizes `sizes`: ±1e-9 of the
    /// largest size (and 1e-12 absolute) is marginal.
    pub fn classify(re: f64, sizes: impl Iterator<Item = f64>) -> Slowest {
        let scale = sizes.fold(0.0f64, f64::max);
        let zero = 1e-9 * scale + 1e-12;
        if !re.is_finite() {
            Slowest::Unknown {
                why: "the averaged linearization has no finite eigenvalues".into(),
            }
        } else if re > zero {
            Slowest::Unstable { re }
        } else if re >= -zero {
            Slowest::Marginal { re }
        } else {
            Slowest::Decays { re }
        }
    }
}

/// The verdict on one run.
#[derive(Clone, Debug, PartialEq)]
pub enum Settle {
    /// The model names no minimizer.
    NotAsked,
    /// In the band from `entered` to t_end, at least `required` s.
    Yes {
        /// When the period mean entered the band for good.
        entered: f64,
        /// The stay the rule asks for.
        required: f64,
    },
    /// In the band from `entered` to t_end, but for less than the rule asks, or with nothing
    /// that bounds the slowest mode; a run to `run_to` (if finite) would decide.
    Undetermined {
        /// When the period mean entered the band.
        entered: f64,
        /// The end time a run needs for the rule (∞: none is enough; see `why`).
        run_to: f64,
        /// Why the stay does not decide.
        why: String,
    },
    /// Outside the band at t_end.
    No {
        /// The final period-mean error.
        error: f64,
        /// The band's half-width.
        band: f64,
    },
}

impl Settle {
    /// Whether the verdict is a proven "yes".
    pub fn settles(&self) -> bool {
        matches!(self, Settle::Yes { .. })
    }

    /// One word for tables and CSV: yes, no, undetermined, not_asked.
    pub fn word(&self) -> &'static str {
        match self {
            Settle::NotAsked => "not_asked",
            Settle::Yes { .. } => "yes",
            Settle::Undetermined { .. } => "undetermined",
            Settle::No { .. } => "no",
        }
    }
}

/// The stay in the band the rule asks for at dither period `period`, run length `t_end` and
/// time constant `tau` (∞: none known).
pub fn required_stay(period: f64, t_end: f64, tau: f64) -> f64 {
    (MIN_PERIODS * period)
        .max(MIN_FRACTION * t_end)
        .max(TIME_CONSTANTS * tau)
}

/// The rule, on the facts: the time the period mean entered the band for good (`None`: it is
/// outside at t_end), the final error and band, the run's length and dither period, and the
/// averaged loop's slowest mode.
pub fn rule(
    entered: Option<f64>,
    error: f64,
    band: f64,
    t_end: f64,
    period: f64,
    slowest: &Slowest,
) -> Settle {
    let Some(entered) = entered else {
        return Settle::No { error, band };
    };
    let stayed = t_end - entered;
    let base = required_stay(period, t_end, 0.0);
    match slowest {
        Slowest::Decays { re } => {
            let required = required_stay(period, t_end, -1.0 / re);
            if stayed >= required {
                Settle::Yes { entered, required }
            } else {
                Settle::Undetermined {
                    entered,
                    run_to: entered + required,
                    why: format!(
                        "it stayed {} s, less than the {} s the rule asks (the longest of \
                         {MIN_PERIODS} dither periods, {}% of the run and {TIME_CONSTANTS} time \
                         constants of the averaged loop's slowest mode, {} s)",
                        num(stayed),
                        num(required),
                        100.0 * MIN_FRACTION,
                        num(-1.0 / re)
                    ),
                }
            }
        }
        Slowest::Unstable { re } => {
            let doubling = std::f64::consts::LN_2 / re;
            let required = base.max(DOUBLINGS * doubling);
            Settle::Undetermined {
                entered,
                run_to: if stayed >= required {
                    f64::INFINITY
                } else {
                    entered + required
                },
                why: if stayed >= required {
                    format!(
                        "it stayed {} s, {} doubling times of the averaged equilibrium, which is \
                         unstable: averaging does not describe this loop here, and only its \
                         periodic steady state would decide",
                        num(stayed),
                        num(stayed / doubling)
                    )
                } else {
                    format!(
                        "the averaged equilibrium is unstable (doubling time {} s), so a stay of \
                         {} s may be a passage",
                        num(doubling),
                        num(stayed)
                    )
                },
            }
        }
        Slowest::Marginal { re } => Settle::Undetermined {
            entered,
            run_to: f64::INFINITY,
            why: format!(
                "the averaged loop's slowest eigenvalue has real part {re:.1e} (zero to \
                 rounding: e.g. a J that is flat at its minimum), so no time constant bounds its \
                 approach; a longer run that stays in the band, with its error falling, would \
                 decide"
            ),
        },
        Slowest::Unknown { why } => Settle::Undetermined {
            entered,
            run_to: f64::INFINITY,
            why: format!(
                "{why}, so no time constant bounds its slowest mode; a longer run that stays in \
                 the band would decide"
            ),
        },
    }
}

/// The verdict on `run`: [`rule`] with its metrics and its averaged loop's slowest mode.
pub fn judge(run: &Run) -> (Settle, Slowest) {
    let m = &run.metrics;
    let (Some(band), Some(error)) = (m.settling_band, m.final_error) else {
        return (
            Settle::NotAsked,
            Slowest::Unknown {
                why: "no target".into(),
            },
        );
    };
    let slowest = Slowest::of(&run.model, run.options.average_nodes);
    let period = std::f64::consts::TAU / run.options.omega;
    (
        rule(
            m.settling_time,
            error,
            band,
            run.options.t_end,
            period,
            &slowest,
        ),
        slowest,
    )
}

/// A settling time that the rule accepts, or `None`: `entered` kept only when a stay from it to
/// `t_end` is what [`rule`] asks at dither period `period` with `slowest`.
pub fn proven(entered: Option<f64>, t_end: f64, period: f64, slowest: &Slowest) -> Option<f64> {
    rule(entered, 0.0, 0.0, t_end, period, slowest)
        .settles()
        .then_some(entered)
        .flatten()
}

/// For a controller that has no averaged model (a baseline of `vocesc compare`): only the
/// rule's ten dither periods and fifth of the run apply.
pub const NO_AVERAGE: Slowest = Slowest::Decays {
    re: f64::NEG_INFINITY,
};

/// The slowest mode in words, for a verdict's tail: "" when it decays.
pub fn slowest_words(slowest: &Slowest) -> String {
    match slowest {
        Slowest::Unstable { re } => format!(
            "; the averaged equilibrium is unstable (largest Re λ = +{re:.3e} 1/s, doubling \
             time {} s)",
            num(std::f64::consts::LN_2 / re)
        ),
        _ => String::new(),
    }
}

/// Wall-clock budget of the orbit a verdict consults (s).
pub const ORBIT_SECONDS: f64 = 2.0;

/// Where averaging gives no time constant (its equilibrium unstable, marginal or not found), what
/// the loop's exact periodic orbit says, as a verdict's tail: the orbit Newton finds from the
/// state the run reaches at its last period boundary before t_end, its stability and whether its
/// mean is in the band. "" where averaging's slowest mode decays.
pub fn orbit_words(run: &Run, slowest: &Slowest) -> String {
    if matches!(slowest, Slowest::Decays { .. }) {
        return String::new();
    }
    let (Some(band), model) = (run.metrics.settling_band, &run.model) else {
        return String::new();
    };
    let settings = vocesc_core::orbit::Settings {
        max_seconds: ORBIT_SECONDS,
        ..Default::default()
    };
    let at_omega = vocesc_core::simulate::with_omega(model, run.options.omega);
    let Ok(mut map) = vocesc_core::orbit::PeriodMap::new(&at_omega, settings.options()) else {
        return String::new();
    };
    let periods = (run.options.t_end / map.period()).floor().max(1.0) as usize;
    let found = vocesc_core::orbit::warm_up(&mut map, &at_omega, periods)
        .map_err(|e| e.to_string())
        .and_then(|guess| {
            vocesc_core::orbit::find_orbit(&mut map, &guess, &settings).map_err(|e| e.to_string())
        });
    let orbit = match found {
        Ok(o) => o,
        Err(_) => {
            return "; no exact periodic orbit was found from the run's end (`vocesc orbit` \
                    says why)"
                .into()
        }
    };
    let error = model
        .minimizer
        .iter()
        .enumerate()
        .filter_map(|(i, t)| t.map(|t| (orbit.mean[i] - t).abs()))
        .fold(0.0, f64::max);
    let means: Vec<String> = model
        .minimizer
        .iter()
        .enumerate()
        .filter(|(_, t)| t.is_some())
        .map(|(i, _)| format!("{} = {}", model.coordinates[i], num(orbit.mean[i])))
        .collect();
    let place = if error <= band {
        "inside the band"
    } else {
        "outside the band"
    };
    match orbit.stability {
        vocesc_core::orbit::Stability::Stable => format!(
            "; the exact periodic orbit the run heads for (`vocesc orbit`) is stable (max |μ| = \
             {:.6}), with mean {} ({place}) and decay time constant {} s",
            orbit.max_multiplier,
            means.join(", "),
            num(1.0 / orbit.decay_rate)
        ),
        _ => format!(
            "; the exact periodic orbit found from the run's end (`vocesc orbit`) is {} (max |μ| \
             = {:.6}), mean {} ({place})",
            orbit.stability.words(),
            orbit.max_multiplier,
            means.join(", ")
        ),
    }
}

/// The verdict for `summary.json`: `{verdict, entered, required | run_to, why, slowest_re}`
/// (null where it does not apply).
pub fn json(verdict: &Settle, slowest: &Slowest) -> serde_json::Value {
    let finite = |v: f64| v.is_finite().then_some(v);
    let (entered, required, run_to, why) = match verdict {
        Settle::Yes { entered, required } => (Some(*entered), Some(*required), None, None),
        Settle::Undetermined {
            entered,
            run_to,
            why,
        } => (Some(*entered), None, finite(*run_to), Some(why.clone())),
        _ => (None, None, None, None),
    };
    let re = match slowest {
        Slowest::Decays { re } | Slowest::Marginal { re } | Slowest::Unstable { re } => finite(*re),
        Slowest::Unknown { .. } => None,
    };
    serde_json::json!({
        "verdict": verdict.word(),
        "entered": entered,
        "required_stay": required,
        "run_to": run_to,
        "why": why,
        "slowest_re": re,
    })
}

fn num(v: f64) -> String {
    if v.is_finite() && (1e-3..1e5).contains(&v.abs()) {
        format!("{v:.3}")
    } else {
        format!("{v:.3e}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const T: f64 = std::f64::consts::TAU / 50.0;

    /// The required stay is the longest of its three parts, each reached on its own: 10·T,
    /// 20% of 25 s = 5 s, 3·τ.
    #[test]
    fn the_required_stay_is_the_longest_part() {
        assert_eq!(required_stay(T, 25.0, 0.0), 5.0);
        assert_eq!(required_stay(T, 1.0, 0.0), 10.0 * T);
        assert_eq!(required_stay(T, 25.0, 4.0), 12.0);
    }

    /// mass_spring, by hand: the averaged loop x'' = −20x − 2x' + 3u, u' = −1.5(x − 1) has
    /// characteristic polynomial s³ + 2s² + 20s + 4.5, slowest root −0.2297 (τ = 4.35 s, 3τ =
    /// 13.06 s). Entered at 10.2 s of 25 s it stayed 14.8 s: yes. Entered at 13 s: undetermined,
    /// with a run to 13 + 13.06 s.
    #[test]
    fn mass_spring_by_hand() {
        let s = Slowest::Decays { re: -0.2297 };
        let r = rule(Some(10.2), 1e-3, 0.1, 25.0, T, &s);
        let Settle::Yes { required, .. } = r else {
            panic!("{r:?}")
        };
        assert!((required - 3.0 / 0.2297).abs() < 1e-9);
        let r = rule(Some(13.0), 1e-3, 0.1, 25.0, T, &s);
        let Settle::Undetermined { run_to, .. } = r else {
            panic!("{r:?}")
        };
        assert!((run_to - (13.0 + 3.0 / 0.2297)).abs() < 1e-9, "{run_to}");
    }

    /// Outside the band at t_end is no, whatever the linearization says.
    #[test]
    fn outside_is_no() {
        let r = rule(None, 0.3, 0.1, 25.0, T, &Slowest::Decays { re: -1.0 });
        assert_eq!(
            r,
            Settle::No {
                error: 0.3,
                band: 0.1
            }
        );
    }

    /// lightly_damped, by hand: s³ + 0.02s² + 25s + 2 has a real root near −2/25 = −0.08, so the
    /// complex pair has real part (0.08 − 0.02)/2 = +0.03: doubling time ln 2/0.03 = 23.1 s. In
    /// the band from 39.697 s of 40 s (main's "yes") it is undetermined, with a run to
    /// 39.697 + 5·23.1 s.
    #[test]
    fn a_stay_near_an_unstable_equilibrium_is_undetermined() {
        let s = Slowest::Unstable { re: 0.03 };
        let r = rule(
            Some(39.697),
            0.01,
            0.05,
            40.0,
            std::f64::consts::TAU / 80.0,
            &s,
        );
        let Settle::Undetermined { run_to, why, .. } = r else {
            panic!("{r:?}")
        };
        let doubling = std::f64::consts::LN_2 / 0.03;
        assert!(
            (run_to - (39.697 + 5.0 * doubling)).abs() < 1e-9,
            "{run_to}"
        );
        assert!(why.contains("unstable"), "{why}");
        assert!((doubling - 23.105).abs() < 1e-3);
    }

    /// A zero slowest eigenvalue (quartic J) gives no time constant: undetermined, never yes.
    #[test]
    fn marginal_and_unknown_are_never_yes() {
        for s in [
            Slowest::Marginal { re: 0.0 },
            Slowest::Unknown { why: "x".into() },
        ] {
            let r = rule(Some(1.0), 1e-6, 0.1, 1e6, T, &s);
            assert_eq!(r.word(), "undetermined", "{s:?}");
        }
    }

    /// The classes, against the largest eigenvalue's size: 1e-9 of it is zero.
    #[test]
    fn classify_by_size() {
        let sizes = || [20.0, 1.0].into_iter();
        assert!(matches!(
            Slowest::classify(1e-6, sizes()),
            Slowest::Unstable { .. }
        ));
        assert!(matches!(
            Slowest::classify(1e-8, sizes()),
            Slowest::Marginal { .. }
        ));
        assert!(matches!(
            Slowest::classify(-1e-7, sizes()),
            Slowest::Decays { .. }
        ));
        assert!(matches!(
            Slowest::classify(f64::NAN, sizes()),
            Slowest::Unknown { .. }
        ));
    }
}
