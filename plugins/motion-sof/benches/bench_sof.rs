//! Milliseconds per frame of the `sof` compensator on SYNTH-640 (640x480, downscale 2), images
//! decoded beforehand. Each sample primes a fresh compensator with frame k-1 (untimed) and times
//! the estimate for frame k, k = 2..=60 in turn.
//! Run: `cargo bench -p rotrack-motion-sof --bench bench_sof`.

use std::path::Path;

use rotrack_core::{MotionCompensator, MotionInput};
use rotrack_imgproc::eval::{shared_or_skip, WarpSequence};
use rotrack_motion_sof::{SofConfig, SparseFlowCompensator};

fn main() {
    cpu_time_report();
    divan::main();
}

/// Prints the thread CPU time per frame over the whole sequence on one thread: a figure that a
/// loaded machine inflates far less than wall time.
fn cpu_time_report() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let Some(shared) = shared_or_skip(&root, "bench_sof CPU time") else {
        return;
    };
    let seq =
        WarpSequence::load(&shared.join("testdata/synth/SYNTH-640")).expect("SYNTH-640 loads");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    let mut comp = make();
    match pool
        .install(|| seq.cpu_ms_per_frame(&mut comp))
        .expect("estimate")
    {
        Some(ms) => {
            eprintln!("sof: {ms:.2} ms of one thread's CPU time per frame (SYNTH-640, 59 frames)")
        }
        None => eprintln!("sof: thread CPU time unavailable on this system"),
    }
}

fn make() -> SparseFlowCompensator {
    SparseFlowCompensator::new(SofConfig::default()).expect("the default config is valid")
}

#[divan::bench(sample_count = 59, sample_size = 1)]
fn sof_frame_640x480(b: divan::Bencher) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let Some(shared) = shared_or_skip(&root, "bench_sof") else {
        return;
    };
    let seq =
        WarpSequence::load(&shared.join("testdata/synth/SYNTH-640")).expect("SYNTH-640 loads");
    let frames: Vec<_> = (0..seq.images.len()).map(|k| seq.frame(k)).collect();
    let mut k = 0;
    b.with_inputs(|| {
        k = k % (frames.len() - 1) + 1;
        let mut comp = make();
        comp.estimate(&MotionInput {
            frame: &frames[k - 1],
            detections: &seq.detections[k - 1],
        })
        .expect("estimate");
        (comp, k)
    })
    .bench_local_values(|(mut comp, k)| {
        comp.estimate(&MotionInput {
            frame: &frames[k],
            detections: &seq.detections[k],
        })
        .expect("estimate")
    });
}
