//! Errors of the packaging side (the FMI side reports through statuses and the logger).

/// What can go wrong building FMUs.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The model file is invalid (located message from core).
    #[error(transparent)]
    Model(#[from] vocesc_core::Error),
    /// The variable table cannot be built (a name clash).
    #[error("{model}: {message}")]
    Variables {
        /// Model file.
        model: String,
        /// What clashed.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Writing an archive failed.
    #[error("{path}: {message}")]
    Zip {
        /// The archive.
        path: String,
        /// The cause.
        message: String,
    },
}
