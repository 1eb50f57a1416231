//! Tick labels: how many an axis gets, and how their values are printed.

use plotters::coord::ranged1d::Ranged;
use plotters::coord::types::RangedCoordf64;

/// How tick values are printed: enough decimals to tell neighbouring ticks
/// apart, and no more (so 0.1 + 0.2 shows as "0.3").
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct TickFormat {
    /// Digits after the decimal point (of the mantissa, when scientific).
    decimals: usize,
    /// Whether values print as `2e7` rather than `20000000`.
    scientific: bool,
}

impl TickFormat {
    /// Chooses the format for the ticks plotters places on `lo..hi` when
    /// asked for at most `n` labels.
    pub(super) fn for_range(lo: f64, hi: f64, n: usize) -> Self {
        let ticks = tick_values((lo, hi), n);
        let step = match ticks.as_slice() {
            [a, b, ..] => (b - a).abs(),
            _ => (hi - lo).abs() / n.max(1) as f64,
        };
        let max_abs = if ticks.is_empty() {
            lo.abs().max(hi.abs())
        } else {
            ticks.iter().map(|v| v.abs()).fold(0.0, f64::max)
        };
        if !(step > 0.0 && step.is_finite()) {
            return TickFormat {
                decimals: 3,
                scientific: false,
            };
        }
        // Steps are 1, 2 or 5 times a power of ten; the epsilon absorbs
        // rounding in the tick computation (0.1 may come out as 0.0999…).
        let step_exp = (step.log10() + 1e-6).floor() as i32;
        let max_exp = if max_abs > 0.0 {
            (max_abs.log10() + 1e-9).floor() as i32
        } else {
            step_exp
        };
        // Digits needed after the leading one to tell ticks apart.
        let digits = max_exp - step_exp;
        let tiny = max_abs > 0.0 && max_exp <= -4;
        if tiny || (max_exp >= 6 && digits <= 3) {
            TickFormat {
                decimals: digits.clamp(0, 12) as usize,
                scientific: true,
            }
        } else {
            TickFormat {
                decimals: (-step_exp).clamp(0, 17) as usize,
                scientific: false,
            }
        }
    }

    /// Prints one tick value.
    pub(super) fn format(self, v: f64) -> String {
        let s = if self.scientific {
            format!("{:.*e}", self.decimals, v)
        } else {
            format!("{:.*}", self.decimals, v)
        };
        let is_zero = s.trim_start_matches('-').parse::<f64>() == Ok(0.0);
        if is_zero && self.scientific {
            // "0" reads better than "0e0".
            "0".to_string()
        } else if is_zero {
            // Avoid "-0.0".
            s.trim_start_matches('-').to_string()
        } else {
            s
        }
    }
}

/// Number of y tick labels for a plot area `plot_h` pixels high.
pub(super) fn y_label_count(plot_h: u32) -> usize {
    (plot_h / 45).clamp(2, 8) as usize
}

/// Number of x tick labels for a plot area `plot_w` pixels wide.
pub(super) fn x_label_count(plot_w: u32) -> usize {
    (plot_w / 110).clamp(2, 15) as usize
}

/// The tick values plotters places on `range` when asked for at most `n`
/// labels. The mesh computes its ticks the same way, so formats and label
/// widths worked out from these match what is drawn.
pub(super) fn tick_values(range: (f64, f64), n: usize) -> Vec<f64> {
    RangedCoordf64::from(range.0..range.1).key_points(n)
}

/// The tick labels drawn on `range` with at most `n` labels in `format`.
pub(super) fn tick_labels(range: (f64, f64), n: usize, format: TickFormat) -> Vec<String> {
    tick_values(range, n)
        .into_iter()
        .map(|v| format.format(v))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_have_sensible_precision() {
        let f = TickFormat::for_range(0.0, 1.0, 11);
        assert_eq!(f.format(0.1 + 0.2), "0.3");
        assert_eq!(f.format(-1e-17), "0.0");
        let f = TickFormat::for_range(-12.0, 12.0, 5);
        assert_eq!(f.format(10.0), "10");
        let f = TickFormat::for_range(0.995, 1.005, 5);
        assert_eq!(f.format(1.0 - 1e-15), "1.000");
        let f = TickFormat::for_range(0.0, 3e7, 5);
        assert!(f.scientific && f.format(2e7) == "2e7", "{:?}", f);
        assert_eq!(f.format(0.0), "0");
        let f = TickFormat::for_range(1e9, 1e9 + 1.0, 5);
        assert_eq!(f.format(1e9 + 0.5), "1000000000.5");
        let f = TickFormat::for_range(1e-12, 2e-12, 5);
        assert_eq!(f.format(1.5e-12), "1.5e-12");
        let f = TickFormat::for_range(0.0, 2.5e-5, 5);
        assert!(f.scientific && f.format(2e-5) == "2e-5", "{:?}", f);
    }
}
