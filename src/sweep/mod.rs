//! `vocesc sweep`: the full loop and its averaged system (as `vocesc simulate` runs them) for
//! every combination of the varied values, on all cores, into one resumable `sweep.csv`.
//!
//! - [`vary`]: which names can be varied and the values they take;
//! - [`case`]: one case, the model file with the varied entries replaced, run as `simulate`
//!   runs it, as one CSV row (every metric of `summary.json`, the status and when it stopped);
//! - [`table`]: the CSV: its columns, writing rows as they finish, reading them back to resume;
//! - [`definition`]: `sweep.json`, what a sweep is, so a resume or a merge of another sweep is
//!   refused;
//! - [`mod@run`]: shards, resuming, the parallel loop;
//! - [`merge`]: joining shards;
//! - [`figure`]: `sweep.png`, a heatmap per metric over two varied names (lines for one).

pub mod case;
pub mod definition;
pub mod error;
pub mod figure;
pub mod merge;
pub mod run;
pub mod table;
pub mod vary;

use std::path::{Path, PathBuf};

use vocesc_core::model::IntegratorChoice;
use vocesc_core::Model;

pub use error::{Result, SweepError};
pub use run::{run, run_until, Report};
pub use vary::{Slot, Spacing, Vary};

/// The results table of a sweep.
pub const TABLE: &str = "sweep.csv";
/// The definition of a sweep.
pub const DEFINITION: &str = "sweep.json";
/// The figure of a sweep.
pub const FIGURE: &str = "sweep.png";

/// Most cases one sweep may have (a row each; about 1 kB of CSV per case).
pub const MAX_CASES: usize = 10_000_000;

/// A deterministic slice of a sweep: the cases whose index is `index − 1` modulo `count`
/// (interleaved, so neighbouring cases of similar cost spread over the shards).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Parse `I/N`.
    pub fn parse(arg: &str) -> Result<Shard> {
        let bad = || SweepError::Shard {
            arg: arg.to_string(),
        };
        let (i, n) = arg.split_once('/').ok_or_else(bad)?;
        let index: usize = i.trim().parse().map_err(|_| bad())?;
        let count: usize = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }

    /// Whether case `case` is in this shard.
    pub fn contains(&self, case: usize) -> bool {
        case % self.count == self.index - 1
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// A sweep: the model file, the varied names with their values, the horizon and the shard.
#[derive(Clone, Debug)]
pub struct Sweep {
    /// The model file as given.
    pub model_file: PathBuf,
    /// Its text (hashed into the definition, so an edited file is not resumed).
    pub text: String,
    /// The model as written.
    pub model: Model,
    /// The file as a TOML table, into which each case writes its values.
    doc: toml::Table,
    /// The varied names, the first varying slowest.
    pub vary: Vec<Vary>,
    /// `--t-end`, if given.
    pub t_end: Option<f64>,
    /// `--shard`, if given.
    pub shard: Option<Shard>,
    /// The integrator of every case, if the command line overrides the model file's
    /// ([`Sweep::with_integrator`]).
    pub integrator: Option<IntegratorChoice>,
}

impl Sweep {
    /// Read the model file and check every `--vary`.
    pub fn new(
        model_file: &Path,
        vary: &[String],
        t_end: Option<f64>,
        shard: Option<Shard>,
    ) -> Result<Sweep> {
        let model = Model::load(model_file)?;
        let text =
            std::fs::read_to_string(model_file).map_err(SweepError::io("read", model_file))?;
        let doc: toml::Table = toml::from_str(&text).map_err(|e| SweepError::BadDefinition {
            path: model_file.to_path_buf(),
            reason: e.to_string(),
        })?;
        let mut parsed: Vec<Vary> = Vec::with_capacity(vary.len());
        for arg in vary {
            let v = vary::parse_vary(&model, arg)?;
            if parsed.iter().any(|p| p.slot == v.slot) {
                return Err(SweepError::Duplicate { name: v.name });
            }
            parsed.push(v);
        }
        if let Some(t) = t_end {
            if !(t.is_finite() && t > 0.0) {
                return Err(vocesc_core::Error::InvalidSetting {
                    setting: "t_end",
                    value: t,
                    expected: "positive",
                }
                .into());
            }
        }
        let cases = parsed
            .iter()
            .fold(1u128, |p, v| p.saturating_mul(v.values.len() as u128));
        if cases > MAX_CASES as u128 {
            return Err(SweepError::TooManyCases {
                cases,
                limit: MAX_CASES,
            });
        }
        Ok(Sweep {
            model_file: model_file.to_path_buf(),
            text,
            model,
            doc,
            vary: parsed,
            t_end,
            shard,
            integrator: None,
        })
    }

    /// The sweep with every case run by `integrator` instead of the model file's (as
    /// `vocesc simulate --integrator ...` runs a file).
    pub fn with_integrator(mut self, integrator: IntegratorChoice) -> Sweep {
        self.integrator = Some(integrator);
        self
    }

    /// Number of cases of the whole sweep (all shards).
    pub fn cases(&self) -> usize {
        self.vary.iter().map(|v| v.values.len()).product()
    }

    /// The varied values of case `case` (the last name varies fastest).
    pub fn values(&self, case: usize) -> Vec<f64> {
        let mut rest = case;
        let mut out = vec![0.0; self.vary.len()];
        for (i, v) in self.vary.iter().enumerate().rev() {
            let n = v.values.len();
            out[i] = v.values[rest % n];
            rest /= n;
        }
        out
    }

    /// Whether case `case` belongs to this run's shard.
    pub fn in_shard(&self, case: usize) -> bool {
        self.shard.is_none_or(|s| s.contains(case))
    }
}
