//! YOLOX-Nano inference in the native engine, one and two threads (the network alone; the
//! detector's pre- and post-processing are in `rotrack-detect-yolox`'s bench).
//!
//! `cargo bench -p rotrack-infer-native --bench bench_native` (needs `../shared/models` or
//! `ROTRACK_SHARED`; prints a SKIP line otherwise).

use std::path::PathBuf;

use divan::Bencher;
use rotrack_infer::{BackendLoader, Tensor};
use rotrack_infer_native::{NativeConfig, NativeLoader};

fn main() {
    divan::main();
}

fn model() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("yolox_nano_416", &["models/yolox_nano.onnx"])
        .map(|d| d.join("models/yolox_nano.onnx"))
}

#[divan::bench(args = [1, 2], sample_count = 30, sample_size = 1)]
fn yolox_nano_416(bencher: Bencher, threads: usize) {
    let Some(model) = model() else {
        return;
    };
    let mut net = NativeLoader::new(NativeConfig { threads })
        .load(&model)
        .unwrap();
    let n = 3 * 416 * 416;
    let x = Tensor::new(
        vec![1, 3, 416, 416],
        (0..n).map(|i| ((i * 7919) % 255) as f32).collect(),
    )
    .unwrap();
    net.run(&[("images", &x)]).unwrap();
    bencher.bench_local(|| net.run(&[("images", divan::black_box(&x))]).unwrap());
}
