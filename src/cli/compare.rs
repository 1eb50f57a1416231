//! `vocesc compare MODEL`: the proposed ESC against the model file's `[baseline]` controller (the
//! paper's Section III.C), both runs written side by side with a comparison figure.

use std::path::PathBuf;

use anyhow::Context;
use clap::ValueEnum;
use vocesc_core::baseline::Variant;
use vocesc_core::{Model, RunOptions};

use crate::cli::failure::Failure;
use crate::cli::simulate::default_out;
use crate::files;
use crate::summary::Style;

/// Which reading of the baseline controller `compare` runs.
#[derive(Clone, Copy, ValueEnum)]
pub enum VariantArg {
    /// As the paper's text states the baseline.
    Paper,
    /// As the authors' published comparison model implements it.
    Authors,
}

/// Options of `vocesc compare`.
// The field docs are the --help text: `[..]` and `<..>` there are plain text, not links or HTML.
#[allow(rustdoc::broken_intra_doc_links, rustdoc::invalid_html_tags)]
#[derive(clap::Args)]
pub struct CompareArgs {
    /// Model file with a [baseline] section, e.g. models/compare_pendulum.toml.
    pub model: PathBuf,
    /// Output directory [default: results/<model file stem>/compare].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// End time in seconds [default: the model's simulation.t_end].
    #[arg(long, value_name = "T")]
    pub t_end: Option<f64>,
    /// Output samples [default: the model's simulation.samples].
    #[arg(long, value_name = "N")]
    pub samples: Option<usize>,
    /// Baseline variant [default: the model's baseline.variant].
    #[arg(long, value_enum)]
    pub variant: Option<VariantArg>,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run `vocesc compare`.
pub fn run(a: CompareArgs) -> Result<(), Failure> {
    let mut model = Model::load(&a.model)?;
    if let (Some(v), Some(spec)) = (a.variant, &model.baseline) {
        model.baseline = Some(spec.with_variant(match v {
            VariantArg::Paper => Variant::Paper,
            VariantArg::Authors => Variant::Authors,
        }));
    }
    let mut opts = RunOptions::from_model(&model);
    if let Some(t) = a.t_end {
        opts.t_end = t;
    }
    if let Some(n) = a.samples {
        opts.samples = n;
    }
    opts.validate()?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| default_out(&a.model).join("compare"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    if !a.quiet {
        eprintln!(
            "comparing the proposed ESC with {} on {} to t = {} s ...",
            model.baseline.as_ref().map_or("no baseline", |b| b.name()),
            model.name,
            opts.t_end
        );
    }
    let c = match vocesc_core::compare::compare(&model, &opts) {
        Ok(c) => c,
        Err(e @ vocesc_core::Error::Run { .. }) => return Err(Failure::RunFailed(e.into())),
        Err(e) => return Err(Failure::BadInput(e.into())),
    };
    let written = files::write_comparison(&c, &out)?;
    if let Err(e) = &written.figure {
        eprintln!("warning: no comparison.png: {e}");
    }
    if !a.quiet {
        print!("{}", crate::summary::compare_summary(&c, Style::detect()));
        println!("  wrote {}", files::listing(&out, &written.files()));
    }
    match &c.baseline.failure {
        Some(f) => Err(Failure::RunFailed(anyhow::anyhow!("{f}"))),
        None => Ok(()),
    }
}
