//! Validation: a raw model file (see [`super::schema`]) becomes a [`Model`], every problem
//! reported at its file, line and column with what was expected.

use std::ops::Range;

use toml::Spanned;

use super::baseline::build_baseline;
use super::schema::*;
use super::verify::{ExpectEntry, ExpectedNumber, PinTable};
use super::*;
use crate::error::{Error, ModelError, Result, SourceLocation};
use crate::expr::{self, Func};

pub(super) struct Cx<'a> {
    file: &'a str,
    src: &'a str,
    /// Coordinate and velocity names as written, so constants that use them get a clear message.
    vars: Vec<String>,
}

impl Cx<'_> {
    pub(super) fn location(&self, span: Range<usize>) -> SourceLocation {
        SourceLocation::from_span(self.file, self.src, span.start, span.end)
    }

    pub(super) fn err(&self, span: Range<usize>, message: impl Into<String>) -> Error {
        ModelError {
            location: self.location(span),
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

pub(super) fn list(names: &[&str]) -> String {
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
    if n == "pi"
        || n == "t"
        || Func::from_name(n).is_some()
        || crate::expr::PAIR_FUNCTIONS.contains(&n.as_str())
    {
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
pub(super) fn scalar(cx: &Cx, s: &SScalar, params: &[Parameter], what: &str) -> Result<Value> {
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

pub(super) fn scalar_vec(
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

pub(super) fn positive_int(
    cx: &Cx,
    v: &Spanned<i64>,
    what: &str,
    min: i64,
    max: i64,
) -> Result<u64> {
    let x = *v.get_ref();
    if x < min || x > max {
        return Err(cx.err(
            v.span(),
            format!("{what} must be an integer between {min} and {max}, got {x}"),
        ));
    }
    Ok(x as u64)
}

pub(super) fn positive_float(cx: &Cx, v: &Spanned<f64>, what: &str) -> Result<f64> {
    let x = *v.get_ref();
    if !(x.is_finite() && x > 0.0) {
        return Err(cx.err(
            v.span(),
            format!("{what} must be a finite positive number, got {x}"),
        ));
    }
    Ok(x)
}

/// Validate model text. `file` is used in messages, `default_name` when the file has no `name`.
pub(super) fn parse(text: &str, file: &str, default_name: &str) -> Result<Model> {
    let mut cx = Cx {
        file,
        src: text,
        vars: Vec::new(),
    };
    if text.len() > MAX_FILE_BYTES {
        return Err(Error::FileTooLarge {
            path: file.to_string(),
            bytes: text.len() as u64,
            limit: MAX_FILE_BYTES,
        });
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

/// Locate a spanned value.
fn located<T: Clone>(cx: &Cx, s: &Spanned<T>) -> Located<T> {
    Located {
        value: s.get_ref().clone(),
        location: cx.location(s.span()),
    }
}

/// The typed `[verify]` section. The removed one-sided bounds are refused with the form that
/// replaced them.
fn build_verify(cx: &Cx, raw: &RawVerify) -> Result<VerifySection> {
    let mut expect = Vec::with_capacity(raw.expect.len());
    let mut pins = Vec::new();
    for (check, table) in &raw.expect {
        let t = table.get_ref();
        if super::verify::pins_equations(check.get_ref()) {
            let fields = [
                ("verdict", t.verdict.as_ref().map(|v| v.span())),
                ("reason", t.reason.as_ref().map(|v| v.span())),
                ("failing", t.failing.as_ref().map(|v| v.span())),
                ("at_least", t.at_least.as_ref().map(|v| v.span())),
                ("at_most", t.at_most.as_ref().map(|v| v.span())),
            ];
            if let Some((key, Some(span))) = fields.into_iter().find(|(_, s)| s.is_some()) {
                return Err(cx.err(
                    span,
                    format!(
                        "[verify.expect.{}] pins equations, `state = \"expression\"`; `{key}` \
                         belongs to a check's table",
                        check.get_ref()
                    ),
                ));
            }
            if let Some((name, _)) = t.numbers.first() {
                return Err(cx.err(
                    name.span(),
                    "numbers belong to a check's table, not to pinned equations",
                ));
            }
            if t.pins.is_empty() {
                return Err(cx.err(
                    table.span(),
                    format!(
                        "[verify.expect.{}] pins no equation; expected lines `state = \"expression\"`",
                        check.get_ref()
                    ),
                ));
            }
            pins.push(PinTable {
                what: located(cx, check),
                location: cx.location(table.span()),
                pins: t
                    .pins
                    .iter()
                    .map(|(k, v)| (located(cx, k), located(cx, v)))
                    .collect(),
            });
            continue;
        }
        if let Some((key, _)) = t.pins.first() {
            return Err(cx.err(
                key.span(),
                format!(
                    "unknown field `{}`, expected `verdict`, `reason`, `failing` or `numbers` \
                     (pinned equations go in [verify.expect.averaged], \
                     [verify.expect.exact_average] or [verify.expect.ad<j>])",
                    key.get_ref()
                ),
            ));
        }
        let (Some(verdict), Some(reason)) = (&t.verdict, &t.reason) else {
            return Err(cx.err(
                table.span(),
                format!(
                    "missing field `{}` in [verify.expect.{}]",
                    if t.verdict.is_none() {
                        "verdict"
                    } else {
                        "reason"
                    },
                    check.get_ref()
                ),
            ));
        };
        for (key, old) in [("at_least", &t.at_least), ("at_most", &t.at_most)] {
            if let Some(old) = old {
                return Err(cx.err(
                    old.span(),
                    format!(
                        "`{key}` was removed: declare each number with its measured value and a \
                         two-sided tolerance, `numbers = {{ name = {{ value = <measured>, rel = \
                         0.05 }} }}` (or `abs = ..`), and list the failing sub-criteria, \
                         `failing = [\"..\"]`"
                    ),
                ));
            }
        }
        expect.push(ExpectEntry {
            check: located(cx, check),
            location: cx.location(table.span()),
            verdict: located(cx, verdict),
            reason: located(cx, reason),
            failing: t.failing.as_ref().map(|f| Located {
                value: f.get_ref().iter().map(|s| located(cx, s)).collect(),
                location: cx.location(f.span()),
            }),
            numbers: t
                .numbers
                .iter()
                .map(|(name, n)| {
                    let n = n.get_ref();
                    ExpectedNumber {
                        name: located(cx, name),
                        value: located(cx, &n.value),
                        rel: n.rel.as_ref().map(|v| located(cx, v)),
                        abs: n.abs.as_ref().map(|v| located(cx, v)),
                    }
                })
                .collect(),
        });
    }
    Ok(VerifySection { expect, pins })
}

/// Parameters, in file order; each may use the ones above it.
fn build_parameters(cx: &Cx, raw: &RawModel) -> Result<Vec<Parameter>> {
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

    Ok(parameters)
}

/// Coordinate names (each also names its velocity `<q>_dot`).
fn build_coordinates(cx: &Cx, plant: &RawPlant, parameters: &[Parameter]) -> Result<Vec<String>> {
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
    Ok(coordinates)
}

/// What the `[plant]` table defines besides the coordinates.
struct PlantParts {
    f: Vec<Expr>,
    j: Expr,
    minimizer: Vec<Option<f64>>,
    units: Units,
}

/// f(q, q̇), J(q), the minimizer q* and the units of `[plant]`.
fn build_plant(
    cx: &Cx,
    plant: &RawPlant,
    parameters: &[Parameter],
    coordinates: &[String],
) -> Result<PlantParts> {
    let n = coordinates.len();
    let velocities: Vec<String> = coordinates
        .iter()
        .map(|q| format!("{q}{VELOCITY_SUFFIX}"))
        .collect();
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
        parameters,
        positions: coordinates,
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
            minimizer[i] = Some(scalar(cx, value, parameters, &what)?.value);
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

    Ok(PlantParts {
        f,
        j,
        minimizer,
        units,
    })
}

/// C, A, k and ω of `[esc]`.
fn build_gains(cx: &Cx, esc: &RawEsc, n: usize, parameters: &[Parameter]) -> Result<Gains> {
    let gains = Gains {
        c: scalar_vec(cx, &esc.c, n, parameters, "esc.c")?,
        a: scalar_vec(cx, &esc.a, n, parameters, "esc.a")?,
        k: scalar(cx, &esc.k, parameters, "esc.k")?,
        omega: scalar(cx, &esc.omega, parameters, "esc.omega")?,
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

    Ok(gains)
}

/// q(0), q̇(0) and û(0) of `[initial]`.
fn build_initial(
    cx: &Cx,
    init: &RawInitial,
    n: usize,
    parameters: &[Parameter],
) -> Result<Initial> {
    let q0 = scalar_vec(cx, &init.q, n, parameters, "initial.q")?;
    let q_dot0 = match &init.q_dot {
        Some(v) => scalar_vec(cx, v, n, parameters, "initial.q_dot")?
            .into_iter()
            .map(|v| v.value)
            .collect(),
        None => vec![0.0; n],
    };
    let u_hat0 = match &init.u_hat {
        Some(v) => scalar(cx, v, parameters, "initial.u_hat")?.value,
        None => 0.0,
    };

    Ok(Initial {
        q: q0.into_iter().map(|v| v.value).collect(),
        q_dot: q_dot0,
        u_hat: u_hat0,
    })
}

/// `[simulation]`: horizon, samples, integrator, bound, averaging nodes.
fn build_simulation(cx: &Cx, sim: &RawSimulation, parameters: &[Parameter]) -> Result<Simulation> {
    let t_end = scalar(cx, &sim.t_end, parameters, "simulation.t_end")?.value;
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
        RawIntegrator::Dp5 | RawIntegrator::Dop853 => {
            if let Some(s) = &sim.steps_per_period {
                let name = if matches!(kind, RawIntegrator::Dp5) {
                    "dp5"
                } else {
                    "dop853"
                };
                return Err(cx.err(
                    s.span(),
                    format!("simulation.steps_per_period applies to integrator = \"rk4\"; {name} takes rtol and atol"),
                ));
            }
            let rtol = match &sim.rtol {
                Some(v) => positive_float(cx, v, "simulation.rtol")?,
                None => 1e-8,
            };
            let atol = match &sim.atol {
                Some(v) => positive_float(cx, v, "simulation.atol")?,
                None => 1e-10,
            };
            if matches!(kind, RawIntegrator::Dp5) {
                IntegratorChoice::Dp5 { rtol, atol }
            } else {
                IntegratorChoice::Dop853 { rtol, atol }
            }
        }
    };
    let bound = match &sim.bound {
        Some(v) => positive_float(cx, v, "simulation.bound")?,
        None => 1e8,
    };
    let average_nodes = match &sim.average_nodes {
        Some(v) => positive_int(cx, v, "simulation.average_nodes", 4, 1 << 16)? as usize,
        None => DEFAULT_AVERAGE_NODES,
    };

    Ok(Simulation {
        t_end,
        samples,
        integrator,
        bound,
        average_nodes,
    })
}

/// `[parameter_info]`: every key must name a parameter.
fn build_parameter_info(
    cx: &Cx,
    raw: &RawModel,
    parameters: &[Parameter],
) -> Result<Vec<ParameterInfo>> {
    let mut info = vec![ParameterInfo::default(); parameters.len()];
    for (name, i) in &raw.parameter_info {
        let Some(p) = parameters.iter().position(|p| &p.name == name.get_ref()) else {
            let names: Vec<&str> = parameters.iter().map(|p| p.name.as_str()).collect();
            return Err(cx.err(
                name.span(),
                format!(
                    "parameter_info names `{}`, which is not a parameter (parameters: {})",
                    name.get_ref(),
                    list(&names)
                ),
            ));
        };
        info[p] = ParameterInfo {
            unit: i.unit.clone(),
            description: i.description.clone(),
        };
    }
    Ok(info)
}

fn build(cx: &Cx, raw: RawModel, default_name: &str) -> Result<Model> {
    let parameters = build_parameters(cx, &raw)?;
    let parameter_info = build_parameter_info(cx, &raw, &parameters)?;
    let coordinates = build_coordinates(cx, &raw.plant, &parameters)?;
    let n = coordinates.len();
    let PlantParts {
        f,
        j,
        minimizer,
        units,
    } = build_plant(cx, &raw.plant, &parameters, &coordinates)?;
    let gains = build_gains(cx, &raw.esc, n, &parameters)?;
    let initial = build_initial(cx, &raw.initial, n, &parameters)?;
    let simulation = build_simulation(cx, &raw.simulation, &parameters)?;
    let baseline = match &raw.baseline {
        Some(b) => Some(build_baseline(cx, b, &parameters, n, gains.omega.value)?),
        None => None,
    };
    let map = match &raw.map {
        Some(m) => build_map(cx, m, &parameters)?,
        None => MapDefaults::default(),
    };
    let name = raw
        .name
        .as_ref()
        .map_or_else(|| default_name.to_string(), |s| s.get_ref().clone());
    Ok(Model {
        name,
        description: raw.description.clone().unwrap_or_default(),
        file: cx.file.to_string(),
        parameters,
        parameter_info,
        coordinates,
        f,
        j,
        minimizer,
        gains,
        initial,
        simulation,
        units,
        baseline,
        verify: raw
            .verify
            .as_ref()
            .map(|v| build_verify(cx, v))
            .transpose()?,
        map,
    })
}

/// `[map]`: two multiplier ranges (positive, LO < HI) and the points along each axis.
fn build_map(cx: &Cx, raw: &RawMap, parameters: &[Parameter]) -> Result<MapDefaults> {
    // Each entry is a pair; `shape` says what its two entries are.
    let two = |span: Range<usize>, len: usize, what: &str, shape: &str| -> Result<()> {
        if len == 2 {
            return Ok(());
        }
        Err(cx.err(
            span,
            format!("{what} has {len} entries, expected 2: {shape}"),
        ))
    };
    let range = |v: &SVec<RawScalar>, what: &str| -> Result<(f64, f64)> {
        let items = v.get_ref();
        two(
            v.span(),
            items.len(),
            what,
            "[LO, HI], multipliers of the model's own value",
        )?;
        let lo = scalar(cx, &items[0], parameters, &format!("{what}[1]"))?.value;
        let hi = scalar(cx, &items[1], parameters, &format!("{what}[2]"))?.value;
        let wrong = if !(lo > 0.0 && hi > 0.0) {
            "multipliers must be positive (the axes are logarithmic)"
        } else if lo >= hi {
            "LO must be less than HI"
        } else {
            return Ok((lo, hi));
        };
        Err(cx.err(v.span(), format!("{what} = [{lo}, {hi}]: {wrong}")))
    };
    let points = |v: &SVec<i64>| -> Result<(usize, usize)> {
        let items = v.get_ref();
        two(v.span(), items.len(), "map.points", "[along ω, along k]")?;
        let max = map::MAX_POINTS as i64;
        let w = positive_int(cx, &items[0], "map.points[1]", 2, max)?;
        let k = positive_int(cx, &items[1], "map.points[2]", 2, max)?;
        Ok((w as usize, k as usize))
    };
    Ok(MapDefaults {
        omega_range: raw
            .omega_range
            .as_ref()
            .map(|v| range(v, "map.omega_range"))
            .transpose()?,
        k_range: raw
            .k_range
            .as_ref()
            .map(|v| range(v, "map.k_range"))
            .transpose()?,
        points: raw.points.as_ref().map(points).transpose()?,
    })
}
