//! The full loop and its averaged system integrated together, serially for a short run and on
//! two threads otherwise, the full loop's q streamed to the averaged side for their deviation.

use std::time::Instant;

use super::grid::{FineTail, RunGrid};
use super::progress::{Probed, FULL_LOOP_SHARE};
use super::{RunOptions, Sampled};
use crate::average::{Autonomous, AveragedField};
use crate::esc::ClosedLoop;
use crate::integrate::{IntegrateError, Options, Trajectory};
use crate::metrics;
use crate::model::Model;

/// How one side of a pair run failed: the error and its output samples so far (large, but
/// made at most twice a run).
pub(super) enum PairFailure {
    Full(IntegrateError, Trajectory),
    Averaged(IntegrateError, Trajectory),
}

/// Both systems of a run, each with its share of the metrics.
pub(super) struct Pair {
    pub(super) full: Side,
    pub(super) averaged: Side,
}

/// One side of a pair run.
type Side = std::result::Result<(Sampled, metrics::MetricStream), PairFailure>;

/// Metric-grid samples of q sent from the full loop to the averaged system per message.
const DEVIATION_CHUNK: usize = 1024;

/// Integrate the full loop (on a second thread) and the averaged system (on this one) at once
/// over `grid`, each sample consumed as it is produced: output samples kept, metric-grid samples
/// fed to the metrics and kept in a [`FineTail`]; the full loop's q at each grid time goes to
/// the averaged side through a bounded channel, for the deviation between the two.
#[allow(clippy::too_many_arguments, clippy::result_large_err)]
pub(super) fn run_pair(
    model: &Model,
    options: &RunOptions,
    grid: &RunGrid,
    sys: &mut ClosedLoop,
    averaged: &mut dyn AveragedField,
    x0: &[f64],
    averaged_opts: &Options,
) -> Pair {
    let n = model.n();
    // A short run's full-loop q on the whole metric grid fits in a few MB: both systems then
    // run one after the other on this thread, the channel holding every chunk (no thread to
    // start, no handing over). A longer run uses a second thread and a bounded channel.
    let serial =
        n > 0 && grid.fine_len().saturating_mul(n) <= SERIAL_GRID_VALUES && !threads_forced();
    let capacity = if serial {
        // One chunk per DEVIATION_CHUNK grid samples: the full side never waits.
        grid.fine_len() / DEVIATION_CHUNK + 2
    } else {
        4
    };
    let (send, receive) = std::sync::mpsc::sync_channel::<Vec<f64>>(capacity);
    // The grid remembers where it was last read, so each thread reads its own.
    let full_grid = grid.clone();
    {
        let full_side = move || {
            let grid = &full_grid;
            let control = ClosedLoop::new(model).expect("built once already");
            let mut stream = metrics::MetricStream::new(model);
            let mut probed = Probed {
                inner: &mut *sys,
                progress: &options.progress,
                offset: 0.0,
                weight: FULL_LOOP_SHARE,
                t_end: options.t_end,
                calls: 0,
            };
            let mut sink = PairSink::new(grid, x0.len(), options.fine_kept);
            let mut chunk = Vec::with_capacity(DEVIATION_CHUNK * n);
            let mut connected = true;
            let start = Instant::now();
            let result = crate::integrate::integrate_into(
                &mut probed,
                0.0,
                x0,
                grid,
                &options.integrator_options(),
                &mut |t: f64, x: &[f64]| {
                    if sink.sample(t, x) {
                        stream.full(t, x, &mut |t, x, u| control.control(t, x, u));
                        if connected {
                            for &q in &x[..n] {
                                chunk.push(q);
                            }
                            if chunk.len() == DEVIATION_CHUNK * n {
                                let full_chunk = std::mem::replace(
                                    &mut chunk,
                                    Vec::with_capacity(DEVIATION_CHUNK * n),
                                );
                                // The averaged side stopped (it failed): keep integrating.
                                connected = send.send(full_chunk).is_ok();
                            }
                        }
                    }
                },
            );
            if connected && !chunk.is_empty() {
                let _ = send.send(chunk);
            }
            drop(send);
            let seconds = start.elapsed().as_secs_f64();
            match result {
                Ok(stats) => Ok((sink.into_sampled(stats, seconds), stream)),
                Err(e) => Err(PairFailure::Full(e, sink.output)),
            }
        };
        let averaged_side = || {
            let mut plant = ClosedLoop::new(model).expect("built once already");
            let mut stream = metrics::MetricStream::new(model);
            let mut auto = Autonomous(&mut *averaged);
            let mut sink = PairSink::new(grid, x0.len(), options.fine_kept);
            // The chunk of the full loop's q being read, and where.
            let (mut pending, mut read) = (Vec::<f64>::new(), 0);
            let start = Instant::now();
            let result = crate::integrate::integrate_into(
                &mut auto,
                0.0,
                x0,
                grid,
                averaged_opts,
                &mut |t: f64, x: &[f64]| {
                    let _ = t;
                    if sink.sample(t, x) {
                        stream.averaged(x, plant.plant_mut());
                        if read == pending.len() {
                            if let Ok(c) = receive.recv() {
                                (pending, read) = (c, 0);
                            }
                        }
                        // Chunks hold whole samples of n values.
                        if let Some(q) = pending.get(read..read + n) {
                            stream.deviation(q, x);
                            read += n;
                        }
                    }
                },
            );
            drop(receive);
            let seconds = start.elapsed().as_secs_f64();
            match result {
                Ok(stats) => Ok((sink.into_sampled(stats, seconds), stream)),
                Err(e) => Err(PairFailure::Averaged(e, sink.output)),
            }
        };
        let (full, averaged) = if serial {
            let full = full_side();
            (full, averaged_side())
        } else {
            std::thread::scope(|scope| {
                let full = scope.spawn(full_side);
                let averaged = averaged_side();
                (full.join().expect("the full loop's thread"), averaged)
            })
        };
        Pair { full, averaged }
    }
}

