//! Milliseconds per frame of the `ecc` compensator on SYNTH-640 (640x480, downscale 2), images
//! decoded beforehand. Each sample primes a fresh compensator with frame k-1 (untimed) and times
//! the estimate for frame k, k = 2..=60 in turn.
//!
//! Also on a synthetic 1280x720 textured pan with a known shift per frame (`HdPair`, downscale
//! 2): each sample primes a fresh compensator with frames 0 and 1 and times frame 2.
//! Run: `cargo bench -p rotrack-motion-ecc --bench bench_ecc`.

use rotrack_testkit::eval;

use eval::{bench_frame, bench_hd_frame, cpu_time_report, cpu_time_report_hd, HdPair};
use rotrack_motion_ecc::{EccCompensator, EccConfig};

fn main() {
    cpu_time_report("ecc", make);
    cpu_time_report_hd("ecc", 15, make);
    divan::main();
}

fn make() -> EccCompensator {
    EccCompensator::new(EccConfig::default()).expect("the default config is valid")
}

#[divan::bench(sample_count = 59, sample_size = 1)]
fn ecc_frame_640x480(b: divan::Bencher) {
    bench_frame(b, "ecc", make);
}

#[divan::bench(sample_count = 30, sample_size = 1)]
fn ecc_frame_1280x720(b: divan::Bencher) {
    bench_hd_frame(b, &HdPair::new(), make);
}
