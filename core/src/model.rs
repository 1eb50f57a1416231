//! Model files: TOML schema -> validated [`Model`] (parameters resolved, expressions checked).
//!
//! The schema is documented with an annotated example in `models/README.md`. Every error names
//! the file, line and column of the offending value (and, for an expression, the position inside
//! it) and says what was expected.

use std::collections::BTreeSet;
use std::ops::Range;
use std::path::Path;

use indexmap::IndexMap;
use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;
use toml::Spanned;

use crate::error::{Error, ModelError, Result, SourceLocation};
use crate::expr::{self, Expr, Func, Tape};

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
    /// Adaptive Dormand–Prince 5(4).
    Dp5 {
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
    /// The file's text, kept so later stages can locate errors in sections they own.
    pub source: String,
    /// Parameters in the order written.
    pub parameters: Vec<Parameter>,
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
    pub baseline: Option<crate::baseline::BaselineSpec>,
    /// The raw `[verify]` table, if any (interpreted by the verify tool).
    pub verify: Option<toml::Table>,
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
            return Err(Error::Setting(format!(
                "{shown}: file is {} bytes; model files are limited to {} bytes",
                meta.len(),
                MAX_FILE_BYTES
            )));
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
        let mut cx = Cx {
            file,
            src: text,
            vars: Vec::new(),
        };
        if text.len() > MAX_FILE_BYTES {
            return Err(Error::Setting(format!(
                "{file}: model text is {} bytes; the limit is {MAX_FILE_BYTES}",
                text.len()
            )));
        }
        let raw: RawModel = toml::from_str(text).map_err(|e| {
            let span = e.span().unwrap_or(0..0);
            let message = e.message().trim_end().replace('\n', "; ");
            cx.err(span, message)
        })?;
        for c in raw.plant.coordinates.get_ref() {
            cx.vars.push(c.get_ref().clone());
            cx.vars.push(format!("{}{VELOCITY_SUFFIX}", c.get_ref()));
        }
        build(&cx, raw, default_name)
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

    fn constants(&self) -> impl Fn(&str) -> Option<f64> + '_ {
        |name| self.parameter(name)
    }

    /// Compile f into a tape over (q, q̇); parameters folded in.
    pub fn compile_f(&self) -> Tape {
        self.compile_over_state(&self.f)
    }

    /// Compile expressions of parameters, q and q̇ (such as f, J or their derivatives) into one
    /// tape over (q, q̇).
    ///
    /// # Panics
    /// If an expression uses a name that is not a parameter, coordinate or velocity; expressions
    /// validated with the model never do.
    pub fn compile_over_state(&self, exprs: &[Expr]) -> Tape {
        let inputs = self.f_inputs();
        let inputs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        Tape::compile(exprs, &inputs, &self.constants())
            .expect("expressions over the model's names compile")
    }

    /// Compile J into a tape over q.
    pub fn compile_j(&self) -> Tape {
        let inputs: Vec<&str> = self.coordinates.iter().map(String::as_str).collect();
        Tape::compile(std::slice::from_ref(&self.j), &inputs, &self.constants())
            .expect("model validation guarantees every name in J is known")
    }

    /// ∂J/∂q_i, structurally differentiated.
    pub fn grad_j(&self) -> Vec<Expr> {
        self.coordinates.iter().map(|q| self.j.diff(q)).collect()
    }

    /// Compile ∇J into a tape over q (n outputs).
    pub fn compile_grad_j(&self) -> Tape {
        let inputs: Vec<&str> = self.coordinates.iter().map(String::as_str).collect();
        Tape::compile(&self.grad_j(), &inputs, &self.constants())
            .expect("model validation guarantees every name in J is known")
    }

    /// The dither period T = 2π/ω.
    pub fn period(&self) -> f64 {
        std::f64::consts::TAU / self.gains.omega.value
    }
}

// ---------------------------------------------------------------------------------------------
// Raw schema (what serde reads). Spans are byte ranges in the file.

/// A number, or an expression of parameters written as a string.
#[derive(Clone, Debug)]
enum RawScalar {
    Num(f64),
    Expr(String),
}

