//! The catalogue's int8 MobileSAM encoder, made from the shared f32 one: the recipe's output must
//! keep the sha256 the catalogue pins (so `rotrack models fetch mobilesam/encoder_int8.onnx` makes
//! a file that verifies), and the fetch path must make it through the deriver. Needs `../shared`
//! (skipped with a printed reason when absent). The mask accuracy of the int8 encoder is tested
//! in `rotrack-segment-mobilesam` (`tests/astronaut.rs`).

use rotrack_infer::models::{self, Fetched, INT8_ENCODER};
use rotrack_infer_tract::quantize::{self, RECIPE_INT8_MATMUL};

#[test]
fn the_int8_encoder_is_reproducible_and_fetchable() {
    let Some(shared) = rotrack_testkit::shared_files_or_skip(
        "int8 MobileSAM encoder",
        &["models/mobilesam/encoder.onnx"],
    ) else {
        return;
    };
    let entry = models::find(INT8_ENCODER).expect("the catalogue has the int8 encoder");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("encoder_int8.onnx");
    let report =
        quantize::quantize_file(&shared.join("models/mobilesam/encoder.onnx"), &out).unwrap();
    eprintln!(
        "{report:?}, {} bytes, sha256 {}",
        std::fs::metadata(&out).unwrap().len(),
        models::sha256_file(&out).unwrap()
    );
    // TinyViT's 40 linear layers; the 20 attention products (q·kᵀ, attn·v) stay in f32.
    assert_eq!((report.quantized, report.kept), (40, 20), "{report:?}");
    models::verify(&out, &entry.sha256).unwrap();
    assert_eq!(std::fs::metadata(&out).unwrap().len(), entry.size);

    // The fetch path: the source from the cache folders, the file made into the destination.
    let has_source = models::cache_dirs()
        .iter()
        .any(|d| d.join("mobilesam/encoder.onnx").is_file());
    if !has_source {
        rotrack_core::skip!("ROTRACK_MODEL_CACHE has no mobilesam/encoder.onnx: fetch not tried");
        return;
    }
    let dest = tempfile::tempdir().unwrap();
    let without = models::fetch(&entry, dest.path(), &[])
        .unwrap_err()
        .to_string();
    assert!(without.contains("tract"), "{without}");
    match models::fetch_with(&entry, dest.path(), &[], Some(quantize::derive)).unwrap() {
        Fetched::Made { path, from } => {
            assert_eq!(path, dest.path().join(INT8_ENCODER));
            assert!(from.contains(RECIPE_INT8_MATMUL), "{from}");
        }
        other => panic!("expected a made file, got {other:?}"),
    }
    // Now it is found and verified, not made again.
    assert!(matches!(
        models::fetch_with(&entry, dest.path(), &[], Some(quantize::derive)).unwrap(),
        Fetched::Cached(_)
    ));
}
