//! The merged sample times of a run, computed on demand (only the output times are stored), and
//! the ring that keeps the metric grid's last samples.

use super::{output_times, RunOptions, METRIC_SAMPLES_PER_PERIOD};
use crate::integrate::Trajectory;

/// The output times and the metric grid of a run, merged in time order (an output time first
/// when the two are equal, as [`run_sampled`] merges them) and computed on demand: only the
/// output times are stored, with their places in the merged order.
///
/// The integrator reads the times in order (validation, then sampling), so [`RunGrid::locate`]
/// starts from where the last call ended (`hint`) and is O(1) per call then; a far jump falls
/// back to a binary search. The hint is per grid, so each thread of a run has its own grid
/// (a clone: only the output times are stored).
#[derive(Clone)]
pub(super) struct RunGrid {
    pub(super) output: Vec<f64>,
    /// `place[i]`: the index of output time i in the merged order.
    pub(super) place: Vec<usize>,
    t_end: f64,
    dt: f64,
    /// The metric grid is t_end − (k_max − j)·dt, j = 0..=k_max ([`metric_times`]).
    k_max: usize,
    /// The number of output times placed before the merged index of the last call.
    hint: std::cell::Cell<usize>,
    /// The merged times themselves, for a short run ([`RunGrid::with_merged`]): then a time is
    /// read by index, not located.
    merged: Option<std::sync::Arc<[f64]>>,
}

impl RunGrid {
    pub(super) fn new(options: &RunOptions) -> Self {
        let output = output_times(options.t_end, options.samples);
        let t_end = options.t_end;
        let dt = options.period() / METRIC_SAMPLES_PER_PERIOD as f64;
        let k_max = (t_end / dt).floor() as usize;
        let mut g = RunGrid {
            output,
            place: Vec::new(),
            t_end,
            dt,
            k_max,
            hint: std::cell::Cell::new(0),
            merged: None,
        };
        // Metric times strictly before each output time: the grid is non-decreasing in j and
        // the output times are sorted, so one walk counts them all.
        let mut before = 0;
        g.place = (0..g.output.len())
            .map(|i| {
                let s = g.output[i];
                while before <= g.k_max && g.fine(before) < s {
                    before += 1;
                }
                i + before
            })
            .collect();
        g
    }

    /// The grid with its merged times stored (`len()` values), as [`SampleTimes::at`] gives
    /// them; for a run short enough that they fit beside its other buffers.
    ///
    /// [`SampleTimes::at`]: crate::integrate::SampleTimes::at
    pub(super) fn with_merged(mut self) -> Self {
        let len = self.output.len() + self.fine_len();
        let mut times = Vec::with_capacity(len);
        let mut i = 0;
        for m in 0..len {
            if self.place.get(i) == Some(&m) {
                times.push(self.output[i]);
                i += 1;
            } else {
                times.push(self.fine(m - i));
            }
        }
        self.merged = Some(times.into());
        self
    }

    pub(super) fn fine(&self, j: usize) -> f64 {
        self.t_end - (self.k_max - j) as f64 * self.dt
    }

    pub(super) fn fine_len(&self) -> usize {
        self.k_max + 1
    }

    /// Output index of merged sample `m`, or the metric-grid index.
    pub(super) fn locate(&self, m: usize) -> Result<usize, usize> {
        // `before`: the number of output times whose place is below m (`place` is strictly
        // increasing): a few steps from the last call's, else a binary search.
        let len = self.place.len();
        let mut before = self.hint.get().min(len);
        // Most calls: m is the one after the last, and the hint is right as it is.
        let below = before == 0 || self.place[before - 1] < m;
        if below && (before == len || self.place[before] >= m) {
            return if self.place.get(before) == Some(&m) {
                Ok(before)
            } else {
                Err(m - before)
            };
        }
        let mut found = false;
        for _ in 0..4 {
            if before > 0 && self.place[before - 1] >= m {
                before -= 1;
            } else if before < len && self.place[before] < m {
                before += 1;
            } else {
                found = true;
                break;
            }
        }
        if !found {
            before = self.place.partition_point(|&p| p < m);
        }
        self.hint.set(before);
        if self.place.get(before) == Some(&m) {
            Ok(before)
        } else {
            Err(m - before)
        }
    }
}

impl crate::integrate::SampleTimes for RunGrid {
    fn len(&self) -> usize {
        self.output.len() + self.fine_len()
    }
    #[inline]
    fn at(&self, m: usize) -> f64 {
        if let Some(times) = &self.merged {
            return times[m];
        }
        match self.locate(m) {
            Ok(i) => self.output[i],
            Err(j) => self.fine(j),
        }
    }
}

/// The last `cap` samples of the metric grid, in a ring.
pub(super) struct FineTail {
    cap: usize,
    traj: Trajectory,
    next: usize,
}

impl FineTail {
    pub(super) fn new(dim: usize, cap: usize, total: usize) -> Self {
        let mut traj = Trajectory::new(dim);
        let keep = cap.min(total);
        traj.t.reserve_exact(keep);
        traj.x.reserve_exact(keep * dim);
        FineTail { cap, traj, next: 0 }
    }

    #[inline]
    pub(super) fn push(&mut self, t: f64, x: &[f64]) {
        if self.cap == 0 {
            return;
        }
        if self.traj.len() < self.cap {
            self.traj.t.push(t);
            self.traj.x.extend_from_slice(x);
        } else {
            let d = self.traj.dim;
            self.traj.t[self.next] = t;
            self.traj.x[self.next * d..(self.next + 1) * d].copy_from_slice(x);
            self.next = (self.next + 1) % self.cap;
        }
    }

    pub(super) fn into_trajectory(mut self) -> Trajectory {
        let d = self.traj.dim;
        self.traj.t.rotate_left(self.next);
        self.traj.x.rotate_left(self.next * d);
        self.traj
    }
}
