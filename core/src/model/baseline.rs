//! The `[baseline]` section: which comparison controller of the paper's Section III.C to run,
//! with its parameters (data only; the controllers themselves are in [`crate::baseline`]).

use std::ops::Range;

use super::read::{scalar, scalar_vec, Cx};
use super::schema::{RawBaseline, RawScalar, SScalar, SVec};
use super::{Model, Parameter};
use crate::error::Result;

/// Which reading of a baseline to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Variant {
    /// As the paper's text states it (default).
    Paper,
    /// As the authors' published Simulink comparison model implements it.
    Authors,
}

impl Variant {
    /// Name as written in model files.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Paper => "paper",
            Variant::Authors => "authors",
        }
    }
}

/// A baseline's own initial state (the paper starts GE2021 elsewhere than the proposed ESC).
#[derive(Clone, Debug, PartialEq)]
pub struct BaselineInitial {
    /// q(0).
    pub q: Vec<f64>,
    /// q̇(0).
    pub q_dot: Vec<f64>,
    /// The controller state u(0) (GE2021 only).
    pub u: f64,
}

/// A validated `[baseline]` section.
#[derive(Clone, Debug, PartialEq)]
pub enum BaselineSpec {
    /// Grushkovskaya & Ebenbauer 2021.
    Ge2021(Ge2021),
    /// Suttner 2022.
    Suttner2022(Suttner2022),
}

impl BaselineSpec {
    /// Citation-style name.
    pub fn name(&self) -> &'static str {
        match self {
            BaselineSpec::Ge2021(_) => "Grushkovskaya & Ebenbauer 2021 (Eq. 6)",
            BaselineSpec::Suttner2022(_) => "Suttner 2022 (Eq. 9)",
        }
    }

    /// Short name for files and tables.
    pub fn short(&self) -> &'static str {
        match self {
            BaselineSpec::Ge2021(_) => "GE2021",
            BaselineSpec::Suttner2022(_) => "Suttner2022",
        }
    }

    /// The variant in use.
    pub fn variant(&self) -> Variant {
        match self {
            BaselineSpec::Ge2021(g) => g.variant,
            BaselineSpec::Suttner2022(s) => s.variant,
        }
    }

    /// The same baseline with another variant.
    pub fn with_variant(&self, variant: Variant) -> BaselineSpec {
        let mut b = self.clone();
        match &mut b {
            BaselineSpec::Ge2021(g) => g.variant = variant,
            BaselineSpec::Suttner2022(s) => s.variant = variant,
        }
        b
    }

    /// Dither frequency (rad/s).
    pub fn omega(&self) -> f64 {
        match self {
            BaselineSpec::Ge2021(g) => g.omega(),
            BaselineSpec::Suttner2022(s) => s.omega,
        }
    }

    /// The baseline's initial state vector.
    pub fn initial_state(&self) -> Vec<f64> {
        let init = match self {
            BaselineSpec::Ge2021(g) => &g.initial,
            BaselineSpec::Suttner2022(s) => &s.initial,
        };
        let mut x = init.q.clone();
        x.extend_from_slice(&init.q_dot);
        if let BaselineSpec::Ge2021(_) = self {
            x.push(init.u);
        }
        x
    }

    /// Names of the state components (q…, q̇…, and `u` for GE2021).
    pub fn state_names(&self, model: &Model) -> Vec<String> {
        let mut names = model.f_inputs();
        if let BaselineSpec::Ge2021(_) = self {
            names.push("u".into());
        }
        names
    }
}

/// Parameters of the GE2021 baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct Ge2021 {
    /// Paper text or authors' model.
    pub variant: Variant,
    /// γ.
    pub gamma: f64,
    /// ε.
    pub epsilon: f64,
    /// η.
    pub eta: f64,
    /// Input direction b (len n).
    pub input: Vec<f64>,
    /// The proposed ESC's ω, which the paper text says GE2021's frequency equals.
    pub paper_omega: f64,
    /// Initial state (q, q̇, u).
    pub initial: BaselineInitial,
}

impl Ge2021 {
    /// Dither frequency ω_b.
    pub fn omega(&self) -> f64 {
        match self.variant {
            Variant::Paper => self.paper_omega,
            Variant::Authors => std::f64::consts::TAU / (self.eta * self.epsilon),
        }
    }

    /// The amplitude 2√π/(η√ε) of Eq. 6.
    pub fn amplitude(&self) -> f64 {
        2.0 * std::f64::consts::PI.sqrt() / (self.eta * self.epsilon.sqrt())
    }

    /// The sign s with which u enters the plant.
    pub fn sign(&self) -> f64 {
        match self.variant {
            Variant::Paper => 1.0,
            Variant::Authors => -1.0,
        }
    }
}

/// Parameters of the Suttner 2022 baseline.
#[derive(Clone, Debug, PartialEq)]
pub struct Suttner2022 {
    /// Paper text or authors' model.
    pub variant: Variant,
    /// (λ1, λ2).
    pub lambda: [f64; 2],
    /// (μ1, μ2).
    pub mu: [f64; 2],
    /// Dither frequency ω (default: the proposed ESC's).
    pub omega: f64,
    /// Input field Y1 (len n).
    pub y1: Vec<f64>,
    /// Input field Y2 (len n).
    pub y2: Vec<f64>,
    /// Initial state (q, q̇).
    pub initial: BaselineInitial,
}

