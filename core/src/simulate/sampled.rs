//! One system integrated on the output times and the metric grid merged, each sample put in its
//! own list as it is computed.

use std::time::Instant;

use super::{Sampled, METRIC_SAMPLES_PER_PERIOD};
use crate::integrate::{IntegrateError, Options, Trajectory};

/// Output sample times: `samples` evenly spaced points on [0, t_end].
pub fn output_times(t_end: f64, samples: usize) -> Vec<f64> {
    let last = (samples - 1) as f64;
    (0..samples)
        .map(|i| {
            if i + 1 == samples {
                t_end
            } else {
                t_end * i as f64 / last
            }
        })
        .collect()
}

/// The metric grid: spacing T/128 ending exactly at t_end.
pub fn metric_times(t_end: f64, period: f64) -> Vec<f64> {
    let dt = period / METRIC_SAMPLES_PER_PERIOD as f64;
    let k = (t_end / dt).floor() as usize;
    (0..=k).map(|i| t_end - (k - i) as f64 * dt).collect()
}

/// How one integration ended: it reached its last sample, or it stopped early (diverged at a
/// time, step size underflow, step limit) and keeps what it computed before. Simulate, compare
/// and verify all read their runs through this.
#[derive(Debug)]
pub enum Outcome {
    /// Every sample was computed.
    Completed(Sampled),
    /// The integrator stopped at the time its error names.
    Stopped {
        /// Why and when.
        error: IntegrateError,
        /// The samples computed before.
        partial: Sampled,
    },
}

impl Outcome {
    /// The samples, complete or partial.
    pub fn sampled(&self) -> &Sampled {
        match self {
            Outcome::Completed(s) | Outcome::Stopped { partial: s, .. } => s,
        }
    }

    /// Why it stopped, if it did.
    pub fn error(&self) -> Option<&IntegrateError> {
        match self {
            Outcome::Completed(_) => None,
            Outcome::Stopped { error, .. } => Some(error),
        }
    }

    /// The samples and, if the run stopped early, why.
    pub fn into_parts(self) -> (Sampled, Option<IntegrateError>) {
        match self {
            Outcome::Completed(s) => (s, None),
            Outcome::Stopped { error, partial } => (partial, Some(error)),
        }
    }
}

/// Integrate `sys` on the union of the two time grids, each sample put in its own list as it
/// is computed.
pub fn run_sampled<S: crate::integrate::OdeSystem + ?Sized>(
    sys: &mut S,
    x0: &[f64],
    output: &[f64],
    fine: &[f64],
    opts: &Options,
) -> Outcome {
    // Merge the two sorted grids, remembering which list each time came from.
    let mut times = Vec::with_capacity(output.len() + fine.len());
    let mut from_output = Vec::with_capacity(times.capacity());
    let (mut i, mut j) = (0, 0);
    while i < output.len() || j < fine.len() {
        if j >= fine.len() || (i < output.len() && output[i] <= fine[j]) {
            times.push(output[i]);
            from_output.push(true);
            i += 1;
        } else {
            times.push(fine[j]);
            from_output.push(false);
            j += 1;
        }
    }
    let mut sink = SplitSink {
        from_output: &from_output,
        k: 0,
        output: Trajectory::new(sys.dim()),
        fine: Trajectory::new(sys.dim()),
    };
    let start = Instant::now();
    let result = crate::integrate::integrate_into(sys, 0.0, x0, times.as_slice(), opts, &mut sink);
    let seconds = start.elapsed().as_secs_f64();
    match result {
        Ok(stats) => Outcome::Completed(Sampled {
            output: sink.output,
            fine: sink.fine,
            stats,
            seconds,
        }),
        Err(e) => {
            // As `integrate` reports it: the error holds every sample in merged order, and
            // an error before any sampling (bad input) leaves both lists empty.
            let e = match e.partial() {
                Some(_) => e.with_partial(sink.merged()),
                None => e,
            };
            let (output, fine) = match e.partial() {
                Some(_) => (sink.output, sink.fine),
                None => Default::default(),
            };
            let partial = Sampled {
                output,
                fine,
                stats: e.stats().unwrap_or_default(),
                seconds,
            };
            Outcome::Stopped { error: e, partial }
        }
    }
}

/// [`run_sampled`]'s samples, each put in its list (output or metric grid) as it is computed.
pub(super) struct SplitSink<'a> {
    from_output: &'a [bool],
    k: usize,
    output: Trajectory,
    fine: Trajectory,
}

impl SplitSink<'_> {
    /// The samples so far in their merged order.
    fn merged(&self) -> Trajectory {
        let dim = self.output.dim;
        let mut all = Trajectory::new(dim);
        let (mut i, mut j) = (0, 0);
        for &out in &self.from_output[..self.k] {
            let (list, at) = if out {
                i += 1;
                (&self.output, i - 1)
            } else {
                j += 1;
                (&self.fine, j - 1)
            };
            all.t.push(list.t[at]);
            all.x.extend_from_slice(list.row(at));
        }
        all
    }
}

impl crate::integrate::Sink for SplitSink<'_> {
    fn reserve(&mut self, dim: usize, samples: usize) -> std::result::Result<(), IntegrateError> {
        let outputs = self.from_output.iter().filter(|&&o| o).count();
        // The same checks, and errors, as one trajectory of all the samples.
        samples
            .checked_mul(dim)
            .ok_or(IntegrateError::OutputOverflow { samples, dim })?;
        for (list, len) in [
            (&mut self.output, outputs),
            (&mut self.fine, samples - outputs),
        ] {
            *list = Trajectory::new(dim);
            list.t
                .try_reserve_exact(len)
                .and_then(|_| list.x.try_reserve_exact(len * dim))
                .map_err(|error| IntegrateError::Allocation { samples, error })?;
        }
        Ok(())
    }

    fn sample(&mut self, t: f64, x: &[f64]) {
        let list = if self.from_output[self.k] {
            &mut self.output
        } else {
            &mut self.fine
        };
        list.push(t, x);
        self.k += 1;
    }
}
