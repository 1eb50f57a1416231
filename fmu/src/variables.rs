//! The one description of each FMU's variables. The modelDescription.xml is written from it
//! ([`crate::description`]) and the instance reads and writes values through it
//! ([`crate::instance`]), so the two cannot drift apart.

use vocesc_core::Model;

/// Which FMU a library instance is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// The ESC controller: input J, outputs u and û.
    Esc,
    /// The plant from the model file: inputs u, outputs q, q̇, J.
    Plant,
}

impl Kind {
    /// Suffix of the model identifier (`<stem>_esc`, `<stem>_plant`).
    pub fn suffix(self) -> &'static str {
        match self {
            Kind::Esc => "esc",
            Kind::Plant => "plant",
        }
    }

    /// Parse [`Kind::suffix`].
    pub fn from_suffix(s: &str) -> Option<Kind> {
        match s {
            "esc" => Some(Kind::Esc),
            "plant" => Some(Kind::Plant),
            _ => None,
        }
    }
}

/// FMI 2.0 causality.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Causality {
    /// Set by the environment, fixed after initialization.
    Parameter,
    /// Computed from parameters during initialization.
    CalculatedParameter,
    /// Set by the environment at communication points.
    Input,
    /// Read by the environment.
    Output,
    /// Computed, readable, not connected (the state derivatives a Jacobian refers to).
    Local,
}

impl Causality {
    /// The attribute value.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

/// FMI 2.0 base type of a variable (value references are numbered per type).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BaseType {
    /// fmi2Real.
    Real,
    /// fmi2Integer.
    Integer,
}

/// One scalar variable.
#[derive(Clone, Debug, PartialEq)]
pub struct Var {
    /// Name (structured naming convention: `u[1]`).
    pub name: String,
    /// Base type.
    pub base: BaseType,
    /// Value reference, the index into the instance's array of that type.
    pub vr: u32,
    /// Causality.
    pub causality: Causality,
    /// Start value for parameters and inputs (and the default of a calculated variable, unused).
    pub start: f64,
    /// Free text.
    pub description: String,
    /// For initial unknowns: the variables (by position in the table) their initial value depends
    /// on. Outputs and calculated parameters only.
    pub initial_deps: Vec<usize>,
    /// Lower bound, declared in the description and enforced by the setters and by
    /// fmi2DeSerializeFMUstate.
    pub min: Option<f64>,
    /// Upper bound, likewise.
    pub max: Option<f64>,
    /// Unit (a name declared in `<UnitDefinitions>`), where the model file determines it.
    pub unit: Option<String>,
    /// For a state derivative: the position in the table of its state (the `derivative`
    /// attribute; the state is a known of fmi2GetDirectionalDerivative).
    pub derivative: Option<usize>,
    /// For outputs and state derivatives: the inputs and states (positions) they depend on at a
    /// communication point (`<Outputs>` / `<Derivatives>` dependencies).
    pub deps: Vec<usize>,
}

impl Var {
    fn real(name: impl Into<String>, vr: usize, causality: Causality, start: f64, d: &str) -> Var {
        Var {
            name: name.into(),
            base: BaseType::Real,
            vr: vr as u32,
            causality,
            start,
            description: d.to_string(),
            initial_deps: Vec::new(),
            min: None,
            max: None,
            unit: None,
            derivative: None,
            deps: Vec::new(),
        }
    }

    fn with_unit(mut self, unit: Option<String>) -> Var {
        self.unit = unit;
        self
    }

    /// `variability` attribute.
    pub fn variability(&self) -> &'static str {
        match self.causality {
            Causality::Parameter | Causality::CalculatedParameter => "fixed",
            Causality::Input | Causality::Output | Causality::Local => match self.base {
                BaseType::Real => "continuous",
                BaseType::Integer => "discrete",
            },
        }
    }

    /// `initial` attribute, if any (inputs have none).
    pub fn initial(&self) -> Option<&'static str> {
        match self.causality {
            Causality::Parameter => Some("exact"),
            Causality::CalculatedParameter | Causality::Output | Causality::Local => {
                Some("calculated")
            }
            Causality::Input => None,
        }
    }

    /// Whether the description carries a start value.
    pub fn has_start(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input)
    }
}

