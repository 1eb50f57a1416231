//! A run's progress, shared with a display thread, and the wrapper that advances it from inside
//! the integrator's right-hand side calls.

/// The fraction of a run done, written by the simulator and read by a display (another thread).
/// Every clone shares one counter; comparing two is always equal (it is not a setting).
#[derive(Clone, Debug, Default)]
pub struct Progress(std::sync::Arc<std::sync::atomic::AtomicU64>);

impl PartialEq for Progress {
    fn eq(&self, _: &Progress) -> bool {
        true
    }
}

impl Progress {
    /// The fraction done, in [0, 1].
    pub fn fraction(&self) -> f64 {
        f64::from_bits(self.0.load(std::sync::atomic::Ordering::Relaxed))
    }

    pub(super) fn set(&self, f: f64) {
        self.0.store(
            f.clamp(0.0, 1.0).to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    /// Move forward to `f` (never back: a system integrated again does not rewind the display).
    /// Non-negative f64s order as their bits do.
    fn advance(&self, f: f64) {
        self.0.fetch_max(
            f.clamp(0.0, 1.0).to_bits(),
            std::sync::atomic::Ordering::Relaxed,
        );
    }
}

/// An ODE system that reports its time to a [`Progress`] every 4096 right-hand sides, as the
/// fraction `offset + weight·t/t_end`.
pub(super) struct Probed<'a, S: ?Sized> {
    pub(super) inner: &'a mut S,
    pub(super) progress: &'a Progress,
    pub(super) offset: f64,
    pub(super) weight: f64,
    pub(super) t_end: f64,
    pub(super) calls: u32,
}

impl<S: crate::integrate::OdeSystem + ?Sized> crate::integrate::OdeSystem for Probed<'_, S> {
    fn dim(&self) -> usize {
        self.inner.dim()
    }
    fn rhs(&mut self, t: f64, x: &[f64], dx: &mut [f64]) {
        self.calls = self.calls.wrapping_add(1);
        if self.calls.is_multiple_of(4096) {
            self.progress
                .advance(self.offset + self.weight * t / self.t_end);
        }
        self.inner.rhs(t, x, dx)
    }
    #[inline(always)]
    fn upcoming(&mut self, times: &[f64]) {
        self.inner.upcoming(times)
    }
}

/// Share of the progress bar given to the full loop (the averaged system, integrated alongside,
/// and the end of the run get the rest).
pub(super) const FULL_LOOP_SHARE: f64 = 0.8;
