//! How the tuner's results read: numbers to four significant digits, judges and orbit verdicts in
//! words, the knobs of a case, and the header of the tuned model file.

use crate::sweep::Slot;
use crate::tune::file;
use crate::tune::knob::{bad, Knob};
use crate::tune::measure::Measured;
use crate::tune::prediction::{Judge, OrbitVerdict, Prediction};
use crate::tune::search::Tuner;

impl Judge {
    /// In words, with the largest validity indicator `validity`.
    pub fn words(&self, validity: f64) -> String {
        match self {
            Judge::Averaged => "judged by the averaged system".into(),
            Judge::Orbit => format!(
                "judged by the exact periodic orbit (averaging does not hold: largest validity \
                 indicator {})",
                sig(validity)
            ),
        }
    }
}

impl OrbitVerdict {
    /// In words, for the printed table.
    pub fn words(&self) -> String {
        match (&self.stability, &self.failure) {
            (Some(s), _) => format!(
                "exact orbit {}: max|μ| {:.6}, decay rate {} 1/s, mean offset from q* {} (band {})",
                s.words(),
                self.max_multiplier,
                sig(self.decay_rate),
                sig(self.offset),
                sig(self.band)
            ),
            (None, Some(why)) => format!("no periodic orbit found: {why}"),
            (None, None) => "no periodic orbit found".into(),
        }
    }
}

impl Tuner {
    /// The knobs' values of a case as `name = value` text.
    pub fn describe(&self, values: &[f64]) -> String {
        self.knobs
            .iter()
            .zip(values)
            .map(|(k, v)| format!("{} = {}", k.name, sig(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// The tuned model file's text for a proposal.
    pub fn tuned_text(
        &self,
        p: &Prediction,
        m: &Measured,
        command: &str,
    ) -> anyhow::Result<String> {
        let model = &self.sweep.model;
        let changed: Vec<(&Knob, f64)> = self
            .knobs
            .iter()
            .zip(p.values.iter().copied())
            .filter(|(k, v)| k.own.to_bits() != v.to_bits())
            .collect();
        let changes: Vec<(Slot, f64)> = changed.iter().map(|(k, v)| (k.slot.clone(), *v)).collect();
        let mut was: Vec<String> = changed
            .iter()
            .map(|(k, v)| format!("{} {} -> {}", k.name, sig(k.own), sig(*v)))
            .collect();
        if was.is_empty() {
            was.push("the file's own gains already meet the targets".into());
        }
        let source = match p.judge {
            Judge::Averaged => "the averaged system".to_string(),
            Judge::Orbit => format!(
                "the exact periodic orbit (averaging does not hold: largest validity indicator {})",
                sig(p.validity)
            ),
        };
        let header = format!(
            "# Tuned by `{command}`: {}.\n\
             # Predicted from {source}: settling {} s, ripple {}; measured by a full-loop \
             run: settling {} s, ripple {}.\n\
             # Everything below is the original file with those gains replaced.\n",
            was.join(", "),
            opt(p.settle),
            sig(p.ripple),
            opt(m.settle),
            sig(m.ripple),
        );
        file::tuned_text(&self.sweep.text, &header, model, &changes).map_err(bad)
    }
}

/// Four significant digits.
pub fn sig(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 || (1e-3..1e5).contains(&v.abs()) {
        let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

fn opt(v: Option<f64>) -> String {
    v.map_or("(not settled)".into(), |t| format!("{t:.3}"))
}
