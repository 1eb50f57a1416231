//! Packaging: the two FMUs of a model file and the SSP that connects them.

use std::io::Write;
use std::path::{Path, PathBuf};

use vocesc_core::Model;
use zip::write::SimpleFileOptions;

use crate::description::{guid, model_description, Header, Xml};
use crate::error::Error;
use crate::resources::CONFIG_FILE;
use crate::variables::{Causality, Kind, Table};

/// The files of one FMU, before zipping.
pub struct FmuFiles {
    /// The model identifier `<stem>_<kind>`.
    pub model_identifier: String,
    /// modelDescription.xml.
    pub description: String,
    /// resources/ entries: (name, contents).
    pub resources: Vec<(String, String)>,
    /// documentation/index.html: the equations, the variables and the model file.
    pub documentation: String,
    /// The folder under `binaries/` (the platform tuple: `linux64` in FMI 2.0,
    /// `x86_64-linux` in FMI 3.0).
    pub platform: &'static str,
}

/// The FMI version an FMU is packaged for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FmiVersion {
    /// FMI 2.0 co-simulation.
    V2,
    /// FMI 3.0 co-simulation.
    V3,
}

/// The model's stem: the file name without extension.
pub fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into())
}

/// The model identifier of the `kind` FMU of a model stem: `<stem>_<kind>` made a C identifier
/// (FMI requires it: it names the binary and may prefix the function names).
pub fn model_identifier(stem: &str, kind: Kind) -> String {
    let mut id: String = stem
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !id.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_') {
        id.insert(0, '_');
    }
    format!("{id}_{}", kind.suffix())
}

/// Everything an FMU of `kind` needs except the binary.
pub fn fmu_files(
    kind: Kind,
    model: &Model,
    model_text: &str,
    stem: &str,
) -> Result<FmuFiles, Error> {
    fmu_files_for(FmiVersion::V2, kind, model, model_text, stem)
}

/// [`fmu_files`] for FMI version `fmi`: the same resources and documentation, the description
/// and the binary folder of that version.
pub fn fmu_files_for(
    fmi: FmiVersion,
    kind: Kind,
    model: &Model,
    model_text: &str,
    stem: &str,
) -> Result<FmuFiles, Error> {
    let table = table(kind, model)?;
    let id = model_identifier(stem, kind);
    let g = guid(kind, model_text);
    let description = match kind {
        Kind::Esc => format!(
            "Single-dither ESC (Elgohary & Eisa 2025, eq. 3) with the gains of {}: du_hat/dt = k*J*omega*cos(omega*t), u = c*u_hat + a*omega*cos(omega*t)",
            model.name
        ),
        Kind::Plant => format!(
            "Plant of {}: q'' = f(q, q') + u; adaptive DP5 to rtol/atol (method = 0) or fixed RK4 substeps (method = 1)",
            model.name
        ),
    };
    let header = Header {
        model_identifier: &id,
        guid: &g,
        description: &description,
        stop_time: model.simulation.t_end,
        step_size: model.period() / 100.0,
        generated: &crate::description::generation_time(),
    };
    let (xml, platform) = match fmi {
        FmiVersion::V2 => (model_description(&table, &header)?, "linux64"),
        FmiVersion::V3 => (
            crate::fmi3::description::model_description(&table, &header, &model.units.time)?,
            "x86_64-linux",
        ),
    };
    let model_file = format!("{stem}.toml");
    let config = format!(
        "# Read by the vocesc FMU when it is instantiated.\nkind = \"{}\"\nmodel = \"{model_file}\"\n",
        kind.suffix()
    );
    let mut documentation = documentation(kind, model, model_text, &table, &id, &description);
    if fmi == FmiVersion::V3 {
        documentation = crate::fmi3::description::documentation(&documentation, &table);
    }
    Ok(FmuFiles {
        model_identifier: id,
        description: xml,
        documentation,
        platform,
        resources: vec![
            (CONFIG_FILE.into(), config),
            (model_file, model_text.to_string()),
        ],
    })
}

/// Text with the five XML/HTML special characters escaped.
fn html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&#39;")
}

