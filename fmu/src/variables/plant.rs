//! The plant's variables: their value references (Reals: the fixed block, then the model's
//! parameters, then the solver's; Integers: the solver's settings) and their declarations,
//! with the structural dependencies of each output and state derivative on f and J.

use vocesc_core::expr::Expr;
use vocesc_core::Model;

use super::{coord_units, BaseType, Causality, CoordUnits, Var};
use crate::units::{expr_dim, unit_string};

/// `u[i]` (input).
pub fn u(i: usize) -> usize {
    i
}
/// q_i (output).
pub fn q(n: usize, i: usize) -> usize {
    n + i
}
/// q̇_i (output).
pub fn q_dot(n: usize, i: usize) -> usize {
    2 * n + i
}
/// J (output).
pub fn j(n: usize) -> usize {
    3 * n
}
/// q_i(start).
pub fn q_start(n: usize, i: usize) -> usize {
    3 * n + 1 + i
}
/// q̇_i(start).
pub fn q_dot_start(n: usize, i: usize) -> usize {
    4 * n + 1 + i
}
/// Model parameter p.
pub fn parameter(n: usize, p: usize) -> usize {
    5 * n + 1 + p
}
/// Relative tolerance of the DP5 steps (after the model parameters; `np` of them).
pub fn rtol(n: usize, np: usize) -> usize {
    5 * n + 1 + np
}
/// Absolute tolerance of the DP5 steps.
pub fn atol(n: usize, np: usize) -> usize {
    5 * n + 2 + np
}
/// d(q̇_i)/dt = f_i(q, q̇) + u_i (local, the derivative of the state q̇_i).
pub fn der_q_dot(n: usize, np: usize, i: usize) -> usize {
    5 * n + 3 + np + i
}
/// Default relative tolerance.
pub const DEFAULT_RTOL: f64 = 1e-8;
/// Default absolute tolerance.
pub const DEFAULT_ATOL: f64 = 1e-10;
/// Smallest relative tolerance (below it DP5's error estimate is rounding noise).
pub const MIN_RTOL: f64 = 1e-14;
/// Integer value reference of the number of RK4 substeps per communication step.
pub const SUBSTEPS: usize = 0;
/// Integer value reference of the integration method ([`METHOD_DP5`] or [`METHOD_RK4`]).
pub const METHOD: usize = 1;
/// Integer value reference of the most DP5 step attempts in one communication step.
pub const MAX_STEPS: usize = 2;
/// `method` = 0: adaptive Dormand–Prince 5(4) with `rtol`, `atol` (the default).
pub const METHOD_DP5: i32 = 0;
/// `method` = 1: `substeps` fixed RK4 steps, no error control.
pub const METHOD_RK4: i32 = 1;
/// Default step attempts per communication step.
pub const DEFAULT_MAX_STEPS: i32 = 100_000;
/// Most substeps per communication step (a bound on the cost of one fmi2DoStep).
pub const MAX_SUBSTEPS: i32 = 1_000_000;
/// Default substeps per communication step.
pub const DEFAULT_SUBSTEPS: i32 = 10;

/// The plant's Real variables in value-reference order, with their dependencies.
pub(super) fn reals(model: &Model) -> Vec<Var> {
    let cu: Vec<CoordUnits> = (0..model.n()).map(|i| coord_units(model, i)).collect();
    let mut vars = signals(model, &cu);
    vars.extend(starts(model, &cu));
    let reach = Reach::new(model, vars.len());
    vars.extend(parameters(model));
    initial_dependencies(&mut vars, model, &reach);
    vars.extend(tolerances(model, &cu));
    vars.extend(state_derivatives(model, &cu, &reach));
    output_dependencies(&mut vars, model);
    vars
}

/// u[i] (inputs), q_i, q̇_i and J (outputs).
fn signals(model: &Model, cu: &[CoordUnits]) -> Vec<Var> {
    use Causality::*;
    let n = model.n();
    let mut vars = Vec::new();
    for (i, units) in cu.iter().enumerate() {
        vars.push(
            Var::real(
                format!("u[{}]", i + 1),
                u(i),
                Input,
                0.0,
                &format!(
                    "force added to the acceleration of {}",
                    model.coordinates[i]
                ),
            )
            .with_unit(units.a.clone()),
        );
    }
    for (i, name) in model.coordinates.iter().enumerate() {
        vars.push(
            Var::real(name.clone(), q(n, i), Output, 0.0, "coordinate").with_unit(cu[i].q.clone()),
        );
    }
    for (i, units) in cu.iter().enumerate() {
        vars.push(
            Var::real(
                model.velocity(i),
                q_dot(n, i),
                Output,
                0.0,
                &format!("velocity of {}", model.coordinates[i]),
            )
            .with_unit(units.v.clone()),
        );
    }
    let j_unit = expr_dim(&model.j, model).map(|d| unit_string(&d));
    vars.push(Var::real("J", j(n), Output, 0.0, "objective J(q)").with_unit(j_unit));
    vars
}