impl<'de> Deserialize<'de> for RawScalar {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = RawScalar;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an expression string such as \"2*pi*26.3\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Num(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> std::result::Result<RawScalar, E> {
                Ok(RawScalar::Expr(v.to_string()))
            }
        }
        d.deserialize_any(V)
    }
}

type SScalar = Spanned<RawScalar>;
type SVec<T> = Spanned<Vec<Spanned<T>>>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawModel {
    name: Option<Spanned<String>>,
    description: Option<String>,
    #[serde(default)]
    parameters: IndexMap<Spanned<String>, SScalar>,
    plant: RawPlant,
    esc: RawEsc,
    initial: RawInitial,
    simulation: RawSimulation,
    baseline: Option<RawBaseline>,
    verify: Option<toml::Table>,
}

/// `[baseline]`: one flat table for every kind; fields that do not apply to the kind are errors.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBaseline {
    kind: Spanned<String>,
    variant: Option<Spanned<String>>,
    // Grushkovskaya & Ebenbauer 2021.
    gamma: Option<SScalar>,
    epsilon: Option<SScalar>,
    eta: Option<SScalar>,
    input: Option<SVec<RawScalar>>,
    // Suttner 2022.
    lambda: Option<SVec<RawScalar>>,
    mu: Option<SVec<RawScalar>>,
    omega: Option<SScalar>,
    y1: Option<SVec<RawScalar>>,
    y2: Option<SVec<RawScalar>>,
    initial: RawBaselineInitial,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBaselineInitial {
    q: SVec<RawScalar>,
    q_dot: Option<SVec<RawScalar>>,
    u: Option<SScalar>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    coordinates: SVec<String>,
    f: SVec<String>,
    #[serde(rename = "J", alias = "j")]
    j: Spanned<String>,
    minimizer: Option<Spanned<IndexMap<Spanned<String>, SScalar>>>,
    units: Option<IndexMap<Spanned<String>, String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEsc {
    c: SVec<RawScalar>,
    a: SVec<RawScalar>,
    k: SScalar,
    omega: SScalar,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawInitial {
    q: SVec<RawScalar>,
    q_dot: Option<SVec<RawScalar>>,
    u_hat: Option<SScalar>,
}

#[derive(Deserialize, Clone, Copy)]
#[serde(rename_all = "lowercase")]
enum RawIntegrator {
    Rk4,
    Dp5,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulation {
    t_end: SScalar,
    samples: Option<Spanned<i64>>,
    integrator: Option<Spanned<RawIntegrator>>,
    steps_per_period: Option<Spanned<i64>>,
    rtol: Option<Spanned<f64>>,
    atol: Option<Spanned<f64>>,
    bound: Option<Spanned<f64>>,
    average_nodes: Option<Spanned<i64>>,
}

// ---------------------------------------------------------------------------------------------
// Validation.

struct Cx<'a> {
    file: &'a str,
    src: &'a str,
    /// Coordinate and velocity names as written, so constants that use them get a clear message.
    vars: Vec<String>,
}

impl Cx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> Error {
        ModelError {
            location: SourceLocation::from_span(self.file, self.src, span.start, span.end),
            message: message.into(),
        }
        .into()
    }

    /// Byte offset where the text of a TOML string value starts, if offsets inside the string map
    /// one-to-one to the file (no escapes); otherwise `None` and errors point at the value.
    fn string_body(&self, span: &Range<usize>) -> Option<usize> {
        let raw = self.src.get(span.clone())?;
        let (open, basic) = if raw.starts_with("\"\"\"") {
            (3, true)
        } else if raw.starts_with("'''") {
            (3, false)
        } else if raw.starts_with('"') {
            (1, true)
        } else if raw.starts_with('\'') {
            (1, false)
        } else {
            return None;
        };
        if basic && raw.contains('\\') {
            return None;
        }
        let mut start = span.start + open;
        // TOML drops a newline right after the opening delimiter of a multi-line string.
        if open == 3 {
            if self.src[start..].starts_with("\r\n") {
                start += 2;
            } else if self.src[start..].starts_with('\n') {
                start += 1;
            }
        }
        Some(start)
    }

    /// Parse the expression in a spanned string; errors point inside the string.
    fn parse_expr(&self, s: &Spanned<String>, what: &str) -> Result<expr::Parsed> {
        let span = s.span();
        expr::parse(s.get_ref()).map_err(|e| {
            let inner = self.inner_span(&span, e.span.start, e.span.end);
            self.err(inner, format!("{what}: {e}"))
        })
    }

    fn inner_span(&self, span: &Range<usize>, start: usize, end: usize) -> Range<usize> {
        match self.string_body(span) {
            Some(body) => (body + start)..(body + end.max(start + 1)),
            None => span.clone(),
        }
    }
}

/// What names an expression may use, for messages and checks.
struct Scope<'a> {
    parameters: &'a [Parameter],
    positions: &'a [String],
    velocities: Vec<String>,
    /// Whether velocities are allowed (f) or not (J).
    allow_velocities: bool,
    /// Whether coordinates are allowed at all (not in gains or parameters).
    allow_positions: bool,
}