/// documentation/index.html of an FMU: what it computes (the paper's eq. 3 or the model's
/// f), how it steps, every variable as the description declares it, and the model file.
fn documentation(
    kind: Kind,
    model: &Model,
    model_text: &str,
    table: &Table,
    id: &str,
    summary: &str,
) -> String {
    let mut d = String::new();
    let mut line = |s: &str| {
        d.push_str(s);
        d.push('\n');
    };
    line("<!DOCTYPE html>");
    line(&format!(
        "<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title></head><body>",
        html(id)
    ));
    line(&format!("<h1>{}</h1>", html(id)));
    line(&format!("<p>{}</p>", html(summary)));
    line(&format!(
        "<p>FMI 2.0 co-simulation FMU generated by vocesc-fmu {} from the model file <code>{}</code> ({}).</p>",
        env!("CARGO_PKG_VERSION"),
        html(&model.file),
        html(&model.description)
    ));
    line("<h2>Equations</h2><pre>");
    match kind {
        Kind::Esc => {
            line("Elgohary &amp; Eisa (2025), eq. (3), the controller's part:");
            line("  d(u_hat)/dt = k * J * omega * cos(omega*t)");
            line("  u[i]        = c[i] * u_hat + a[i] * omega * cos(omega*t)");
            line("J is the input (held, or linear over a step with fmi2SetRealInputDerivatives);");
            line("u_hat advances by its exact increment over each communication step.");
        }
        Kind::Plant => {
            for (i, q) in model.coordinates.iter().enumerate() {
                line(&html(&format!("  {q}'' = {} + u[{}]", model.f[i], i + 1)));
            }
            line(&html(&format!("  J = {}", model.j)));
            line("u is the input (held, or linear over a step with fmi2SetRealInputDerivatives).");
            line("method = 0 (default): adaptive Dormand-Prince 5(4), every local error within");
            line("rtol*|x| + atol, at most max_steps attempts per communication step; a step that");
            line("cannot be taken returns fmi2Discard with the state still at its start");
            line("(fmi2LastSuccessfulTime), fmi2Terminated true when the solution diverged.");
            line("method = 1: substeps fixed RK4 steps per communication step, no error control.");
        }
    }
    line("</pre><h2>Variables</h2>");
    line("<table border=\"1\"><tr><th>name</th><th>value reference</th><th>type</th><th>causality</th><th>unit</th><th>start</th><th>min</th><th>max</th><th>description</th></tr>");
    let opt = |v: Option<f64>| v.map_or(String::new(), |x| format!("{x:?}"));
    for v in &table.vars {
        let ty = match v.base {
            crate::variables::BaseType::Real => "Real",
            crate::variables::BaseType::Integer => "Integer",
        };
        line(&format!(
            "<tr><td>{}</td><td>{}</td><td>{ty}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            html(&v.name),
            v.vr,
            v.causality.as_str(),
            html(v.unit.as_deref().unwrap_or("")),
            if v.has_start() { format!("{:?}", v.start) } else { String::new() },
            opt(v.min),
            opt(v.max),
            html(&v.description)
        ));
    }
    line("</table>");
    line("<h2>Model file</h2>");
    line(&format!("<pre>{}</pre>", html(model_text)));
    line("</body></html>");
    d
}

fn table(kind: Kind, model: &Model) -> Result<Table, Error> {
    Table::new(kind, model).map_err(|source| Error::Variables {
        model: model.file.clone(),
        source,
    })
}

fn zip_err(path: &Path) -> impl Fn(zip::result::ZipError) -> Error + '_ {
    move |source| Error::Zip {
        path: path.to_path_buf(),
        source,
    }
}

