//! The FMI 3.0 modelDescription.xml, written from the same variable [`Table`] as the FMI 2.0
//! one (units, limits, dependencies), in FMI 3.0's vocabulary: `instantiationToken`,
//! `<Float64>`/`<Int32>` variables with value references unique across types
//! ([`ValueRefs`]), the independent variable `time`, and `<Output>`,
//! `<ContinuousStateDerivative>`, `<InitialUnknown>` elements whose dependencies are value
//! references (FMI 2.0: indices).

use crate::description::{
    categories_and_experiment, unit_definitions, unit_names, Header, Xml, AUTHOR, COPYRIGHT,
};
use crate::error::Error;
use crate::variables::{BaseType, Causality, Table};

/// FMI 3.0 value references of a table. FMI 2.0 numbers Reals and Integers separately; FMI 3.0
/// wants one number per variable, so the Reals keep theirs (0..n_reals), the Integers follow
/// (n_reals + their FMI 2.0 number), and the independent variable `time` comes last.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ValueRefs {
    /// Number of Float64 variables (the FMI 2.0 Reals).
    pub n_floats: u32,
    /// Number of Int32 variables (the FMI 2.0 Integers).
    pub n_ints: u32,
}

/// What an FMI 3.0 value reference names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Vr3 {
    /// A Float64: the FMI 2.0 Real with this value reference.
    Float(u32),
    /// An Int32: the FMI 2.0 Integer with this value reference.
    Int(u32),
    /// The independent variable `time`.
    Time,
    /// Nothing.
    Unknown,
}

impl ValueRefs {
    /// The value references of `table`.
    pub fn of(table: &Table) -> ValueRefs {
        ValueRefs {
            n_floats: table.n_reals as u32,
            n_ints: table.n_integers as u32,
        }
    }

    /// The value reference of `time`.
    pub fn time(self) -> u32 {
        self.n_floats + self.n_ints
    }

    /// The FMI 3.0 value reference of the variable at `pos` in `table`.
    pub fn of_position(self, table: &Table, pos: usize) -> u32 {
        let v = &table.vars[pos];
        match v.base {
            BaseType::Real => v.vr,
            BaseType::Integer => self.n_floats + v.vr,
        }
    }

    /// What `vr` names.
    pub fn resolve(self, vr: u32) -> Vr3 {
        if vr < self.n_floats {
            Vr3::Float(vr)
        } else if vr - self.n_floats < self.n_ints {
            Vr3::Int(vr - self.n_floats)
        } else if vr == self.time() {
            Vr3::Time
        } else {
            Vr3::Unknown
        }
    }
}

/// A number as the shortest text that reads back to the same f64.
fn num(v: f64) -> String {
    format!("{v:?}")
}

