//! What can go wrong defining, resuming or merging a sweep. A case that fails (diverges, is
//! rejected by the model file's checks, exceeds a limit) is not an error: it is a row with its
//! status ([`super::case::Status`]).

use std::path::PathBuf;

/// Errors of `vocesc sweep`.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// `--vary` without `NAME=RANGE`.
    #[error("--vary {arg:?}: expected NAME=RANGE, e.g. k=1:100:log:16 or omega=25,50,100")]
    VaryShape {
        /// The argument as given.
        arg: String,
    },
    /// A `--vary` name that the model file does not have.
    #[error("--vary {name}: {model} has no gain, parameter or initial value of that name; valid names: {}", valid.join(", "))]
    UnknownName {
        /// The name as given.
        name: String,
        /// The model's name.
        model: String,
        /// Every name that can be varied.
        valid: Vec<String>,
    },
    /// A bare name that is both a gain (or initial value) and a parameter.
    #[error("--vary {name}: ambiguous in {model}, say which: {}", candidates.join(" or "))]
    Ambiguous {
        /// The name as given.
        name: String,
        /// The model's name.
        model: String,
        /// The qualified names it could mean.
        candidates: Vec<String>,
    },
    /// The same name varied twice.
    #[error("--vary {name} is given twice")]
    Duplicate {
        /// The canonical name.
        name: String,
    },
    /// A range or list that does not describe values.
    #[error("--vary {name}={range}: {reason}")]
    BadRange {
        /// The canonical name.
        name: String,
        /// The range as given.
        range: String,
        /// What is wrong with it.
        reason: String,
    },
    /// `--shard` not of the form I/N with 1 ≤ I ≤ N.
    #[error("--shard {arg:?}: expected I/N with 1 <= I <= N, e.g. 3/8")]
    Shard {
        /// The argument as given.
        arg: String,
    },
    /// More cases than a sweep may have.
    #[error("{cases} cases is more than a sweep may have ({limit}); use fewer values or --shard")]
    TooManyCases {
        /// The product of the value counts (saturating).
        cases: u128,
        /// The limit.
        limit: usize,
    },
    /// The output folder holds another sweep.
    #[error("{} holds a different sweep ({what}); rerun with its arguments to resume it, or choose another --out", path.display())]
    DifferentSweep {
        /// The sweep.json found.
        path: PathBuf,
        /// What differs.
        what: String,
    },
    /// A sweep.csv that cannot be resumed or merged.
    #[error("{}:{line}: {reason}", path.display())]
    BadTable {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// Sweeps to merge that do not join into one.
    #[error("cannot merge: {0}")]
    Merge(String),
    /// A sweep.json that cannot be read.
    #[error("{}: {reason}", path.display())]
    BadDefinition {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A file could not be read or written.
    #[error("cannot {what} {}: {source}", path.display())]
    Io {
        /// "read" or "write".
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// The model file.
    #[error(transparent)]
    Core(#[from] vocesc_core::Error),
    /// The thread pool could not start.
    #[error("cannot start {jobs} worker threads: {message}")]
    Threads {
        /// Requested threads.
        jobs: usize,
        /// Why.
        message: String,
    },
}

impl SweepError {
    /// An I/O error on `path`.
    pub fn io(what: &'static str, path: &std::path::Path) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.to_path_buf();
        move |source| SweepError::Io { what, path, source }
    }
}

/// Result alias of the sweep module.
pub type Result<T, E = SweepError> = std::result::Result<T, E>;
