//! Milliseconds per frame of the `sof` compensator on SYNTH-640 (640x480, downscale 2), images
//! decoded beforehand. Each sample primes a fresh compensator with frame k-1 (untimed) and times
//! the estimate for frame k, k = 2..=60 in turn.
//!
//! Also on a synthetic 1280x720 textured pan with a known shift per frame (`HdPair`, downscale
//! 2): each sample primes a fresh compensator with frames 0 and 1 and times frame 2.
//! With `ROTRACK_CMC_SEQ=<dir>` it only runs the compensator over that sequence on disk (see
//! `crates/rotrack-imgproc/bench-opencv/`) and prints CPU time and warp error per frame.
//! Run: `cargo bench -p rotrack-motion-sof --bench bench_sof`.

use rotrack_testkit::eval;

use eval::{
    bench_frame, bench_hd_frame, cpu_time_report, cpu_time_report_hd, sequence_report_from_env,
    HdPair,
};
use rotrack_motion_sof::{SofConfig, SparseFlowCompensator};

fn main() {
    if sequence_report_from_env("sof", make) {
        return;
    }
    cpu_time_report("sof", make);
    cpu_time_report_hd("sof", 15, make);
    divan::main();
}

fn make() -> SparseFlowCompensator {
    SparseFlowCompensator::new(SofConfig::default()).expect("the default config is valid")
}

#[divan::bench(sample_count = 59, sample_size = 1)]
fn sof_frame_640x480(b: divan::Bencher) {
    bench_frame(b, "sof", make);
}

#[divan::bench(sample_count = 30, sample_size = 1)]
fn sof_frame_1280x720(b: divan::Bencher) {
    bench_hd_frame(b, &HdPair::new(), make);
}
