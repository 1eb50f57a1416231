//! Packaging: the two FMUs of a model file and the SSP that connects them.

use std::io::Write;
use std::path::{Path, PathBuf};

use vocesc_core::Model;
use zip::write::SimpleFileOptions;

use crate::description::{guid, model_description, Header};
use crate::error::Error;
use crate::instance::CONFIG_FILE;
use crate::variables::{Causality, Kind, Table};

/// The files of one FMU, before zipping.
pub struct FmuFiles {
    /// The model identifier `<stem>_<kind>`.
    pub model_identifier: String,
    /// modelDescription.xml.
    pub description: String,
    /// resources/ entries: (name, contents).
    pub resources: Vec<(String, String)>,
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
    let table = Table::new(kind, model).map_err(|message| Error::Variables {
        model: model.file.clone(),
        message,
    })?;
    let id = model_identifier(stem, kind);
    let g = guid(kind, model_text);
    let description = match kind {
        Kind::Esc => format!(
            "Single-dither ESC (Elgohary & Eisa 2025, eq. 3) with the gains of {}: du_hat/dt = k*J*omega*cos(omega*t), u = c*u_hat + a*omega*cos(omega*t)",
            model.name
        ),
        Kind::Plant => format!("Plant of {}: q'' = f(q, q') + u, RK4 substeps", model.name),
    };
    let xml = model_description(
        &table,
        &Header {
            model_identifier: &id,
            guid: &g,
            description: &description,
            stop_time: model.simulation.t_end,
            step_size: model.period() / 100.0,
        },
    );
    let model_file = format!("{stem}.toml");
    let config = format!(
        "# Read by the vocesc FMU at fmi2Instantiate.\nkind = \"{}\"\nmodel = \"{model_file}\"\n",
        kind.suffix()
    );
    Ok(FmuFiles {
        model_identifier: id,
        description: xml,
        resources: vec![
            (CONFIG_FILE.into(), config),
            (model_file, model_text.to_string()),
        ],
    })
}

fn zip_err(path: &Path) -> impl Fn(zip::result::ZipError) -> Error + '_ {
    move |e| Error::Zip {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> Error + '_ {
    move |source| Error::Io {
        path: path.display().to_string(),
        source,
    }
}

/// Write `out` as an FMU archive with `library` as its linux64 binary.
pub fn write_fmu(files: &FmuFiles, library: &[u8], out: &Path) -> Result<(), Error> {
    let f = std::fs::File::create(out).map_err(io_err(out))?;
    let mut z = zip::ZipWriter::new(f);
    let opts = SimpleFileOptions::default().compression_method(zip::CompressionMethod::Deflated);
    let mut add = |name: &str, data: &[u8]| -> Result<(), Error> {
        z.start_file(name, opts).map_err(zip_err(out))?;
        z.write_all(data).map_err(io_err(out))
    };
    add("modelDescription.xml", files.description.as_bytes())?;
    add(
        &format!("binaries/linux64/{}.so", files.model_identifier),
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
    use crate::description::xml_escape as x;
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    s.push_str(&format!(
        "<ssd:SystemStructureDescription xmlns:ssc=\"http://ssp-standard.org/SSP1/SystemStructureCommon\" xmlns:ssd=\"http://ssp-standard.org/SSP1/SystemStructureDescription\" version=\"1.0\" name=\"{}\">\n",
        x(stem)
    ));
    s.push_str(&format!(
        "  <ssd:System name=\"{}\">\n    <ssd:Elements>\n",
        x(stem)
    ));
    for kind in [Kind::Esc, Kind::Plant] {
        let table = Table::new(kind, model).map_err(|message| Error::Variables {
            model: model.file.clone(),
            message,
        })?;
        let name = kind.suffix();
        s.push_str(&format!(
            "      <ssd:Component name=\"{name}\" type=\"application/x-fmu-sharedlibrary\" source=\"resources/{}.fmu\">\n        <ssd:Connectors>\n",
            x(&model_identifier(stem, kind))
        ));
        for v in &table.vars {
            let kind = match v.causality {
                Causality::Input => "input",
                Causality::Output => "output",
                _ => continue,
            };
            s.push_str(&format!(
                "          <ssd:Connector name=\"{}\" kind=\"{kind}\"><ssc:Real/></ssd:Connector>\n",
                x(&v.name)
            ));
        }
        s.push_str("        </ssd:Connectors>\n      </ssd:Component>\n");
    }
    s.push_str("    </ssd:Elements>\n    <ssd:Connections>\n");
    s.push_str("      <ssd:Connection startElement=\"plant\" startConnector=\"J\" endElement=\"esc\" endConnector=\"J\"/>\n");
    for i in 1..=model.n() {
        s.push_str(&format!(
            "      <ssd:Connection startElement=\"esc\" startConnector=\"u[{i}]\" endElement=\"plant\" endConnector=\"u[{i}]\"/>\n"
        ));
    }
    s.push_str("    </ssd:Connections>\n  </ssd:System>\n");
    s.push_str(&format!(
        "  <ssd:DefaultExperiment startTime=\"0.0\" stopTime=\"{:?}\"/>\n</ssd:SystemStructureDescription>\n",
        model.simulation.t_end
    ));
    Ok(s)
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

/// Build both FMUs and the SSP of the model file into `out_dir`.
pub fn build(model_path: &Path, library: &Path, out_dir: &Path) -> Result<Built, Error> {
    let text = std::fs::read_to_string(model_path).map_err(io_err(model_path))?;
    let stem = stem(model_path);
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)?;
    let lib = std::fs::read(library).map_err(io_err(library))?;
    std::fs::create_dir_all(out_dir).map_err(io_err(out_dir))?;
    let mut paths = Vec::new();
    for kind in [Kind::Esc, Kind::Plant] {
        let files = fmu_files(kind, &model, &text, &stem)?;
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
    Ok((format!("file://{}", res.display()), guid(kind, &text)))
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
