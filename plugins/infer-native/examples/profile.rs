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
    // Arithmetic rate per convolution kind, from the labels ("Conv <kind> KxK cin C -> [n, c, h, w]").
    let mut rate: HashMap<String, (f64, f64)> = HashMap::new();
    for (label, t) in &per_step {
        if let Some(macs) = conv_macs(label) {
            let kind = label.split(" cin").next().unwrap_or(label).to_string();
            let e = rate.entry(kind).or_default();
            e.0 += macs;
            e.1 += t / runs as f64;
        }
    }
    for (k, (macs, t)) in &rate {
        println!(
            "{k:>40} {:8.1} MMAC {:6.1} GMAC/s",
            macs / 1e6,
            macs / t / 1e9
        );
    }
    per_step.sort_by(|a, b| b.1.total_cmp(&a.1));
    println!("slowest steps:");
    let show = std::env::var("ALL").map(|_| usize::MAX).unwrap_or(12);
    for (l, t) in per_step.iter().take(show) {
        let rate = conv_macs(l)
            .map(|m| format!(" {:6.1} GMAC/s", m * runs as f64 / t / 1e9))
            .unwrap_or_default();
        println!("{:8.3} ms{rate}  {l}", 1e3 * t / runs as f64);
    }
    Ok(())
}

/// Multiply-adds of a convolution step, read from its label.
fn conv_macs(label: &str) -> Option<f64> {
    let rest = label.strip_prefix("Conv ")?;
    let mut words = rest.split_whitespace();
    let kind = words.next()?;
    let kernel = words.next()?;
    let (kh, kw) = kernel.split_once('x')?;
    let kk: f64 = kh.parse::<f64>().ok()? * kw.parse::<f64>().ok()?;
    let cin: f64 = rest
        .split(" cin ")
        .nth(1)?
        .split_whitespace()
        .next()?
        .parse()
        .ok()?;
    let dims: Vec<f64> = rest
        .split('[')
        .nth(1)?
        .trim_end_matches(']')
        .split(',')
        .filter_map(|d| d.trim().parse().ok())
        .collect();
    let out: f64 = dims.iter().product();
    Some(if kind == "Depthwise" {
        out * kk
    } else {
        out * kk * cin
    })
}
