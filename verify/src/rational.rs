//! Exact rational numbers on `i128` (`num_rational::Ratio<i128>`), with checked arithmetic.
//!
//! Both the e-graph's constant folding and the polynomial normal form compute with these, so a
//! folded constant is exact and the two agree. Every operation returns `None` on overflow; the
//! callers then keep the expression unfolded (e-graph) or report "undecided" (normal form).

use std::cmp::Ordering;
use std::fmt;

use num_rational::Ratio;
use num_traits::{CheckedAdd, CheckedDiv, CheckedMul, CheckedSub, Zero};

/// A reduced fraction `n/d` with `d > 0` and `gcd(n, d) = 1`: a `num_rational::Ratio<i128>`
/// used only through its checked operations (its unchecked ones panic on overflow).
///
/// The order is by (numerator, denominator), not by value: it only has to be a total order for
/// the e-graph's node keys, and this one keeps the e-graph's tie-breaking (and hence the printed
/// output) as it was.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Rational(Ratio<i128>);

impl PartialOrd for Rational {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Rational {
    fn cmp(&self, other: &Self) -> Ordering {
        (self.numer(), self.denom()).cmp(&(other.numer(), other.denom()))
    }
}

impl Rational {
    /// Zero.
    pub const ZERO: Rational = Rational(Ratio::new_raw(0, 1));
    /// One.
    pub const ONE: Rational = Rational(Ratio::new_raw(1, 1));

    /// `n/d`, reduced; `None` when `d = 0` or on overflow.
    pub fn new(n: i128, d: i128) -> Option<Rational> {
        // `Ratio::new` panics on d = 0 and overflows negating i128::MIN; reduce checked here.
        if d == 0 {
            return None;
        }
        Rational::int(n).checked_div(Rational::int(d))
    }

    /// An integer.
    pub fn int(n: i128) -> Rational {
        Rational(Ratio::from_integer(n))
    }

    /// Numerator.
    pub fn numer(self) -> i128 {
        *self.0.numer()
    }

    /// Denominator (positive).
    pub fn denom(self) -> i128 {
        *self.0.denom()
    }

    /// Whether this is zero.
    pub fn is_zero(self) -> bool {
        self.0.is_zero()
    }

    /// The integer value, if this is an integer.
    pub fn as_integer(self) -> Option<i128> {
        self.0.is_integer().then_some(self.numer())
    }

    /// Nearest `f64`.
    pub fn to_f64(self) -> f64 {
        self.numer() as f64 / self.denom() as f64
    }

    /// The exact value of the decimal literal that `v` prints as (shortest round-trip form), so
    /// `0.3` is 3/10, the number the model's author wrote. `None` for non-finite values and for
    /// decimals that do not fit.
    pub fn from_f64_decimal(v: f64) -> Option<Rational> {
        if !v.is_finite() {
            return None;
        }
        // `{:e}` gives the shortest round-trip digits as `d.ddde±x`.
        let text = format!("{:e}", v.abs());
        let (mantissa, exp) = text.split_once('e')?;
        let exp: i32 = exp.parse().ok()?;
        let (int_part, frac_part) = mantissa.split_once('.').unwrap_or((mantissa, ""));
        let digits = format!("{int_part}{frac_part}");
        let mut n: i128 = digits.parse().ok()?;
        let scale = exp - frac_part.len() as i32;
        let ten = |k: u32| 10i128.checked_pow(k);
        let r = if scale >= 0 {
            n = n.checked_mul(ten(scale as u32)?)?;
            Rational::int(n)
        } else {
            Rational::new(n, ten(scale.unsigned_abs())?)?
        };
        if v < 0.0 {
            r.checked_neg()
        } else {
            Some(r)
        }
    }

    /// `-self`.
    pub fn checked_neg(self) -> Option<Rational> {
        // Reduced with a positive denominator stays so when only the numerator changes sign.
        Some(Rational(Ratio::new_raw(
            self.numer().checked_neg()?,
            self.denom(),
        )))
    }