/// q_i(start), q̇_i(start).
fn starts(model: &Model, cu: &[CoordUnits]) -> Vec<Var> {
    let n = model.n();
    let mut vars = Vec::new();
    for (i, name) in model.coordinates.iter().enumerate() {
        vars.push(
            Var::real(
                format!("{name}_start"),
                q_start(n, i),
                Causality::Parameter,
                model.initial.q[i],
                &format!("initial value of {name}"),
            )
            .with_unit(cu[i].q.clone()),
        );
    }
    for (i, units) in cu.iter().enumerate() {
        vars.push(
            Var::real(
                format!("{}_start", model.velocity(i)),
                q_dot_start(n, i),
                Causality::Parameter,
                model.initial.q_dot[i],
                &format!("initial value of {}", model.velocity(i)),
            )
            .with_unit(units.v.clone()),
        );
    }
    vars
}

/// Every `[parameters]` entry: a parameter, or a calculated parameter if others define it.
fn parameters(model: &Model) -> Vec<Var> {
    let n = model.n();
    let mut vars = Vec::new();
    for (p, par) in model.parameters.iter().enumerate() {
        let dependent = model.is_dependent(p);
        let info = model.parameter_info.get(p).cloned().unwrap_or_default();
        let described = |fallback: String| match &info.description {
            Some(d) if dependent => format!("{d} ({} = {})", par.name, par.expr),
            Some(d) => d.clone(),
            None => fallback,
        };
        let var = Var::real(
            par.name.clone(),
            parameter(n, p),
            if dependent {
                Causality::CalculatedParameter
            } else {
                Causality::Parameter
            },
            par.value,
            &described(if dependent {
                format!("model parameter {} = {}", par.name, par.expr)
            } else {
                format!("model parameter {} of {}", par.name, model.name)
            }),
        );
        vars.push(var.with_unit(info.unit.clone()));
    }
    vars
}

/// Which independent parameters (positions in the table) each model parameter depends on,
/// transitively (none for an independent one).
struct Reach {
    /// Position in the table of the first model parameter.
    first_param: usize,
    /// By model parameter.
    of: Vec<Vec<usize>>,
}

impl Reach {
    fn new(model: &Model, first_param: usize) -> Reach {
        let mut of: Vec<Vec<usize>> = Vec::new();
        for (p, par) in model.parameters.iter().enumerate() {
            let mut r = Vec::new();
            if model.is_dependent(p) {
                for (q, other) in model.parameters.iter().enumerate().take(p) {
                    if par.expr.depends_on(&other.name) {
                        if model.is_dependent(q) {
                            r.extend(of[q].iter().copied());
                        } else {
                            r.push(first_param + q);
                        }
                    }
                }
                r.sort_unstable();
                r.dedup();
            }
            of.push(r);
        }
        Reach { first_param, of }
    }

    /// The independent parameters `e` mentions, directly or through dependent ones (unsorted,
    /// possibly repeated).
    fn params_of(&self, model: &Model, e: &Expr) -> Vec<usize> {
        let mut d = Vec::new();
        for (p, par) in model.parameters.iter().enumerate() {
            if e.depends_on(&par.name) {
                if model.is_dependent(p) {
                    d.extend(self.of[p].iter().copied());
                } else {
                    d.push(self.first_param + p);
                }
            }
        }
        d
    }
}

/// The initial-unknown dependencies of the calculated parameters, q, q̇ and J.
fn initial_dependencies(vars: &mut [Var], model: &Model, reach: &Reach) {
    let n = model.n();
    for (p, r) in reach.of.iter().enumerate() {
        if model.is_dependent(p) {
            vars[reach.first_param + p].initial_deps = r.clone();
        }
    }
    for i in 0..n {
        vars[q(n, i)].initial_deps = vec![q_start(n, i)];
        vars[q_dot(n, i)].initial_deps = vec![q_dot_start(n, i)];
    }
    let mut jdeps: Vec<usize> = (0..n).map(|i| q_start(n, i)).collect();
    jdeps.extend(reach.params_of(model, &model.j));
    jdeps.sort_unstable();
    jdeps.dedup();
    vars[j(n)].initial_deps = jdeps;
}

/// rtol and atol, each within [min, 1].
fn tolerances(model: &Model, cu: &[CoordUnits]) -> Vec<Var> {
    let (n, np) = (model.n(), model.parameters.len());
    let tol = |name: &str, vr: usize, start: f64, min: f64, d: &str, unit| {
        let mut v = Var::real(name, vr, Causality::Parameter, start, d).with_unit(unit);
        v.min = Some(min);
        v.max = Some(1.0);
        v
    };
    vec![
        tol(
            "rtol",
            rtol(n, np),
            DEFAULT_RTOL,
            MIN_RTOL,
            "relative tolerance of the DP5 steps (method = 0)",
            Some("1".into()),
        ),
        tol(
            "atol",
            atol(n, np),
            DEFAULT_ATOL,
            0.0,
            &atol_description(model, cu),
            atol_unit(cu),
        ),
    ]
}

