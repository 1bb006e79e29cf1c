//! YOLOX on the reference image, on every backend (tract, native, ort), and its bad-input errors.
//!
//! Reference (MODELS.md, ONNX Runtime + the Python demo's pre/post-processing): on `astronaut.png`
//! exactly one detection above 0.5, a `person` at 0.926 with box about [11, 20, 369, 507].
//! Needs `../shared` (models and test images): skipped with a printed reason when absent. The `ort`
//! tests also need `ORT_DYLIB_PATH` (see `scripts/install-ort.sh`).

use std::path::{Path, PathBuf};

use rotrack_core::registry::BuildContext;
use rotrack_core::{ColorImage, Detection, Detector, Frame};
use rotrack_detect_yolox::{load_image, YoloxDetector, YoloxError};
use rotrack_infer::{BackendLoader, InferError, InferenceBackend};
use rotrack_infer_native::{NativeConfig, NativeLoader};
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};

const YOLOX_SHA256: &str = "695e750a5d5754bb5a8d5325643b59282191a7e7a564e435a415fd3c578eab14";

fn shared() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip(
        "YOLOX on the astronaut",
        &["models/yolox_nano.onnx", "testdata/images/astronaut.png"],
    )
}

fn yolox_path(shared: &Path) -> PathBuf {
    // Resolving through the model module checks the hash like the detector does.
    rotrack_infer::models::resolve(
        shared.join("models/yolox_nano.onnx").to_str().unwrap(),
        Some(YOLOX_SHA256),
        None,
    )
    .unwrap()
}

fn tract(model: &Path) -> Result<Box<dyn InferenceBackend>, InferError> {
    TractLoader::new(TractConfig { threads: 2 }).load(model)
}

fn native(model: &Path) -> Result<Box<dyn InferenceBackend>, InferError> {
    NativeLoader::new(NativeConfig { threads: 2 }).load(model)
}

/// The ORT loader, or `None` with a SKIP line when no runtime library is configured.
fn ort_loader() -> Option<OrtLoader> {
    rotrack_testkit::ort_library_or_skip("YOLOX on ONNX Runtime").then(|| {
        OrtLoader::new(OrtConfig {
            spin_wait: None,
            threads: 2,
            library: None,
            ..Default::default()
        })
    })
}

fn detector(backend: Box<dyn InferenceBackend>) -> YoloxDetector {
    YoloxDetector::new(backend, None, &["person".to_string()], 0.1, 0.45).unwrap()
}

fn check_reference(dets: &[Detection], backend: &str) {
    let strong: Vec<_> = dets.iter().filter(|d| d.score > 0.5).collect();
    assert_eq!(
        strong.len(),
        1,
        "{backend}: detections above 0.5: {strong:?}"
    );
    let d = strong[0];
    assert_eq!(d.class_id, 0, "{backend}: class");
    assert!(
        (d.score - 0.926).abs() <= 0.01,
        "{backend}: score {}",
        d.score
    );
    let b = d.bbox;
    for (got, want) in [b.x1, b.y1, b.x2, b.y2]
        .into_iter()
        .zip([11.0, 20.0, 369.0, 507.0])
    {
        assert!(
            (got - want).abs() <= 2.0,
            "{backend}: box {b:?} vs [11, 20, 369, 507]"
        );
    }
    eprintln!(
        "{backend}: person {:.4} [{:.1}, {:.1}, {:.1}, {:.1}]",
        d.score, b.x1, b.y1, b.x2, b.y2
    );
}

#[test]
fn tract_finds_the_astronaut() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    let img = load_image(&shared.join("testdata/images/astronaut.png"))?;
    let mut det = detector(tract(&yolox_path(&shared))?);
    assert_eq!(det.input_size(), (416, 416));
    check_reference(&det.detect_image(&img)?, "tract");
    Ok(())
}

#[test]
fn native_finds_the_astronaut_and_agrees_with_tract() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    let img = load_image(&shared.join("testdata/images/astronaut.png"))?;
    let model = yolox_path(&shared);
    let mut native = detector(native(&model)?);
    assert_eq!(native.input_size(), (416, 416));
    check_reference(&native.detect_image(&img)?, "native");
    let mut tract = detector(tract(&model)?);
    let (a, b) = (native.raw_output(&img)?, tract.raw_output(&img)?);
    let diff = a.max_abs_diff(&b).expect("same output shape");
    eprintln!("max |native - tract| over the raw output: {diff:.2e}");
    assert!(diff < 1e-3, "raw outputs differ by {diff}");
    Ok(())
}

