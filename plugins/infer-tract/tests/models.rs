//! The tract backend on the shared models: signatures, a run, and load errors.
//! Skipped with a printed reason when `../shared/models` is absent.

use std::path::PathBuf;

use rotrack_core::registry::BuildContext;
use rotrack_infer::{load_backend, BackendLoader, InferError, Tensor};
use rotrack_infer_tract::{TractConfig, TractLoader};

fn models() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("shared-model tests", &["models/yolox_nano.onnx"])
        .map(|d| d.join("models"))
}

fn loader() -> TractLoader {
    TractLoader::new(TractConfig { threads: 2 })
}

#[test]
fn yolox_signature_and_run() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    let mut net = loader().load(&dir.join("yolox_nano.onnx"))?;
    assert_eq!(net.kind(), "tract");
    assert_eq!(net.inputs().len(), 1);
    assert_eq!(net.inputs()[0].to_string(), "images [1,3,416,416]");
    assert_eq!(net.outputs()[0].to_string(), "output [1,3549,85]");
    let x = Tensor::full(vec![1, 3, 416, 416], 114.0);
    let out = net.run(&[("images", &x)])?;
    assert_eq!(out.len(), 1);
    assert_eq!(out[0].0, "output");
    assert_eq!(out[0].1.shape, [1, 3549, 85]);
    // Objectness is a probability; a flat grey image has no confident object.
    assert!(out[0]
        .1
        .data
        .chunks_exact(85)
        .all(|r| (0.0..=1.0).contains(&r[4]) && r[4] < 0.5));
    // Wrong inputs are errors before the model runs.
    let e = net
        .run(&[("images", &Tensor::zeros(vec![1, 3, 320, 320]))])
        .unwrap_err();
    assert!(
        matches!(e, InferError::BadInput { .. }) && e.to_string().contains("[1,3,416,416]"),
        "{e}"
    );
    assert!(matches!(
        net.run(&[("img", &x)]),
        Err(InferError::BadInput { .. })
    ));
    Ok(())
}

#[test]
fn registered_as_backend_tract() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    rotrack_infer_tract::link();
    let table: toml::Table = "kind = \"tract\"\nthreads = 1".parse()?;
    let net = load_backend(
        Some(&table),
        "detector.backend",
        &BuildContext::new("t.toml"),
        &dir.join("yolox_nano.onnx"),
    )?;
    assert_eq!(net.kind(), "tract");
    // The default when no table is given is tract too.
    let net = load_backend(
        None,
        "detector.backend",
        &BuildContext::new("t.toml"),
        &dir.join("yolox_nano.onnx"),
    )?;
    assert_eq!(net.kind(), "tract");
    let bad: toml::Table = "kind = \"tract\"\nthread = 1".parse()?;
    let e = load_backend(
        Some(&bad),
        "detector.backend",
        &BuildContext::new("t.toml"),
        &dir.join("yolox_nano.onnx"),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("thread") && e.contains("t.toml"), "{e}");
    Ok(())
}

#[test]
fn truncated_and_missing_models_are_errors() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    let tmp = tempfile::tempdir()?;
    let bytes = std::fs::read(dir.join("yolox_nano.onnx"))?;
    for (i, len) in [0, 100, bytes.len() / 2, bytes.len() - 1]
        .into_iter()
        .enumerate()
    {
        let p = tmp.path().join(format!("cut{i}.onnx"));
        std::fs::write(&p, &bytes[..len])?;
        let e = loader()
            .load(&p)
            .err()
            .unwrap_or_else(|| panic!("a {len}-byte prefix must not load"));
        assert!(matches!(e, InferError::InvalidModel { .. }), "{len}: {e}");
        assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    }
    let e = loader()
        .load(&tmp.path().join("absent.onnx"))
        .err()
        .unwrap();
    assert!(
        matches!(e, InferError::Io { .. }) && e.to_string().contains("absent.onnx"),
        "{e}"
    );
    let e = loader().load(tmp.path()).err().unwrap();
    assert!(e.to_string().contains("not a file"), "{e}");
    Ok(())
}

/// The MobileSAM decoder has an open point count: plans are made per input shape.
#[test]
fn mobilesam_decoder_runs_with_open_point_count() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    let mut net = loader().load(&dir.join("mobilesam/decoder.onnx"))?;
    let names: Vec<_> = net.inputs().iter().map(|i| i.to_string()).collect();
    eprintln!(
        "decoder inputs: {names:?}, outputs: {:?}",
        net.outputs()
            .iter()
            .map(|o| o.to_string())
            .collect::<Vec<_>>()
    );
    let embedding = Tensor::zeros(vec![1, 256, 64, 64]);
    let mask = Tensor::zeros(vec![1, 1, 256, 256]);
    let has_mask = Tensor::zeros(vec![1]);
    // `orig_im_size` is `[h, w]`: the mask comes back 64 rows by 48 columns.
    let size = Tensor::new(vec![2], vec![64.0, 48.0])?;
    for n in [2usize, 3] {
        let coords = Tensor::new(vec![1, n, 2], (0..2 * n).map(|i| 10.0 * i as f32).collect())?;
        let labels = Tensor::new(
            vec![1, n],
            (0..n)
                .map(|i| if i < 2 { 2.0 + i as f32 } else { -1.0 })
                .collect(),
        )?;
        let out = net.run(&[
            ("image_embeddings", &embedding),
            ("point_coords", &coords),
            ("point_labels", &labels),
            ("mask_input", &mask),
            ("has_mask_input", &has_mask),
            ("orig_im_size", &size),
        ])?;
        let masks = &out
            .iter()
            .find(|(n, _)| n == "masks")
            .expect("masks output")
            .1;
        assert_eq!(masks.shape, [1, 1, 64, 48], "{n} points");
    }
    Ok(())
}
