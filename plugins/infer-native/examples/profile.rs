//! Where the native engine spends its time on a model: wall time per step kind, over runs.
//!
//! `cargo run --release -p rotrack-infer-native --example profile -- <model.onnx> [threads] [runs]`
//! (inputs: a fixed pattern in the model's fixed input shapes).

use std::collections::HashMap;

use rotrack_infer::{InferenceBackend, Tensor};
use rotrack_infer_native::{NativeBackend, NativeConfig};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or_else(|| anyhow::anyhow!("usage: profile <model.onnx> [threads] [runs]"))?;
    let threads: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let runs: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let mut net = NativeBackend::load(path.as_ref(), &NativeConfig { threads })?;
    let inputs: Vec<Tensor> = net
        .inputs()
        .iter()
        .map(|i| {
            let shape = i
                .fixed_shape()
                .ok_or_else(|| anyhow::anyhow!("input {} has an open shape", i.name))?;
            let n: usize = shape.iter().product();
            Ok(Tensor::new(
                shape,
                (0..n).map(|k| ((k * 7919) % 255) as f32).collect(),
            )?)
        })
        .collect::<anyhow::Result<_>>()?;
    let refs: Vec<&Tensor> = inputs.iter().collect();
    net.profile(&refs)?;
    let mut per_kind: HashMap<String, (f64, usize)> = HashMap::new();
    let mut per_step: Vec<(String, f64)> = Vec::new();
    let mut total = 0.0;
    for r in 0..runs {
        for (i, (label, t)) in net.profile(&refs)?.into_iter().enumerate() {
            total += t;
            let kind: String = label.split(" [").next().unwrap_or(&label).to_string();
            let kind = kind.split(" cin").next().unwrap_or(&kind).to_string();
            let e = per_kind.entry(kind).or_default();
            e.0 += t;
            e.1 += 1;
            if r == 0 {
                per_step.push((label, t));
            } else {
                per_step[i].1 += t;
            }
        }
    }
    println!(
        "{threads} threads, {runs} runs: {:.2} ms per run",
        1e3 * total / runs as f64
    );
    let mut kinds: Vec<_> = per_kind.into_iter().collect();
    kinds.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    for (k, (t, n)) in kinds {
        println!(
            "{k:>40} {:8.3} ms/run {:5} steps",
            1e3 * t / runs as f64,
            n / runs
        );
    }
    per_step.sort_by(|a, b| b.1.total_cmp(&a.1));
    println!("slowest steps:");
    for (l, t) in per_step.iter().take(12) {
        println!("{:8.3} ms  {l}", 1e3 * t / runs as f64);
    }
    Ok(())
}
