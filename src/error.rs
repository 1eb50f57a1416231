//! The application's error type: what can go wrong writing a run's files, drawing its figures
//! and reproducing the paper. Failures of the core crate (model files, CSV and JSON writers) are
//! wrapped unchanged, so their messages read exactly as the core crate words them.

use std::path::PathBuf;

use crate::plot::PlotError;

/// Everything that can go wrong in the `vocesc` application.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A folder could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read {
        /// The folder as given.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A file or folder could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A figure could not be drawn or saved.
    #[error("cannot write {}: {source}", path.display())]
    Plot {
        /// The image file.
        path: PathBuf,
        /// Why rendering failed.
        #[source]
        source: PlotError,
    },
    /// `vocesc reproduce` found no model files to run. Worded as the core crate words a bad
    /// setting, since that is what a wrong `--models` folder is.
    #[error("invalid setting: no model files (*.toml) in {}", dir.display())]
    NoModelFiles {
        /// The folder searched.
        dir: PathBuf,
    },
    /// A failure of the core crate, shown as the core crate shows it.
    #[error(transparent)]
    Core(#[from] vocesc_core::Error),
}

/// Result alias for the application crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;
