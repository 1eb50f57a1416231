//! modelDescription.xml, written from the variable [`Table`] with `quick-xml`, and the GUID that
//! ties an FMU's description to its resources.

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;
use uuid::Uuid;

use crate::error::Error;
use crate::log::LOG_CATEGORIES;
use crate::variables::{BaseType, Causality, Kind, Table};

/// The GUID of the `kind` FMU built from the model text: a name-based (v5, SHA-1) UUID of the
/// crate version, the kind and the model file, so a changed model or library shows as a
/// mismatch. Written in braces, `{xxxxxxxx-xxxx-5xxx-yxxx-xxxxxxxxxxxx}`.
pub fn guid(kind: Kind, model_text: &str) -> String {
    let namespace = Uuid::new_v5(&Uuid::NAMESPACE_OID, b"vocesc-fmu");
    let mut name = Vec::with_capacity(model_text.len() + 32);
    for part in [env!("CARGO_PKG_VERSION"), kind.suffix(), model_text] {
        name.extend_from_slice(part.as_bytes());
        name.push(0xff);
    }
    format!("{{{}}}", Uuid::new_v5(&namespace, &name).hyphenated())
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

/// An indenting XML writer into memory; its errors are I/O errors of a `Vec`, i.e. none in
/// practice, reported as [`Error::Xml`] naming the document.
pub(crate) struct Xml {
    w: Writer<Vec<u8>>,
    what: &'static str,
}

impl Xml {
    pub(crate) fn new(what: &'static str) -> Result<Xml, Error> {
        let mut x = Xml {
            w: Writer::new_with_indent(Vec::new(), b' ', 2),
            what,
        };
        x.event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
        Ok(x)
    }

    fn event(&mut self, e: Event<'_>) -> Result<(), Error> {
        let what = self.what;
        self.w
            .write_event(e)
            .map_err(|source| Error::Xml { what, source })
    }

    /// `<name attrs...>`.
    pub(crate) fn open(&mut self, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
        self.event(Event::Start(
            BytesStart::new(name).with_attributes(attrs.iter().copied()),
        ))
    }

    /// `<name attrs.../>`.
    pub(crate) fn empty(&mut self, name: &str, attrs: &[(&str, &str)]) -> Result<(), Error> {
        self.event(Event::Empty(
            BytesStart::new(name).with_attributes(attrs.iter().copied()),
        ))
    }

    /// `</name>`.
    pub(crate) fn close(&mut self, name: &str) -> Result<(), Error> {
        self.event(Event::End(BytesEnd::new(name)))
    }

    /// `<!--text-->`.
    pub(crate) fn comment(&mut self, text: &str) -> Result<(), Error> {
        self.event(Event::Comment(BytesText::new(text)))
    }

    /// The document, with a final newline.
    pub(crate) fn finish(self) -> String {
        let mut s = String::from_utf8(self.w.into_inner()).unwrap_or_default();
        s.push('\n');
        s
    }
}

/// The modelDescription.xml text.
pub fn model_description(table: &Table, h: &Header) -> Result<String, Error> {
    let mut x = Xml::new("modelDescription.xml")?;
    let tool = format!("vocesc-fmu {}", env!("CARGO_PKG_VERSION"));
    x.open(
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0"),
            ("modelName", h.model_identifier),
            ("guid", h.guid),
            ("description", h.description),
            ("generationTool", &tool),
            ("variableNamingConvention", "structured"),
            ("numberOfEventIndicators", "0"),
        ],
    )?;
    x.empty(
        "CoSimulation",
        &[
            ("modelIdentifier", h.model_identifier),
            ("needsExecutionTool", "false"),
            ("canHandleVariableCommunicationStepSize", "true"),
            ("canInterpolateInputs", "true"),
            ("maxOutputDerivativeOrder", "1"),
            ("canRunAsynchronuously", "false"),
            ("canBeInstantiatedOnlyOncePerProcess", "false"),
            ("canNotUseMemoryManagementFunctions", "true"),
            ("canGetAndSetFMUstate", "true"),
            ("canSerializeFMUstate", "true"),
            ("providesDirectionalDerivative", "false"),
        ],
    )?;
    x.open("LogCategories", &[])?;
    for (name, d) in LOG_CATEGORIES {
        x.empty("Category", &[("name", name), ("description", d)])?;
    }
    x.close("LogCategories")?;
    x.empty(
        "DefaultExperiment",
        &[
            ("startTime", "0.0"),
            ("stopTime", &num(h.stop_time)),
            ("stepSize", &num(h.step_size)),
        ],
    )?;
    x.open("ModelVariables", &[])?;
    for (pos, v) in table.vars.iter().enumerate() {
        x.comment(&format!(" {} ", pos + 1))?;
        let vr = v.vr.to_string();
        let mut attrs = vec![
            ("name", v.name.as_str()),
            ("valueReference", vr.as_str()),
            ("description", v.description.as_str()),
            ("causality", v.causality.as_str()),
            ("variability", v.variability()),
        ];
        if let Some(i) = v.initial() {
            attrs.push(("initial", i));
        }
        x.open("ScalarVariable", &attrs)?;
        let ty = match v.base {
            BaseType::Real => "Real",
            BaseType::Integer => "Integer",
        };
        let min = v.min.map(|m| (m as i64).to_string());
        let max = v.max.map(|m| (m as i64).to_string());
        let start = v.has_start().then(|| match v.base {
            BaseType::Real => num(v.start),
            BaseType::Integer => (v.start as i64).to_string(),
        });
        let mut attrs = Vec::new();
        if let Some(m) = &min {
            attrs.push(("min", m.as_str()));
        }
        if let Some(m) = &max {
            attrs.push(("max", m.as_str()));
        }
        if let Some(s) = &start {
            attrs.push(("start", s.as_str()));
        }
        x.empty(ty, &attrs)?;
        x.close("ScalarVariable")?;
    }
    x.close("ModelVariables")?;
    x.open("ModelStructure", &[])?;
    x.open("Outputs", &[])?;
    for (pos, v) in table.vars.iter().enumerate() {
        if v.causality == Causality::Output {
            // No output depends directly on an input: both FMUs integrate their inputs.
            let index = (pos + 1).to_string();
            x.empty("Unknown", &[("index", &index), ("dependencies", "")])?;
        }
    }
    x.close("Outputs")?;
    x.open("InitialUnknowns", &[])?;
    for (pos, v) in table.vars.iter().enumerate() {
        if matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter
        ) {
            let deps: Vec<String> = v.initial_deps.iter().map(|d| (d + 1).to_string()).collect();
            let index = (pos + 1).to_string();
            x.empty(
                "Unknown",
                &[("index", &index), ("dependencies", &deps.join(" "))],
            )?;
        }
    }
    x.close("InitialUnknowns")?;
    x.close("ModelStructure")?;
    x.close("fmiModelDescription")?;
    Ok(x.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guid_depends_on_kind_and_text() {
        let a = guid(Kind::Esc, "x");
        assert_eq!(a.len(), 38);
        assert_eq!(&a[15..16], "5", "a version-5 UUID: {a}");
        assert_ne!(a, guid(Kind::Plant, "x"));
        assert_ne!(a, guid(Kind::Esc, "y"));
        assert_eq!(a, guid(Kind::Esc, "x"));
    }

    #[test]
    fn escapes_markup() {
        let mut x = Xml::new("test").unwrap();
        x.empty("a", &[("d", r#"a<b & "c""#)]).unwrap();
        assert!(
            x.finish().contains(r#"d="a&lt;b &amp; &quot;c&quot;""#),
            "attribute text is escaped"
        );
    }
}
