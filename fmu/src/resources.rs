//! What an FMU's `resources/` folder holds: `vocesc-fmu.toml` (which FMU, which model file) and
//! the model file, read at fmi2Instantiate.

use std::path::{Path, PathBuf};

use vocesc_core::Model;

use crate::variables::Kind;

/// Name of the file in `resources/` that says which FMU this is and where its model is.
pub const CONFIG_FILE: &str = "vocesc-fmu.toml";

/// What `resources/` holds: the kind and the model.
#[derive(Debug)]
pub struct Resources {
    /// Which FMU.
    pub kind: Kind,
    /// The model.
    pub model: Model,
    /// The model text (for the GUID).
    pub text: String,
}

/// Why the resources cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ResourceError {
    /// No such folder.
    #[error("resources folder {} does not exist", path.display())]
    MissingFolder {
        /// The folder.
        path: PathBuf,
    },
    /// A file cannot be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The config file is not TOML.
    #[error("{}: {message}", path.display())]
    Config {
        /// The config file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
    /// A key of the config file is missing or not a string.
    #[error("{}: missing string key `{key}`", path.display())]
    MissingKey {
        /// The config file.
        path: PathBuf,
        /// The key.
        key: &'static str,
    },
    /// `kind` is neither "esc" nor "plant".
    #[error("{}: kind must be \"esc\" or \"plant\"", path.display())]
    Kind {
        /// The config file.
        path: PathBuf,
    },
    /// `model` is a path, not a file name.
    #[error("{}: model must be a file name in resources/", path.display())]
    ModelPath {
        /// The config file.
        path: PathBuf,
    },
    /// The model file is invalid (boxed: core's error is large).
    #[error("bad model file: {0}")]
    Model(Box<vocesc_core::Error>),
}

impl From<vocesc_core::Error> for ResourceError {
    fn from(e: vocesc_core::Error) -> Self {
        ResourceError::Model(Box::new(e))
    }
}

/// Read `resources/vocesc-fmu.toml` and the model it names; errors name the file and place.
pub fn load_resources(dir: &Path) -> Result<Resources, ResourceError> {
    if !dir.is_dir() {
        return Err(ResourceError::MissingFolder { path: dir.into() });
    }
    let cfg_path = dir.join(CONFIG_FILE);
    let cfg = std::fs::read_to_string(&cfg_path).map_err(|source| ResourceError::Read {
        path: cfg_path.clone(),
        source,
    })?;
    let table: toml::Table = toml::from_str(&cfg).map_err(|e| ResourceError::Config {
        path: cfg_path.clone(),
        message: e.message().to_string(),
    })?;
    let get = |key: &'static str| {
        table
            .get(key)
            .and_then(|v| v.as_str())
            .ok_or_else(|| ResourceError::MissingKey {
                path: cfg_path.clone(),
                key,
            })
    };
    let kind = Kind::from_suffix(get("kind")?).ok_or_else(|| ResourceError::Kind {
        path: cfg_path.clone(),
    })?;
    let file = get("model")?;
    if file.contains('/') || file.contains('\\') {
        return Err(ResourceError::ModelPath { path: cfg_path });
    }
    let model_path: PathBuf = dir.join(file);
    let text = std::fs::read_to_string(&model_path).map_err(|source| ResourceError::Read {
        path: model_path.clone(),
        source,
    })?;
    let stem = Path::new(file)
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "model".into());
    let model = Model::parse(&text, &model_path.display().to_string(), &stem)?;
    Ok(Resources { kind, model, text })
}
