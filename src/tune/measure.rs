//! What a full-loop run of a candidate measured ([`Measured`]): settling time (held to the
//! settling rule of `crate::settle`), ripple and peak force.

use crate::settle::{self, Slowest};

/// What a full-loop run measured.
#[derive(Clone, Debug)]
pub struct Measured {
    /// Settling time (None: not settled by t_end; also when the run failed).
    pub settle: Option<f64>,
    /// Largest peak-to-peak ripple over the coordinates over the last period.
    pub ripple: f64,
    /// Peak |u_i| at the output samples.
    pub force: f64,
    /// Why the run failed, if it did.
    pub failure: Option<String>,
}

/// The measured values of a completed run.
pub fn measured(run: &vocesc_core::Run) -> Measured {
    measured_with(run, &Slowest::of(&run.model, run.options.average_nodes))
}

/// [`measured`], its settling time held to the rule with the slowest mode `slowest`.
pub fn measured_with(run: &vocesc_core::Run, slowest: &Slowest) -> Measured {
    let n = run.model.n();
    let law = match vocesc_core::EscLaw::from_model(&run.model) {
        Ok(l) => l,
        Err(e) => {
            return Measured {
                settle: None,
                ripple: f64::INFINITY,
                force: f64::INFINITY,
                failure: Some(e.to_string()),
            }
        }
    };
    let out = &run.full.output;
    let mut force = 0.0f64;
    for r in 0..out.len() {
        let row = out.row(r);
        let d = law.dither(out.t[r]);
        for i in 0..n {
            force = force.max(law.force(i, row[2 * n], d).abs());
        }
    }
    // A settling time counts only when the settling rule accepts it (src/settle.rs).
    Measured {
        settle: settle::proven(
            run.metrics.settling_time,
            run.options.t_end,
            run.options.period(),
            slowest,
        ),
        ripple: run.metrics.ripple.iter().copied().fold(0.0, f64::max),
        force,
        failure: None,
    }
}