/// The variables of one FMU plus where the code finds them.
#[derive(Clone, Debug)]
pub struct Table {
    /// FMU kind.
    pub kind: Kind,
    /// Number of coordinates n.
    pub n: usize,
    /// All variables, in description order (reals first, then integers).
    pub vars: Vec<Var>,
    /// Number of Real variables (value references 0..n_reals).
    pub n_reals: usize,
    /// Number of Integer variables.
    pub n_integers: usize,
    /// Position in `vars` of the Real with value reference r.
    pub real_index: Vec<usize>,
}

/// Value references of the ESC controller (Real).
pub mod esc {
    /// J, the measured objective (input).
    pub const J: usize = 0;
    /// `u[i]` (output), i = 0..n-1.
    pub fn u(i: usize) -> usize {
        1 + i
    }
    /// û (output).
    pub fn u_hat(n: usize) -> usize {
        1 + n
    }
    /// Learning rate k.
    pub fn k(n: usize) -> usize {
        2 + n
    }
    /// Dither frequency ω.
    pub fn omega(n: usize) -> usize {
        3 + n
    }
    /// `c[i]`.
    pub fn c(n: usize, i: usize) -> usize {
        4 + n + i
    }
    /// `a[i]`.
    pub fn a(n: usize, i: usize) -> usize {
        4 + 2 * n + i
    }
    /// û(start).
    pub fn u_hat_start(n: usize) -> usize {
        4 + 3 * n
    }
    /// dû/dt = k·J·d(t) (local, the derivative of the state û).
    pub fn der_u_hat(n: usize) -> usize {
        5 + 3 * n
    }
    /// Number of Real variables.
    pub fn count(n: usize) -> usize {
        6 + 3 * n
    }
}

/// Value references of the plant (Real); model parameters follow the fixed block.
pub mod plant {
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
}

/// Why a model's variable table cannot be built.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TableError {
    /// Two variables would share a name.
    #[error(
        "variable name `{name}` is used twice (a model parameter clashes with an FMU variable)"
    )]
    DuplicateName {
        /// The name.
        name: String,
    },
}

/// Units of one coordinate as the model file gives them: the coordinate's, its velocity's and
/// its acceleration's (time unit from `[plant] units`, default s).
#[derive(Clone, Debug, Default)]
struct CoordUnits {
    q: Option<String>,
    v: Option<String>,
    a: Option<String>,
}