impl Scope<'_> {
    fn known(&self, name: &str) -> bool {
        name == "pi"
            || self.parameters.iter().any(|p| p.name == name)
            || (self.allow_positions && self.positions.iter().any(|q| q == name))
            || (self.allow_velocities && self.velocities.iter().any(|v| v == name))
    }

    fn describe(&self) -> String {
        let mut parts = Vec::new();
        let params: Vec<&str> = self.parameters.iter().map(|p| p.name.as_str()).collect();
        parts.push(if params.is_empty() {
            "no parameters".to_string()
        } else {
            format!("parameters {}", list(&params))
        });
        if self.allow_positions {
            let mut vars: Vec<&str> = self.positions.iter().map(String::as_str).collect();
            if self.allow_velocities {
                vars.extend(self.velocities.iter().map(String::as_str));
            }
            parts.push(format!("variables {}", list(&vars)));
        }
        parts.push("`pi`".into());
        parts.join("; ")
    }
}

fn list(names: &[&str]) -> String {
    const SHOWN: usize = 12;
    let mut s: Vec<String> = names.iter().take(SHOWN).map(|n| format!("`{n}`")).collect();
    if names.len() > SHOWN {
        s.push(format!("… ({} more)", names.len() - SHOWN));
    }
    s.join(", ")
}

/// Check every symbol of `parsed` against `scope`.
fn check_names(
    cx: &Cx,
    s: &Spanned<String>,
    parsed: &expr::Parsed,
    scope: &Scope,
    what: &str,
) -> Result<()> {
    for (name, span) in &parsed.symbols {
        if scope.known(name) {
            continue;
        }
        let at = cx.inner_span(&s.span(), span.start, span.end);
        let message = if !scope.allow_velocities && scope.velocities.iter().any(|v| v == name) {
            format!("{what} must depend on positions and parameters only, but uses the velocity `{name}`")
        } else if !scope.allow_positions
            && (scope.positions.iter().any(|v| v == name)
                || scope.velocities.iter().any(|v| v == name))
        {
            format!("{what} must be a constant (numbers, parameters, `pi`), but uses the variable `{name}`")
        } else {
            format!(
                "unknown name `{name}` in {what}; expected one of: {}",
                scope.describe()
            )
        };
        return Err(cx.err(at, message));
    }
    Ok(())
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn check_new_name(cx: &Cx, name: &Spanned<String>, kind: &str, taken: &[&str]) -> Result<()> {
    let n = name.get_ref();
    if !is_identifier(n) {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is not an identifier (letters, digits and `_`, not starting with a digit)"),
        ));
    }
    if n == "pi" || n == "t" || Func::from_name(n).is_some() {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is reserved (`pi`, `t` and function names)"),
        ));
    }
    if taken.contains(&n.as_str()) {
        return Err(cx.err(
            name.span(),
            format!("{kind} name `{n}` is already used by a parameter, coordinate or velocity"),
        ));
    }
    Ok(())
}

