//! Every registered component's stated option ranges are wired: the defaults lie inside them, a value
//! just outside each range (or NaN, or an infinity) is refused by the component's `check` (what
//! `rotrack check` runs without a sequence) naming the key, and each ranged key is a real key of the
//! component (a value inside its range is not refused as unknown).

use rotrack::core::options::{Range, Rule};
use rotrack::core::registry::{factories, ComponentFactory};

fn table(key: &str, value: toml::Value) -> toml::Table {
    toml::Table::from_iter([(key.to_string(), value)])
}

/// Values outside the rule's range, as TOML values of the key's type.
fn outside(rule: &Rule) -> Vec<toml::Value> {
    use toml::Value;
    match rule.range {
        Range::Int(lo, hi) => {
            let mut v = vec![];
            if hi < i64::MAX {
                v.push(Value::Integer(hi + 1));
            }
            if lo > i64::MIN {
                v.push(Value::Integer(lo - 1));
            }
            v.push(Value::Integer(i64::MAX));
            v
        }
        Range::Odd(lo, hi, _) => {
            let mut v = vec![Value::Integer(hi + 2), Value::Integer(i64::MAX - 1)];
            let even = if lo % 2 == 0 { lo } else { lo + 1 };
            if even != 0 && even <= hi {
                v.push(Value::Integer(even));
            }
            v
        }
        Range::Real(_) => vec![
            Value::Float(f64::NAN),
            Value::Float(f64::INFINITY),
            Value::Float(f64::NEG_INFINITY),
            Value::Float(1e300),
            Value::Float(-1e300),
        ],
        // Lists of two and three (the key's own length is one of them).
        Range::Reals(i) => {
            let m = Value::Float(midpoint(&i.to_string()));
            vec![
                Value::Array(vec![Value::Float(f64::NAN), m.clone()]),
                Value::Array(vec![m.clone(), Value::Float(1e300)]),
                Value::Array(vec![Value::Float(f64::NAN), m.clone(), m.clone()]),
                Value::Array(vec![m.clone(), m, Value::Float(-1e300)]),
            ]
        }
    }
}

/// A value inside the rule's range.
fn inside(rule: &Rule) -> toml::Value {
    use toml::Value;
    match rule.range {
        Range::Int(lo, hi) => Value::Integer(lo + (hi.min(lo + 100) - lo) / 2),
        Range::Odd(lo, hi, _) => {
            let v = lo + (hi.min(lo + 100) - lo) / 2;
            Value::Integer(if v % 2 == 0 { v + 1 } else { v })
        }
        Range::Real(i) => Value::Float(midpoint(&i.to_string())),
        Range::Reals(i) => {
            let m = midpoint(&i.to_string());
            Value::Array(vec![Value::Float(m); 2])
        }
    }
}

/// The midpoint of an interval written as `[lo, hi)` (the form its `Display` gives).
fn midpoint(text: &str) -> f64 {
    let inner = &text[1..text.len() - 1];
    let (lo, hi) = inner.split_once(", ").expect("interval text");
    (lo.parse::<f64>().unwrap() + hi.parse::<f64>().unwrap()) / 2.0
}

fn who(f: &ComponentFactory) -> String {
    format!("[{}] kind `{}`", f.role, f.kind)
}

#[test]
fn every_stated_range_is_checked_and_names_its_key() {
    rotrack::link();
    let mut rules = 0;
    for f in factories() {
        let defaults = (f.defaults)();
        rotrack::core::options::check_rules(f.ranges, &defaults)
            .unwrap_or_else(|e| panic!("{}: a default is out of its range: {e}", who(f)));
        for rule in f.ranges {
            rules += 1;
            let mut out_of_range = 0;
            for bad in outside(rule) {
                let e = (f.check)(&table(rule.key, bad.clone()))
                    .expect_err(&format!("{}: `{} = {bad}` accepted", who(f), rule.key))
                    .to_string();
                // Out of range, or (a negative count, a huge integer) not even of the key's type.
                assert!(
                    e.contains(&format!("`{}", rule.key))
                        && (e.contains("range") || e.contains("invalid")),
                    "{}: `{} = {bad}`: {e}",
                    who(f),
                    rule.key
                );
                out_of_range += usize::from(e.contains("out of range"));
            }
            assert!(
                out_of_range > 0,
                "{}: no value of `{}` reached its range check",
                who(f),
                rule.key
            );
            if let Err(e) = (f.check)(&table(rule.key, inside(rule))) {
                let e = e.to_string();
                assert!(
                    !e.contains("unknown field") && !e.contains(&format!("`{}` = ", rule.key)),
                    "{}: `{}` inside its range refused: {e}",
                    who(f),
                    rule.key
                );
            }
        }
    }
    assert!(rules >= 60, "only {rules} ranged options");
}

#[test]
fn the_tracker_table_is_range_checked_when_a_config_is_read() {
    for (bad, key) in [
        ("new_track_thresh = nan", "new_track_thresh"),
        ("new_track_thresh = -1.0", "new_track_thresh"),
        // A score threshold above any confidence: the run would write no rows.
        ("new_track_thresh = 1.7", "new_track_thresh"),
        ("duplicate_thresh = 2.0", "duplicate_thresh"),
        ("track_buffer = 100000000", "track_buffer"),
    ] {
        let text = format!(
            "[detector]\nkind = \"motfile\"\n[associator]\nkind = \"byte\"\n[tracker]\n{bad}\n"
        );
        let e = rotrack::pipeline::PipelineConfig::from_str(&text, "x.toml")
            .expect_err(bad)
            .to_string();
        assert!(
            e.contains("x.toml") && e.contains(&format!("`{key}`")) && e.contains("range"),
            "{bad}: {e}"
        );
    }
}
