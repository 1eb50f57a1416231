//! Min/max decimation: thins a long series to a few points per pixel column
//! while keeping the envelope a reader would see at full resolution.

/// The min/max-per-column decimation used by render, exposed for tests: returns (t, y) with at most 2*columns points, preserving the global min and max of y and the first and last t.
///
/// Inputs of at most `2 * columns` points are returned unchanged (truncated
/// to the shorter of `t` and `y`). Longer inputs keep their first and last
/// finite points plus, for each of `columns - 1` equal-width time bins over
/// the rest, the point with the smallest and the point with the largest `y`;
/// the kept points stay in their original order. Points with a non-finite
/// `t` or `y` are dropped from long inputs. `columns` below 2 is treated as 2.
pub fn decimate(t: &[f64], y: &[f64], columns: usize) -> (Vec<f64>, Vec<f64>) {
    let n = t.len().min(y.len());
    let columns = columns.max(2);
    if n <= columns.saturating_mul(2) {
        return (t[..n].to_vec(), y[..n].to_vec());
    }
    let finite = |i: &usize| t[*i].is_finite() && y[*i].is_finite();
    let (first, last) = match ((0..n).find(finite), (0..n).rev().find(finite)) {
        (Some(f), Some(l)) => (f, l),
        _ => return (Vec::new(), Vec::new()),
    };
    let mut keep = Vec::with_capacity(2 * columns);
    keep.push(first);
    keep.push(last);
    for (lo, hi) in bin_extrema(t, y, (first, last), columns - 1)
        .into_iter()
        .flatten()
    {
        keep.push(lo);
        keep.push(hi);
    }
    keep.sort_unstable();
    keep.dedup();
    keep.iter().map(|&i| (t[i], y[i])).unzip()
}

/// Splits the time span of the finite points `first..=last` into `bins`
/// equal-width bins and returns, per bin, the indices of the point with the
/// smallest and of the point with the largest `y` among the finite points
/// strictly between `first` and `last` (`None` for an empty bin). The ends
/// are left out because the caller keeps them anyway.
fn bin_extrema(
    t: &[f64],
    y: &[f64],
    (first, last): (usize, usize),
    bins: usize,
) -> Vec<Option<(usize, usize)>> {
    let finite = |i: &usize| t[*i].is_finite() && y[*i].is_finite();
    let (t_min, t_max) = (first..=last)
        .filter(finite)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), i| {
            (lo.min(t[i]), hi.max(t[i]))
        });
    let span = t_max - t_min;
    // Per bin: (index of min y, index of max y).
    let mut extrema: Vec<Option<(usize, usize)>> = vec![None; bins];
    for i in (first + 1..last).filter(finite) {
        let frac = if span > 0.0 && span.is_finite() {
            (t[i] - t_min) / span
        } else {
            0.0
        };
        // Float-to-int casts saturate, so this stays in 0..bins.
        let b = ((frac * bins as f64) as usize).min(bins - 1);
        extrema[b] = Some(match extrema[b] {
            None => (i, i),
            Some((lo, hi)) => (
                if y[i] < y[lo] { i } else { lo },
                if y[i] > y[hi] { i } else { hi },
            ),
        });
    }
    extrema
}

/// Decimates one series (`t`, `y`, finite points only) for a plot `plot_w`
/// pixels wide spanning `x_range`, as the points to draw.
///
/// A series covering only part of the x range gets the matching share of
/// the columns, so short series are not thinned harder than long ones.
pub(super) fn decimated(t: &[f64], y: &[f64], x_range: (f64, f64), plot_w: u32) -> Vec<(f64, f64)> {
    let (lo, hi) = t
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &t| {
            (lo.min(t), hi.max(t))
        });
    let frac = ((hi - lo) / (x_range.1 - x_range.0)).clamp(0.0, 1.0);
    let frac = if frac.is_finite() { frac } else { 1.0 };
    let columns = (f64::from(plot_w) * frac).ceil() as usize;
    let (t, y) = decimate(t, y, columns.max(2));
    t.into_iter().zip(y).collect()
}

