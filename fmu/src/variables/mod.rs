//! The one description of each FMU's variables. The modelDescription.xml is written from it
//! ([`crate::description`]) and the instance reads and writes values through it
//! ([`crate::instance`]), so the two cannot drift apart. [`Table::new`] takes each kind's
//! variables from [`esc`] or [`plant`], where their value references are numbered.

use vocesc_core::Model;

pub mod esc;
pub mod plant;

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
        let (reals, integers) = match kind {
            Kind::Esc => (esc::variables(model), Vec::new()),
            Kind::Plant => (plant::reals(model), plant::integers()),
        };
        Table::from_vars(kind, model.n(), reals, integers)
    }

    /// The table of the Reals `vars` and the Integers `ints` (in this order in [`Table::vars`]),
    /// with the index by value reference; a name used twice is an error.
    fn from_vars(
        kind: Kind,
        n: usize,
        mut vars: Vec<Var>,
        ints: Vec<Var>,
    ) -> Result<Table, TableError> {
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

    const MODEL: &str = include_str!("../../../tests/fixtures/fmu_variables.toml");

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
