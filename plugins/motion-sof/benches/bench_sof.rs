//! Milliseconds per frame of the `sof` compensator on SYNTH-640 (640x480, downscale 2), images
//! decoded beforehand. Each sample primes a fresh compensator with frame k-1 (untimed) and times
//! the estimate for frame k, k = 2..=60 in turn.
//! Run: `cargo bench -p rotrack-motion-sof --bench bench_sof`.

use rotrack_imgproc::eval::{bench_frame, cpu_time_report};
use rotrack_motion_sof::{SofConfig, SparseFlowCompensator};

fn main() {
    cpu_time_report("sof", make);
    divan::main();
}

fn make() -> SparseFlowCompensator {
    SparseFlowCompensator::new(SofConfig::default()).expect("the default config is valid")
}

#[divan::bench(sample_count = 59, sample_size = 1)]
fn sof_frame_640x480(b: divan::Bencher) {
    bench_frame(b, "sof", make);
}
