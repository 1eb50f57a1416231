//! sin and cos of the dither phase ωt, the loop's most frequent call.
//!
//! The one idea: reduce x by multiples of π/2 in three exact-product pieces (Cody–Waite), then
//! evaluate the Taylor series of sin and cos on [−π/4, π/4], where nine terms of each are below
//! half an ulp. Beyond [`REDUCED_UP_TO`] the pieces are no longer exact and the platform's libm
//! answers instead.

/// Largest |x| reduced here (k = round(2x/π) < 2^20, so k times a 33-bit piece of π/2 is exact).
pub const REDUCED_UP_TO: f64 = 1.0e6;

/// π/2 = P1 + P2 + P3, P1 and P2 with 33 significant bits (fdlibm's pio2_1, pio2_2, pio2_3).
const P1: f64 = 1.570_796_326_734_125_6;
const P2: f64 = 6.077_100_506_303_966e-11;
const P3: f64 = 2.022_266_248_711_166_5e-21;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;

/// Whether x is reduced here (false for NaN and ±∞, which libm answers).
#[inline(always)]
fn in_range(x: f64) -> bool {
    x.abs() <= REDUCED_UP_TO
}

/// Adding and subtracting 1.5·2^52 rounds to the nearest integer (ties to even) without a libm
/// call (the x86-64 baseline has no rounding instruction).
const ROUND: f64 = 6_755_399_441_055_744.0;

/// The reduced argument r ∈ [−π/4, π/4] and the quadrant k (x = r + kπ/2), for |x| ≤
/// [`REDUCED_UP_TO`].
#[inline(always)]
fn reduce(x: f64) -> (f64, i64) {
    let k = (x * TWO_OVER_PI + ROUND) - ROUND;
    (((x - k * P1) - k * P2) - k * P3, k as i64)
}

/// `v` negated when `negate`, without a branch (the quadrant of ωt is not predictable).
#[inline(always)]
fn signed(v: f64, negate: bool) -> f64 {
    f64::from_bits(v.to_bits() ^ ((negate as u64) << 63))
}

/// (sin x, cos x), within about one ulp of the correctly rounded values (the tests compare
/// with libm over |x| ≤ 10⁶).
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !in_range(x) {
        return x.sin_cos();
    }
    let (r, k) = reduce(x);
    let (s, c) = (sin_series(r), cos_series(r));
    // Quadrant k mod 4 rotates (s, c) to (s, c), (c, −s), (−s, −c), (−c, s).
    let odd = k & 1 != 0;
    let (sv, cv) = if odd { (c, s) } else { (s, c) };
    (signed(sv, k & 2 != 0), signed(cv, (k + 1) & 2 != 0))
}

/// cos x ([`sin_cos`]'s second value).
#[inline]
pub fn cos(x: f64) -> f64 {
    if !in_range(x) {
        return x.cos();
    }
    let (r, k) = reduce(x);
    // Both series, then a select: cheaper than a mispredicted branch on the quadrant.
    let (s, c) = (sin_series(r), cos_series(r));
    signed(if k & 1 != 0 { s } else { c }, (k + 1) & 2 != 0)
}

/// sin x ([`sin_cos`]'s first value).
#[inline]
pub fn sin(x: f64) -> f64 {
    if !in_range(x) {
        return x.sin();
    }
    let (r, k) = reduce(x);
    let (s, c) = (sin_series(r), cos_series(r));
    signed(if k & 1 != 0 { c } else { s }, k & 2 != 0)
}

/// Taylor coefficients (−1)^j/(2j+1)! and (−1)^j/(2j)!, j = 1…8.
const S: [f64; 8] = [
    -1.0 / 6.0,
    1.0 / 120.0,
    -1.0 / 5040.0,
    1.0 / 362_880.0,
    -1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    -1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
];
const C: [f64; 8] = [
    -1.0 / 2.0,
    1.0 / 24.0,
    -1.0 / 720.0,
    1.0 / 40_320.0,
    -1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    -1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
];

/// Σ_j p_j z^j for up to eight coefficients, by Estrin's scheme: pairs first, so the chain of
/// dependent operations is three deep instead of seven.
#[inline(always)]
fn estrin(z: f64, p: &[f64]) -> f64 {
    let c = |i: usize| p.get(i).copied().unwrap_or(0.0);
    let (z2, z4) = (z * z, z * z * (z * z));
    let lo = (c(0) + z * c(1)) + z2 * (c(2) + z * c(3));
    let hi = (c(4) + z * c(5)) + z2 * (c(6) + z * c(7));
    lo + z4 * hi
}

/// sin r for |r| ≤ π/4: r + r³·P(r²), the leading term exact.
#[inline(always)]
fn sin_series(r: f64) -> f64 {
    let z = r * r;
    r + r * z * estrin(z, &S)
}

/// cos r for |r| ≤ π/4: 1 − r²/2 + r⁴·Q(r²), with 1 − r²/2 split so its rounding is recovered.
#[inline(always)]
fn cos_series(r: f64) -> f64 {
    let z = r * r;
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    // (1 − w) − hz is the rounding error of w, exactly.
    w + (((1.0 - w) - hz) + z * z * estrin(z, &C[1..]))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_rng::Rng;

    /// Distance in units of the last place of the reference (at least 2^-1074).
    fn ulps(got: f64, want: f64) -> f64 {
        let ulp = (want.abs() * f64::EPSILON).max(f64::MIN_POSITIVE);
        (got - want).abs() / ulp
    }

    #[test]
    fn agrees_with_libm_within_about_one_ulp() {
        let mut rng = Rng::new(17);
        let (mut worst_rel, mut worst_abs) = (0.0f64, 0.0f64);
        for i in 0..400_000 {
            // Small, medium and large arguments, both signs.
            let scale = [1.0, 10.0, 2000.0, REDUCED_UP_TO][i % 4];
            let x = rng.range(-scale, scale);
            let (s, c) = sin_cos(x);
            assert_eq!(
                (s, c),
                (sin(x), cos(x)),
                "the three entry points agree at {x}"
            );
            for (got, want) in [(s, x.sin()), (c, x.cos())] {
                worst_abs = worst_abs.max((got - want).abs());
                if want.abs() > 1e-3 {
                    worst_rel = worst_rel.max(ulps(got, want));
                }
            }
        }
        // Measured: 1.04 ulps and 1.1e-16 (libm is itself within half an ulp).
        assert!(
            worst_rel <= 1.1,
            "worst relative difference {worst_rel} ulps"
        );
        assert!(
            worst_abs <= 1.2e-16,
            "worst absolute difference {worst_abs}"
        );
    }

    #[test]
    fn quadrants_and_exact_points() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(std::f64::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() <= f64::EPSILON && c.abs() < 1e-16);
        let (s, c) = sin_cos(std::f64::consts::PI);
        assert!(s.abs() < 2e-16 && (c + 1.0).abs() <= f64::EPSILON);
        let (s, c) = sin_cos(-std::f64::consts::FRAC_PI_2);
        assert!((s + 1.0).abs() <= f64::EPSILON && c.abs() < 1e-16);
        // Beyond the reduced range and for non-finite input, libm answers.
        assert_eq!(sin_cos(1e7), 1e7f64.sin_cos());
        assert!(sin_cos(f64::NAN).0.is_nan() && cos(f64::INFINITY).is_nan());
    }
}
