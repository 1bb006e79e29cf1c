//! YOLOX-Nano latency per 640x480 frame on each backend (tract, native, ort) (2 threads; `-1t`: one thread), split into
//! pre-processing (letterbox), inference and post-processing (decoding + NMS).
//!
//! ```text
//! ORT_DYLIB_PATH=$(scripts/install-ort.sh) cargo bench -p rotrack-detect-yolox --bench bench_yolox
//! ```
//! Needs `../shared/models/yolox_nano.onnx` and `astronaut.png` (or `ROTRACK_SHARED`); the `ort` cases
//! need `ORT_DYLIB_PATH`. Missing inputs skip a case with a printed reason.

use std::path::PathBuf;
use std::sync::OnceLock;

use divan::Bencher;
use rotrack_core::ColorImage;
use rotrack_detect_yolox::{load_image, YoloxDetector};
use rotrack_infer::BackendLoader;
use rotrack_infer_native::{NativeConfig, NativeLoader};
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};

fn main() {
    divan::main();
}

fn shared() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("bench_yolox", &["models/yolox_nano.onnx"])
}

/// A 640x480 frame: the astronaut photo (cropped to 480 rows) on the left of a grey canvas.
fn frame() -> Option<&'static ColorImage> {
    static FRAME: OnceLock<Option<ColorImage>> = OnceLock::new();
    FRAME
        .get_or_init(|| {
            let src = load_image(&shared()?.join("testdata/images/astronaut.png")).ok()?;
            let mut img = ColorImage {
                width: 640,
                height: 480,
                data: vec![128; 640 * 480 * 3],
            };
            for y in 0..480usize {
                let row = &src.data
                    [y * src.width as usize * 3..(y * src.width as usize + src.width as usize) * 3];
                img.data[y * 640 * 3..y * 640 * 3 + row.len()].copy_from_slice(row);
            }
            Some(img)
        })
        .as_ref()
}

/// `tract` / `native` / `ort` with 2 threads, `tract-1t` / `native-1t` / `ort-1t` with one.
fn detector(kind: &str) -> Option<YoloxDetector> {
    let model = shared()?.join("models/yolox_nano.onnx");
    let threads = if kind.ends_with("-1t") { 1 } else { 2 };
    let backend = if kind.starts_with("tract") {
        TractLoader::new(TractConfig { threads }).load(&model)
    } else if kind.starts_with("native") {
        NativeLoader::new(NativeConfig { threads }).load(&model)
    } else {
        std::env::var_os("ORT_DYLIB_PATH")?;
        OrtLoader::new(OrtConfig {
            spin_wait: None,
            threads,
            library: None,
            ..Default::default()
        })
        .load(&model)
    };
    match backend {
        Ok(b) => YoloxDetector::new(b, None, &["person".into()], 0.1, 0.45).ok(),
        Err(e) => {
            eprintln!("SKIP {kind}: {e}");
            None
        }
    }
}

fn skip(what: &str) {
    eprintln!("SKIP {what}: shared model/image or ORT_DYLIB_PATH not available");
}

/// Letterboxing a 640x480 frame into the 416x416 input.
#[divan::bench]
fn preprocess(bencher: Bencher) {
    let (Some(img), Some(mut det)) = (frame(), detector("tract")) else {
        return skip("preprocess");
    };
    bencher.bench_local(|| det.preprocess(divan::black_box(img)).unwrap());
}

/// Decoding and NMS of the network output for that frame.
#[divan::bench]
fn postprocess(bencher: Bencher) {
    let (Some(img), Some(mut det)) = (frame(), detector("tract")) else {
        return skip("postprocess");
    };
    let ratio = det.preprocess(img).unwrap();
    let out = det.infer().unwrap();
    bencher.bench_local(|| det.postprocess(divan::black_box(&out), ratio));
}

/// The whole detection (pre + inference + post) on each backend.
#[divan::bench(args = ["tract", "tract-1t", "native", "native-1t", "ort", "ort-1t"], sample_count = 30, sample_size = 1)]
fn detect(bencher: Bencher, kind: &str) {
    let (Some(img), Some(mut det)) = (frame(), detector(kind)) else {
        return skip(kind);
    };
    det.detect_image(img).unwrap();
    bencher.bench_local(|| det.detect_image(divan::black_box(img)).unwrap());
}

/// Inference alone on each backend.
#[divan::bench(args = ["tract", "tract-1t", "native", "native-1t", "ort", "ort-1t"], sample_count = 30, sample_size = 1)]
fn inference(bencher: Bencher, kind: &str) {
    let (Some(img), Some(mut det)) = (frame(), detector(kind)) else {
        return skip(kind);
    };
    det.preprocess(img).unwrap();
    det.infer().unwrap();
    bencher.bench_local(|| det.infer().unwrap());
}