pub(crate) fn io_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Write `out` as an FMU archive with `library` as its binary for [`FmuFiles::platform`].
pub fn write_fmu(files: &FmuFiles, library: &[u8], out: &Path) -> Result<(), Error> {
    let f = std::fs::File::create(out).map_err(io_err(out))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, data: &[u8]| -> Result<(), Error> {
        z.start_file(name, opts).map_err(zip_err(out))?;
        z.write_all(data).map_err(io_err(out))
    };
    add("modelDescription.xml", files.description.as_bytes())?;
    add("documentation/index.html", files.documentation.as_bytes())?;
    add(
        &format!("binaries/{}/{}.so", files.platform, files.model_identifier),
        library,
    )?;
    for (name, text) in &files.resources {
        add(&format!("resources/{name}"), text.as_bytes())?;
    }
    z.finish().map_err(zip_err(out))?;
    Ok(())
}

/// SystemStructure.ssd connecting `<stem>_esc` and `<stem>_plant`: `J` → `J`, `u[i]` → `u[i]`.
pub fn system_structure(model: &Model, stem: &str) -> Result<String, Error> {
    let mut x = Xml::new("SystemStructure.ssd")?;
    x.open(
        "ssd:SystemStructureDescription",
        &[
            (
                "xmlns:ssc",
                "http://ssp-standard.org/SSP1/SystemStructureCommon",
            ),
            (
                "xmlns:ssd",
                "http://ssp-standard.org/SSP1/SystemStructureDescription",
            ),
            ("version", "1.0"),
            ("name", stem),
        ],
    )?;
    x.open("ssd:System", &[("name", stem)])?;
    x.open("ssd:Elements", &[])?;
    for kind in [Kind::Esc, Kind::Plant] {
        let table = table(kind, model)?;
        let source = format!("resources/{}.fmu", model_identifier(stem, kind));
        x.open(
            "ssd:Component",
            &[
                ("name", kind.suffix()),
                ("type", "application/x-fmu-sharedlibrary"),
                ("source", &source),
            ],
        )?;
        x.open("ssd:Connectors", &[])?;
        for v in &table.vars {
            let kind = match v.causality {
                Causality::Input => "input",
                Causality::Output => "output",
                _ => continue,
            };
            x.open("ssd:Connector", &[("name", &v.name), ("kind", kind)])?;
            x.empty("ssc:Real", &[])?;
            x.close("ssd:Connector")?;
        }
        x.close("ssd:Connectors")?;
        x.close("ssd:Component")?;
    }
    x.close("ssd:Elements")?;
    x.open("ssd:Connections", &[])?;
    let connect = |x: &mut Xml, from: &str, out: &str, to: &str, input: &str| {
        x.empty(
            "ssd:Connection",
            &[
                ("startElement", from),
                ("startConnector", out),
                ("endElement", to),
                ("endConnector", input),
            ],
        )
    };
    connect(&mut x, "plant", "J", "esc", "J")?;
    for i in 1..=model.n() {
        let u = format!("u[{i}]");
        connect(&mut x, "esc", &u, "plant", &u)?;
    }
    x.close("ssd:Connections")?;
    x.close("ssd:System")?;
    x.empty(
        "ssd:DefaultExperiment",
        &[
            ("startTime", "0.0"),
            ("stopTime", &format!("{:?}", model.simulation.t_end)),
        ],
    )?;
    x.close("ssd:SystemStructureDescription")?;
    Ok(x.finish())
}

/// Write the SSP archive holding the SSD and both FMUs.
pub fn write_ssp(ssd: &str, fmus: &[PathBuf], out: &Path) -> Result<(), Error> {
    let f = std::fs::File::create(out).map_err(io_err(out))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    z.start_file("SystemStructure.ssd", opts)
        .map_err(zip_err(out))?;
    z.write_all(ssd.as_bytes()).map_err(io_err(out))?;
    for p in fmus {
        let data = std::fs::read(p).map_err(io_err(p))?;
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        z.start_file(format!("resources/{name}"), opts)
            .map_err(zip_err(out))?;
        z.write_all(&data).map_err(io_err(out))?;
    }
    z.finish().map_err(zip_err(out))?;
    Ok(())
}

/// What [`build`] wrote.
#[derive(Debug)]
pub struct Built {
    /// `<stem>_esc.fmu`.
    pub esc: PathBuf,
    /// `<stem>_plant.fmu`.
    pub plant: PathBuf,
    /// `<stem>.ssp`.
    pub ssp: PathBuf,
}