    /// `self + o`.
    pub fn checked_add(self, o: Rational) -> Option<Rational> {
        self.0.checked_add(&o.0).map(Rational)
    }

    /// `self - o`.
    pub fn checked_sub(self, o: Rational) -> Option<Rational> {
        self.0.checked_sub(&o.0).map(Rational)
    }

    /// `self * o`.
    pub fn checked_mul(self, o: Rational) -> Option<Rational> {
        self.0.checked_mul(&o.0).map(Rational)
    }

    /// `1/self`; `None` for zero.
    pub fn recip(self) -> Option<Rational> {
        Rational::ONE.checked_div(self)
    }

    /// `self / o`; `None` when `o = 0`.
    pub fn checked_div(self, o: Rational) -> Option<Rational> {
        self.0.checked_div(&o.0).map(Rational)
    }

    /// `self^e` for an integer exponent; `None` for `0^negative` and on overflow.
    pub fn pow(self, e: i64) -> Option<Rational> {
        let base = if e < 0 { self.recip()? } else { self };
        let mut out = Rational::ONE;
        for _ in 0..e.unsigned_abs() {
            out = out.checked_mul(base)?;
        }
        Some(out)
    }

    /// Whether the denominator has only the prime factors 2 and 5 (a terminating decimal).
    pub fn is_terminating_decimal(self) -> bool {
        let mut d = self.denom();
        while d % 2 == 0 {
            d /= 2;
        }
        while d % 5 == 0 {
            d /= 5;
        }
        d == 1
    }
}

impl fmt::Display for Rational {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.denom() == 1 {
            write!(f, "{}", self.numer())
        } else {
            write!(f, "{}/{}", self.numer(), self.denom())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(n: i128, d: i128) -> Rational {
        Rational::new(n, d).unwrap()
    }

    #[test]
    fn reduces_and_normalises_sign() {
        assert_eq!(r(6, -4), r(-3, 2));
        assert_eq!(r(-3, 2).numer(), -3);
        assert_eq!(r(-3, 2).denom(), 2);
        assert!(Rational::new(1, 0).is_none());
    }

    #[test]
    fn arithmetic() {
        assert_eq!(r(1, 2).checked_add(r(1, 3)), Some(r(5, 6)));
        assert_eq!(r(1, 2).checked_sub(r(1, 3)), Some(r(1, 6)));
        assert_eq!(r(2, 3).checked_mul(r(9, 4)), Some(r(3, 2)));
        assert_eq!(r(2, 3).checked_div(r(4, 9)), Some(r(3, 2)));
        assert_eq!(r(2, 3).pow(-2), Some(r(9, 4)));
        assert_eq!(Rational::ZERO.pow(-1), None);
        assert_eq!(Rational::int(i128::MAX).checked_add(Rational::ONE), None);
    }

    #[test]
    fn decimals_are_read_as_written() {
        assert_eq!(Rational::from_f64_decimal(0.3), Some(r(3, 10)));
        assert_eq!(Rational::from_f64_decimal(-2.5e-5), Some(r(-1, 40000)));
        assert_eq!(
            Rational::from_f64_decimal(7.12e3),
            Some(Rational::int(7120))
        );
        assert_eq!(Rational::from_f64_decimal(0.0), Some(Rational::ZERO));
        assert_eq!(Rational::from_f64_decimal(f64::NAN), None);
        assert_eq!(Rational::from_f64_decimal(1e300), None);
        // 0.1 + 0.2 prints as 0.30000000000000004 and is read as exactly that decimal.
        assert_ne!(Rational::from_f64_decimal(0.1 + 0.2), Some(r(3, 10)));
        assert!(r(9, 100).is_terminating_decimal());
        assert!(!r(1, 3).is_terminating_decimal());
    }
}