/// The FMI 3.0 modelDescription.xml text; `time_unit` is the model file's unit of time (the
/// independent variable's unit).
pub fn model_description(table: &Table, h: &Header, time_unit: &str) -> Result<String, Error> {
    let refs = ValueRefs::of(table);
    let vr3 = |pos: usize| refs.of_position(table, pos).to_string();
    let mut x = Xml::new("modelDescription.xml")?;
    let tool = format!("vocesc-fmu {}", env!("CARGO_PKG_VERSION"));
    x.open(
        "fmiModelDescription",
        &[
            ("fmiVersion", "3.0"),
            ("modelName", h.model_identifier),
            ("instantiationToken", h.guid),
            ("description", h.description),
            ("author", AUTHOR),
            ("version", env!("CARGO_PKG_VERSION")),
            ("copyright", COPYRIGHT),
            ("license", env!("CARGO_PKG_LICENSE")),
            ("generationTool", &tool),
            ("generationDateAndTime", h.generated),
            ("variableNamingConvention", "structured"),
        ],
    )?;
    // Every flag written out, also the false ones, so a reader sees what was decided.
    x.empty(
        "CoSimulation",
        &[
            ("modelIdentifier", h.model_identifier),
            ("needsExecutionTool", "false"),
            ("canBeInstantiatedOnlyOncePerProcess", "false"),
            ("canGetAndSetFMUState", "true"),
            ("canSerializeFMUState", "true"),
            ("providesDirectionalDerivatives", "true"),
            ("providesAdjointDerivatives", "false"),
            ("providesPerElementDependencies", "false"),
            ("canHandleVariableCommunicationStepSize", "true"),
            ("maxOutputDerivativeOrder", "1"),
            ("providesIntermediateUpdate", "false"),
            ("mightReturnEarlyFromDoStep", "false"),
            ("canReturnEarlyAfterIntermediateUpdate", "false"),
            ("hasEventMode", "false"),
            ("providesEvaluateDiscreteStates", "false"),
        ],
    )?;
    let mut units = unit_names(table);
    if !units.iter().any(|u| u == time_unit) {
        units.push(time_unit.to_string());
        units.sort();
    }
    unit_definitions(&mut x, &units)?;
    categories_and_experiment(&mut x, h)?;
    x.open("ModelVariables", &[])?;
    let time_vr = refs.time().to_string();
    x.empty(
        "Float64",
        &[
            ("name", "time"),
            ("valueReference", &time_vr),
            ("description", "simulation time (the independent variable)"),
            ("causality", "independent"),
            ("variability", "continuous"),
            ("unit", time_unit),
        ],
    )?;
    for (pos, v) in table.vars.iter().enumerate() {
        let vr = vr3(pos);
        let mut attrs = vec![
            ("name", v.name.clone()),
            ("valueReference", vr),
            ("description", v.description.clone()),
            ("causality", v.causality.as_str().to_string()),
            ("variability", v.variability().to_string()),
        ];
        if let Some(i) = v.initial() {
            attrs.push(("initial", i.to_string()));
        }
        let text = |b: f64| match v.base {
            BaseType::Real => num(b),
            BaseType::Integer => (b as i64).to_string(),
        };
        if let Some(u) = &v.unit {
            attrs.push(("unit", u.clone()));
        }
        if let Some(m) = v.min {
            attrs.push(("min", text(m)));
        }
        if let Some(m) = v.max {
            attrs.push(("max", text(m)));
        }
        if v.has_start() {
            attrs.push(("start", text(v.start)));
        }
        if let Some(d) = v.derivative {
            attrs.push(("derivative", vr3(d)));
        }
        let attrs: Vec<(&str, &str)> = attrs.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let ty = match v.base {
            BaseType::Real => "Float64",
            BaseType::Integer => "Int32",
        };
        x.empty(ty, &attrs)?;
    }
    x.close("ModelVariables")?;
    x.open("ModelStructure", &[])?;
    let unknown = |x: &mut Xml, tag: &str, pos: usize, deps: &[usize]| {
        let deps: Vec<String> = deps.iter().map(|&d| vr3(d)).collect();
        x.empty(
            tag,
            &[
                ("valueReference", &vr3(pos)),
                ("dependencies", &deps.join(" ")),
            ],
        )
    };
    for (pos, v) in table.vars.iter().enumerate() {
        if v.causality == Causality::Output {
            unknown(&mut x, "Output", pos, &v.deps)?;
        }
    }
    for (pos, v) in table.vars.iter().enumerate() {
        if v.derivative.is_some() {
            unknown(&mut x, "ContinuousStateDerivative", pos, &v.deps)?;
        }
    }
    for (pos, v) in table.vars.iter().enumerate() {
        if matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter | Causality::Local
        ) {
            unknown(&mut x, "InitialUnknown", pos, &v.initial_deps)?;
        }
    }
    x.close("ModelStructure")?;
    x.close("fmiModelDescription")?;
    Ok(x.finish())
}

/// The FMI 2.0 FMU's documentation/index.html `doc` made the FMI 3.0 FMU's: the header names
/// FMI 3.0, and a section before the model file says what differs (value references and
/// types, held inputs, the independent variable, fmi3Discard).
pub fn documentation(doc: &str, table: &Table) -> String {
    let refs = ValueRefs::of(table);
    let mut s = String::from(
        "<h2>FMI 3.0</h2>\n<p>The same controller and plant code as the FMI 2.0 FMU, behind the \
         FMI 3.0 co-simulation API. Reals are Float64 and keep their value references, \
         Integers are Int32 with value reference (number of Reals) + (FMI 2.0 value \
         reference); the independent variable <code>time</code> is Float64 with value \
         reference ",
    );
    s.push_str(&refs.time().to_string());
    s.push_str(
        ". FMI 3.0 has no fmi2SetRealInputDerivatives, so inputs are held over a \
         communication step. A plant step that cannot be taken to tolerance returns fmi3Discard \
         with lastSuccessfulTime at the step's start (terminateSimulation true when the \
         solution diverged); the FMU stays in Step Mode and a shorter step may follow. There \
         is no event mode, no clocks and no configuration mode.</p>\n<table border=\"1\"><tr>\
         <th>name</th><th>FMI 3.0 value reference</th><th>type</th></tr>\n",
    );
    for (pos, v) in table.vars.iter().enumerate() {
        let ty = match v.base {
            BaseType::Real => "Float64",
            BaseType::Integer => "Int32",
        };
        s.push_str(&format!(
            "<tr><td>{}</td><td>{}</td><td>{ty}</td></tr>\n",
            v.name.replace('&', "&amp;").replace('<', "&lt;"),
            refs.of_position(table, pos)
        ));
    }
    s.push_str("</table>\n<h2>Model file</h2>");
    doc.replacen(
        "FMI 2.0 co-simulation FMU generated",
        "FMI 3.0 co-simulation FMU generated",
        1,
    )
    .replacen("<h2>Model file</h2>", &s, 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_are_unique_across_types() {
        let r = ValueRefs {
            n_floats: 3,
            n_ints: 2,
        };
        assert_eq!(r.resolve(0), Vr3::Float(0));
        assert_eq!(r.resolve(2), Vr3::Float(2));
        assert_eq!(r.resolve(3), Vr3::Int(0));
        assert_eq!(r.resolve(4), Vr3::Int(1));
        assert_eq!(r.resolve(5), Vr3::Time);
        assert_eq!(r.time(), 5);
        assert_eq!(r.resolve(6), Vr3::Unknown);
        assert_eq!(r.resolve(u32::MAX), Vr3::Unknown);
    }
}
