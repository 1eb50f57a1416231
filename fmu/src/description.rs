//! modelDescription.xml, written from the variable [`Table`], and the GUID that ties an FMU's
//! description to its resources.

use std::fmt::Write as _;

use crate::variables::{BaseType, Causality, Kind, Table};

/// Log categories the FMU understands (fmi2SetDebugLogging).
pub const LOG_CATEGORIES: [(&str, &str); 3] = [
    (
        "logStatusError",
        "errors: misuse of the API and failed computations",
    ),
    ("logStatusWarning", "warnings"),
    ("logCalls", "every call of the FMI API"),
];

/// The GUID of the `kind` FMU built from the model text: a 128-bit FNV-1a hash of the crate
/// version, the kind and the model file, so a changed model or library shows as a mismatch.
pub fn guid(kind: Kind, model_text: &str) -> String {
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    for part in [env!("CARGO_PKG_VERSION"), kind.suffix(), model_text] {
        for b in part.bytes().chain([0xff]) {
            h ^= b as u128;
            h = h.wrapping_mul(PRIME);
        }
    }
    let x = format!("{h:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &x[0..8],
        &x[8..12],
        &x[12..16],
        &x[16..20],
        &x[20..32]
    )
}

/// Escape text for an XML attribute value.
pub fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\n' => out.push_str("&#10;"),
            c if (c as u32) < 0x20 => {}
            c => out.push(c),
        }
    }
    out
}

/// A number as the shortest text that reads back to the same f64.
fn num(v: f64) -> String {
    format!("{v:?}")
}

/// Everything the description needs besides the table.
pub struct Header<'a> {
    /// The model identifier (`<stem>_esc`), also the binary's name.
    pub model_identifier: &'a str,
    /// The GUID.
    pub guid: &'a str,
    /// Description text.
    pub description: &'a str,
    /// Default experiment stop time.
    pub stop_time: f64,
    /// Default experiment step size.
    pub step_size: f64,
}

/// The modelDescription.xml text.
pub fn model_description(table: &Table, h: &Header) -> String {
    let mut x = String::new();
    let _ = writeln!(x, r#"<?xml version="1.0" encoding="UTF-8"?>"#);
    let _ = writeln!(
        x,
        r#"<fmiModelDescription fmiVersion="2.0" modelName="{id}" guid="{guid}" description="{d}" generationTool="vocesc-fmu {v}" variableNamingConvention="structured" numberOfEventIndicators="0">"#,
        id = xml_escape(h.model_identifier),
        guid = h.guid,
        d = xml_escape(h.description),
        v = env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(
        x,
        r#"  <CoSimulation modelIdentifier="{}" needsExecutionTool="false" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true" maxOutputDerivativeOrder="1" canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false" canNotUseMemoryManagementFunctions="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true" providesDirectionalDerivative="false"/>"#,
        xml_escape(h.model_identifier)
    );
    let _ = writeln!(x, "  <LogCategories>");
    for (name, d) in LOG_CATEGORIES {
        let _ = writeln!(
            x,
            r#"    <Category name="{name}" description="{}"/>"#,
            xml_escape(d)
        );
    }
    let _ = writeln!(x, "  </LogCategories>");
    let _ = writeln!(
        x,
        r#"  <DefaultExperiment startTime="0.0" stopTime="{}" stepSize="{}"/>"#,
        num(h.stop_time),
        num(h.step_size)
    );
    let _ = writeln!(x, "  <ModelVariables>");
    for (pos, v) in table.vars.iter().enumerate() {
        let _ = write!(
            x,
            r#"    <!-- {} --><ScalarVariable name="{}" valueReference="{}" description="{}" causality="{}" variability="{}""#,
            pos + 1,
            xml_escape(&v.name),
            v.vr,
            xml_escape(&v.description),
            v.causality.as_str(),
            v.variability()
        );
        if let Some(i) = v.initial() {
            let _ = write!(x, r#" initial="{i}""#);
        }
        let ty = match v.base {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
        };
        let _ = write!(x, "><{ty}");
        if let Some(m) = v.min {
            let _ = write!(x, r#" min="{}""#, m as i64);
        }
        if v.has_start() {
            match v.base {
                BaseType::Real => {
                    let _ = write!(x, r#" start="{}""#, num(v.start));
                }
                BaseType::Integer => {
                    let _ = write!(x, r#" start="{}""#, v.start as i64);
                }
            }
        }
        let _ = writeln!(x, "/></ScalarVariable>");
    }
    let _ = writeln!(x, "  </ModelVariables>");
    let _ = writeln!(x, "  <ModelStructure>");
    let _ = writeln!(x, "    <Outputs>");
    for (pos, v) in table.vars.iter().enumerate() {
        if v.causality == Causality::Output {
            // No output depends directly on an input: both FMUs integrate their inputs.
            let _ = writeln!(x, r#"      <Unknown index="{}" dependencies=""/>"#, pos + 1);
        }
    }
    let _ = writeln!(x, "    </Outputs>");
    let _ = writeln!(x, "    <InitialUnknowns>");
    for (pos, v) in table.vars.iter().enumerate() {
        if matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter
        ) {
            let deps: Vec<String> = v.initial_deps.iter().map(|d| (d + 1).to_string()).collect();
            let _ = writeln!(
                x,
                r#"      <Unknown index="{}" dependencies="{}"/>"#,
                pos + 1,
                deps.join(" ")
            );
        }
    }
    let _ = writeln!(x, "    </InitialUnknowns>");
    let _ = writeln!(x, "  </ModelStructure>");
    let _ = writeln!(x, "</fmiModelDescription>");
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_depends_on_kind_and_text() {
        let a = guid(Kind::Esc, "x");
        assert_eq!(a.len(), 38);
        assert_ne!(a, guid(Kind::Plant, "x"));
        assert_ne!(a, guid(Kind::Esc, "y"));
        assert_eq!(a, guid(Kind::Esc, "x"));
    }

    #[test]
    fn escapes_markup() {
        assert_eq!(xml_escape(r#"a<b & "c""#), "a&lt;b &amp; &quot;c&quot;");
    }
}
