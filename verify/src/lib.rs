//! # verify — the paper's Lie brackets and closed-form averaged system, derived and checked
//!
//! For a model file (see `models/README.md`), [`bracket::derive`] forms the drift Z and the
//! dither field Ŷ of paper eq. (3) with the parameters kept as symbols ([`fields`]), computes
//! ad_Ŷ^j Z = \[Ŷ, ad_Ŷ^{j−1} Z\] until it is identically zero ([`ad`]), and the closed-form
//! average Z + Σ_{j even} (⟨sin^j⟩/j!)·ad_Ŷ^j Z (eq. x̄-dot when ad³ = 0). "Identically zero" is
//! decided by the normal form of [`normal`]; the e-graph ([`lang`], crate `egg`) only makes the
//! printed expressions short. The seven [`checks`] then test the derivation numerically against
//! core's physics; what each does is in `docs/verify.md`.
//!
//! The one idea: the symbolic derivation is deliberately independent of core's `EscLaw` and
//! `Plant` — it restates eq. (3) from the model's expressions — so the checks compare core against
//! a second statement of the law rather than against itself. The command line (`verify MODEL`,
//! or `vocesc verify MODEL`) is the module `cli`, behind the default feature `cli`: the library
//! builds without clap, anyhow and indicatif.
//!
//! ```
//! let model = vocesc_core::Model::parse(
//!     include_str!("../../models/mass_spring.toml"), "mass_spring.toml", "mass_spring")?;
//! let d = verify::bracket::derive(&model, 8, &verify::lang::Limits::default()).unwrap();
//! assert_eq!(d.vanishing, Some(3)); // ad³Z ≡ 0: assumption A2
//! # Ok::<(), vocesc_core::Error>(())
//! ```

pub mod ad;
pub mod average;
pub mod bracket;
pub mod canon;
pub mod checks;
#[cfg(feature = "cli")]
pub mod cli;
pub mod exact;
pub mod expect;
pub mod fields;
pub mod higher;
pub mod lang;
pub mod linalg;
pub mod normal;
mod number;
pub mod numeric;
pub mod pins;
pub mod rational;
pub mod reach;
pub mod report;
pub mod series;
pub mod update;
pub mod validity;

use std::path::Path;
use std::time::Instant;

use vocesc_core::Model;

use crate::average::ClosedForm;
use crate::bracket::{Derivation, DeriveError};
use crate::checks::{CheckResult, Context};
use crate::expect::{outcome, ExpectError, Expectations, Outcome};
use crate::lang::Limits;

/// What to do.
#[derive(Clone, Debug)]
pub struct Settings {
    /// Highest bracket order tried.
    pub max_order: usize,
    /// E-graph limits per simplification.
    pub limits: Limits,
    /// Derive only; run no checks.
    pub derive_only: bool,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            max_order: bracket::DEFAULT_MAX_ORDER,
            limits: Limits::default(),
            derive_only: false,
        }
    }
}

