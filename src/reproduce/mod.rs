//! `vocesc reproduce`: run every scenario, evaluate the paper's claims on the measured numbers,
//! and write `REPORT.md`. Verdicts are computed, never written by hand: a claim that does not
//! hold says so.
//!
//! The steps live in their own modules: `jobs` runs the scenarios in parallel, `claims` judges
//! the paper's claims on the results, `markdown` renders the report.

mod claims;
mod jobs;
mod markdown;
pub mod orbit;
pub mod validity;

use std::path::{Path, PathBuf};
use std::time::Instant;

use vocesc_core::baseline::Variant;
use vocesc_core::compare::Comparison;
use vocesc_core::model::Model;
use vocesc_core::simulate::Run;

use crate::error::{Error, Result};

pub use claims::{FAR_LOWER_RIPPLE, NEAR_ZERO_CONTROL};
pub use jobs::Progress;
pub use markdown::markdown;

/// One evaluated claim.
#[derive(Clone, Debug)]
pub struct Claim {
    /// Where the paper makes it.
    pub source: &'static str,
    /// The claim.
    pub text: String,
    /// The numbers it was judged on.
    pub measured: String,
    /// The rule applied.
    pub criterion: String,
    /// `Some(true)` holds, `Some(false)` does not, `None` could not be evaluated (and why is in
    /// `measured`).
    pub holds: Option<bool>,
    /// For a claim judged against a band: its verdict with the band at 2%, 5% (the one in
    /// `holds`) and 10% (the bands of `claims::BANDS`), so a verdict at the edge of its band shows.
    pub bands: Option<[bool; 3]>,
    /// The evidence decides neither way (`holds` is `None`): a settling claim whose stay in the
    /// band is too short for [`crate::settle`]'s rule; `measured` says why.
    pub undetermined: bool,
}

impl Claim {
    /// "holds", "does not hold", "undetermined" or "not evaluated".
    pub fn verdict(&self) -> &'static str {
        match self.holds {
            Some(true) => "holds",
            Some(false) => "does not hold",
            None if self.undetermined => "undetermined",
            None => "not evaluated",
        }
    }
}

/// Result of one scenario (one model file).
pub struct Scenario {
    /// File stem: names the scenario's output folder and its section of the report.
    pub stem: String,
    /// The model (if it loaded).
    pub model: Option<Model>,
    /// The simulate run, or why it failed.
    pub run: std::result::Result<Run, String>,
    /// Comparisons by variant (paper first), for models with a baseline.
    pub comparisons: Vec<(Variant, std::result::Result<Comparison, String>)>,
}

impl Scenario {
    /// The model's `name` (what claims look scenarios up by), if the model loaded.
    pub fn name(&self) -> Option<&str> {
        self.model.as_ref().map(|m| m.name.as_str())
    }
}

/// The whole reproduction.
pub struct Report {
    /// Scenarios in file-name order.
    pub scenarios: Vec<Scenario>,
    /// Evaluated claims.
    pub claims: Vec<Claim>,
    /// Wall time of all runs (s).
    pub seconds: f64,
    /// The flapper's validity map ([`validity`]), if the models folder has the flapper.
    pub validity: Option<std::result::Result<validity::Validity, String>>,
    /// The flappers' exact periodic orbits ([`orbit`]), by scenario stem.
    pub orbits: Vec<(String, std::result::Result<orbit::Orbits, String>)>,
}

/// Run every `*.toml` in `models_dir`, writing per-scenario outputs under `out`, and evaluate the
/// claims. `progress(done, total, what)` is called as jobs finish.
pub fn reproduce(models_dir: &Path, out: &Path, progress: &Progress<'_>) -> Result<Report> {
    let start = Instant::now();
    let mut scenarios: Vec<Scenario> = model_files(models_dir)?
        .iter()
        .map(|f| load_scenario(f))
        .collect();
    jobs::run_all(&mut scenarios, out, progress);
    let claims = claims::evaluate(&scenarios);
    let validity = scenarios
        .iter()
        .find(|s| s.name() == Some(validity::MODEL))
        .map(|s| validity::run(&models_dir.join(format!("{}.toml", s.stem)), out, &s.stem));
    let orbits = scenarios
        .iter()
        .filter(|s| s.name().is_some_and(|n| orbit::MODELS.contains(&n)))
        .map(|s| {
            let file = models_dir.join(format!("{}.toml", s.stem));
            (s.stem.clone(), orbit::run(&file, &s.stem))
        })
        .collect();
    Ok(Report {
        scenarios,
        claims,
        seconds: start.elapsed().as_secs_f64(),
        validity,
        orbits,
    })
}

/// The `*.toml` files in `dir`, sorted so scenarios (and the report) come in file-name order.
fn model_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|source| Error::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::NoModelFiles {
            dir: dir.to_path_buf(),
        });
    }
    Ok(files)
}

/// A scenario before its runs: the model, or why it did not load (which then stands as the
/// scenario's run failure, so the report shows it).
fn load_scenario(file: &Path) -> Scenario {
    let stem = file
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let (model, run) = match Model::load(file) {
        Ok(m) => (Some(m), Err("not run".to_string())),
        Err(e) => (None, Err(e.to_string())),
    };
    Scenario {
        stem,
        model,
        run,
        comparisons: Vec::new(),
    }
}
