//! Tests of the int8 MatMul quantizer on small models built here.

use std::path::Path;

use prost::Message;
use rotrack_infer::{BackendLoader, Tensor};
use tract_onnx::pb::{
    tensor_proto::DataType, tensor_shape_proto, type_proto, GraphProto, ModelProto, NodeProto,
    OperatorSetIdProto, TensorProto, TensorShapeProto, TypeProto, ValueInfoProto,
};

use crate::quantize::{quantize_matmul_int8, quantize_symmetric};
use crate::{TractConfig, TractLoader};

fn value(name: &str, dims: &[i64]) -> ValueInfoProto {
    ValueInfoProto {
        name: name.into(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: DataType::Float as i32,
                shape: Some(TensorShapeProto {
                    dim: dims
                        .iter()
                        .map(|&d| tensor_shape_proto::Dimension {
                            value: Some(tensor_shape_proto::dimension::Value::DimValue(d)),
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

fn weight(name: &str, rows: usize, cols: usize, seed: u32) -> TensorProto {
    let raw = (0..rows * cols)
        .flat_map(|i| {
            let v = (((i as u32).wrapping_mul(2654435761) ^ seed) % 2001) as f32 / 1000.0 - 1.0;
            v.to_le_bytes()
        })
        .collect();
    TensorProto {
        name: name.into(),
        dims: vec![rows as i64, cols as i64],
        data_type: DataType::Float as i32,
        raw_data: raw,
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str) -> NodeProto {
    NodeProto {
        name: format!("{op}_{output}"),
        op_type: op.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        ..Default::default()
    }
}

/// `Y = relu(X·W1)·W2·(X·W3)ᵀ + C`: three products with a constant weight (two of them share
/// the activation `X`) and one product of two activations, which stays in f32.
fn model(opset: i64) -> ModelProto {
    ModelProto {
        ir_version: 7,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: opset,
        }],
        graph: Some(GraphProto {
            name: "g".into(),
            node: vec![
                node("MatMul", &["X", "W1"], "H"),
                node("MatMul", &["X", "W3"], "K"),
                node("Relu", &["H"], "R"),
                node("MatMul", &["R", "W2"], "P"),
                node("Transpose", &["K"], "KT"),
                node("MatMul", &["P", "KT"], "Q"),
                node("Add", &["Q", "C"], "Y"),
            ],
            initializer: vec![
                weight("W1", 8, 6, 1),
                weight("W2", 6, 5, 2),
                weight("W3", 8, 5, 3),
                TensorProto {
                    name: "C".into(),
                    dims: vec![1],
                    data_type: DataType::Float as i32,
                    float_data: vec![0.5],
                    ..Default::default()
                },
            ],
            input: vec![value("X", &[3, 8])],
            output: vec![value("Y", &[3, 3])],
            ..Default::default()
        }),
        ..Default::default()
    }
}

fn run(bytes: &[u8], x: &Tensor) -> Vec<f32> {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("m.onnx");
    std::fs::write(&p, bytes).unwrap();
    let mut b = TractLoader::new(TractConfig { threads: 1 })
        .load(&p)
        .unwrap();
    let out = b.run(&[("X", x)]).unwrap();
    out[0].1.data.clone()
}

#[test]
fn weight_products_become_int8_and_stay_close() {
    let m = model(13);
    let bytes = m.encode_to_vec();
    let (q, report) = quantize_matmul_int8(&bytes, Path::new("t.onnx")).unwrap();
    assert_eq!(report.quantized, 3, "{report:?}");
    assert_eq!(report.kept, 1, "P·Kᵀ has no constant side");
    assert_eq!(report.weights, 8 * 6 + 6 * 5 + 8 * 5);
    let qm = ModelProto::decode(q.as_slice()).unwrap();
    let g = qm.graph.unwrap();
    let count = |op: &str| g.node.iter().filter(|n| n.op_type == op).count();
    assert_eq!(count("DynamicQuantizeLinear"), 2, "X once, R once");
    assert_eq!(count("MatMulInteger"), 3);
    assert_eq!(count("MatMul"), 1);
    let names: Vec<_> = g.initializer.iter().map(|t| t.name.as_str()).collect();
    for gone in ["W1", "W2", "W3"] {
        assert!(!names.contains(&gone), "{gone} still in {names:?}");
    }
    for kept in ["C", "W1_quantized", "W1_scale", "W1_zero_point"] {
        assert!(names.contains(&kept), "{kept} missing from {names:?}");
    }

    let x = Tensor::new(
        vec![3, 8],
        (0..24).map(|i| ((i * 7) % 11) as f32 / 5.0 - 1.0).collect(),
    )
    .unwrap();
    let want = run(&bytes, &x);
    let got = run(&q, &x);
    let scale = want.iter().fold(0f32, |a, v| a.max(v.abs()));
    let worst = want
        .iter()
        .zip(&got)
        .fold(0f32, |a, (w, g)| a.max((w - g).abs()));
    // Two chained 8-bit products: a few percent of the output's range, not more.
    assert!(
        worst <= 0.05 * scale,
        "max error {worst} against a range of {scale}: {want:?} vs {got:?}"
    );
    assert!(worst > 0.0, "nothing was quantized: outputs are identical");
}

#[test]
fn a_weight_read_elsewhere_keeps_its_f32_copy() {
    let mut m = model(13);
    let g = m.graph.as_mut().unwrap();
    g.node.push(node("Shape", &["W1"], "S"));
    g.output.push(value("S", &[2]));
    let (q, _) = quantize_matmul_int8(&m.encode_to_vec(), Path::new("t.onnx")).unwrap();
    let g = ModelProto::decode(q.as_slice()).unwrap().graph.unwrap();
    let names: Vec<_> = g.initializer.iter().map(|t| t.name.as_str()).collect();
    assert!(names.contains(&"W1") && !names.contains(&"W2"), "{names:?}");
}

#[test]
fn the_output_is_a_pure_function_of_the_input() {
    let bytes = model(13).encode_to_vec();
    let a = quantize_matmul_int8(&bytes, Path::new("t.onnx")).unwrap().0;
    let b = quantize_matmul_int8(&bytes, Path::new("t.onnx")).unwrap().0;
    assert_eq!(a, b);
}

#[test]
fn refusals_name_the_model_and_the_reason() {
    let old = quantize_matmul_int8(&model(10).encode_to_vec(), Path::new("old.onnx"))
        .unwrap_err()
        .to_string();
    assert!(
        old.contains("old.onnx") && old.contains("opset 10"),
        "{old}"
    );
    let junk = quantize_matmul_int8(b"\x0a\xff\xff\xff", Path::new("junk.onnx"))
        .unwrap_err()
        .to_string();
    assert!(
        junk.contains("junk.onnx") && junk.contains("not an ONNX model"),
        "{junk}"
    );
    let mut m = model(13);
    m.graph.as_mut().unwrap().initializer[1]
        .raw_data
        .truncate(7);
    let short = quantize_matmul_int8(&m.encode_to_vec(), Path::new("s.onnx"))
        .unwrap_err()
        .to_string();
    assert!(
        short.contains("`W2`") && short.contains("values"),
        "{short}"
    );
    let mut m = model(13);
    m.graph.as_mut().unwrap().initializer[0].raw_data[0..4]
        .copy_from_slice(&f32::NAN.to_le_bytes());
    let nan = quantize_matmul_int8(&m.encode_to_vec(), Path::new("n.onnx"))
        .unwrap_err()
        .to_string();
    assert!(nan.contains("`W1`") && nan.contains("NaN"), "{nan}");
}

#[test]
fn symmetric_rounding_matches_the_rule() {
    let (q, s) = quantize_symmetric(&[0.0, 1.27, -2.54, 0.01, 0.03, -0.03]).unwrap();
    assert!((s - 0.02).abs() < 1e-7, "{s}");
    // 0.01 / 0.02 = 0.5 rounds to 0 (even), 0.03 / 0.02 = 1.5 to 2.
    assert_eq!(q, [0, 64, -127, 0, 2, -2]);
    assert_eq!(quantize_symmetric(&[0.0; 4]).unwrap(), (vec![0; 4], 1.0));
    assert!(quantize_symmetric(&[f32::INFINITY]).is_err());
}

/// Thousands of mutated model files: each an `Ok` or an `Err`, never a panic.
#[test]
fn mutated_models_never_panic() {
    let bytes = model(13).encode_to_vec();
    let mut state = 0x9e3779b97f4a7c15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let (mut ok, mut err) = (0, 0);
    for _ in 0..4000 {
        let mut b = bytes.clone();
        for _ in 0..1 + next() % 6 {
            let i = (next() as usize) % b.len();
            match next() % 3 {
                0 => b[i] = next() as u8,
                1 => {
                    b.remove(i);
                }
                _ => b.insert(i, next() as u8),
            }
        }
        match quantize_matmul_int8(&b, Path::new("fuzz.onnx")) {
            Ok(_) => ok += 1,
            Err(_) => err += 1,
        }
    }
    assert!(ok > 0 && err > 0, "ok {ok}, err {err}");
}