#[test]
fn ort_finds_the_astronaut_and_agrees_with_tract() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    let Some(loader) = ort_loader() else {
        return Ok(());
    };
    let img = load_image(&shared.join("testdata/images/astronaut.png"))?;
    let model = yolox_path(&shared);
    let mut ort = detector(loader.load(&model)?);
    check_reference(&ort.detect_image(&img)?, "ort");
    let mut tract = detector(tract(&model)?);
    let (a, b) = (ort.raw_output(&img)?, tract.raw_output(&img)?);
    let diff = a.max_abs_diff(&b).expect("same output shape");
    eprintln!("max |ort - tract| over the raw output: {diff:.2e}");
    assert!(diff < 1e-3, "raw outputs differ by {diff}");
    let mut native = detector(native(&model)?);
    let diff = a
        .max_abs_diff(&native.raw_output(&img)?)
        .expect("same output shape");
    eprintln!("max |ort - native| over the raw output: {diff:.2e}");
    assert!(diff < 1e-3, "raw outputs differ by {diff}");
    Ok(())
}

#[test]
fn builds_from_a_toml_config_and_detects_on_a_frame() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    rotrack_infer_tract::link();
    let cfg = format!(
        "kind = \"yolox\"\nmodel = \"{}\"\nsha256 = \"{YOLOX_SHA256}\"\nclasses = [\"person\", \"sports ball\"]\n\
         [backend]\nkind = \"tract\"\nthreads = 2\n",
        shared.join("models/yolox_nano.onnx").display()
    );
    let table: toml::Table = cfg.parse()?;
    let mut det = BuildContext::new("test.toml").build::<dyn Detector>(&table, "detector")?;
    assert!(det.needs_color());
    let img = load_image(&shared.join("testdata/images/astronaut.png"))?;
    let frame = Frame {
        index: 1,
        width: img.width,
        height: img.height,
        color: Some(img.into()),
        ..Default::default()
    };
    check_reference(&det.detect(&frame)?, "tract via config");
    // Without the image: a frame error, not a panic.
    let e = det
        .detect(&Frame {
            index: 7,
            ..Default::default()
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("frame 7") && e.contains("colour"), "{e}");
    Ok(())
}

#[test]
fn config_errors_name_the_problem() {
    let Some(shared) = shared() else { return };
    rotrack_infer_tract::link();
    let ctx = BuildContext::new("bad.toml");
    let model = shared.join("models/yolox_nano.onnx");
    let build = |extra: &str| {
        let t: toml::Table = format!("kind = \"yolox\"\nmodel = \"{}\"\n{extra}", model.display())
            .parse()
            .unwrap();
        ctx.build::<dyn Detector>(&t, "detector")
            .err()
            .map(|e| e.to_string())
    };
    let e = build("classes = [\"persn\"]").expect("unknown class");
    assert!(
        e.contains("persn") && e.contains("bad.toml") && e.contains("sports ball"),
        "{e}"
    );
    let e = build("sha256 = \"00\"").expect("wrong hash");
    assert!(e.contains("sha256") && e.contains(YOLOX_SHA256), "{e}");
    let e = build("score_tresh = 0.2").expect("misspelt key");
    assert!(e.contains("score_tresh"), "{e}");
}

#[test]
fn missing_and_truncated_models_are_errors() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    rotrack_infer_tract::link();
    // Missing model by catalogue name with no cache, and by path.
    let t: toml::Table = "kind = \"yolox\"\nmodel = \"no/such/model.onnx\"".parse()?;
    let e = BuildContext::new("m.toml")
        .build::<dyn Detector>(&t, "detector")
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("no/such/model.onnx") && e.contains("not found"),
        "{e}"
    );
    let e = tract(Path::new("/nonexistent/yolox.onnx"))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("/nonexistent/yolox.onnx"), "{e}");

    // A truncated copy: a load error naming the file, on both backends.
    let dir = tempfile::tempdir()?;
    let truncated = dir.path().join("truncated.onnx");
    let bytes = std::fs::read(shared.join("models/yolox_nano.onnx"))?;
    std::fs::write(&truncated, &bytes[..bytes.len() / 3])?;
    match tract(&truncated) {
        Err(InferError::InvalidModel { path, message, .. }) => {
            assert_eq!(path, truncated);
            eprintln!("tract on a truncated model: {message}");
        }
        other => panic!("expected InvalidModel, got {:?}", other.map(|b| b.kind())),
    }
    if let Some(loader) = ort_loader() {
        let e = loader
            .load(&truncated)
            .err()
            .expect("ort must refuse a truncated model");
        assert!(matches!(e, InferError::InvalidModel { .. }), "{e}");
        eprintln!("ort on a truncated model: {e}");
    }
    Ok(())
}

#[test]
fn a_model_with_the_wrong_signature_is_refused() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    if rotrack_testkit::shared_files_or_skip("wrong signature", &["models/mobilesam/decoder.onnx"])
        .is_none()
    {
        return Ok(());
    }
    let decoder = shared.join("models/mobilesam/decoder.onnx");
    let e = YoloxDetector::new(tract(&decoder)?, None, &[], 0.1, 0.45).unwrap_err();
    assert!(matches!(e, YoloxError::Signature(_)), "{e}");
    assert!(e.to_string().contains("image_embeddings"), "{e}");
    if let Some(loader) = ort_loader() {
        let e = YoloxDetector::new(loader.load(&decoder)?, None, &[], 0.1, 0.45).unwrap_err();
        assert!(matches!(e, YoloxError::Signature(_)), "{e}");
    }
    Ok(())
}

