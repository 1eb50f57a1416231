//! Errors of the packaging side (the FMI side reports through statuses and the logger).

use std::path::PathBuf;

use crate::variables::TableError;

/// What can go wrong building FMUs.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The model file is invalid (located message from core; boxed, core's error is large).
    #[error(transparent)]
    Model(Box<vocesc_core::Error>),
    /// The variable table cannot be built (a name clash).
    #[error("{model}: {source}")]
    Variables {
        /// Model file.
        model: String,
        /// What clashed.
        #[source]
        source: TableError,
    },
    /// Reading or writing a file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Writing an archive failed.
    #[error("{}: {source}", path.display())]
    Zip {
        /// The archive.
        path: PathBuf,
        /// The cause.
        #[source]
        source: zip::result::ZipError,
    },
    /// Writing an XML document failed.
    #[error("writing {what}: {source}")]
    Xml {
        /// Which document.
        what: &'static str,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The in-process reference run failed.
    #[error("{model}: the reference run failed: {message}")]
    Reference {
        /// Model file.
        model: String,
        /// The run's failure.
        message: String,
    },
}

impl From<vocesc_core::Error> for Error {
    fn from(e: vocesc_core::Error) -> Self {
        Error::Model(Box::new(e))
    }
}