/// Build both FMI 2.0 FMUs and the SSP of the model file into `out_dir`.
pub fn build(model_path: &Path, library: &Path, out_dir: &Path) -> Result<Built, Error> {
    build_for(FmiVersion::V2, model_path, library, out_dir)
}

/// [`build`] for FMI version `fmi`.
pub fn build_for(
    fmi: FmiVersion,
    model_path: &Path,
    library: &Path,
    out_dir: &Path,
) -> Result<Built, Error> {
    let text = std::fs::read_to_string(model_path).map_err(io_err(model_path))?;
    let stem = stem(model_path);
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)?;
    let lib = std::fs::read(library).map_err(io_err(library))?;
    std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let mut paths = Vec::new();
    for kind in [Kind::Esc, Kind::Plant] {
        let files = fmu_files_for(fmi, kind, &model, &text, &stem)?;
        let p = out_dir.join(format!("{}.fmu", files.model_identifier));
        write_fmu(&files, &lib, &p)?;
        paths.push(p);
    }
    let ssp = out_dir.join(format!("{stem}.ssp"));
    write_ssp(&system_structure(&model, &stem)?, &paths, &ssp)?;
    Ok(Built {
        esc: paths[0].clone(),
        plant: paths[1].clone(),
        ssp,
    })
}

/// Unpack the resources of an FMU of `kind` into `dir` (for in-process tests and benches):
/// `dir/resources/...`. Returns the `file:` URI of the resources folder and the GUID.
pub fn unpack_resources(
    kind: Kind,
    model_path: &Path,
    dir: &Path,
) -> Result<(String, String), Error> {
    let text = std::fs::read_to_string(model_path).map_err(io_err(model_path))?;
    let stem = stem(model_path);
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)?;
    let files = fmu_files(kind, &model, &text, &stem)?;
    let res = dir.join("resources");
    std::fs::create_dir_all(&res).map_err(io_err(&res))?;
    for (name, body) in &files.resources {
        let p = res.join(name);
        std::fs::write(&p, body).map_err(io_err(&p))?;
    }
    let res = std::fs::canonicalize(&res).map_err(io_err(&res))?;
    let uri = crate::uri::path_to_file_uri(&res).ok_or_else(|| Error::Io {
        path: res.clone(),
        source: std::io::Error::other("not an absolute path"),
    })?;
    Ok((uri, guid(kind, &text)))
}

/// Write the in-process reference of a model file (core's `vocesc_core::simulate`) as CSV: the
/// period means of each coordinate and of û on the T/128 metric grid, columns
/// `t, <coordinates...>, u_hat`, numbers in their shortest round-trip form.
pub fn write_reference(model_path: &Path, out: &Path) -> Result<(), Error> {
    let model = Model::load(model_path)?;
    let run = vocesc_core::simulate(&model, &vocesc_core::RunOptions::from_model(&model)).map_err(
        |f| Error::Reference {
            model: model.file.clone(),
            message: f.to_string(),
        },
    )?;
    // State columns: q (0..n), q_dot (n..2n), u_hat (2n).
    let n = model.n();
    let cols: Vec<Vec<(f64, f64)>> = (0..n)
        .chain([2 * n])
        .map(|i| vocesc_core::metrics::period_means(&run.full.fine, i))
        .collect();
    let mut s = String::from("t");
    for q in &model.coordinates {
        s.push_str(&format!(",{q}"));
    }
    s.push_str(",u_hat\n");
    for k in 0..cols[0].len() {
        s.push_str(&format!("{:?}", cols[0][k].0));
        for c in &cols {
            s.push_str(&format!(",{:?}", c[k].1));
        }
        s.push('\n');
    }
    std::fs::write(out, s).map_err(io_err(out))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn model_identifiers_are_c_identifiers() {
        assert_eq!(
            model_identifier("mass_spring", Kind::Esc),
            "mass_spring_esc"
        );
        assert_eq!(
            model_identifier("my-model.v2", Kind::Plant),
            "my_model_v2_plant"
        );
        assert_eq!(model_identifier("2dof", Kind::Esc), "_2dof_esc");
    }
}
