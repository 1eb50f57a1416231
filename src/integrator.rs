//! The integrator flags `--integrator`, `--steps-per-period`, `--rtol` and `--atol`, as
//! `vocesc simulate`, `sweep` and `map` take them: one rule for what they override, so a sweep's
//! or a map's case is the `simulate` run of the same flags.

use anyhow::{bail, Result};
use vocesc_core::model::IntegratorChoice;

/// Tolerances of dp5/dop853 when neither the flags nor the base integrator give them.
pub const DEFAULT_TOLERANCES: (f64, f64) = (1e-8, 1e-10);

/// The integrator named by `--integrator`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum IntegratorArg {
    /// Classical RK4, fixed step dividing the dither period.
    Rk4,
    /// Adaptive Dormand–Prince 5(4).
    Dp5,
    /// Adaptive Dormand–Prince 8(5,3): far fewer steps at tight tolerances.
    Dop853,
}

impl IntegratorArg {
    /// The name as the model file and the flag spell it.
    pub fn name(self) -> &'static str {
        match self {
            IntegratorArg::Rk4 => "rk4",
            IntegratorArg::Dp5 => "dp5",
            IntegratorArg::Dop853 => "dop853",
        }
    }
}

/// The flags as given (`None`: not given).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Flags {
    /// `--integrator`.
    pub integrator: Option<IntegratorArg>,
    /// `--steps-per-period` (rk4 only).
    pub steps_per_period: Option<u64>,
    /// `--rtol` (dp5/dop853 only).
    pub rtol: Option<f64>,
    /// `--atol` (dp5/dop853 only).
    pub atol: Option<f64>,
}

impl Flags {
    /// Whether any flag was given.
    pub fn any(&self) -> bool {
        *self != Flags::default()
    }

    /// The integrator these flags make of `base` (the model file's, or a command's own
    /// default): the kind is `--integrator`, else the base's; RK4's steps per period and the
    /// Dormand–Prince pairs' tolerances are the flags', else the base's (carried over between
    /// dp5 and dop853), else RK4's default step and [`DEFAULT_TOLERANCES`]. A flag that does
    /// not apply to the kind is refused.
    pub fn apply(&self, base: IntegratorChoice) -> Result<IntegratorChoice> {
        let kind = self
            .integrator
            .map_or_else(|| base.name(), IntegratorArg::name);
        if kind == "rk4" && (self.rtol.is_some() || self.atol.is_some()) {
            bail!("--rtol/--atol apply to --integrator dp5 or dop853");
        }
        if kind != "rk4" && self.steps_per_period.is_some() {
            bail!("--steps-per-period applies to --integrator rk4");
        }
        Ok(if kind == "rk4" {
            let file = match base {
                IntegratorChoice::Rk4 { steps_per_period } => steps_per_period,
                _ => None,
            };
            IntegratorChoice::Rk4 {
                steps_per_period: self.steps_per_period.or(file),
            }
        } else {
            let (rtol, atol) = base.tolerances().unwrap_or(DEFAULT_TOLERANCES);
            let (rtol, atol) = (self.rtol.unwrap_or(rtol), self.atol.unwrap_or(atol));
            if !(rtol > 0.0 && rtol.is_finite() && atol > 0.0 && atol.is_finite()) {
                bail!("--rtol and --atol must be positive");
            }
            if kind == "dp5" {
                IntegratorChoice::Dp5 { rtol, atol }
            } else {
                IntegratorChoice::Dop853 { rtol, atol }
            }
        })
    }
}

/// `choice` as `vocesc simulate` flags (`--integrator rk4 --steps-per-period 128`), for
/// definitions, messages and the tests that rerun a case.
pub fn flags_of(choice: IntegratorChoice) -> Vec<String> {
    match choice {
        IntegratorChoice::Rk4 { steps_per_period } => {
            let mut f = vec!["--integrator".into(), "rk4".into()];
            if let Some(n) = steps_per_period {
                f.extend(["--steps-per-period".into(), n.to_string()]);
            }
            f
        }
        IntegratorChoice::Dp5 { rtol, atol } | IntegratorChoice::Dop853 { rtol, atol } => vec![
            "--integrator".into(),
            choice.name().into(),
            "--rtol".into(),
            format!("{rtol:?}"),
            "--atol".into(),
            format!("{atol:?}"),
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FILE_RK4: IntegratorChoice = IntegratorChoice::Rk4 {
        steps_per_period: None,
    };

    #[test]
    fn no_flag_is_the_base() {
        let dop = IntegratorChoice::Dop853 {
            rtol: 1e-10,
            atol: 1e-12,
        };
        assert_eq!(Flags::default().apply(dop).unwrap(), dop);
        assert_eq!(Flags::default().apply(FILE_RK4).unwrap(), FILE_RK4);
    }

    #[test]
    fn tolerances_come_from_the_flags_then_the_base_then_the_defaults() {
        let f = Flags {
            integrator: Some(IntegratorArg::Dop853),
            rtol: Some(1e-11),
            ..Flags::default()
        };
        assert_eq!(
            f.apply(FILE_RK4).unwrap(),
            IntegratorChoice::Dop853 {
                rtol: 1e-11,
                atol: 1e-10
            }
        );
        let dp5 = IntegratorChoice::Dp5 {
            rtol: 1e-6,
            atol: 1e-9,
        };
        assert_eq!(
            f.apply(dp5).unwrap(),
            IntegratorChoice::Dop853 {
                rtol: 1e-11,
                atol: 1e-9
            }
        );
        let rk4 = Flags {
            integrator: Some(IntegratorArg::Rk4),
            ..Flags::default()
        };
        assert_eq!(
            rk4.apply(dp5).unwrap(),
            IntegratorChoice::Rk4 {
                steps_per_period: None
            }
        );
    }

    #[test]
    fn a_flag_of_the_other_kind_is_refused() {
        let rtol_on_rk4 = Flags {
            rtol: Some(1e-9),
            ..Flags::default()
        };
        assert!(rtol_on_rk4.apply(FILE_RK4).is_err());
        let steps_on_dop = Flags {
            integrator: Some(IntegratorArg::Dop853),
            steps_per_period: Some(64),
            ..Flags::default()
        };
        assert!(steps_on_dop.apply(FILE_RK4).is_err());
        let negative = Flags {
            integrator: Some(IntegratorArg::Dp5),
            atol: Some(-1.0),
            ..Flags::default()
        };
        assert!(negative.apply(FILE_RK4).is_err());
    }

    #[test]
    fn flags_name_the_choice() {
        assert_eq!(
            flags_of(IntegratorChoice::Dop853 {
                rtol: 1e-11,
                atol: 1e-13
            })
            .join(" "),
            "--integrator dop853 --rtol 1e-11 --atol 1e-13"
        );
        assert_eq!(flags_of(FILE_RK4).join(" "), "--integrator rk4");
    }
}
