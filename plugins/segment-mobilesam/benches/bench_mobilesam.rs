//! MobileSAM encoder and decoder latency per backend, on `astronaut.png` (512x512).
//!
//! `cargo bench -p rotrack-segment-mobilesam --bench bench_mobilesam` (needs `../shared`; the `ort`
//! benches also need `ORT_DYLIB_PATH`). Threads: 2.

use std::path::{Path, PathBuf};

use rotrack_core::{BBox, ColorImage, Prompt};
use rotrack_infer::BackendLoader;
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};
use rotrack_segment_mobilesam::{encoder_input, MobileSam};

fn main() {
    divan::main();
}

fn shared() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("bench_mobilesam", &["models/mobilesam/encoder.onnx"])
}

fn image(shared: &Path) -> ColorImage {
    rotrack_mot::images::load_color(&shared.join("testdata/images/astronaut.png"))
        .expect("astronaut.png")
}

fn sam(loader: &dyn BackendLoader, shared: &Path) -> MobileSam {
    let m = shared.join("models/mobilesam");
    let enc = loader.load(&m.join("encoder.onnx")).expect("encoder");
    let dec = loader.load(&m.join("decoder.onnx")).expect("decoder");
    MobileSam::new(enc, dec, 0.0).expect("mobilesam")
}

fn ort_loader() -> Option<OrtLoader> {
    match std::env::var_os("ORT_DYLIB_PATH") {
        Some(p) if Path::new(&p).is_file() => Some(OrtLoader::new(OrtConfig {
            spin_wait: None,
            threads: 2,
            library: None,
            ..Default::default()
        })),
        _ => {
            rotrack_core::skip!("ORT_DYLIB_PATH unset");
            None
        }
    }
}

fn bench_encoder(bencher: divan::Bencher, loader: Option<&dyn BackendLoader>) {
    let (Some(shared), Some(loader)) = (shared(), loader) else {
        return;
    };
    let img = image(&shared);
    let mut s = sam(loader, &shared);
    bencher.bench_local(|| s.embed(divan::black_box(&img)).expect("encoder"));
}

fn bench_decoder(bencher: divan::Bencher, loader: Option<&dyn BackendLoader>) {
    let (Some(shared), Some(loader)) = (shared(), loader) else {
        return;
    };
    let img = image(&shared);
    let mut s = sam(loader, &shared);
    let emb = s.embed(&img).expect("encoder");
    let prompt = Prompt {
        bbox: Some(BBox::new(11.0, 20.0, 369.0, 507.0)),
        ..Default::default()
    };
    // The first run builds the decoder's plan for this point count.
    s.decode(&emb, img.width, img.height, &prompt, 0)
        .expect("decoder");
    bencher.bench_local(|| {
        s.decode(&emb, img.width, img.height, divan::black_box(&prompt), 0)
            .expect("decoder")
    });
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn encoder_tract(bencher: divan::Bencher) {
    bench_encoder(bencher, Some(&TractLoader::new(TractConfig { threads: 2 })));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn decoder_tract(bencher: divan::Bencher) {
    bench_decoder(bencher, Some(&TractLoader::new(TractConfig { threads: 2 })));
}

#[divan::bench(sample_count = 3, sample_size = 1)]
fn encoder_ort(bencher: divan::Bencher) {
    let l = ort_loader();
    bench_encoder(bencher, l.as_ref().map(|l| l as &dyn BackendLoader));
}

#[divan::bench(sample_count = 10, sample_size = 1)]
fn decoder_ort(bencher: divan::Bencher) {
    let l = ort_loader();
    bench_decoder(bencher, l.as_ref().map(|l| l as &dyn BackendLoader));
}

#[divan::bench(sample_count = 10)]
fn preprocess_512(bencher: divan::Bencher) {
    let Some(shared) = shared() else { return };
    let img = image(&shared);
    bencher.bench_local(|| encoder_input(divan::black_box(&img)).expect("preprocess"));
}