/// Whether a polyline turns back on itself at a large share of its points, as a min/max envelope
/// of an oscillation does (a smooth curve turns at a handful of extrema).
pub(super) fn zigzags(points: &[(f64, f64)]) -> bool {
    let turns = points
        .windows(3)
        .filter(|w| (w[1].1 - w[0].1) * (w[2].1 - w[1].1) < 0.0)
        .count();
    turns * 4 > points.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random values in [-1, 1).
    fn noise(n: usize, seed: u64) -> Vec<f64> {
        let mut state = seed;
        (0..n)
            .map(|_| {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
            })
            .collect()
    }

    #[test]
    fn decimate_is_identity_when_short() {
        let t = vec![0.0, 1.0, 2.0, 3.0, f64::NAN];
        let y = vec![5.0, -1.0, 2.0, 7.0, 1.0];
        let (dt, dy) = decimate(&t, &y, 3);
        assert_eq!(dt.len(), 5);
        assert!(dt[..4] == t[..4] && dt[4].is_nan());
        assert_eq!(dy, y);
        // Unequal lengths: truncated to the shorter one.
        let (dt, dy) = decimate(&t, &y[..2], 3);
        assert_eq!((dt, dy), (vec![0.0, 1.0], vec![5.0, -1.0]));
    }

    #[test]
    fn decimate_keeps_ends_extrema_order_and_bound() {
        let n = 10_007;
        let t: Vec<f64> = (0..n).map(|i| 0.5 + i as f64 * 0.01).collect();
        let y = noise(n, 7);
        let (g_min, g_max) = y
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        for columns in [0, 1, 2, 3, 10, 137, 1000] {
            let (dt, dy) = decimate(&t, &y, columns);
            assert_eq!(dt.len(), dy.len());
            assert!(dt.len() <= 2 * columns.max(2), "{columns}: {}", dt.len());
            assert_eq!(dt[0], t[0]);
            assert_eq!(dt[dt.len() - 1], t[n - 1]);
            assert!(dy.contains(&g_min) && dy.contains(&g_max), "{columns}");
            assert!(dt.windows(2).all(|w| w[0] < w[1]), "time order, {columns}");
            // Every kept point is an original sample.
            for (a, b) in dt.iter().zip(&dy) {
                let i = ((a - 0.5) / 0.01).round() as usize;
                assert_eq!(y[i], *b);
            }
        }
        // With enough columns, both extremes of each column are kept.
        let (dt, _) = decimate(&t, &y, 1000);
        assert!(dt.len() > 1900, "{}", dt.len());
    }

    #[test]
    fn decimate_keeps_each_column_envelope() {
        // Alternating +1/-1 with a slowly growing amplitude: every column
        // must show both signs.
        let n = 20_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let y: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 } * (1.0 + i as f64 * 1e-4))
            .collect();
        let (dt, dy) = decimate(&t, &y, 100);
        for c in 0..99 {
            let lo = 1.0 + c as f64 * (n - 1) as f64 / 99.0;
            let hi = 1.0 + (c + 1) as f64 * (n - 1) as f64 / 99.0;
            let col: Vec<f64> = dt
                .iter()
                .zip(&dy)
                .filter(|(t, _)| **t >= lo && **t < hi - 1.0)
                .map(|(_, y)| *y)
                .collect();
            assert!(
                col.iter().any(|v| *v > 0.9) && col.iter().any(|v| *v < -0.9),
                "{c}"
            );
        }
    }

    #[test]
    fn decimate_skips_non_finite_points_of_long_input() {
        let n = 5000;
        let mut t: Vec<f64> = (0..n).map(|i| i as f64).collect();
        let mut y = noise(n, 3);
        t[0] = f64::NAN;
        y[1234] = f64::INFINITY;
        y[n - 1] = f64::NAN;
        let (dt, dy) = decimate(&t, &y, 50);
        assert!(dt.iter().chain(&dy).all(|v| v.is_finite()));
        assert_eq!(dt[0], 1.0);
        assert_eq!(dt[dt.len() - 1], (n - 2) as f64);
        let all_nan = vec![f64::NAN; 1000];
        assert_eq!(decimate(&all_nan, &all_nan, 10), (vec![], vec![]));
    }

    #[test]
    fn decimate_million_point_sine_spans_unit_range() {
        let n = 1_000_000;
        let t: Vec<f64> = (0..n).map(|i| i as f64 * 1e-4).collect();
        let y: Vec<f64> = t.iter().map(|t| (7.0 * t).sin()).collect();
        let (dt, dy) = decimate(&t, &y, 1000);
        assert!(dt.len() <= 2000);
        let max = dy.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let min = dy.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            (max - 1.0).abs() < 1e-3 && (min + 1.0).abs() < 1e-3,
            "{min} {max}"
        );
        assert_eq!((dt[0], dt[dt.len() - 1]), (t[0], t[n - 1]));
    }
}
