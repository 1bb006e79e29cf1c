//! MobileSAM on the reference image, on both backends.
//!
//! Reference (MODELS.md, ONNX Runtime): the box prompt [11, 20, 369, 507] on `astronaut.png` gives a
//! mask of about 106,900 pixels whose bounding box is about [17, 17, 359, 512]. Tolerances: pixel
//! count within 2%, bounding box within 3 px. A second prompt on the same frame must not re-run the
//! encoder. Needs `../shared` (models, test image): skipped with a printed reason when absent; the
//! `ort` test also needs `ORT_DYLIB_PATH` (see `scripts/install-ort.sh`). Run in release: tract is
//! about 10x slower in debug builds.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rotrack_core::{BBox, Frame, Mask, Prompt, Segmenter};
use rotrack_infer::{BackendLoader, InferenceBackend};
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};
use rotrack_segment_mobilesam::MobileSam;

const ENCODER_SHA256: &str = "18348d144bd357285285dbd75dacd8c44a2789ea63c5edbc908e681516e95246";
const DECODER_SHA256: &str = "800b1500d3e4422f9499706b75544b3604031e182f7f5f0f69f778e3512c4131";
const REFERENCE_AREA: f64 = 106_900.0;
const REFERENCE_BBOX: [u32; 4] = [17, 17, 359, 512];

fn shared() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip(
        "MobileSAM on the astronaut",
        &[
            "models/mobilesam/encoder.onnx",
            "models/mobilesam/decoder.onnx",
            "testdata/images/astronaut.png",
        ],
    )
}

fn model(shared: &Path, name: &str, sha: &str) -> PathBuf {
    let p = shared.join("models/mobilesam").join(name);
    rotrack_infer::models::resolve(p.to_str().unwrap(), Some(sha), None).unwrap()
}

fn load(
    loader: &dyn BackendLoader,
    shared: &Path,
) -> anyhow::Result<(Box<dyn InferenceBackend>, Box<dyn InferenceBackend>)> {
    Ok((
        loader.load(&model(shared, "encoder.onnx", ENCODER_SHA256))?,
        loader.load(&model(shared, "decoder.onnx", DECODER_SHA256))?,
    ))
}

fn astronaut_frame(shared: &Path) -> anyhow::Result<Frame> {
    let img = rotrack_mot::images::load_color(&shared.join("testdata/images/astronaut.png"))?;
    Ok(Frame {
        index: 1,
        width: img.width,
        height: img.height,
        color: Some(Arc::new(img)),
        ..Default::default()
    })
}

fn check_reference(mask: &Mask, backend: &str) {
    let area = mask.area() as f64;
    let [x1, y1, x2, y2] = mask.bounding_box().expect("an empty mask");
    // `Mask::bounding_box` gives the last pixel inside; the reference box ends one past it.
    let got = [x1, y1, x2 + 1, y2 + 1];
    eprintln!(
        "{backend}: mask area {area}, bbox {got:?}, score {}",
        mask.score
    );
    assert!(
        (area - REFERENCE_AREA).abs() <= 0.02 * REFERENCE_AREA,
        "{backend}: area {area} vs ~{REFERENCE_AREA}"
    );
    for (g, w) in got.iter().zip(REFERENCE_BBOX) {
        assert!(
            g.abs_diff(w) <= 3,
            "{backend}: bbox {got:?} vs {REFERENCE_BBOX:?}"
        );
    }
    assert!(mask.score > 0.9, "{backend}: predicted IoU {}", mask.score);
}

fn box_prompt() -> Prompt {
    Prompt {
        bbox: Some(BBox::new(11.0, 20.0, 369.0, 507.0)),
        ..Default::default()
    }
}

