//! Milliseconds per frame of the `orb` compensator on SYNTH-640 (640x480, downscale 2), images
//! decoded beforehand. Each sample primes a fresh compensator with frame k-1 (untimed) and times
//! the estimate for frame k, k = 2..=60 in turn.
//!
//! Also on a synthetic 1280x720 textured pan with a known shift per frame (`HdPair`, downscale
//! 2): each sample primes a fresh compensator with frames 0 and 1 and times frame 2.
//! With `ROTRACK_CMC_SEQ=<dir>` it only runs the compensator over that sequence on disk (see
//! `crates/rotrack-imgproc/bench-opencv/`) and prints CPU time and warp error per frame.
//! Run: `cargo bench -p rotrack-motion-orb --bench bench_orb`.

use rotrack_testkit::eval;

use eval::{
    bench_frame, bench_hd_frame, cpu_time_report, cpu_time_report_hd, sequence_report_from_env,
    HdPair,
};
use rotrack_motion_orb::{OrbCompensator, OrbConfig};

fn main() {
    if sequence_report_from_env("orb", make) {
        return;
    }
    cpu_time_report("orb", make);
    cpu_time_report_hd("orb", 15, make);
    divan::main();
}

fn make() -> OrbCompensator {
    OrbCompensator::new(OrbConfig::default()).expect("the default config is valid")
}

#[divan::bench(sample_count = 59, sample_size = 1)]
fn orb_frame_640x480(b: divan::Bencher) {
    bench_frame(b, "orb", make);
}

#[divan::bench(sample_count = 30, sample_size = 1)]
fn orb_frame_1280x720(b: divan::Bencher) {
    bench_hd_frame(b, &HdPair::new(), make);
}