/// Evaluate a scalar (number or expression of parameters) to a finite value.
fn scalar(cx: &Cx, s: &SScalar, params: &[Parameter], what: &str) -> Result<Value> {
    let span = s.span();
    let (expr, value) = match s.get_ref() {
        RawScalar::Num(v) => (Expr::Num(*v), *v),
        RawScalar::Expr(text) => {
            let spanned = Spanned::new(span.clone(), text.clone());
            let parsed = cx.parse_expr(&spanned, what)?;
            let scope = Scope {
                parameters: params,
                positions: &cx.vars,
                velocities: Vec::new(),
                allow_velocities: false,
                allow_positions: false,
            };
            check_names(cx, &spanned, &parsed, &scope, what)?;
            let env = |n: &str| params.iter().find(|p| p.name == n).map(|p| p.value);
            let v = parsed
                .expr
                .eval(&env)
                .map_err(|name| cx.err(span.clone(), format!("{what}: unknown name `{name}`")))?;
            (parsed.expr, v)
        }
    };
    if !value.is_finite() {
        return Err(cx.err(
            span,
            format!("{what} must be a finite number, but evaluates to {value}"),
        ));
    }
    Ok(Value { expr, value })
}

fn scalar_vec(
    cx: &Cx,
    v: &SVec<RawScalar>,
    n: usize,
    params: &[Parameter],
    what: &str,
) -> Result<Vec<Value>> {
    if v.get_ref().len() != n {
        return Err(cx.err(
            v.span(),
            format!(
                "{what} has {} entries, expected {n} (one per coordinate)",
                v.get_ref().len()
            ),
        ));
    }
    v.get_ref()
        .iter()
        .enumerate()
        .map(|(i, s)| scalar(cx, s, params, &format!("{what}[{}]", i + 1)))
        .collect()
}

fn positive_int(cx: &Cx, v: &Spanned<i64>, what: &str, min: i64, max: i64) -> Result<u64> {
    let x = *v.get_ref();
    if x < min || x > max {
        return Err(cx.err(
            v.span(),
            format!("{what} must be an integer between {min} and {max}, got {x}"),
        ));
    }
    Ok(x as u64)
}

fn positive_float(cx: &Cx, v: &Spanned<f64>, what: &str) -> Result<f64> {
    let x = *v.get_ref();
    if !(x.is_finite() && x > 0.0) {
        return Err(cx.err(
            v.span(),
            format!("{what} must be a finite positive number, got {x}"),
        ));
    }
    Ok(x)
}