fn run_reference(loader: &dyn BackendLoader, backend: &str, shared: &Path) -> anyhow::Result<Mask> {
    let (enc, dec) = load(loader, shared)?;
    let mut sam = MobileSam::new(enc, dec, 0.0)?;
    let frame = astronaut_frame(shared)?;
    let masks = sam.segment(&frame, &[box_prompt()])?;
    check_reference(&masks[0], backend);
    assert_eq!(sam.encoder_runs(), 1);
    // A second prompt on the same frame (the astronaut's helmet, with a background point on the
    // flag behind): the decoder runs, the encoder does not.
    let second = Prompt {
        foreground: vec![(200.0, 110.0)],
        background: vec![(420.0, 80.0)],
        ..Default::default()
    };
    let again = sam.segment(&frame, &[second, box_prompt()])?;
    assert_eq!(
        sam.encoder_runs(),
        1,
        "{backend}: the encoder re-ran for a prompt on the same frame"
    );
    assert_eq!(sam.decoder_runs(), 3);
    assert_eq!(
        again[1], masks[0],
        "{backend}: the same prompt gave another mask"
    );
    assert!(
        again[0].area() > 0 && again[0].area() < masks[0].area(),
        "{backend}: helmet mask {}",
        again[0].area()
    );
    Ok(masks.into_iter().next().unwrap())
}

#[test]
fn tract_segments_the_astronaut_and_reuses_the_embedding() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    run_reference(
        &TractLoader::new(TractConfig { threads: 2 }),
        "tract",
        &shared,
    )?;
    Ok(())
}

#[test]
fn ort_segments_the_astronaut_and_reuses_the_embedding() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    if !rotrack_testkit::ort_library_or_skip("MobileSAM on ONNX Runtime") {
        return Ok(());
    }
    run_reference(
        &OrtLoader::new(OrtConfig {
            spin_wait: None,
            threads: 2,
            library: None,
            ..Default::default()
        }),
        "ort",
        &shared,
    )?;
    Ok(())
}

#[test]
fn a_frame_without_colour_is_an_error_naming_it() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    let (enc, dec) = load(&TractLoader::new(TractConfig { threads: 1 }), &shared)?;
    let mut sam = MobileSam::new(enc, dec, 0.0)?;
    let frame = Frame {
        index: 12,
        width: 64,
        height: 48,
        ..Default::default()
    };
    let msg = sam
        .segment(&frame, &[box_prompt()])
        .unwrap_err()
        .to_string();
    assert!(msg.contains("frame 12") && msg.contains("colour"), "{msg}");
    assert_eq!(sam.encoder_runs(), 0);
    Ok(())
}

/// The catalogue's int8 encoder (made here from the shared f32 one by the tract crate's quantizer)
/// on ONNX Runtime: the reference checks still hold, and the box prompt's mask has IoU >= 0.99 with
/// the f32 encoder's (measured 0.999; BENCHMARKS.md "An int8 MobileSAM encoder").
#[test]
fn ort_int8_encoder_gives_the_f32_mask() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    if !rotrack_testkit::ort_library_or_skip("MobileSAM on ONNX Runtime") {
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let int8 = dir.path().join("encoder_int8.onnx");
    rotrack_infer_tract::quantize::quantize_file(
        &model(&shared, "encoder.onnx", ENCODER_SHA256),
        &int8,
    )?;
    rotrack_infer::models::verify(&int8, &[rotrack_infer::models::INT8_ENCODER_SHA256.into()])?;
    let loader = OrtLoader::new(OrtConfig {
        threads: 2,
        ..Default::default()
    });
    let frame = astronaut_frame(&shared)?;
    let (enc, dec) = load(&loader, &shared)?;
    let f32_mask = MobileSam::new(enc, dec, 0.0)?.segment(&frame, &[box_prompt()])?;
    let enc8 = loader.load(&int8)?;
    let dec = loader.load(&model(&shared, "decoder.onnx", DECODER_SHA256))?;
    let int8_mask = MobileSam::new(enc8, dec, 0.0)?.segment(&frame, &[box_prompt()])?;
    check_reference(&int8_mask[0], "ort int8");
    let (a, b) = (&f32_mask[0].data, &int8_mask[0].data);
    let inter = a
        .iter()
        .zip(b)
        .filter(|(x, y)| **x != 0 && **y != 0)
        .count();
    let union = a
        .iter()
        .zip(b)
        .filter(|(x, y)| **x != 0 || **y != 0)
        .count();
    let iou = inter as f64 / union.max(1) as f64;
    eprintln!("int8 vs f32 mask IoU {iou:.4} ({inter} / {union})");
    assert!(iou >= 0.99, "int8 vs f32 mask IoU {iou}");
    Ok(())
}
