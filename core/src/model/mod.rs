//! Model files: TOML schema -> validated [`Model`] (parameters resolved, expressions checked).
//!
//! The schema is documented with an annotated example in `models/README.md`. Every error names
//! the file, line and column of the offending value (and, for an expression, the position inside
//! it) and says what was expected.

use std::collections::BTreeSet;
use std::path::Path;

use crate::error::{Error, Result};
use crate::expr::Expr;

pub mod baseline;
mod build;
pub mod map;
mod read;
mod schema;
pub mod verify;

pub use baseline::{BaselineInitial, BaselineSpec, Ge2021, Suttner2022, Variant};
pub use map::MapDefaults;
pub use verify::{pins_equations, Located, PinTable, VerifySection};

/// Default number of Gauss–Chebyshev nodes of the averaged system (see [`crate::average`]).
pub const DEFAULT_AVERAGE_NODES: usize = 32;

/// Largest model file we read; beyond this the file is refused before parsing.
pub const MAX_FILE_BYTES: usize = 16 << 20;

/// Suffix that turns a coordinate name into its velocity's name (`x` -> `x_dot`).
pub const VELOCITY_SUFFIX: &str = "_dot";

/// A named parameter: its defining expression (kept for symbolic work) and its value.
#[derive(Clone, Debug, PartialEq)]
pub struct Parameter {
    /// Name, usable in every later expression.
    pub name: String,
    /// The expression as written (a number is `Expr::Num`).
    pub expr: Expr,
    /// Its value.
    pub value: f64,
}

/// What `[parameter_info]` says about one parameter (free text; shown by hosts of the FMUs).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParameterInfo {
    /// Unit, if given (e.g. `kg`, `N/m`).
    pub unit: Option<String>,
    /// Description, if given.
    pub description: Option<String>,
}

/// A numeric value that was written as a number or an expression of parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct Value {
    /// The expression as written (symbolic, parameters unresolved).
    pub expr: Expr,
    /// Its value with all parameters substituted.
    pub value: f64,
}

/// ESC gains of paper eq. (3): q̈ = f + C·û + A·ω·cos ωt, dû/dt = k·J·ω·cos ωt.
#[derive(Clone, Debug, PartialEq)]
pub struct Gains {
    /// C, one entry per coordinate.
    pub c: Vec<Value>,
    /// A, one entry per coordinate.
    pub a: Vec<Value>,
    /// Learning rate k.
    pub k: Value,
    /// Dither frequency ω in rad/s.
    pub omega: Value,
}

impl Gains {
    /// Numeric C.
    pub fn c_values(&self) -> Vec<f64> {
        self.c.iter().map(|v| v.value).collect()
    }
    /// Numeric A.
    pub fn a_values(&self) -> Vec<f64> {
        self.a.iter().map(|v| v.value).collect()
    }
}

/// Initial state (q, q̇, û).
#[derive(Clone, Debug, PartialEq)]
pub struct Initial {
    /// q(0).
    pub q: Vec<f64>,
    /// q̇(0).
    pub q_dot: Vec<f64>,
    /// û(0).
    pub u_hat: f64,
}

/// Which integrator a run uses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IntegratorChoice {
    /// Classical RK4 with `steps_per_period` steps per dither period (h = 2π/(ω·N)).
    Rk4 {
        /// Steps per dither period; `None` picks the smallest N with h ≤ 1e-4 s (the authors' h).
        steps_per_period: Option<u64>,
    },
    /// Adaptive Dormand–Prince 5(4) with its 4th-order dense output
    /// ([`crate::integrate::Method::Dp5`]).
    Dp5 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (all components).
        atol: f64,
    },
    /// Adaptive Dormand–Prince 8(5,3) with its 7th-order dense output
    /// ([`crate::integrate::Method::Dop853`]).
    Dop853 {
        /// Relative tolerance.
        rtol: f64,
        /// Absolute tolerance (all components).
        atol: f64,
    },
}

/// The authors' RK4 step, used to pick the default steps per period.
pub const DEFAULT_MAX_STEP: f64 = 1e-4;

impl IntegratorChoice {
    /// Short name as used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            IntegratorChoice::Rk4 { .. } => "rk4",
            IntegratorChoice::Dp5 { .. } => "dp5",
            IntegratorChoice::Dop853 { .. } => "dop853",
        }
    }

    /// The tolerances of an adaptive integrator.
    pub fn tolerances(&self) -> Option<(f64, f64)> {
        match *self {
            IntegratorChoice::Rk4 { .. } => None,
            IntegratorChoice::Dp5 { rtol, atol } | IntegratorChoice::Dop853 { rtol, atol } => {
                Some((rtol, atol))
            }
        }
    }
}

/// Simulation settings of a model file (all overridable from the command line).
#[derive(Clone, Debug, PartialEq)]
pub struct Simulation {
    /// End time in seconds.
    pub t_end: f64,
    /// Number of output samples, evenly spaced on [0, t_end] (both ends included).
    pub samples: usize,
    /// Integrator.
    pub integrator: IntegratorChoice,
    /// Divergence bound on every state component.
    pub bound: f64,
    /// Quadrature nodes of the averaged system (see [`crate::average`]).
    pub average_nodes: usize,
}

/// Axis units for figures and tables (free text).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Units {
    /// Unit of time, default "s".
    pub time: String,
    /// Unit per coordinate, if given.
    pub coordinates: Vec<Option<String>>,
}