/// Most full-loop values (metric-grid samples × n) of a run whose two systems run one after
/// the other ([`run_pair`]): 2^20 (8 MB, a 25 s mass_spring run at ω = 50 needs 25,466).
pub(super) const SERIAL_GRID_VALUES: usize = 1 << 20;

/// One system's samples in the merged order of a [`RunGrid`]: output samples kept, metric-grid
/// samples kept in a [`FineTail`].
pub(super) struct PairSink<'a> {
    grid: &'a RunGrid,
    m: usize,
    next_output: usize,
    pub(super) output: Trajectory,
    fine: FineTail,
}

impl<'a> PairSink<'a> {
    pub(super) fn new(grid: &'a RunGrid, dim: usize, fine_kept: usize) -> Self {
        let mut output = Trajectory::new(dim);
        output.t.reserve_exact(grid.output.len());
        output.x.reserve_exact(grid.output.len() * dim);
        PairSink {
            grid,
            m: 0,
            next_output: 0,
            output,
            fine: FineTail::new(dim, fine_kept, grid.fine_len()),
        }
    }

    /// Take the next sample; true when it is on the metric grid.
    #[inline]
    fn sample(&mut self, t: f64, x: &[f64]) -> bool {
        let m = self.m;
        self.m += 1;
        if self.grid.place.get(self.next_output) == Some(&m) {
            self.next_output += 1;
            self.output.t.push(t);
            self.output.x.extend_from_slice(x);
            false
        } else {
            self.fine.push(t, x);
            true
        }
    }

    fn into_sampled(self, stats: crate::integrate::Stats, seconds: f64) -> Sampled {
        Sampled {
            output: self.output,
            fine: self.fine.into_trajectory(),
            stats,
            seconds,
        }
    }
}

/// Whether a test asks even a short run to use two threads (never outside tests).
#[cfg(not(test))]
fn threads_forced() -> bool {
    false
}

#[cfg(test)]
fn threads_forced() -> bool {
    super::tests::FORCE_THREADS.with(|f| f.get())
}