fn coord_units(model: &Model, i: usize) -> CoordUnits {
    let t = &model.units.time;
    match model.units.coordinates.get(i).cloned().flatten() {
        Some(q) => CoordUnits {
            v: Some(format!("{q}/{t}")),
            a: Some(format!("{q}/{t}2")),
            q: Some(q),
        },
        None => CoordUnits::default(),
    }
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

/// Names an FMU of `kind` would declare beyond the model's parameters; a clash is an error.
fn check_unique(vars: &[Var]) -> Result<(), TableError> {
    let mut seen = std::collections::BTreeSet::new();
    for v in vars {
        if !seen.insert(v.name.as_str()) {
            return Err(TableError::DuplicateName {
                name: v.name.clone(),
            });
        }
    }
    Ok(())
}

impl Table {
    /// The variable table of the `kind` FMU of `model`.
    pub fn new(kind: Kind, model: &Model) -> Result<Table, TableError> {
        let n = model.n();
        let mut vars = Vec::new();
        let mut ints = Vec::new();
        match kind {
            Kind::Esc => {
                use Causality::*;
                let c = model.gains.c_values();
                let a = model.gains.a_values();
                let t_unit = &model.units.time;
                let j_dim = crate::units::expr_dim(&model.j, model);
                let j_unit = j_dim.map(|d| crate::units::unit_string(&d));
                let k_unit = j_dim.map(|d| crate::units::unit_string(&crate::units::inverse(&d)));
                vars.push(
                    Var::real("J", esc::J, Input, 0.0, "measured objective J")
                        .with_unit(j_unit.clone()),
                );
                for i in 0..n {
                    vars.push(
                        Var::real(
                            format!("u[{}]", i + 1),
                            esc::u(i),
                            Output,
                            0.0,
                            &format!(
                                "control force on {} (an acceleration): c*u_hat + a*omega*cos(omega*t)",
                                model.coordinates[i]
                            ),
                        )
                        .with_unit(coord_units(model, i).a),
                    );
                }
                // û is a pure number: c carries the force's unit (u = c·û + a·d).
                vars.push(
                    Var::real(
                        "u_hat",
                        esc::u_hat(n),
                        Output,
                        0.0,
                        "ESC estimate u_hat (a pure number: c carries the force's unit)",
                    )
                    .with_unit(Some("1".into())),
                );
                vars.push(
                    Var::real(
                        "k",
                        esc::k(n),
                        Parameter,
                        model.gains.k.value,
                        "learning rate (unit 1/[J]: du_hat/dt = k*J*omega*cos(omega*t))",
                    )
                    .with_unit(k_unit),
                );
                let mut omega = Var::real(
                    "omega",
                    esc::omega(n),
                    Parameter,
                    model.gains.omega.value,
                    "dither frequency; must be > 0 (min is the smallest positive normal double)",
                )
                .with_unit(Some(format!("rad/{t_unit}")));
                omega.min = Some(f64::MIN_POSITIVE);
                vars.push(omega);
                for (i, ci) in c.iter().enumerate() {
                    vars.push(
                        Var::real(
                            format!("c[{}]", i + 1),
                            esc::c(n, i),
                            Parameter,
                            *ci,
                            "gain of u_hat (the unit of the force u[i])",
                        )
                        .with_unit(coord_units(model, i).a),
                    );
                }
                for (i, ai) in a.iter().enumerate() {
                    // a*omega is an acceleration, so a is a velocity (rad is dimensionless).
                    vars.push(
                        Var::real(
                            format!("a[{}]", i + 1),
                            esc::a(n, i),
                            Parameter,
                            *ai,
                            "dither amplitude (a*omega is the dither's acceleration)",
                        )
                        .with_unit(coord_units(model, i).v),
                    );
                }
                vars.push(
                    Var::real(
                        "u_hat_start",
                        esc::u_hat_start(n),
                        Parameter,
                        model.initial.u_hat,
                        "initial u_hat",
                    )
                    .with_unit(Some("1".into())),
                );
                // Initial values: u[i] from c[i], a[i], ω, û(start); û from û(start).
                for i in 0..n {
                    vars[esc::u(i)].initial_deps = vec![
                        esc::omega(n),
                        esc::c(n, i),
                        esc::a(n, i),
                        esc::u_hat_start(n),
                    ];
                }
                vars[esc::u_hat(n)].initial_deps = vec![esc::u_hat_start(n)];
                // û is the state; dû/dt = k·J·d(t) its derivative (eq. 3). At a communication
                // point u_i = c_i·û + a_i·d(t) and û depend on û only, dû/dt on J only.
                let mut der = Var::real(
                    "der(u_hat)",
                    esc::der_u_hat(n),
                    Local,
                    0.0,
                    "dû/dt = k*J*omega*cos(omega*t), the learning law",
                )
                .with_unit(Some(format!("1/{t_unit}")));
                der.derivative = Some(esc::u_hat(n));
                der.deps = vec![esc::J];
                der.initial_deps = vec![esc::J, esc::k(n), esc::omega(n)];
                vars.push(der);
                for i in 0..n {
                    vars[esc::u(i)].deps = vec![esc::u_hat(n)];
                }
                vars[esc::u_hat(n)].deps = vec![esc::u_hat(n)];
            }
            Kind::Plant => {
                use Causality::*;
                let cu: Vec<CoordUnits> = (0..n).map(|i| coord_units(model, i)).collect();
                for (i, units) in cu.iter().enumerate() {
                    vars.push(
                        Var::real(
                            format!("u[{}]", i + 1),
                            plant::u(i),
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
                for (i, q) in model.coordinates.iter().enumerate() {
                    vars.push(
                        Var::real(q.clone(), plant::q(n, i), Output, 0.0, "coordinate")
                            .with_unit(cu[i].q.clone()),
                    );
                }
                for (i, units) in cu.iter().enumerate() {
                    vars.push(
                        Var::real(
                            model.velocity(i),
                            plant::q_dot(n, i),
                            Output,
                            0.0,
                            &format!("velocity of {}", model.coordinates[i]),
                        )
                        .with_unit(units.v.clone()),
                    );
                }
                let j_unit =
                    crate::units::expr_dim(&model.j, model).map(|d| crate::units::unit_string(&d));
                vars.push(
                    Var::real("J", plant::j(n), Output, 0.0, "objective J(q)").with_unit(j_unit),
                );
                for (i, q) in model.coordinates.iter().enumerate() {
                    vars.push(
                        Var::real(
                            format!("{q}_start"),
                            plant::q_start(n, i),
                            Parameter,
                            model.initial.q[i],
                            &format!("initial value of {q}"),
                        )
                        .with_unit(cu[i].q.clone()),
                    );
                }
                for (i, units) in cu.iter().enumerate() {
                    vars.push(
                        Var::real(
                            format!("{}_start", model.velocity(i)),
                            plant::q_dot_start(n, i),
                            Parameter,
                            model.initial.q_dot[i],
                            &format!("initial value of {}", model.velocity(i)),
                        )
                        .with_unit(units.v.clone()),
                    );
                }
                let first_param = vars.len();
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
                        plant::parameter(n, p),
                        if dependent {
                            CalculatedParameter
                        } else {
                            Parameter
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
                // Which independent parameters each parameter depends on, transitively.
                let mut reach: Vec<Vec<usize>> = Vec::new();
                for (p, par) in model.parameters.iter().enumerate() {
                    let mut r = Vec::new();
                    if model.is_dependent(p) {
                        for (q, other) in model.parameters.iter().enumerate().take(p) {
                            if par.expr.depends_on(&other.name) {
                                if model.is_dependent(q) {
                                    r.extend(reach[q].iter().copied());
                                } else {
                                    r.push(first_param + q);
                                }
                            }
                        }
                        r.sort_unstable();
                        r.dedup();
                    }
                    reach.push(r);
                }
                for (p, r) in reach.iter().enumerate() {
                    if model.is_dependent(p) {
                        vars[first_param + p].initial_deps = r.clone();
                    }
                }
                for i in 0..n {
                    vars[plant::q(n, i)].initial_deps = vec![plant::q_start(n, i)];
                    vars[plant::q_dot(n, i)].initial_deps = vec![plant::q_dot_start(n, i)];
                }
                let mut jdeps: Vec<usize> = (0..n).map(|i| plant::q_start(n, i)).collect();
                for (p, par) in model.parameters.iter().enumerate() {
                    if model.j.depends_on(&par.name) {
                        if model.is_dependent(p) {
                            jdeps.extend(reach[p].iter().copied());
                        } else {
                            jdeps.push(first_param + p);
                        }
                    }
                }
                jdeps.sort_unstable();
                jdeps.dedup();
                vars[plant::j(n)].initial_deps = jdeps;
                let np = model.parameters.len();
                let mut tol = |name: &str, vr: usize, start: f64, min: f64, d: &str, unit| {
                    let mut v = Var::real(name, vr, Parameter, start, d).with_unit(unit);
                    v.min = Some(min);
                    v.max = Some(1.0);
                    vars.push(v);
                };
                tol(
                    "rtol",
                    plant::rtol(n, np),
                    plant::DEFAULT_RTOL,
                    plant::MIN_RTOL,
                    "relative tolerance of the DP5 steps (method = 0)",
                    Some("1".into()),
                );
                tol(
                    "atol",
                    plant::atol(n, np),
                    plant::DEFAULT_ATOL,
                    0.0,
                    &atol_description(model, &cu),
                    atol_unit(&cu),
                );
                // The states are q and q̇: q̇_i is the derivative of q_i, der(q̇_i) = f_i + u_i
                // of q̇_i. Dependencies are structural (which names f_i and J mention).
                let params_of = |e: &vocesc_core::expr::Expr| {
                    let mut d = Vec::new();
                    for (p, par) in model.parameters.iter().enumerate() {
                        if e.depends_on(&par.name) {
                            if model.is_dependent(p) {
                                d.extend(reach[p].iter().copied());
                            } else {
                                d.push(first_param + p);
                            }
                        }
                    }
                    d
                };
                for (i, (f, units)) in model.f.iter().zip(&cu).enumerate() {
                    let mut deps = vec![plant::u(i)];
                    let mut init = vec![plant::u(i)];
                    for j in 0..n {
                        if f.depends_on(&model.coordinates[j]) {
                            deps.push(plant::q(n, j));
                            init.push(plant::q_start(n, j));
                        }
                        if f.depends_on(&model.velocity(j)) {
                            deps.push(plant::q_dot(n, j));
                            init.push(plant::q_dot_start(n, j));
                        }
                    }
                    init.extend(params_of(f));
                    deps.sort_unstable();
                    init.sort_unstable();
                    init.dedup();
                    let mut der = Var::real(
                        format!("der({})", model.velocity(i)),
                        plant::der_q_dot(n, np, i),
                        Local,
                        0.0,
                        &format!(
                            "acceleration of {}: f[{}](q, q_dot) + u[{}]",
                            model.coordinates[i],
                            i + 1,
                            i + 1
                        ),
                    )
                    .with_unit(units.a.clone());
                    der.derivative = Some(plant::q_dot(n, i));
                    der.deps = deps;
                    der.initial_deps = init;
                    vars.push(der);
                }
                for i in 0..n {
                    vars[plant::q(n, i)].deps = vec![plant::q(n, i)];
                    vars[plant::q_dot(n, i)].deps = vec![plant::q_dot(n, i)];
                    vars[plant::q_dot(n, i)].derivative = Some(plant::q(n, i));
                }
                vars[plant::j(n)].deps = (0..n)
                    .filter(|&j| model.j.depends_on(&model.coordinates[j]))
                    .map(|j| plant::q(n, j))
                    .collect();
                let int =
                    |name: &str, vr: usize, start: i32, (min, max): (i32, i32), d: &str| Var {
                        name: name.into(),
                        base: BaseType::Integer,
                        vr: vr as u32,
                        causality: Parameter,
                        start: start as f64,
                        description: d.into(),
                        initial_deps: Vec::new(),
                        min: Some(min as f64),
                        max: Some(max as f64),
                        unit: None,
                        derivative: None,
                        deps: Vec::new(),
                    };
                ints.push(int(
                    "substeps",
                    plant::SUBSTEPS,
                    plant::DEFAULT_SUBSTEPS,
                    (1, plant::MAX_SUBSTEPS),
                    "RK4 substeps per communication step (method = 1)",
                ));
                ints.push(int(
                    "method",
                    plant::METHOD,
                    plant::METHOD_DP5,
                    (plant::METHOD_DP5, plant::METHOD_RK4),
                    "0: adaptive DP5 to rtol/atol, fmi2Discard when a step cannot be taken to \
                     tolerance; 1: fixed RK4 substeps, no error control",
                ));
                ints.push(int(
                    "max_steps",
                    plant::MAX_STEPS,
                    plant::DEFAULT_MAX_STEPS,
                    (1, plant::MAX_SUBSTEPS),
                    "most DP5 step attempts in one communication step (method = 0)",
                ));
            }
        }
        let n_reals = vars.len();
        let n_integers = ints.len();
        vars.extend(ints);
        check_unique(&vars)?;
        let mut real_index = vec![usize::MAX; n_reals];
        for (pos, v) in vars.iter().enumerate() {
            if v.base == BaseType::Real {
                real_index[v.vr as usize] = pos;
            }
        }
        debug_assert!(real_index.iter().all(|&p| p != usize::MAX));
        Ok(Table {
            kind,
            n,
            vars,
            n_reals,
            n_integers,
            real_index,
        })
    }

    /// The Real variable with value reference `vr`.
    pub fn real(&self, vr: u32) -> Option<&Var> {
        self.real_index.get(vr as usize).map(|&p| &self.vars[p])
    }

    /// The Integer variable with value reference `vr`.
    pub fn integer(&self, vr: u32) -> Option<&Var> {
        if (vr as usize) < self.n_integers {
            Some(&self.vars[self.n_reals + vr as usize])
        } else {
            None
        }
    }

    /// Start values of the Reals (0 for calculated variables).
    pub fn real_starts(&self) -> Vec<f64> {
        (0..self.n_reals)
            .map(|r| {
                let v = &self.vars[self.real_index[r]];
                if v.has_start() {
                    v.start
                } else {
                    0.0
                }
            })
            .collect()
    }

    /// Start values of the Integers.
    pub fn integer_starts(&self) -> Vec<i32> {
        self.vars[self.n_reals..]
            .iter()
            .map(|v| v.start as i32)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODEL: &str = include_str!("../../tests/fixtures/fmu_variables.toml");

    fn model() -> Model {
        Model::parse(MODEL, "t.toml", "t").unwrap()
    }

    #[test]
    fn esc_value_references_are_dense_and_in_order() {
        let t = Table::new(Kind::Esc, &model()).unwrap();
        assert_eq!(t.n_reals, esc::count(2));
        let names: Vec<&str> = t.vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "J",
                "u[1]",
                "u[2]",
                "u_hat",
                "k",
                "omega",
                "c[1]",
                "c[2]",
                "a[1]",
                "a[2]",
                "u_hat_start",
                "der(u_hat)"
            ]
        );
        assert!(t.vars.iter().enumerate().all(|(i, v)| v.vr as usize == i));
        assert_eq!(t.vars[esc::u_hat_start(2)].start, 0.5);
        assert_eq!(t.vars[esc::c(2, 1)].start, 2.0);
    }

    #[test]
    fn dependent_parameters_are_calculated_with_transitive_dependencies() {
        let m = model();
        let t = Table::new(Kind::Plant, &m).unwrap();
        let pos = |name: &str| t.vars.iter().position(|v| v.name == name).unwrap();
        assert_eq!(t.vars[pos("w")].causality, Causality::CalculatedParameter);
        assert_eq!(t.vars[pos("w2")].causality, Causality::CalculatedParameter);
        assert_eq!(t.vars[pos("k")].causality, Causality::Parameter);
        // w2 depends on w, which depends on m and k: the knowns are m and k.
        assert_eq!(t.vars[pos("w2")].initial_deps, vec![pos("m"), pos("k")]);
        assert_eq!(
            t.vars[pos("J")].initial_deps,
            vec![pos("x_start"), pos("y_start"), pos("x_desired")]
        );
        assert_eq!(t.integer(0).unwrap().name, "substeps");
    }

    #[test]
    fn units_and_descriptions_come_from_the_model_file() {
        let text = format!(
            "{MODEL}\n[parameter_info]\nm = {{ unit = \"kg\", description = \"moving mass\" }}\n"
        );
        let m = Model::parse(&text, "t.toml", "t").unwrap();
        let t = Table::new(Kind::Plant, &m).unwrap();
        let var = |name: &str| t.vars.iter().find(|v| v.name == name).unwrap();
        assert_eq!(var("m").description, "moving mass");
        assert_eq!(var("m").unit.as_deref(), Some("kg"));
        // k has no entry: a generated description, no unit.
        assert_eq!(var("k").unit, None);
        assert!(var("k").description.contains("model parameter k"));
        let e = Table::new(Kind::Esc, &m).unwrap();
        let evar = |name: &str| e.vars.iter().find(|v| v.name == name).unwrap();
        assert_eq!(evar("omega").unit.as_deref(), Some("rad/s"));
        assert_eq!(evar("omega").min, Some(f64::MIN_POSITIVE));
        let bad = format!("{MODEL}\n[parameter_info]\nmass = {{ unit = \"kg\" }}\n");
        let err = Model::parse(&bad, "t.toml", "t").unwrap_err().to_string();
        assert!(
            err.contains("t.toml:") && err.contains("`mass`, which is not a parameter"),
            "{err}"
        );
    }

    #[test]
    fn every_esc_and_solver_variable_has_its_derived_unit() {
        let units = |u: &str| {
            let text = MODEL.replace(
                "J = \"(x - x_desired)^2 + y^2\"",
                &format!("J = \"(x - x_desired)^2 + y^2\"\nunits = {u}"),
            );
            let m = Model::parse(&text, "t.toml", "t").unwrap();
            let get = |kind| {
                let t = Table::new(kind, &m).unwrap();
                move |name: &str| {
                    let v = t.vars.iter().find(|v| v.name == name).unwrap();
                    (v.unit.clone(), v.description.clone())
                }
            };
            (get(Kind::Esc), get(Kind::Plant))
        };
        let (e, p) = units("{ x = \"m\", y = \"m\" }");
        let u = |f: &dyn Fn(&str) -> (Option<String>, String), n: &str| f(n).0;
        // J = (x - x_desired)^2 + y^2 in m2; û a pure number, so c = [u] and k = 1/[J].
        assert_eq!(u(&e, "J").as_deref(), Some("m2"));
        assert_eq!(u(&p, "J").as_deref(), Some("m2"));
        assert_eq!(u(&e, "u_hat").as_deref(), Some("1"));
        assert_eq!(u(&e, "u_hat_start").as_deref(), Some("1"));
        assert_eq!(u(&e, "k").as_deref(), Some("1/m2"));
        assert_eq!(u(&e, "c[2]").as_deref(), Some("m/s2"));
        assert_eq!(u(&e, "a[1]").as_deref(), Some("m/s"));
        assert_eq!(u(&e, "omega").as_deref(), Some("rad/s"));
        assert_eq!(u(&e, "der(u_hat)").as_deref(), Some("1/s"));
        assert_eq!(u(&p, "rtol").as_deref(), Some("1"));
        // atol bounds x (m) and x_dot (m/s) alike: no single unit; the description says which.
        let (atol_unit, atol_text) = p("atol");
        assert_eq!(atol_unit, None);
        assert!(atol_text.contains("x in m, x_dot in m/s"), "{atol_text}");
        // J = m2 + rad2 is inconsistent: no unit rather than a wrong one (and so none for k).
        let (e, p) = units("{ x = \"m\", y = \"rad\" }");
        assert_eq!(u(&e, "J"), None);
        assert_eq!(u(&p, "J"), None);
        assert_eq!(u(&e, "k"), None);
        assert_eq!(u(&e, "c[2]").as_deref(), Some("rad/s2"));
    }

    #[test]
    fn a_parameter_named_like_an_fmu_variable_is_rejected() {
        let text = MODEL
            .replace("x_desired = 0.5", "x_start = 0.5")
            .replace("x_desired", "x_start");
        let m = Model::parse(&text, "t.toml", "t").unwrap();
        let e = Table::new(Kind::Plant, &m).unwrap_err();
        assert_eq!(
            e,
            TableError::DuplicateName {
                name: "x_start".into()
            }
        );
        assert!(e.to_string().contains("`x_start` is used twice"), "{e}");
    }
}
