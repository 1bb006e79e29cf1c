//! Proposing trials: random search, or TPE (the `tpe` crate: one univariate Tree-structured
//! Parzen Estimator per key, as Optuna's default TPE sampler).
//!
//! Every proposal is a pure function of the seed, the trial number and the finished trials it
//! learns from, so a study gives the same trials whatever runs them (one thread, `--jobs 8`, a Ray
//! cluster): each trial draws from its own generator (`StdRng` seeded by the study's seed and the
//! trial number), and TPE learns only from trials of earlier batches, told in trial order.

use rand::{RngExt, SeedableRng};

use crate::space::{Dist, Param, Space};

/// How trials are proposed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SamplerKind {
    /// Every key drawn independently from its distribution.
    Random,
    /// Random for the first `startup` trials, then TPE.
    Tpe,
}

impl SamplerKind {
    /// `random` or `tpe`.
    pub fn name(self) -> &'static str {
        match self {
            SamplerKind::Random => "random",
            SamplerKind::Tpe => "tpe",
        }
    }
}

impl std::str::FromStr for SamplerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "random" => Ok(SamplerKind::Random),
            "tpe" => Ok(SamplerKind::Tpe),
            _ => Err(format!("unknown sampler `{s}`: random or tpe")),
        }
    }
}

/// A finished trial a sampler learns from: its values (in the space's key order) and its loss
/// (lower is better).
#[derive(Debug, Clone)]
pub struct Observation {
    /// The values, one per key of the space.
    pub values: Vec<toml::Value>,
    /// Lower is better.
    pub loss: f64,
}

