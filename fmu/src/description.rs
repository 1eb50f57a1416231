//! modelDescription.xml, written from the variable [`Table`] with `quick-xml`, and the GUID that
//! ties an FMU's description to its resources.

use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::Writer;
use uuid::Uuid;

use crate::error::Error;
use crate::log::LOG_CATEGORIES;
use crate::units::base_unit;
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
    /// generationDateAndTime, an xs:dateTime in UTC ([`date_time`]).
    pub generated: &'a str,
}

/// The FMUs' author attribute.
pub const AUTHOR: &str = "the vocesc authors";
/// The FMUs' copyright attribute.
pub const COPYRIGHT: &str = "Copyright the vocesc authors";

/// `secs` since the Unix epoch as an xs:dateTime in UTC (`2026-12-16T21:40:00Z`).
pub fn date_time(secs: u64) -> String {
    // Days to a civil date (proleptic Gregorian), the algorithm of H. Hinnant's
    // "chrono-Compatible Low-Level Date Algorithms".
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// The generation time: `SOURCE_DATE_EPOCH` if set (reproducible builds), else now.
pub fn generation_time() -> String {
    let secs = std::env::var("SOURCE_DATE_EPOCH")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs())
        });
    date_time(secs)
}

/// The distinct units of the table's variables, sorted.
pub fn unit_names(table: &Table) -> Vec<String> {
    let set: std::collections::BTreeSet<&String> =
        table.vars.iter().filter_map(|v| v.unit.as_ref()).collect();
    set.into_iter().cloned().collect()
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

/// `<UnitDefinitions>` with one `<Unit>` per name (and its `<BaseUnit>` exponents when the
/// unit is one [`base_unit`] knows); the element is the same in FMI 2.0 and 3.0.
pub(crate) fn unit_definitions(x: &mut Xml, units: &[String]) -> Result<(), Error> {
    x.open("UnitDefinitions", &[])?;
    for u in units {
        match base_unit(u) {
            Some(exps) => {
                x.open("Unit", &[("name", u)])?;
                let e: Vec<(String, String)> = exps
                    .iter()
                    .filter(|(_, e)| *e != 0)
                    .map(|(n, e)| (n.to_string(), e.to_string()))
                    .collect();
                let attrs: Vec<(&str, &str)> =
                    e.iter().map(|(n, v)| (n.as_str(), v.as_str())).collect();
                x.empty("BaseUnit", &attrs)?;
                x.close("Unit")?;
            }
            None => x.empty("Unit", &[("name", u)])?,
        }
    }
    x.close("UnitDefinitions")
}

/// `<LogCategories>` and `<DefaultExperiment>`, which follow the unit definitions in both
/// versions' modelDescription.
pub(crate) fn categories_and_experiment(x: &mut Xml, h: &Header) -> Result<(), Error> {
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
    )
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
            ("author", AUTHOR),
            ("version", env!("CARGO_PKG_VERSION")),
            ("copyright", COPYRIGHT),
            ("license", env!("CARGO_PKG_LICENSE")),
            ("generationTool", &tool),
            ("generationDateAndTime", h.generated),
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
            ("providesDirectionalDerivative", "true"),
        ],
    )?;
    let units = unit_names(table);
    if !units.is_empty() {
        unit_definitions(&mut x, &units)?;
    }
    categories_and_experiment(&mut x, h)?;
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
        let bound = |b: Option<f64>| {
            b.map(|m| match v.base {
                BaseType::Real => num(m),
                BaseType::Integer => (m as i64).to_string(),
            })
        };
        let (min, max) = (bound(v.min), bound(v.max));
        let start = v.has_start().then(|| match v.base {
            BaseType::Real => num(v.start),
            BaseType::Integer => (v.start as i64).to_string(),
        });
        let mut attrs = Vec::new();
        let derivative = v.derivative.map(|d| (d + 1).to_string());
        if let Some(d) = &derivative {
            attrs.push(("derivative", d.as_str()));
        }
        if let Some(u) = &v.unit {
            attrs.push(("unit", u.as_str()));
        }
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
    // The knowns at a communication point are the inputs and the states; no output depends
    // directly on an input (both FMUs integrate their inputs), only the state derivatives do.
    let unknown = |x: &mut Xml, pos: usize, deps: &[usize]| {
        let deps: Vec<String> = deps.iter().map(|d| (d + 1).to_string()).collect();
        let index = (pos + 1).to_string();
        x.empty(
            "Unknown",
            &[("index", &index), ("dependencies", &deps.join(" "))],
        )
    };
    for (pos, v) in table.vars.iter().enumerate() {
        if v.causality == Causality::Output {
            unknown(&mut x, pos, &v.deps)?;
        }
    }
    x.close("Outputs")?;
    x.open("Derivatives", &[])?;
    for (pos, v) in table.vars.iter().enumerate() {
        if v.derivative.is_some() {
            unknown(&mut x, pos, &v.deps)?;
        }
    }
    x.close("Derivatives")?;
    x.open("InitialUnknowns", &[])?;
    for (pos, v) in table.vars.iter().enumerate() {
        if matches!(
            v.causality,
            Causality::Output | Causality::CalculatedParameter | Causality::Local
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
    fn dates_and_units() {
        assert_eq!(date_time(0), "1970-01-01T00:00:00Z");
        // 2000-02-29 12:34:56 UTC (a leap day), from the definition: 11016 days after the epoch.
        assert_eq!(date_time(11_016 * 86_400 + 45_296), "2000-02-29T12:34:56Z");
        let e = |u: &str| base_unit(u).map(|e| e.map(|(_, k)| k));
        assert_eq!(e("m/s2"), Some([0, 1, -2, 0, 0, 0, 0, 0]));
        assert_eq!(e("rad/s"), Some([0, 0, -1, 0, 0, 0, 0, 1]));
        assert_eq!(e("N.m"), Some([1, 2, -2, 0, 0, 0, 0, 0]));
        assert_eq!(e("kg.m2/s"), Some([1, 2, -1, 0, 0, 0, 0, 0]));
        assert_eq!(e("furlong"), None);
        assert_eq!(e("1"), Some([0; 8]));
        assert_eq!(e("1/m2"), Some([0, -2, 0, 0, 0, 0, 0, 0]));
        assert_eq!(e("m/1"), None);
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
