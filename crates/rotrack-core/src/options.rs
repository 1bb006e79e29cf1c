//! Stated ranges of numeric config options, checked wherever a component is checked or built.
//!
//! A component lists its numeric options as [`Rule`]s (a key and its [`Range`]) when it registers
//! ([`register_component!`](crate::register_component) `ranges:`). `rotrack check` and every build
//! check the config table against them, and `rotrack list` prints each range beside the key's
//! default. The ranges keep memory and time bounded (window sides, iteration and feature counts)
//! and refuse NaN, infinities and values that make no sense (negative thresholds). A failed check
//! is a message naming the key, the value and the range, e.g. ``"`win_size` = 100001 is out of
//! range: must be an odd integer in [3, 101]"``; the registry adds the table, the kind and the file.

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

/// The stated range of one numeric option.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Range {
    /// An integer in `[lo, hi]`.
    Int(i64, i64),
    /// An odd integer in `[lo, hi]`, or 0 (meaning none) when the flag is set.
    Odd(i64, i64, bool),
    /// A finite real number in the interval.
    Real(Interval),
    /// A list of finite real numbers, each in the interval.
    Reals(Interval),
}

impl Range {
    /// Checks one TOML value of option `key`. A value of another type passes: the config's
    /// deserialisation reports type errors, with the type it expected.
    pub fn check(&self, key: &str, value: &toml::Value) -> Result<(), String> {
        use toml::Value;
        match (self, value) {
            (Range::Int(lo, hi), Value::Integer(v)) => int_in(key, *v, *lo..=*hi),
            (Range::Odd(lo, hi, zero), Value::Integer(v)) => {
                if (*zero && *v == 0) || (v.rem_euclid(2) == 1 && (*lo..=*hi).contains(v)) {
                    Ok(())
                } else {
                    Err(format!(
                        "`{key}` = {v} is out of range: must be {}",
                        self.describe()
                    ))
                }
            }
            (Range::Real(i), Value::Float(v)) => i.check(key, *v),
            (Range::Real(i), Value::Integer(v)) => i.check(key, *v as f64),
            (Range::Reals(i), Value::Array(list)) => {
                for (n, item) in list.iter().enumerate() {
                    let v = match item {
                        Value::Float(v) => *v,
                        Value::Integer(v) => *v as f64,
                        _ => continue,
                    };
                    i.check(&format!("{key}[{n}]"), v)?;
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// The range in words, as `rotrack list` prints it (`an odd integer in [3, 101]`).
    pub fn describe(&self) -> String {
        match self {
            Range::Int(lo, hi) => format!("an integer in [{lo}, {hi}]"),
            Range::Odd(lo, hi, zero) => format!(
                "an odd integer in [{lo}, {hi}]{}",
                if *zero { " or 0 (none)" } else { "" }
            ),
            Range::Real(i) => format!("a finite number in {i}"),
            Range::Reals(i) => format!("finite numbers, each in {i}"),
        }
    }
}

/// One option's stated range: the key in the component's table and its [`Range`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rule {
    /// The key in the component's config table.
    pub key: &'static str,
    /// Its range.
    pub range: Range,
}

impl Rule {
    /// An integer option in `[lo, hi]`.
    pub const fn int(key: &'static str, lo: i64, hi: i64) -> Self {
        Rule {
            key,
            range: Range::Int(lo, hi),
        }
    }

    /// An odd integer option in `[lo, hi]` (or 0 for none when `zero_means_none`).
    pub const fn odd(key: &'static str, lo: i64, hi: i64, zero_means_none: bool) -> Self {
        Rule {
            key,
            range: Range::Odd(lo, hi, zero_means_none),
        }
    }

    /// A real option in `interval`.
    pub const fn real(key: &'static str, interval: Interval) -> Self {
        Rule {
            key,
            range: Range::Real(interval),
        }
    }

    /// A list of reals, each in `interval`.
    pub const fn reals(key: &'static str, interval: Interval) -> Self {
        Rule {
            key,
            range: Range::Reals(interval),
        }
    }
}

/// Checks the options of a config table that `rules` state a range for (keys that are absent take
/// their defaults, which the registry's tests check against the same rules).
pub fn check_rules(rules: &[Rule], table: &toml::Table) -> Result<(), String> {
    for r in rules {
        if let Some(v) = table.get(r.key) {
            r.range.check(r.key, v)?;
        }
    }
    Ok(())
}

/// Checks a config value against `rules` through its TOML form (for configs built in code rather
/// than read from a table).
pub fn check_config<C: serde::Serialize>(rules: &[Rule], config: &C) -> Result<(), String> {
    let table = toml::Table::try_from(config).map_err(|e| e.to_string())?;
    check_rules(rules, &table)
}

/// The rule for `key`, if `rules` has one.
pub fn rule_for<'a>(rules: &'a [Rule], key: &str) -> Option<&'a Rule> {
    rules.iter().find(|r| r.key == key)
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

    #[test]
    fn rules_check_tables_and_describe_ranges() {
        const RULES: &[Rule] = &[
            Rule::odd("win_size", 3, 101, false),
            Rule::int("levels", 1, 8),
            Rule::real("epsilon", Interval::open_closed(0.0, 10.0)),
            Rule::reals("anchor", Interval::closed(0.0, 1.0)),
            Rule::odd("blur", 1, 31, true),
        ];
        let t = |s: &str| s.parse::<toml::Table>().unwrap();
        assert!(check_rules(RULES, &t("win_size = 21\nlevels = 3\nepsilon = 1")).is_ok());
        assert_eq!(
            check_rules(RULES, &t("win_size = 100001")).unwrap_err(),
            "`win_size` = 100001 is out of range: must be an odd integer in [3, 101]"
        );
        assert!(check_rules(RULES, &t("win_size = -3")).is_err());
        assert!(check_rules(RULES, &t("win_size = 4")).is_err());
        assert!(check_rules(RULES, &t("blur = 0")).is_ok());
        assert!(check_rules(RULES, &t("levels = 9")).is_err());
        assert!(check_rules(RULES, &t("epsilon = nan")).is_err());
        assert!(check_rules(RULES, &t("epsilon = 0")).is_err());
        let e = check_rules(RULES, &t("anchor = [0.5, 1.5]")).unwrap_err();
        assert!(e.starts_with("`anchor[1]` = 1.5"), "{e}");
        // Wrong types are left to deserialisation.
        assert!(check_rules(RULES, &t("levels = \"x\"")).is_ok());
        assert_eq!(RULES[0].range.describe(), "an odd integer in [3, 101]");
        assert_eq!(
            RULES[4].range.describe(),
            "an odd integer in [1, 31] or 0 (none)"
        );
        #[derive(serde::Serialize)]
        struct C {
            levels: u32,
        }
        assert!(check_config(RULES, &C { levels: 3 }).is_ok());
        assert!(check_config(RULES, &C { levels: 30 }).is_err());
    }
}
