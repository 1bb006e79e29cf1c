//! The native backend against tract (always) and ONNX Runtime (with `ORT_DYLIB_PATH`): YOLOX-Nano
//! from `../shared/models`, and small synthetic graphs that exercise the operators and attributes
//! YOLOX does not (groups, asymmetric pads, auto_pad, ceil_mode, negative slice steps, ...).
//! Every comparison runs both kernel sets: the fast one (the best of the CPU: AVX-512, else AVX2)
//! and the portable one, forced per backend.
//! Tolerance: 1e-3 absolute on YOLOX's raw output (as between tract and ort), 1e-4 on the
//! synthetic graphs, for either set. Shared-model tests print `SKIP:` when `../shared` is absent.

use std::path::PathBuf;

use prost::Message;
use rotrack_core::registry::BuildContext;
use rotrack_infer::{load_backend, BackendLoader, InferError, InferenceBackend, Tensor};
use rotrack_infer_native::{NativeBackend, NativeConfig, NativeLoader};
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};
use tract_onnx::pb;

fn models() -> Option<PathBuf> {
    rotrack_testkit::shared_files_or_skip("shared-model tests", &["models/yolox_nano.onnx"])
        .map(|d| d.join("models"))
}

fn native(threads: usize) -> NativeLoader {
    NativeLoader::new(NativeConfig { threads })
}

/// The kernel sets every comparison runs: the fast one (false) and the forced portable one.
const PATHS: [bool; 2] = [false, true];

/// The kernel set the running CPU should give, from its features (the engine's own choice is
/// checked against this).
fn expected_isa() -> &'static str {
    if std::env::var(rotrack_infer_native::PORTABLE_ENV).is_ok_and(|v| {
        matches!(
            v.trim().to_ascii_lowercase().as_str(),
            "1" | "true" | "yes" | "on"
        )
    }) {
        return "portable";
    }
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        let avx2 = has!("avx2") && has!("fma");
        if avx2 && has!("avx512f") && has!("avx512vl") {
            return "avx512";
        }
        if avx2 {
            return "avx2";
        }
    }
    "portable"
}

#[test]
fn the_engine_reports_the_kernels_of_this_cpu() {
    let isa = rotrack_infer_native::isa_path();
    eprintln!("native kernels on this CPU: {isa}");
    assert_eq!(isa, expected_isa());
}

