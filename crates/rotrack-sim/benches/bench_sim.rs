//! Generation speed of the simulator at 640x480.
//!
//! `render_frame`: ray casting, depth noise, ground truth and detections of one frame, in memory.
//! `write_sequence_30`: a whole 30-frame sequence written to disk (PNG encoding included), which is
//! what `rotrack sim` costs; divide 30 by the time for frames per second.

use std::path::Path;

use rotrack_sim::{embedded, generate, Options, Scenario, Simulator};

fn main() {
    divan::main();
}

fn shaky() -> Scenario {
    Scenario::parse(embedded::SHAKY, Path::new("shaky")).expect("embedded scenario parses")
}

#[divan::bench(sample_count = 20)]
fn render_frame(bencher: divan::Bencher) {
    let sim = Simulator::new(shaky(), 1);
    let mut k = 0u32;
    bencher.bench_local(|| {
        k = k % 300 + 1;
        divan::black_box(sim.frame(k))
    });
}

#[divan::bench(sample_count = 5)]
fn write_sequence_30(bencher: divan::Bencher) {
    let s = shaky();
    let dir = tempfile::tempdir().expect("temp dir");
    bencher.bench_local(|| {
        let opts = Options {
            frames: Some(30),
            progress: false,
        };
        divan::black_box(generate(&s, 1, dir.path(), &opts).expect("generate"))
    });
}