/// A validated model: plant, objective, ESC gains, initial state, settings.
#[derive(Clone, Debug)]
pub struct Model {
    /// Model name (the `name` key, or the file stem).
    pub name: String,
    /// Free-text description.
    pub description: String,
    /// The file name as given (for messages).
    pub file: String,
    /// Parameters in the order written.
    pub parameters: Vec<Parameter>,
    /// Unit and description of each parameter (same order as `parameters`; empty where
    /// `[parameter_info]` says nothing).
    pub parameter_info: Vec<ParameterInfo>,
    /// Generalized coordinates q.
    pub coordinates: Vec<String>,
    /// Accelerations f(q, q̇), one per coordinate, over parameters and variables.
    pub f: Vec<Expr>,
    /// Objective J(q).
    pub j: Expr,
    /// The minimizer q* where the file gives it (coordinates left out are free).
    pub minimizer: Vec<Option<f64>>,
    /// ESC gains.
    pub gains: Gains,
    /// Initial state.
    pub initial: Initial,
    /// Simulation settings.
    pub simulation: Simulation,
    /// Axis units.
    pub units: Units,
    /// The comparison controller of the `[baseline]` section, if any.
    pub baseline: Option<BaselineSpec>,
    /// The `[verify]` section, if any: expectations the verify tool checks (typed and located
    /// here; their meaning is verify's).
    pub verify: Option<VerifySection>,
    /// The `[map]` section: the model's own defaults for `vocesc map`.
    pub map: MapDefaults,
}

impl Model {
    /// Read and validate a model file.
    pub fn load(path: impl AsRef<Path>) -> Result<Model> {
        let path = path.as_ref();
        let shown = path.display().to_string();
        let meta = std::fs::metadata(path).map_err(|source| Error::Read {
            path: shown.clone(),
            source,
        })?;
        if meta.len() > MAX_FILE_BYTES as u64 {
            return Err(Error::FileTooLarge {
                path: shown,
                bytes: meta.len(),
                limit: MAX_FILE_BYTES,
            });
        }
        let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
            path: shown.clone(),
            source,
        })?;
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "model".into());
        Model::parse(&text, &shown, &stem)
    }

    /// Validate model text. `file` is used in messages, `default_name` when the file has no `name`.
    pub fn parse(text: &str, file: &str, default_name: &str) -> Result<Model> {
        build::parse(text, file, default_name)
    }

    /// Number of coordinates n.
    pub fn n(&self) -> usize {
        self.coordinates.len()
    }

    /// Name of the velocity of coordinate `i`.
    pub fn velocity(&self, i: usize) -> String {
        format!("{}{VELOCITY_SUFFIX}", self.coordinates[i])
    }

    /// Names of the state components in order: q..., q̇..., `u_hat`.
    pub fn state_names(&self) -> Vec<String> {
        let mut names = self.coordinates.clone();
        names.extend((0..self.n()).map(|i| self.velocity(i)));
        names.push("u_hat".into());
        names
    }

    /// Value of a parameter.
    pub fn parameter(&self, name: &str) -> Option<f64> {
        self.parameters
            .iter()
            .find(|p| p.name == name)
            .map(|p| p.value)
    }

    /// Initial state vector (q, q̇, û).
    pub fn initial_state(&self) -> Vec<f64> {
        let mut x = self.initial.q.clone();
        x.extend_from_slice(&self.initial.q_dot);
        x.push(self.initial.u_hat);
        x
    }

    /// Input names of the f tape: q..., q̇... .
    pub fn f_inputs(&self) -> Vec<String> {
        let mut names = self.coordinates.clone();
        names.extend((0..self.n()).map(|i| self.velocity(i)));
        names
    }

    /// ∂J/∂q_i, structurally differentiated.
    pub fn grad_j(&self) -> Vec<Expr> {
        self.coordinates.iter().map(|q| self.j.diff(q)).collect()
    }

    /// Whether parameter `p` is written as an expression of other parameters (a dependent, or
    /// calculated, parameter) rather than as a number of its own.
    pub fn is_dependent(&self, p: usize) -> bool {
        let e = &self.parameters[p].expr;
        self.parameters.iter().any(|q| e.depends_on(&q.name))
    }

    /// The value of every parameter, in file order: an independent parameter takes `given(p)`
    /// where that is `Some` and its file value otherwise; a dependent one is evaluated again from
    /// the values above it (so overriding `k` moves `w = "sqrt(k/m)"` with it).
    pub fn resolve_parameters(&self, given: &dyn Fn(usize) -> Option<f64>) -> Result<Vec<f64>> {
        let mut values: Vec<f64> = Vec::with_capacity(self.parameters.len());
        for (p, par) in self.parameters.iter().enumerate() {
            let v = if self.is_dependent(p) {
                let env = |name: &str| {
                    self.parameters[..p]
                        .iter()
                        .position(|q| q.name == name)
                        .map(|q| values[q])
                };
                par.expr.eval(&env).map_err(|name| Error::UnknownName {
                    name,
                    what: format!("parameter `{}`", par.name),
                })?
            } else {
                given(p).unwrap_or(par.value)
            };
            if !v.is_finite() {
                return Err(Error::NonFiniteParameter {
                    name: par.name.clone(),
                    value: v,
                });
            }
            values.push(v);
        }
        Ok(values)
    }

    /// The dither period T = 2π/ω.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.gains.omega.value
    }
}

/// Names used by an expression that are velocities of `model` (for checks such as "J depends on
/// positions only").
pub fn velocities_used(model: &Model, e: &Expr) -> BTreeSet<String> {
    let vel: BTreeSet<String> = (0..model.n()).map(|i| model.velocity(i)).collect();
    e.symbols().intersection(&vel).cloned().collect()
}