fn build(cx: &Cx, raw: RawModel, default_name: &str) -> Result<Model> {
    // Parameters, in order; each may use the ones above it.
    let mut parameters: Vec<Parameter> = Vec::new();
    for (name, value) in &raw.parameters {
        let taken: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
        check_new_name(cx, name, "parameter", &taken)?;
        let what = format!("parameter `{}`", name.get_ref());
        let v = scalar(cx, value, &parameters, &what).map_err(|e| {
            // A name that is defined further down deserves a more precise hint.
            if let (Error::Model(m), RawScalar::Expr(text)) = (&e, value.get_ref()) {
                if let Ok(p) = expr::parse(text) {
                    for (sym, _) in &p.symbols {
                        let later = raw.parameters.keys().any(|k| k.get_ref() == sym)
                            && !parameters.iter().any(|q| &q.name == sym);
                        if later && m.message.contains(&format!("`{sym}`")) {
                            return cx.err(
                                value.span(),
                                format!("{what} uses `{sym}`, which is defined below it; parameters may only use parameters defined above them"),
                            );
                        }
                    }
                }
            }
            e
        })?;
        parameters.push(Parameter {
            name: name.get_ref().clone(),
            expr: v.expr,
            value: v.value,
        });
    }

    // Coordinates.
    let plant = &raw.plant;
    let coords = plant.coordinates.get_ref();
    if coords.is_empty() {
        return Err(cx.err(
            plant.coordinates.span(),
            "plant.coordinates is empty; expected at least one coordinate name such as [\"x\"]",
        ));
    }
    let mut coordinates: Vec<String> = Vec::new();
    for c in coords {
        let mut taken: Vec<String> = parameters.iter().map(|p| p.name.clone()).collect();
        for q in &coordinates {
            taken.push(q.clone());
            taken.push(format!("{q}{VELOCITY_SUFFIX}"));
        }
        let taken: Vec<&str> = taken.iter().map(String::as_str).collect();
        check_new_name(cx, c, "coordinate", &taken)?;
        let vel = format!("{}{VELOCITY_SUFFIX}", c.get_ref());
        if taken.contains(&vel.as_str()) || parameters.iter().any(|p| p.name == vel) {
            return Err(cx.err(
                c.span(),
                format!(
                    "the velocity name `{vel}` of coordinate `{}` is already used",
                    c.get_ref()
                ),
            ));
        }
        coordinates.push(c.get_ref().clone());
    }
    let n = coordinates.len();
    let velocities: Vec<String> = coordinates
        .iter()
        .map(|q| format!("{q}{VELOCITY_SUFFIX}"))
        .collect();

    // f(q, q̇).
    if plant.f.get_ref().len() != n {
        return Err(cx.err(
            plant.f.span(),
            format!(
                "plant.f has {} entries, expected {n} (one acceleration per coordinate: {})",
                plant.f.get_ref().len(),
                list(&coordinates.iter().map(String::as_str).collect::<Vec<_>>())
            ),
        ));
    }
    let scope_f = Scope {
        parameters: &parameters,
        positions: &coordinates,
        velocities: velocities.clone(),
        allow_velocities: true,
        allow_positions: true,
    };
    let mut f = Vec::with_capacity(n);
    for (i, s) in plant.f.get_ref().iter().enumerate() {
        let what = format!("plant.f[{}] (acceleration of `{}`)", i + 1, coordinates[i]);
        let parsed = cx.parse_expr(s, &what)?;
        check_names(cx, s, &parsed, &scope_f, &what)?;
        f.push(parsed.expr);
    }

    // J(q).
    let scope_j = Scope {
        allow_velocities: false,
        ..scope_f
    };
    let parsed_j = cx.parse_expr(&plant.j, "plant.J")?;
    check_names(cx, &plant.j, &parsed_j, &scope_j, "plant.J")?;
    let j = parsed_j.expr;

    // Minimizer q*.
    let mut minimizer = vec![None; n];
    if let Some(m) = &plant.minimizer {
        for (name, value) in m.get_ref() {
            let Some(i) = coordinates.iter().position(|q| q == name.get_ref()) else {
                return Err(cx.err(
                    name.span(),
                    format!(
                        "plant.minimizer names `{}`, which is not a coordinate; expected one of {}",
                        name.get_ref(),
                        list(&coordinates.iter().map(String::as_str).collect::<Vec<_>>())
                    ),
                ));
            };
            let what = format!("plant.minimizer.{}", name.get_ref());
            minimizer[i] = Some(scalar(cx, value, &parameters, &what)?.value);
        }
    }

    let mut units = Units {
        time: "s".into(),
        coordinates: vec![None; n],
    };
    if let Some(u) = &plant.units {
        for (name, unit) in u {
            if name.get_ref() == "t" {
                units.time = unit.clone();
            } else if let Some(i) = coordinates.iter().position(|q| q == name.get_ref()) {
                units.coordinates[i] = Some(unit.clone());
            } else {
                return Err(cx.err(
                    name.span(),
                    format!(
                        "plant.units names `{}`; expected `t` or a coordinate",
                        name.get_ref()
                    ),
                ));
            }
        }
    }

    // Gains.
    let esc = &raw.esc;
    let gains = Gains {
        c: scalar_vec(cx, &esc.c, n, &parameters, "esc.c")?,
        a: scalar_vec(cx, &esc.a, n, &parameters, "esc.a")?,
        k: scalar(cx, &esc.k, &parameters, "esc.k")?,
        omega: scalar(cx, &esc.omega, &parameters, "esc.omega")?,
    };
    if gains.omega.value <= 0.0 {
        return Err(cx.err(
            esc.omega.span(),
            format!(
                "esc.omega must be positive (rad/s), got {}",
                gains.omega.value
            ),
        ));
    }

    // Initial state.
    let init = &raw.initial;
    let q0 = scalar_vec(cx, &init.q, n, &parameters, "initial.q")?;
    let q_dot0 = match &init.q_dot {
        Some(v) => scalar_vec(cx, v, n, &parameters, "initial.q_dot")?
            .into_iter()
            .map(|v| v.value)
            .collect(),
        None => vec![0.0; n],
    };
    let u_hat0 = match &init.u_hat {
        Some(v) => scalar(cx, v, &parameters, "initial.u_hat")?.value,
        None => 0.0,
    };

    // Simulation settings.
    let sim = &raw.simulation;
    let t_end = scalar(cx, &sim.t_end, &parameters, "simulation.t_end")?.value;
    if t_end <= 0.0 {
        return Err(cx.err(
            sim.t_end.span(),
            format!("simulation.t_end must be positive (seconds), got {t_end}"),
        ));
    }
    let samples = match &sim.samples {
        Some(s) => positive_int(cx, s, "simulation.samples", 2, 10_000_000)? as usize,
        None => 2001,
    };
    let kind = sim
        .integrator
        .as_ref()
        .map_or(RawIntegrator::Rk4, |s| *s.get_ref());
    let integrator = match kind {
        RawIntegrator::Rk4 => {
            for (opt, name) in [(&sim.rtol, "rtol"), (&sim.atol, "atol")] {
                if let Some(v) = opt {
                    return Err(cx.err(
                        v.span(),
                        format!("simulation.{name} applies to integrator = \"dp5\"; rk4 takes steps_per_period"),
                    ));
                }
            }
            IntegratorChoice::Rk4 {
                steps_per_period: match &sim.steps_per_period {
                    Some(s) => Some(positive_int(
                        cx,
                        s,
                        "simulation.steps_per_period",
                        4,
                        100_000_000,
                    )?),
                    None => None,
                },
            }
        }
        RawIntegrator::Dp5 => {
            if let Some(s) = &sim.steps_per_period {
                return Err(cx.err(
                    s.span(),
                    "simulation.steps_per_period applies to integrator = \"rk4\"; dp5 takes rtol and atol",
                ));
            }
            IntegratorChoice::Dp5 {
                rtol: match &sim.rtol {
                    Some(v) => positive_float(cx, v, "simulation.rtol")?,
                    None => 1e-8,
                },
                atol: match &sim.atol {
                    Some(v) => positive_float(cx, v, "simulation.atol")?,
                    None => 1e-10,
                },
            }
        }
    };
    let bound = match &sim.bound {
        Some(v) => positive_float(cx, v, "simulation.bound")?,
        None => 1e8,
    };
    let average_nodes = match &sim.average_nodes {
        Some(v) => positive_int(cx, v, "simulation.average_nodes", 4, 1 << 16)? as usize,
        None => crate::average::DEFAULT_NODES,
    };

    let baseline = match &raw.baseline {
        Some(b) => Some(build_baseline(cx, b, &parameters, n, gains.omega.value)?),
        None => None,
    };
    let name = raw
        .name
        .as_ref()
        .map_or_else(|| default_name.to_string(), |s| s.get_ref().clone());
    Ok(Model {
        name,
        description: raw.description.clone().unwrap_or_default(),
        file: cx.file.to_string(),
        source: cx.src.to_string(),
        parameters,
        coordinates,
        f,
        j,
        minimizer,
        gains,
        initial: Initial {
            q: q0.into_iter().map(|v| v.value).collect(),
            q_dot: q_dot0,
            u_hat: u_hat0,
        },
        simulation: Simulation {
            t_end,
            samples,
            integrator,
            bound,
            average_nodes,
        },
        units,
        baseline,
        verify: raw.verify,
    })
}

/// Names used by an expression that are velocities of `model` (for checks such as "J depends on
/// positions only").
pub fn velocities_used(model: &Model, e: &Expr) -> BTreeSet<String> {
    let vel: BTreeSet<String> = (0..model.n()).map(|i| model.velocity(i)).collect();
    e.symbols().intersection(&vel).cloned().collect()
}

fn build_baseline(
    cx: &Cx,
    b: &RawBaseline,
    params: &[Parameter],
    n: usize,
    esc_omega: f64,
) -> Result<crate::baseline::BaselineSpec> {
    use crate::baseline::{BaselineInitial, BaselineSpec, Ge2021, Suttner2022, Variant};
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