/// Why verification could not be carried out (bad input; exit status 2).
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// The model file is invalid. (Transparent: the message is core's, printed once, not
    /// again as its own cause.)
    #[error(transparent)]
    Model(#[from] Box<vocesc_core::Error>),
    /// The `[verify]` table is invalid.
    #[error(transparent)]
    Expect(#[from] ExpectError),
    /// The derivation could not be done.
    #[error("{file}: {reason}")]
    Derive {
        /// The model file.
        file: String,
        /// What went wrong (part of this message, so not also a `source`).
        reason: DeriveError,
    },
    /// The derived averaged system names something that is neither a state nor a parameter.
    #[error("{file}: the averaged system uses an unknown name `{name}`")]
    UnknownName {
        /// The model file.
        file: String,
        /// The name.
        name: String,
    },
}

/// Wall times (s).
#[derive(Clone, Debug, Default)]
pub struct Timings {
    /// The symbolic derivation (brackets, zero tests, e-graph, averaged system).
    pub derive: f64,
    /// The base simulation shared by the checks.
    pub base_run: f64,
    /// Each check.
    pub checks: Vec<(&'static str, f64)>,
    /// Everything, including reading the model.
    pub total: f64,
}

/// A finished verification.
pub struct Verification {
    /// The model.
    pub model: Model,
    /// The derivation.
    pub derivation: Derivation,
    /// Each check with its outcome after expectations.
    pub results: Vec<(CheckResult, Outcome)>,
    /// The model's expectations.
    pub expectations: Expectations,
    /// Wall times.
    pub timings: Timings,
    /// How far the model is from the averaging regime (`None` if its plant does not compile).
    pub validity: Option<validity::Validity>,
    /// Why the full loop at the model's own gains did not run to t_end, if it did not.
    pub base_failure: Option<String>,
    /// The model file's pinned equations against the derivation.
    pub pins: Vec<pins::Pin>,
}

impl Verification {
    /// Whether every check passed or failed as declared.
    pub fn ok(&self) -> bool {
        self.results.iter().all(|(_, o)| o.ok())
            && self
                .derivation
                .orders
                .iter()
                .all(|o| o.mismatched.is_empty())
            && self.derivation.averaged_mismatched.is_empty()
            && self.pins.iter().all(pins::Pin::ok)
    }
}

/// The model with every gain written as a plain number turned into a named parameter — c1…cn for
/// C, a1…an for A, k — so the derivation reads like the paper (eq. system9: A, (∂f/∂q̇)A + kJC,
/// −k∇J·q̇) instead of carrying bare numbers. A name already used by the model keeps the number.
pub fn symbolic_gains(model: &Model) -> Model {
    let mut m = model.clone();
    let mut taken: Vec<String> = m.parameters.iter().map(|p| p.name.clone()).collect();
    taken.extend(m.state_names());
    taken.push("pi".into());
    let mut name_gain =
        |value: &mut vocesc_core::model::Value, name: String, params: &mut Vec<_>| {
            if matches!(value.expr, vocesc_core::expr::Expr::Num(_)) && !taken.contains(&name) {
                params.push(vocesc_core::model::Parameter {
                    name: name.clone(),
                    expr: value.expr.clone(),
                    value: value.value,
                });
                value.expr = vocesc_core::expr::Expr::Sym(name.clone());
                taken.push(name);
            }
        };
    let mut params = std::mem::take(&mut m.parameters);
    for (i, c) in m.gains.c.iter_mut().enumerate() {
        name_gain(c, format!("c{}", i + 1), &mut params);
    }
    for (i, a) in m.gains.a.iter_mut().enumerate() {
        name_gain(a, format!("a{}", i + 1), &mut params);
    }
    name_gain(&mut m.gains.k, "k".into(), &mut params);
    m.parameters = params;
    m
}

/// A stage of verify's work, told as it starts to a progress display ([`verify_with_progress`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Deriving the brackets and the closed-form averaged system (egg).
    Derive,
    /// The runs the checks share: the full loop and core's exact first-order average at the
    /// model's ω, and the closed form on the same output times.
    BaseRun,
    /// Check `number` (1–7) of [`checks::run_all`], `id` as in [`checks::CHECK_IDS`].
    Check {
        /// Its number, 1–7.
        number: usize,
        /// Its identifier.
        id: &'static str,
    },
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stage::Derive => write!(f, "deriving the brackets and the averaged system"),
            Stage::BaseRun => write!(f, "running the full loop and its exact average at ω"),
            Stage::Check { number, id } => write!(
                f,
                "check {number} of {}: {}",
                checks::CHECK_IDS.len(),
                report::short::short_title(id)
            ),
        }
    }
}

/// Load, derive and check one model file.
pub fn verify(path: &Path, settings: &Settings) -> Result<Verification, VerifyError> {
    verify_with_progress(path, settings, &|_| {})
}

/// [`verify`], telling `progress` each [`Stage`] as it starts (the checks of a plant the
/// averaging does not fit can take minutes; the command line shows the stage and the time).
pub fn verify_with_progress(
    path: &Path,
    settings: &Settings,
    progress: &dyn Fn(Stage),
) -> Result<Verification, VerifyError> {
    let start = Instant::now();
    let model = symbolic_gains(&Model::load(path).map_err(Box::new)?);
    progress(Stage::Derive);
    let derivation =
        bracket::derive(&model, settings.max_order, &settings.limits).map_err(|reason| {
            VerifyError::Derive {
                file: model.file.clone(),
                reason,
            }
        })?;
    checked(model, derivation, settings, start, progress)
}

