//! The tuner's own cost beside a trial's: proposing a trial (random, and TPE fitted on 20, 100
//! and 400 finished trials over 7 keys) and checking a space against a config and the registry.
//!
//! Run: `cargo bench -p rotrack-tune --bench bench_tune`.

use rotrack_tune::sampler::{propose, Observation};
use rotrack_tune::{SamplerKind, Space};

const SPACE: &str = "[associator]\n\
high_thresh = { uniform = [0.3, 0.8] }\n\
low_thresh = { uniform = [0.05, 0.3] }\n\
match_thresh = { uniform = [0.6, 0.95] }\n\
second_match_thresh = { uniform = [0.3, 0.8] }\n\
iou = { choice = [\"continuous\", \"plus-one\"] }\n\
[tracker]\n\
new_track_thresh = { log-uniform = [0.3, 0.9] }\n\
track_buffer = { int = [10, 90] }\n";

const BASE: &str = "name = \"b\"\n[detector]\nkind = \"motfile\"\npath = \"det.txt\"\n\
[associator]\nkind = \"byte\"\n";

fn space() -> Space {
    Space::parse(SPACE, "bench").expect("parses")
}

/// `n` finished trials drawn at random, with a smooth loss of their values.
fn history(s: &Space, n: usize) -> Vec<Observation> {
    (0..n)
        .map(|id| {
            let values = propose(s, SamplerKind::Random, 1, id, 0, &[]).expect("draws");
            let loss = values
                .iter()
                .filter_map(|v| v.as_float().or(v.as_integer().map(|i| i as f64 / 100.0)))
                .map(|x| (x - 0.5).powi(2))
                .sum();
            Observation { values, loss }
        })
        .collect()
}

fn main() {
    rotrack::link();
    divan::main();
}

#[divan::bench]
fn propose_random(b: divan::Bencher) {
    let s = space();
    b.bench(|| propose(&s, SamplerKind::Random, 3, 1000, 0, &[]).expect("draws"));
}

#[divan::bench(args = [20, 100, 400])]
fn propose_tpe(b: divan::Bencher, n: usize) {
    let s = space();
    let h = history(&s, n);
    b.bench(|| propose(&s, SamplerKind::Tpe, 3, 1000, 0, &h).expect("draws"));
}

#[divan::bench]
fn check_space(b: divan::Bencher) {
    let mut s = space();
    let base: toml::Table = BASE.parse().expect("parses");
    b.bench_local(|| s.check_against(&base).expect("valid"));
}
