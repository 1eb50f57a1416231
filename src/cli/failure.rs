//! How a subcommand fails: bad input (exit status 2) or a run that failed (exit status 1). The
//! binary turns each into its exit status; `?` on any error is bad input.

/// A failed subcommand, by the exit status it ends with.
#[derive(Debug)]
pub enum Failure {
    /// The model file or the options were refused.
    BadInput(anyhow::Error),
    /// The run itself failed (diverged, step-size underflow, a target not met).
    RunFailed(anyhow::Error),
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Failure::BadInput(e.into())
    }
}