/// `ROTRACK_NATIVE_PORTABLE=1` forces the portable kernels for the whole process: checked in a
/// child process running this test (the variable is read once per process).
#[test]
fn the_environment_variable_forces_the_portable_kernels() {
    const CHILD: &str = "ROTRACK_NATIVE_TEST_CHILD";
    if std::env::var_os(CHILD).is_some() {
        assert_eq!(rotrack_infer_native::isa_path(), "portable");
        return;
    }
    let name = "the_environment_variable_forces_the_portable_kernels";
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args(["--exact", name, "--test-threads", "1"])
        .env(rotrack_infer_native::PORTABLE_ENV, "1")
        .env(CHILD, "1")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

fn tract() -> TractLoader {
    TractLoader::new(TractConfig { threads: 1 })
}

/// A deterministic, image-like input.
fn pattern(shape: Vec<usize>, scale: f32) -> Tensor {
    let n: usize = shape.iter().product();
    let data = (0..n)
        .map(|i| (((i * 7919) % 251) as f32 / 251.0 - 0.3) * scale)
        .collect();
    Tensor::new(shape, data).unwrap()
}

fn run_one(net: &mut dyn InferenceBackend, x: &Tensor) -> Tensor {
    let name = net.inputs()[0].name.clone();
    net.run(&[(name.as_str(), x)]).unwrap().remove(0).1
}

#[test]
fn yolox_matches_tract_and_ort() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    let model = dir.join("yolox_nano.onnx");
    let x = pattern(vec![1, 3, 416, 416], 255.0);
    let want = run_one(tract().load(&model)?.as_mut(), &x);
    let fast = rotrack_infer_native::isa_path();
    if fast != "avx512" {
        eprintln!(
            "no AVX-512 kernels on this CPU ({fast}): the fast path runs the portable kernels (gemm{})",
            if fast == "avx2" { ", element-wise loops for AVX2" } else { "" }
        );
    }
    let mut outputs = Vec::new();
    for portable in PATHS {
        for threads in [1, 2] {
            let config = NativeConfig { threads };
            let mut net = if portable {
                NativeBackend::load_portable(&model, &config)?
            } else {
                NativeBackend::load(&model, &config)?
            };
            let isa = net.isa_path();
            assert_eq!(isa, if portable { "portable" } else { fast });
            let path = if portable {
                "portable path"
            } else {
                "fast path"
            };
            assert_eq!(net.kind(), "native");
            assert_eq!(net.inputs()[0].to_string(), "images [1,3,416,416]");
            assert_eq!(net.outputs()[0].to_string(), "output [1,3549,85]");
            let got = run_one(&mut net, &x);
            let diff = got.max_abs_diff(&want).expect("same shape");
            eprintln!("{path} ({isa} kernels), {threads} threads: max |native - tract| {diff:.2e}");
            assert!(
                diff < 1e-3,
                "{path} ({isa}), {threads} threads: differs from tract by {diff}"
            );
            // A second run reuses the plan's buffers: same result.
            assert_eq!(run_one(&mut net, &x).data, got.data);
            outputs.push((portable, threads, got));
        }
    }
    // The loader's switch gives the same kernels as `load_portable`.
    let got = run_one(native(1).with_portable(true).load(&model)?.as_mut(), &x);
    assert_eq!(
        got.data, outputs[2].2.data,
        "portable loader vs load_portable"
    );
    let between = outputs[0]
        .2
        .max_abs_diff(&outputs[2].2)
        .expect("same shape");
    eprintln!("max |fast - portable| {between:.2e} (1 thread)");
    if rotrack_testkit::ort_library_or_skip("native against ONNX Runtime") {
        let mut ort = OrtLoader::new(OrtConfig {
            spin_wait: None,
            threads: 2,
            library: None,
            ..Default::default()
        })
        .load(&model)?;
        let reference = run_one(ort.as_mut(), &x);
        let got = run_one(native(2).load(&model)?.as_mut(), &x);
        let diff = got.max_abs_diff(&reference).expect("same shape");
        eprintln!("max |native - ort| {diff:.2e}");
        assert!(diff < 1e-3, "differs from ort by {diff}");
    }
    Ok(())
}

#[test]
fn bad_models_and_inputs_are_errors() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    let tmp = tempfile::tempdir()?;
    let bytes = std::fs::read(dir.join("yolox_nano.onnx"))?;
    for (i, len) in [0, 100, bytes.len() / 2, bytes.len() - 1]
        .into_iter()
        .enumerate()
    {
        let p = tmp.path().join(format!("cut{i}.onnx"));
        std::fs::write(&p, &bytes[..len])?;
        let e = native(1)
            .load(&p)
            .err()
            .unwrap_or_else(|| panic!("a {len}-byte prefix must not load"));
        assert!(matches!(e, InferError::InvalidModel { .. }), "{len}: {e}");
        assert!(e.to_string().contains(&p.display().to_string()), "{e}");
    }
    let e = native(1)
        .load(&tmp.path().join("absent.onnx"))
        .err()
        .unwrap();
    assert!(matches!(e, InferError::Io { .. }), "{e}");
    // The MobileSAM decoder uses operators outside the engine's set: refused, naming one.
    let e = native(1)
        .load(&dir.join("mobilesam/decoder.onnx"))
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("not supported by the native engine") && e.contains("node"),
        "{e}"
    );
    let mut net = native(1).load(&dir.join("yolox_nano.onnx"))?;
    let e = net
        .run(&[("images", &Tensor::zeros(vec![1, 3, 320, 320]))])
        .unwrap_err();
    assert!(matches!(e, InferError::BadInput { .. }), "{e}");
    Ok(())
}

