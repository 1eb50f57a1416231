//! What the benchmarks share: CPU time from /proc and the best wall time of repeated calls.

use std::time::Instant;

/// (own CPU, children's CPU) in seconds, from /proc/self/stat.
pub fn cpu_seconds() -> (f64, f64) {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which may hold spaces) in parentheses.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(f64::NAN))
        .collect();
    // rest[0] is field 3 (state): utime 14, stime 15, cutime 16, cstime 17.
    let tick = |i: usize| f.get(i - 3).copied().unwrap_or(f64::NAN) / 100.0;
    (tick(14) + tick(15), tick(16) + tick(17))
}

/// Best wall time per call of `f` over `repeats` calls (after one warm-up).
pub fn best<T>(repeats: usize, mut f: impl FnMut() -> T) -> f64 {
    std::hint::black_box(f());
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let start = Instant::now();
        std::hint::black_box(f());
        best = best.min(start.elapsed().as_secs_f64());
    }
    best
}
