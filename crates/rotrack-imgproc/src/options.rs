//! Range checks for the numeric config options of the image-based motion compensators.
//!
//! Every numeric option of the `ecc`, `orb` and `sof` configs is checked when the compensator is
//! built, against a stated range that keeps memory and time per frame bounded (window and kernel
//! sides, pyramid levels, iteration and feature counts) and refuses NaN, infinities and values
//! that make no sense (negative thresholds). A failed check is a message naming the key, the
//! value and the range, e.g. ``"`win_size` = 100001 is out of range: must be an odd integer in
//! [3, 101]"``; the driver ([`crate::ImageCmc::new`]) turns it into a
//! [`rotrack_core::Error::Config`], to which the registry adds the table, the kind and the file.

use std::fmt;
use std::ops::RangeInclusive;

/// An interval of real numbers, each end open or closed. [`Interval::check`] refuses NaN and
/// infinities whatever the ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    lo: f64,
    lo_open: bool,
    hi: f64,
    hi_open: bool,
}

impl Interval {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            lo_open: false,
            hi,
            hi_open: false,
        }
    }

    /// `(lo, hi]`.
    pub const fn open_closed(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            lo_open: true,
            hi,
            hi_open: false,
        }
    }

    /// `[lo, hi)`.
    pub const fn closed_open(lo: f64, hi: f64) -> Self {
        Interval {
            lo,
            lo_open: false,
            hi,
            hi_open: true,
        }
    }

    /// Whether `v` is a finite number inside the interval (false for NaN).
    pub fn contains(&self, v: f64) -> bool {
        let above = if self.lo_open {
            v > self.lo
        } else {
            v >= self.lo
        };
        let below = if self.hi_open {
            v < self.hi
        } else {
            v <= self.hi
        };
        v.is_finite() && above && below
    }

    /// `Ok` when `value` lies in the interval, else a message naming `key`, the value and the range.
    pub fn check(&self, key: &str, value: f64) -> Result<(), String> {
        if self.contains(value) {
            Ok(())
        } else {
            Err(format!(
                "`{key}` = {value} is out of range: must be a finite number in {self}"
            ))
        }
    }
}

impl fmt::Display for Interval {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}{}, {}{}",
            if self.lo_open { '(' } else { '[' },
            self.lo,
            self.hi,
            if self.hi_open { ')' } else { ']' }
        )
    }
}

/// `Ok` when the integer `value` lies in `range`, else a message naming `key`, the value and the
/// range.
pub fn int_in<T>(key: &str, value: T, range: RangeInclusive<T>) -> Result<(), String>
where
    T: PartialOrd + fmt::Display,
{
    if range.contains(&value) {
        Ok(())
    } else {
        Err(format!(
            "`{key}` = {value} is out of range: must be an integer in [{}, {}]",
            range.start(),
            range.end()
        ))
    }
}

/// `Ok` when `value` is odd and lies in `range` (or is 0 when `zero_means_none`), else a message
/// naming `key`, the value and the range.
pub fn odd_in(
    key: &str,
    value: usize,
    range: RangeInclusive<usize>,
    zero_means_none: bool,
) -> Result<(), String> {
    if (zero_means_none && value == 0) || (value % 2 == 1 && range.contains(&value)) {
        Ok(())
    } else {
        Err(format!(
            "`{key}` = {value} is out of range: must be an odd integer in [{}, {}]{}",
            range.start(),
            range.end(),
            if zero_means_none { " or 0 (none)" } else { "" }
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_refuse_nan_infinities_and_values_outside() {
        let unit = Interval::closed_open(0.0, 1.0);
        assert!(unit.check("q", 0.0).is_ok() && unit.check("q", 0.5).is_ok());
        for bad in [1.0, -0.1, f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let e = unit.check("q", bad).unwrap_err();
            assert!(e.contains("`q`") && e.contains("[0, 1)"), "{e}");
        }
        let e = Interval::open_closed(0.0, 10.0)
            .check("epsilon", f64::NAN)
            .unwrap_err();
        assert_eq!(
            e,
            "`epsilon` = NaN is out of range: must be a finite number in (0, 10]"
        );
        assert!(Interval::open_closed(0.0, 10.0).check("e", 0.0).is_err());
        assert!(Interval::closed(0.0, 10.0).check("e", 10.0).is_ok());
        // An unbounded end still refuses infinities.
        assert!(Interval::closed(0.0, f64::INFINITY)
            .check("e", f64::INFINITY)
            .is_err());
    }

    #[test]
    fn integer_ranges_name_key_value_and_range() {
        assert!(int_in("max_iters", 30usize, 1..=1000).is_ok());
        assert_eq!(
            int_in("max_iters", 1_000_000_000usize, 1..=1000).unwrap_err(),
            "`max_iters` = 1000000000 is out of range: must be an integer in [1, 1000]"
        );
        assert!(odd_in("win_size", 21, 3..=101, false).is_ok());
        for bad in [0, 1, 4, 103, 100_001, usize::MAX] {
            let e = odd_in("win_size", bad, 3..=101, false).unwrap_err();
            assert!(
                e.contains(&format!("= {bad} ")) && e.contains("[3, 101]"),
                "{e}"
            );
        }
        assert!(odd_in("blur_ksize", 0, 1..=31, true).is_ok());
        let e = odd_in("blur_ksize", usize::MAX, 1..=31, true).unwrap_err();
        assert!(e.ends_with("odd integer in [1, 31] or 0 (none)"), "{e}");
    }
}