#[test]
fn bad_images_are_errors() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    let mut det = detector(tract(&yolox_path(&shared))?);
    let dir = tempfile::tempdir()?;

    let gray = dir.path().join("gray.png");
    image::GrayImage::from_pixel(32, 24, image::Luma([90])).save(&gray)?;
    let e = load_image(&gray).unwrap_err().to_string();
    assert!(e.contains("gray.png") && e.contains("grayscale"), "{e}");

    let deep = dir.path().join("rgb16.png");
    image::ImageBuffer::<image::Rgb<u16>, _>::from_pixel(32, 24, image::Rgb([1000u16, 2000, 3000]))
        .save(&deep)?;
    let e = load_image(&deep).unwrap_err().to_string();
    assert!(e.contains("rgb16.png") && e.contains("16 bits"), "{e}");

    let depth = dir.path().join("depth16.png");
    image::ImageBuffer::<image::Luma<u16>, _>::from_pixel(32, 24, image::Luma([1500u16]))
        .save(&depth)?;
    assert!(load_image(&depth)
        .unwrap_err()
        .to_string()
        .contains("grayscale"));

    // Buffers that bypass the loader: zero-sized, one byte per pixel.
    let e = det
        .detect_image(&ColorImage {
            width: 0,
            height: 0,
            data: vec![],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("zero size"), "{e}");
    let e = det
        .detect_image(&ColorImage {
            width: 0,
            height: 480,
            data: vec![],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("zero size"), "{e}");
    let e = det
        .detect_image(&ColorImage {
            width: 32,
            height: 24,
            data: vec![0; 32 * 24],
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("grayscale"), "{e}");
    // A frame with a zero-sized image is a frame error.
    let frame = Frame {
        index: 3,
        color: Some(ColorImage::zeros(0, 0).into()),
        ..Default::default()
    };
    let e = det.detect(&frame).unwrap_err().to_string();
    assert!(e.starts_with("frame 3") && e.contains("zero size"), "{e}");
    // A one-pixel image is valid input and gives no detection above 0.5.
    let one = ColorImage::zeros(1, 1);
    assert!(det.detect_image(&one)?.iter().all(|d| d.score < 0.5));
    Ok(())
}

/// `execution_provider = "cuda"` (or `tensorrt`) on a library without that provider (the CPU
/// wheel) runs on the CPU, says so in `device()`, and detects exactly as the CPU provider does; on
/// a GPU build it names the GPU provider and still finds the reference person.
#[test]
fn a_gpu_provider_falls_back_to_the_cpu_and_says_which_ran() -> anyhow::Result<()> {
    let Some(shared) = shared() else {
        return Ok(());
    };
    if ort_loader().is_none() {
        return Ok(());
    }
    let img = load_image(&shared.join("testdata/images/astronaut.png"))?;
    let model = yolox_path(&shared);
    let cpu = OrtLoader::new(OrtConfig {
        threads: 2,
        ..Default::default()
    })
    .load(&model)?;
    assert_eq!(
        cpu.device(),
        None,
        "the CPU provider is not reported as a device"
    );
    let mut cpu = detector(cpu);
    let want = cpu.raw_output(&img)?;
    let available = rotrack_infer_ort::available_providers()?;
    eprintln!("providers of the loaded library: {available:?}");
    for p in [
        rotrack_infer_ort::Provider::Cuda,
        rotrack_infer_ort::Provider::Tensorrt,
    ] {
        let b = OrtLoader::new(OrtConfig {
            threads: 2,
            execution_provider: p,
            ..Default::default()
        })
        .load(&model)?;
        let device = b.device().expect("a GPU provider was asked for");
        let mut det = detector(b);
        // A provider the library lists may still fail to register (the GPU build without CUDA
        // installed): then it falls back too.
        if device == p.ort_name() {
            assert!(available.iter().any(|a| a == p.ort_name()), "{available:?}");
            check_reference(&det.detect_image(&img)?, p.ort_name());
        } else {
            assert_eq!(device, "CPUExecutionProvider (fallback)");
            let diff = want
                .max_abs_diff(&det.raw_output(&img)?)
                .expect("same shape");
            assert_eq!(diff, 0.0, "the fallback is the CPU provider itself");
        }
    }
    Ok(())
}

#[test]
fn provider_options_are_checked() {
    rotrack_infer_ort::link();
    let ctx = BuildContext::new("test.toml");
    for (bad, key) in [
        (
            "kind = \"ort\"\nexecution_provider = \"gpu\"",
            "execution_provider",
        ),
        ("kind = \"ort\"\ndevice_id = 100", "device_id"),
    ] {
        let table: toml::Table = bad.parse().unwrap();
        let e = ctx
            .build::<dyn BackendLoader>(&table, "detector.backend")
            .err()
            .unwrap_or_else(|| panic!("{bad} was accepted"))
            .to_string();
        assert!(e.contains(key), "{bad}: {e}");
    }
}