#[test]
fn selected_from_config_with_a_fallback_for_unsupported_models() -> anyhow::Result<()> {
    let Some(dir) = models() else { return Ok(()) };
    rotrack_infer_native::link();
    rotrack_infer_tract::link();
    let ctx = BuildContext::new("t.toml");
    let table: toml::Table = "kind = \"native\"\nthreads = 1\nfallback = [\"tract\"]".parse()?;
    let net = load_backend(
        Some(&table),
        "detector.backend",
        &ctx,
        &dir.join("yolox_nano.onnx"),
    )?;
    assert_eq!(net.kind(), "native");
    let net = load_backend(
        Some(&table),
        "segmenter.backend",
        &ctx,
        &dir.join("mobilesam/decoder.onnx"),
    )?;
    assert_eq!(net.kind(), "tract", "the decoder falls back to tract");
    let bad: toml::Table = "kind = \"native\"\nthread = 1".parse()?;
    let e = load_backend(
        Some(&bad),
        "detector.backend",
        &ctx,
        &dir.join("yolox_nano.onnx"),
    )
    .err()
    .unwrap()
    .to_string();
    assert!(e.contains("thread") && e.contains("t.toml"), "{e}");
    Ok(())
}

// ---- synthetic graphs -------------------------------------------------------------------------

fn ints(name: &str, v: &[i64]) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Ints as i32,
        ints: v.to_vec(),
        ..Default::default()
    }
}

fn int(name: &str, v: i64) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::Int as i32,
        i: v,
        ..Default::default()
    }
}

fn string(name: &str, v: &str) -> pb::AttributeProto {
    pb::AttributeProto {
        name: name.into(),
        r#type: pb::attribute_proto::AttributeType::String as i32,
        s: v.as_bytes().to_vec(),
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str, attrs: Vec<pb::AttributeProto>) -> pb::NodeProto {
    pb::NodeProto {
        op_type: op.into(),
        name: format!("{op}_{output}"),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        attribute: attrs,
        ..Default::default()
    }
}

fn f32_init(name: &str, dims: &[i64], seed: usize) -> pb::TensorProto {
    let n: i64 = dims.iter().product();
    pb::TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: 1,
        float_data: (0..n as usize)
            .map(|i| (((i + seed) * 31) % 17) as f32 / 17.0 - 0.5)
            .collect(),
        ..Default::default()
    }
}

fn i64_init(name: &str, v: &[i64]) -> pb::TensorProto {
    pb::TensorProto {
        name: name.into(),
        dims: vec![v.len() as i64],
        data_type: 7,
        int64_data: v.to_vec(),
        ..Default::default()
    }
}

fn value(name: &str, dims: &[i64]) -> pb::ValueInfoProto {
    use pb::tensor_shape_proto::{dimension, Dimension};
    pb::ValueInfoProto {
        name: name.into(),
        r#type: Some(pb::TypeProto {
            value: Some(pb::type_proto::Value::TensorType(pb::type_proto::Tensor {
                elem_type: 1,
                shape: Some(pb::TensorShapeProto {
                    dim: dims
                        .iter()
                        .map(|&d| Dimension {
                            value: Some(dimension::Value::DimValue(d)),
                            ..Default::default()
                        })
                        .collect(),
                }),
            })),
            ..Default::default()
        }),
        ..Default::default()
    }
}