/// Check a derivation against the numerical side of `model` (its plant, its simulations, its
/// `[verify]` expectations). [`verify`] passes the derivation of the same model; passing one
/// derived from a different model, or altered, is how the seeded-fault tests
/// (`verify/tests/it/faults.rs`) show that a wrong derivation or a wrong numerical side makes
/// verify fail. `start` is when the run began (for the total time).
pub fn verify_derived(
    model: Model,
    derivation: Derivation,
    settings: &Settings,
    start: Instant,
) -> Result<Verification, VerifyError> {
    checked(model, derivation, settings, start, &|_| {})
}

/// [`verify_derived`], telling `progress` each [`Stage`] as it starts.
fn checked(
    model: Model,
    derivation: Derivation,
    settings: &Settings,
    start: Instant,
    progress: &dyn Fn(Stage),
) -> Result<Verification, VerifyError> {
    let expectations = Expectations::of(&model)?;
    let pins = pins::check(&model, &derivation)
        .map_err(|e| VerifyError::Model(Box::new(vocesc_core::Error::Model(e))))?;
    let mut timings = Timings {
        derive: derivation.seconds,
        ..Default::default()
    };
    let validity = validity::indicators(&model).ok();
    let mut results = Vec::new();
    let mut base_failure = None;
    if !settings.derive_only {
        let closed = ClosedForm::new(&model, &derivation.averaged, &averaged_label(&derivation))
            .map_err(|e| match *e {
                vocesc_core::Error::UnknownName { name, .. } => VerifyError::UnknownName {
                    file: model.file.clone(),
                    name,
                },
                other => VerifyError::Model(Box::new(other)),
            })?;
        let t = Instant::now();
        progress(Stage::BaseRun);
        let cx = Context::new(&model, &derivation, closed)?;
        timings.base_run = t.elapsed().as_secs_f64();
        base_failure = cx.base.as_ref().err().map(|e| e.to_string());
        let mut raw = Vec::new();
        for (mut r, seconds) in
            checks::run_all(&cx, |number, id| progress(Stage::Check { number, id }))
        {
            r.list_criteria();
            timings.checks.push((r.id, seconds));
            raw.push(r);
        }
        expectations.validate(&raw)?;
        results = raw
            .into_iter()
            .map(|r| {
                let o = outcome(&r, expectations.for_check(r.id));
                (r, o)
            })
            .collect();
    }
    timings.total = start.elapsed().as_secs_f64();
    Ok(Verification {
        model,
        derivation,
        results,
        expectations,
        timings,
        validity,
        base_failure,
        pins,
    })
}

/// "Z + 1/4·ad²Z"-style description of the closed form.
pub fn averaged_label(d: &Derivation) -> String {
    let mut s = String::from("closed form Z");
    for (j, w) in &d.weights {
        s.push_str(&format!(" + ({w})·ad^{j}Z"));
    }
    if d.truncated() {
        s.push_str(&format!(" (series cut at order {})", d.max_order));
    }
    s
}

#[cfg(test)]
mod symbolic_gain_tests {
    use super::*;

    fn load(stem: &str) -> Model {
        Model::load(format!(
            "{}/../models/{stem}.toml",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap()
    }

    #[test]
    fn numeric_gains_become_named_parameters_with_the_same_values() {
        let m = symbolic_gains(&load("mass_spring"));
        assert_eq!(m.gains.c[0].expr, vocesc_core::expr::Expr::sym("c1"));
        assert_eq!(m.gains.a[0].expr, vocesc_core::expr::Expr::sym("a1"));
        assert_eq!(m.gains.k.expr, vocesc_core::expr::Expr::sym("k"));
        assert_eq!(
            (m.parameter("c1"), m.parameter("a1"), m.parameter("k")),
            (Some(3.0), Some(0.3), Some(5.0))
        );
        // Gains written as expressions stay as written; names the model uses are not taken.
        let f = symbolic_gains(&load("flapper"));
        assert_eq!(f.gains.a[1].expr.to_string(), "a2/I_F");
        assert_eq!(f.parameter("a1"), Some(5.322e-13));
        assert_eq!(f.gains.c[1].expr, vocesc_core::expr::Expr::sym("c2"));
        assert_eq!(f.parameter("c2"), Some(1.0));
    }
}
