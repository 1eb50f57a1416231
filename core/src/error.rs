//! The crate's error type: bad input is an error value with a location, never a panic.

use std::fmt;

use crate::integrate::IntegrateError;

/// A position in a source file, 1-based line and column (columns count characters).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SourceLocation {
    /// The file as the user named it.
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// The text of that line, for the snippet under the message.
    pub line_text: String,
    /// How many characters to underline (at least 1).
    pub width: usize,
}

impl SourceLocation {
    /// Locate the byte range `start..end` of `source`.
    pub fn from_span(file: &str, source: &str, start: usize, end: usize) -> Self {
        let start = floor_char_boundary(source, start.min(source.len()));
        let end = floor_char_boundary(source, end.clamp(start, source.len()));
        let line_start = source[..start].rfind('\n').map_or(0, |i| i + 1);
        let line_end = source[start..]
            .find('\n')
            .map_or(source.len(), |i| start + i);
        let line = source[..start].matches('\n').count() + 1;
        let column = source[line_start..start].chars().count() + 1;
        let shown_end = end.min(line_end);
        let width = source[start..shown_end].chars().count().max(1);
        let line_text: String = source[line_start..line_end]
            .trim_end_matches('\r')
            .chars()
            .take(200)
            .collect();
        SourceLocation {
            file: file.to_string(),
            line,
            column,
            line_text,
            width,
        }
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

impl fmt::Display for SourceLocation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}", self.file, self.line, self.column)
    }
}

/// A located problem in a model file, printed like a compiler diagnostic:
/// `file:line:column: message`, then the line with the offending part underlined.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ModelError {
    /// Where.
    pub location: SourceLocation,
    /// What was wrong and what was expected.
    pub message: String,
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let loc = &self.location;
        write!(f, "{loc}: {}", self.message)?;
        if !loc.line_text.is_empty() {
            let gutter = loc.line.to_string().len();
            let pad: String = loc
                .line_text
                .chars()
                .take(loc.column.saturating_sub(1))
                .map(|c| if c == '\t' { '\t' } else { ' ' })
                .collect();
            let width = loc.width.min(120);
            write!(
                f,
                "\n{:gutter$} |\n{} | {}\n{:gutter$} | {}{}",
                "",
                loc.line,
                loc.line_text,
                "",
                pad,
                "^".repeat(width)
            )?;
        }
        Ok(())
    }
}

impl std::error::Error for ModelError {}

/// Everything that can go wrong in the core crate.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Read {
        /// The path as given.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The path.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// A model file is malformed or inconsistent.
    #[error("{0}")]
    Model(Box<ModelError>),
    /// A model file is larger than [`crate::model::MAX_FILE_BYTES`].
    #[error("{path}: file is {bytes} bytes; model files are limited to {limit} bytes")]
    FileTooLarge {
        /// The file as given.
        path: String,
        /// Its size.
        bytes: u64,
        /// The limit.
        limit: usize,
    },
    /// A run setting (from the command line or an API caller) is out of range.
    #[error("invalid setting: {setting} must be {expected}, got {value}")]
    InvalidSetting {
        /// The setting's name.
        setting: &'static str,
        /// The value given.
        value: f64,
        /// What it must be.
        expected: &'static str,
    },
    /// More output samples than fit in memory.
    #[error("invalid setting: {requested} output samples requested; the limit is {limit}")]
    TooManySamples {
        /// Samples requested.
        requested: usize,
        /// [`crate::simulate::MAX_SAMPLES`].
        limit: usize,
    },
    /// The metric grid of a run would not fit in memory.
    #[error(
        "invalid setting: t_end = {t_end} s at ω = {omega} rad/s spans {periods:.0} dither periods; \
         metrics sample every period {per_period} times, so at most {limit} periods fit (shorten t_end)"
    )]
    TooManyPeriods {
        /// End time.
        t_end: f64,
        /// Dither frequency.
        omega: f64,
        /// Periods in [0, t_end].
        periods: f64,
        /// Samples per period of the metric grid.
        per_period: usize,
        /// Most periods that fit.
        limit: usize,
    },
    /// More fixed steps than a run may take.
    #[error(
        "invalid setting: {steps:.3e} RK4 steps requested (t_end {t_end} s at ω = {omega}); \
         reduce t_end or steps per period"
    )]
    TooManyFixedSteps {
        /// Steps requested.
        steps: f64,
        /// End time.
        t_end: f64,
        /// Dither frequency.
        omega: f64,
    },
    /// `compare` on a model without a `[baseline]` section.
    #[error("invalid setting: {file} has no [baseline] section to compare against")]
    NoBaseline {
        /// The model file.
        file: String,
    },
    /// C and A of an ESC law have different lengths (or differ from the plant's n).
    #[error("the ESC gains do not fit: C has {c} entries, A (or the plant) {a}")]
    GainLengths {
        /// Entries of C.
        c: usize,
        /// Entries of A, or the plant's n.
        a: usize,
    },
    /// A gain is NaN or infinite.
    #[error("the ESC gains must be finite numbers")]
    NonFiniteGain,
    /// A parameter vector of the wrong length.
    #[error("{model}: {given} parameter values given, the model has {expected}")]
    ParameterCount {
        /// The model's name.
        model: String,
        /// Values given.
        given: usize,
        /// Parameters of the model.
        expected: usize,
    },
    /// A parameter's value is not finite (e.g. a dependent parameter divides by zero).
    #[error("parameter `{name}` evaluates to {value}")]
    NonFiniteParameter {
        /// The parameter.
        name: String,
        /// Its value.
        value: f64,
    },
    /// An expression uses a name that is neither an input nor a parameter.
    #[error("cannot compile {what}: unknown name `{name}`")]
    UnknownName {
        /// The name.
        name: String,
        /// Which expressions.
        what: String,
    },
    /// A run failed part-way (divergence, step-size underflow, ...); [`crate::simulate::RunFailure`]
    /// keeps the partial trajectory, this keeps what and when.
    #[error("{system} of {model}: {error}")]
    Run {
        /// Which system failed ("closed loop" or "averaged system").
        system: &'static str,
        /// The model's name.
        model: String,
        /// The integrator's error, with the time (boxed: it carries the partial trajectory).
        error: Box<IntegrateError>,
    },
    /// The integrator failed (divergence, step-size underflow, ...).
    #[error(transparent)]
    Integrate(#[from] Box<IntegrateError>),
}

impl From<ModelError> for Error {
    fn from(e: ModelError) -> Self {
        Error::Model(Box::new(e))
    }
}

/// Result alias for the core crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn location_counts_lines_and_char_columns() {
        let src = "a = 1\nb = \"ä + x\"\n";
        let start = src.find('x').unwrap();
        let loc = SourceLocation::from_span("m.toml", src, start, start + 1);
        assert_eq!((loc.line, loc.column), (2, 10));
        assert_eq!(loc.line_text, "b = \"ä + x\"");
        let shown = ModelError {
            location: loc,
            message: "unknown name `x`".into(),
        }
        .to_string();
        assert!(
            shown.starts_with("m.toml:2:10: unknown name `x`"),
            "{shown}"
        );
        assert!(shown.ends_with("|          ^"), "{shown}");
    }

    #[test]
    fn location_survives_out_of_range_spans() {
        let loc = SourceLocation::from_span("m.toml", "ab", 10, 3);
        assert_eq!((loc.line, loc.column), (1, 3));
    }
}