/// Writes a one-input, one-output opset-13 model into a temporary folder.
fn write_model(
    name: &str,
    input: &[i64],
    output: &str,
    nodes: Vec<pb::NodeProto>,
    inits: Vec<pb::TensorProto>,
) -> anyhow::Result<(tempfile::TempDir, PathBuf)> {
    let model = pb::ModelProto {
        ir_version: 8,
        opset_import: vec![pb::OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        graph: Some(pb::GraphProto {
            name: name.into(),
            node: nodes,
            initializer: inits,
            input: vec![value("x", input)],
            output: vec![pb::ValueInfoProto {
                name: output.into(),
                ..Default::default()
            }],
            ..Default::default()
        }),
        ..Default::default()
    };
    let tmp = tempfile::tempdir()?;
    let path = tmp.path().join(format!("{name}.onnx"));
    std::fs::write(&path, model.encode_to_vec())?;
    Ok((tmp, path))
}

/// Writes a one-input, one-output opset-13 model and compares native with tract on it.
fn compare(
    name: &str,
    input: &[i64],
    output: &str,
    nodes: Vec<pb::NodeProto>,
    inits: Vec<pb::TensorProto>,
) -> anyhow::Result<()> {
    let (_tmp, path) = write_model(name, input, output, nodes, inits)?;
    let x = pattern(input.iter().map(|&d| d as usize).collect(), 4.0);
    let want = run_one(tract().load(&path)?.as_mut(), &x);
    for portable in PATHS {
        for threads in [1, 2] {
            let got = run_one(
                native(threads)
                    .with_portable(portable)
                    .load(&path)?
                    .as_mut(),
                &x,
            );
            assert_eq!(got.shape, want.shape, "{name}: shape");
            let diff = got.max_abs_diff(&want).unwrap();
            assert!(
                diff < 1e-4,
                "{name} ({threads} threads, portable {portable}): differs from tract by {diff}"
            );
        }
    }
    Ok(())
}

#[test]
fn grouped_strided_convolution_with_asymmetric_pads_and_relu() -> anyhow::Result<()> {
    compare(
        "grouped",
        &[1, 4, 11, 13],
        "y",
        vec![
            node(
                "Conv",
                &["x", "w", "b"],
                "c",
                vec![
                    int("group", 2),
                    ints("kernel_shape", &[3, 3]),
                    ints("strides", &[2, 2]),
                    ints("pads", &[0, 1, 1, 0]),
                ],
            ),
            node("Relu", &["c"], "y", vec![]),
        ],
        vec![f32_init("w", &[6, 2, 3, 3], 1), f32_init("b", &[6], 2)],
    )
}

#[test]
fn dilated_depthwise_same_padding_and_silu() -> anyhow::Result<()> {
    compare(
        "depthwise",
        &[1, 3, 37, 70],
        "y",
        vec![
            node(
                "Conv",
                &["x", "w", "b"],
                "c",
                vec![
                    int("group", 3),
                    ints("dilations", &[2, 2]),
                    string("auto_pad", "SAME_UPPER"),
                ],
            ),
            node("Sigmoid", &["c"], "s", vec![]),
            node("Mul", &["s", "c"], "y", vec![]),
        ],
        vec![f32_init("w", &[3, 1, 3, 3], 3), f32_init("b", &[3], 4)],
    )
}

#[test]
fn pooling_resizing_slicing_and_layout_ops() -> anyhow::Result<()> {
    compare(
        "layout",
        &[1, 2, 9, 10],
        "y",
        vec![
            node(
                "MaxPool",
                &["x"],
                "p",
                vec![
                    ints("kernel_shape", &[3, 3]),
                    ints("strides", &[2, 2]),
                    int("ceil_mode", 1),
                ],
            ),
            node(
                "Resize",
                &["p", "", "scales"],
                "r",
                vec![
                    string("mode", "nearest"),
                    string("coordinate_transformation_mode", "asymmetric"),
                    string("nearest_mode", "floor"),
                ],
            ),
            node(
                "Slice",
                &["r", "starts", "ends", "axes", "steps"],
                "s",
                vec![],
            ),
            node("Div", &["s", "d"], "q", vec![]),
            node("Transpose", &["q"], "t", vec![ints("perm", &[0, 3, 1, 2])]),
            node("Reshape", &["t", "shape"], "f", vec![]),
            node("Concat", &["f", "f"], "y", vec![int("axis", 1)]),
        ],
        vec![
            pb::TensorProto {
                name: "scales".into(),
                dims: vec![4],
                data_type: 1,
                float_data: vec![1.0, 1.0, 2.0, 2.0],
                ..Default::default()
            },
            i64_init("starts", &[-1, 1]),
            i64_init("ends", &[-100, 9]),
            i64_init("axes", &[3, 2]),
            i64_init("steps", &[-2, 3]),
            f32_init("d", &[1, 2, 1, 1], 5),
            i64_init("shape", &[1, -1]),
        ],
    )
}

#[test]
fn chained_slices_and_transposes_fold_into_one_gather() -> anyhow::Result<()> {
    compare(
        "chained",
        &[1, 3, 10, 12],
        "y",
        vec![
            node("Slice", &["x", "s1", "e1", "a1", "k1"], "p", vec![]),
            node("Slice", &["p", "s2", "e2", "a2", "k2"], "q", vec![]),
            node("Transpose", &["q"], "t", vec![ints("perm", &[0, 3, 2, 1])]),
            node("Slice", &["t", "s3", "e3", "a3", "k3"], "y", vec![]),
        ],
        vec![
            i64_init("s1", &[1]),
            i64_init("e1", &[12]),
            i64_init("a1", &[3]),
            i64_init("k1", &[2]),
            i64_init("s2", &[1]),
            i64_init("e2", &[10]),
            i64_init("a2", &[2]),
            i64_init("k2", &[2]),
            i64_init("s3", &[-1]),
            i64_init("e3", &[-100]),
            i64_init("a3", &[1]),
            i64_init("k3", &[-2]),
        ],
    )
}

/// `SiLU(conv1x1(x))` followed by an Add: folded into the convolution when the Add is the only
/// reader and the other operand exists before it; left alone otherwise. Every case must give the
/// graph's result.
#[test]
fn residual_additions_after_a_1x1_convolution() -> anyhow::Result<()> {
    let conv_silu = || {
        vec![
            node("Conv", &["x", "w", "b"], "c", vec![]),
            node("Sigmoid", &["c"], "s", vec![]),
            node("Mul", &["c", "s"], "m", vec![]),
        ]
    };
    let inits = || vec![f32_init("w", &[8, 8, 1, 1], 3), f32_init("b", &[8], 4)];
    let shape = [1, 8, 20, 21];
    // How many Add steps the engine runs on its own (those not folded into a convolution).
    let adds = |name: &str, nodes: Vec<pb::NodeProto>| -> anyhow::Result<usize> {
        let (_tmp, path) = write_model(name, &shape, "y", nodes, inits())?;
        let mut net = NativeBackend::load(&path, &NativeConfig { threads: 1 })?;
        let x = pattern(shape.iter().map(|&d| d as usize).collect(), 4.0);
        Ok(net
            .profile(&[&x])?
            .iter()
            .filter(|(label, _)| label.starts_with("Binary"))
            .count())
    };
    // Folded: y = x + m.
    let mut nodes = conv_silu();
    nodes.push(node("Add", &["x", "m"], "y", vec![]));
    compare("residual", &shape, "y", nodes.clone(), inits())?;
    assert_eq!(adds("residual", nodes)?, 0, "the Add is folded");
    // Not folded: m has a second reader.
    let mut nodes = conv_silu();
    nodes.push(node("Add", &["m", "x"], "z", vec![]));
    nodes.push(node("Add", &["z", "m"], "y", vec![]));
    compare("shared", &shape, "y", nodes.clone(), inits())?;
    assert_eq!(adds("shared", nodes)?, 2);
    // Not folded: the other operand is computed after the convolution.
    let mut nodes = conv_silu();
    nodes.push(node("Relu", &["x"], "r", vec![]));
    nodes.push(node("Add", &["m", "r"], "y", vec![]));
    compare("late", &shape, "y", nodes.clone(), inits())?;
    assert_eq!(adds("late", nodes)?, 1);
    Ok(())
}