/// The generator of trial `id` of a study seeded with `seed`.
fn trial_rng(seed: u64, id: usize) -> rand::rngs::StdRng {
    let mix = seed ^ (id as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    rand::rngs::StdRng::seed_from_u64(mix)
}

/// The value on the sampler's own axis: the value itself, its logarithm, an integer's cell centre,
/// a choice's index.
fn internal(p: &Param, v: &toml::Value) -> Option<f64> {
    let num = match v {
        toml::Value::Float(f) => Some(*f),
        toml::Value::Integer(i) => Some(*i as f64),
        _ => None,
    };
    match &p.dist {
        Dist::Uniform(lo, hi) => num.map(|x| x.clamp(*lo, below(*lo, *hi))),
        Dist::LogUniform(lo, hi) => num.map(|x| x.ln().clamp(lo.ln(), below(lo.ln(), hi.ln()))),
        Dist::Int(..) => num.map(|x| x + 0.5),
        Dist::Choice(c) => c.iter().position(|x| x == v).map(|i| i as f64),
    }
}

/// The largest axis value below `hi` that the estimators accept (their ranges are half-open).
fn below(lo: f64, hi: f64) -> f64 {
    hi - (hi - lo) * 1e-9
}

/// `x` to 4 significant digits (readable configs; the trial runs with exactly this value).
fn round4(x: f64) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(3 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// The config value of an axis value.
fn value(p: &Param, x: f64) -> toml::Value {
    match &p.dist {
        Dist::Uniform(lo, hi) => toml::Value::Float(round4(x).clamp(*lo, *hi)),
        Dist::LogUniform(lo, hi) => toml::Value::Float(round4(x.exp()).clamp(*lo, *hi)),
        Dist::Int(lo, hi) => toml::Value::Integer((x.floor() as i64).clamp(*lo, *hi)),
        Dist::Choice(c) => c[(x.floor().max(0.0) as usize).min(c.len() - 1)].clone(),
    }
}

/// The axis range of a key, as `tpe` takes it.
fn axis(p: &Param) -> Result<tpe::range::Range, String> {
    let r = match &p.dist {
        Dist::Uniform(lo, hi) => tpe::range(*lo, *hi),
        Dist::LogUniform(lo, hi) => tpe::range(lo.ln(), hi.ln()),
        Dist::Int(lo, hi) => tpe::range(*lo as f64, *hi as f64 + 1.0),
        Dist::Choice(c) => tpe::categorical_range(c.len()),
    };
    r.map_err(|e| format!("{}: {e}", p.key))
}

/// Draws uniformly on the key's axis.
fn random_axis(p: &Param, rng: &mut rand::rngs::StdRng) -> f64 {
    let u: f64 = rng.random();
    match &p.dist {
        Dist::Uniform(lo, hi) => lo + u * (hi - lo),
        Dist::LogUniform(lo, hi) => lo.ln() + u * (hi.ln() - lo.ln()),
        Dist::Int(lo, hi) => *lo as f64 + u * ((hi - lo + 1) as f64),
        Dist::Choice(c) => u * c.len() as f64,
    }
}

/// The share of the observations TPE models as good: [`GAMMA`].
fn builder() -> tpe::TpeOptimizerBuilder {
    let mut b = tpe::TpeOptimizerBuilder::new();
    b.gamma(GAMMA);
    b
}

/// The share of the finished trials TPE models as the good ones: 0.25, hyperopt's default (the
/// `tpe` crate's 0.1 leaves two good trials out of twenty, and a good-set density as wide as the
/// whole range; the minimum bandwidth is range / (1 + good trials), as in Optuna).
pub const GAMMA: f64 = 0.25;

/// The values of trial `id`: random while `id < startup` or with [`SamplerKind::Random`], else
/// TPE fitted on `history` (told in the order given).
pub fn propose(
    space: &Space,
    kind: SamplerKind,
    seed: u64,
    id: usize,
    startup: usize,
    history: &[Observation],
) -> Result<Vec<toml::Value>, String> {
    let mut rng = trial_rng(seed, id);
    if kind == SamplerKind::Random || id < startup || history.is_empty() {
        return Ok(space
            .params
            .iter()
            .map(|p| value(p, random_axis(p, &mut rng)))
            .collect());
    }
    let mut out = Vec::with_capacity(space.params.len());
    for (k, p) in space.params.iter().enumerate() {
        // A histogram over a choice's indices, a Parzen estimator on a numeric axis.
        let estimator = if matches!(p.dist, Dist::Choice(_)) {
            tpe::histogram_estimator()
        } else {
            tpe::parzen_estimator()
        };
        let key_err = |e: &dyn std::fmt::Display| format!("{}: {e}", p.key);
        let mut opt = builder()
            .build(estimator, axis(p)?)
            .map_err(|e| key_err(&e))?;
        for o in history {
            if let Some(x) = internal(p, &o.values[k]) {
                opt.tell(x, o.loss).map_err(|e| key_err(&e))?;
            }
        }
        let x = opt.ask(&mut rng).map_err(|e| key_err(&e))?;
        out.push(value(p, x));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> Space {
        Space::parse(
            "[a]\nx = { uniform = [0.0, 1.0] }\nn = { int = [1, 3] }\n\
             l = { log-uniform = [0.01, 10.0] }\nc = { choice = [\"p\", \"q\"] }\n",
            "t",
        )
        .unwrap()
    }

    #[test]
    fn random_draws_stay_in_range_and_are_reproducible() {
        let s = space();
        for id in 0..500 {
            let v = propose(&s, SamplerKind::Random, 7, id, 0, &[]).unwrap();
            assert_eq!(v, propose(&s, SamplerKind::Random, 7, id, 0, &[]).unwrap());
            let x = v[3].as_float().unwrap();
            assert!((0.0..=1.0).contains(&x), "{x}");
            let n = v[2].as_integer().unwrap();
            assert!((1..=3).contains(&n), "{n}");
            let l = v[1].as_float().unwrap();
            assert!((0.01..=10.0).contains(&l), "{l}");
            assert!(matches!(v[0].as_str(), Some("p" | "q")));
        }
        // Another seed, other values.
        assert_ne!(
            propose(&s, SamplerKind::Random, 7, 3, 0, &[]).unwrap(),
            propose(&s, SamplerKind::Random, 8, 3, 0, &[]).unwrap()
        );
    }

    #[test]
    fn tpe_moves_towards_the_good_region() {
        // Loss (x - 0.8)^2 on one uniform key, trials told one by one: after 10 random ones, TPE's
        // proposals have a far lower mean loss than random draws (whose mean is 0.173).
        let s = Space::parse("[a]\nx = { uniform = [0.0, 1.0] }\n", "t").unwrap();
        for seed in 1..=3 {
            let mut history = Vec::new();
            for id in 0..50 {
                let v = propose(&s, SamplerKind::Tpe, seed, id, 10, &history).unwrap();
                let x = v[0].as_float().unwrap();
                history.push(Observation {
                    values: v,
                    loss: (x - 0.8).powi(2),
                });
            }
            let late: f64 = history[30..].iter().map(|o| o.loss).sum::<f64>() / 20.0;
            assert!(
                late < 0.173 / 4.0,
                "seed {seed}: mean loss {late} of the last 20 proposals"
            );
        }
    }

    #[test]
    fn axis_values_round_trip_through_config_values() {
        let s = space();
        for id in 0..200 {
            let v = propose(&s, SamplerKind::Random, 3, id, 0, &[]).unwrap();
            for (p, val) in s.params.iter().zip(&v) {
                let x = internal(p, val).unwrap();
                assert!(axis(p).unwrap().contains(x), "{} {val} -> {x}", p.key);
                assert_eq!(&value(p, x), val, "{}", p.key);
            }
        }
    }
}