/// The unit of atol: one number bounds the error of every state, q_i and q̇_i alike, each in
/// its own unit; a single unit is true only when all states share one, which q and q̇ never
/// do (m and m/s). So atol has no unit attribute and its description lists the states' units.
fn atol_unit(cu: &[CoordUnits]) -> Option<String> {
    let mut all = cu.iter().flat_map(|u| [u.q.clone(), u.v.clone()]);
    let first = all.next().flatten()?;
    all.all(|u| u.as_deref() == Some(first.as_str()))
        .then_some(first)
}

fn atol_description(model: &Model, cu: &[CoordUnits]) -> String {
    let mut parts = Vec::new();
    for (i, u) in cu.iter().enumerate() {
        if let (Some(q), Some(v)) = (&u.q, &u.v) {
            parts.push(format!(
                "{} in {q}, {} in {v}",
                model.coordinates[i],
                model.velocity(i)
            ));
        }
    }
    let mut d = String::from(
        "absolute tolerance of the DP5 steps (method = 0), applied to each state in that state's unit",
    );
    if !parts.is_empty() {
        d.push_str(&format!(" ({})", parts.join("; ")));
    }
    d
}

/// der(q̇_i) = f_i + u_i, the derivative of the state q̇_i (q̇_i is that of q_i). Dependencies
/// are structural: the names f_i mentions.
fn state_derivatives(model: &Model, cu: &[CoordUnits], reach: &Reach) -> Vec<Var> {
    let (n, np) = (model.n(), model.parameters.len());
    let mut vars = Vec::new();
    for (i, (f, units)) in model.f.iter().zip(cu).enumerate() {
        let mut deps = vec![u(i)];
        let mut init = vec![u(i)];
        for k in 0..n {
            if f.depends_on(&model.coordinates[k]) {
                deps.push(q(n, k));
                init.push(q_start(n, k));
            }
            if f.depends_on(&model.velocity(k)) {
                deps.push(q_dot(n, k));
                init.push(q_dot_start(n, k));
            }
        }
        init.extend(reach.params_of(model, f));
        deps.sort_unstable();
        init.sort_unstable();
        init.dedup();
        let mut der = Var::real(
            format!("der({})", model.velocity(i)),
            der_q_dot(n, np, i),
            Causality::Local,
            0.0,
            &format!(
                "acceleration of {}: f[{}](q, q_dot) + u[{}]",
                model.coordinates[i],
                i + 1,
                i + 1
            ),
        )
        .with_unit(units.a.clone());
        der.derivative = Some(q_dot(n, i));
        der.deps = deps;
        der.initial_deps = init;
        vars.push(der);
    }
    vars
}

/// What the outputs depend on at a communication point: q_i and q̇_i on themselves (q̇_i is
/// the derivative of q_i), J on the coordinates it mentions.
fn output_dependencies(vars: &mut [Var], model: &Model) {
    let n = model.n();
    for i in 0..n {
        vars[q(n, i)].deps = vec![q(n, i)];
        vars[q_dot(n, i)].deps = vec![q_dot(n, i)];
        vars[q_dot(n, i)].derivative = Some(q(n, i));
    }
    vars[j(n)].deps = (0..n)
        .filter(|&k| model.j.depends_on(&model.coordinates[k]))
        .map(|k| q(n, k))
        .collect();
}

/// The Integer parameters: substeps, method, max_steps.
pub(super) fn integers() -> Vec<Var> {
    let int = |name: &str, vr: usize, start: i32, (min, max): (i32, i32), d: &str| Var {
        name: name.into(),
        base: BaseType::Integer,
        vr: vr as u32,
        causality: Causality::Parameter,
        start: start as f64,
        description: d.into(),
        initial_deps: Vec::new(),
        min: Some(min as f64),
        max: Some(max as f64),
        unit: None,
        derivative: None,
        deps: Vec::new(),
    };
    vec![
        int(
            "substeps",
            SUBSTEPS,
            DEFAULT_SUBSTEPS,
            (1, MAX_SUBSTEPS),
            "RK4 substeps per communication step (method = 1)",
        ),
        int(
            "method",
            METHOD,
            METHOD_DP5,
            (METHOD_DP5, METHOD_RK4),
            "0: adaptive DP5 to rtol/atol, fmi2Discard when a step cannot be taken to \
             tolerance; 1: fixed RK4 substeps, no error control",
        ),
        int(
            "max_steps",
            MAX_STEPS,
            DEFAULT_MAX_STEPS,
            (1, MAX_SUBSTEPS),
            "most DP5 step attempts in one communication step (method = 0)",
        ),
    ]
}