pub(super) fn build_baseline(
    cx: &Cx,
    b: &RawBaseline,
    params: &[Parameter],
    n: usize,
    esc_omega: f64,
) -> Result<BaselineSpec> {
    let num = |s: &SScalar, what: &str| scalar(cx, s, params, what).map(|v| v.value);
    let vec = |v: &SVec<RawScalar>, len: usize, what: &str| -> Result<Vec<f64>> {
        Ok(scalar_vec(cx, v, len, params, what)?
            .into_iter()
            .map(|v| v.value)
            .collect())
    };
    let variant = match &b.variant {
        None => Variant::Paper,
        Some(v) => match v.get_ref().as_str() {
            "paper" => Variant::Paper,
            "authors" => Variant::Authors,
            other => {
                return Err(cx.err(
                    v.span(),
                    format!("unknown baseline.variant `{other}`, expected `paper` or `authors`"),
                ))
            }
        },
    };
    let init = &b.initial;
    let q = vec(&init.q, n, "baseline.initial.q")?;
    let q_dot = match &init.q_dot {
        Some(v) => vec(v, n, "baseline.initial.q_dot")?,
        None => vec![0.0; n],
    };
    let positive = |s: &Option<SScalar>, name: &str, default: Option<f64>| -> Result<f64> {
        match s {
            Some(s) => {
                let what = format!("baseline.{name}");
                let v = num(s, &what)?;
                if v <= 0.0 {
                    return Err(cx.err(s.span(), format!("{what} must be positive, got {v}")));
                }
                Ok(v)
            }
            None => default.ok_or_else(|| {
                cx.err(
                    b.kind.span(),
                    format!("baseline of kind `{}` needs `{name}`", b.kind.get_ref()),
                )
            }),
        }
    };
    // Fields of the other kind are mistakes, not silently ignored.
    let reject = |present: &[(&str, Option<Range<usize>>)]| -> Result<()> {
        for (name, span) in present {
            if let Some(span) = span {
                return Err(cx.err(
                    span.clone(),
                    format!(
                        "baseline.{name} does not apply to kind `{}`",
                        b.kind.get_ref()
                    ),
                ));
            }
        }
        Ok(())
    };
    match b.kind.get_ref().as_str() {
        "ge2021" => {
            reject(&[
                ("lambda", b.lambda.as_ref().map(|v| v.span())),
                ("mu", b.mu.as_ref().map(|v| v.span())),
                ("omega", b.omega.as_ref().map(|v| v.span())),
                ("y1", b.y1.as_ref().map(|v| v.span())),
                ("y2", b.y2.as_ref().map(|v| v.span())),
            ])?;
            let input = match &b.input {
                Some(v) => vec(v, n, "baseline.input")?,
                None => vec![1.0; n],
            };
            let u0 = match &init.u {
                Some(s) => num(s, "baseline.initial.u")?,
                None => 0.0,
            };
            Ok(BaselineSpec::Ge2021(Ge2021 {
                variant,
                gamma: positive(&b.gamma, "gamma", None)?,
                epsilon: positive(&b.epsilon, "epsilon", None)?,
                eta: positive(&b.eta, "eta", None)?,
                input,
                paper_omega: esc_omega,
                initial: BaselineInitial { q, q_dot, u: u0 },
            }))
        }
        "suttner2022" => {
            reject(&[
                ("gamma", b.gamma.as_ref().map(|v| v.span())),
                ("epsilon", b.epsilon.as_ref().map(|v| v.span())),
                ("eta", b.eta.as_ref().map(|v| v.span())),
                ("input", b.input.as_ref().map(|v| v.span())),
                ("initial.u", init.u.as_ref().map(|v| v.span())),
            ])?;
            let pair = |v: &Option<SVec<RawScalar>>, name: &str| -> Result<[f64; 2]> {
                match v {
                    Some(v) => {
                        let x = vec(v, 2, &format!("baseline.{name}"))?;
                        Ok([x[0], x[1]])
                    }
                    None => Err(cx.err(
                        b.kind.span(),
                        format!(
                            "baseline of kind `suttner2022` needs `{name}` = [{name}1, {name}2]"
                        ),
                    )),
                }
            };
            let field = |v: &Option<SVec<RawScalar>>, name: &str| -> Result<Vec<f64>> {
                match v {
                    Some(v) => vec(v, n, &format!("baseline.{name}")),
                    None => Ok(vec![1.0; n]),
                }
            };
            Ok(BaselineSpec::Suttner2022(Suttner2022 {
                variant,
                lambda: pair(&b.lambda, "lambda")?,
                mu: pair(&b.mu, "mu")?,
                omega: positive(&b.omega, "omega", Some(esc_omega))?,
                y1: field(&b.y1, "y1")?,
                y2: field(&b.y2, "y2")?,
                initial: BaselineInitial { q, q_dot, u: 0.0 },
            }))
        }
        other => Err(cx.err(
            b.kind.span(),
            format!("unknown baseline.kind `{other}`, expected `ge2021` or `suttner2022`"),
        )),
    }
}
