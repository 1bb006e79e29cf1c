//! Paired latency comparison of inference backends on YOLOX-Nano: the backends take turns in
//! blocks (12 runs, the first two not counted, then a 20 ms pause so that the worker threads
//! of the previous backend stop spinning), so that every backend sees the same moments of a noisy
//! machine; the ratio of each pair of neighbouring blocks is reported next to the medians.
//!
//! ```sh
//! export ORT_DYLIB_PATH="$(scripts/install-ort.sh)"
//! cargo run --release -p rotrack-detect-yolox --example compare_backends -- [runs] [threads] [model.onnx]
//! ```
//! Backends: `native`, `ort` (when `ORT_DYLIB_PATH` is set) and `tract`; preprocessing of one
//! 640x480 frame is done once, outside the timing.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use rotrack_detect_yolox::YoloxDetector;
use rotrack_infer::BackendLoader;
use rotrack_infer_native::{NativeConfig, NativeLoader};
use rotrack_infer_ort::{OrtConfig, OrtLoader};
use rotrack_infer_tract::{TractConfig, TractLoader};

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs: usize = args.first().map(|s| s.parse()).transpose()?.unwrap_or(100);
    let threads: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let shared = std::env::var_os("ROTRACK_SHARED")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("../shared"));
    let model = args
        .get(2)
        .map(PathBuf::from)
        .unwrap_or_else(|| shared.join("models/yolox_nano.onnx"));
    let image = rotrack_detect_yolox::load_image(&shared.join("testdata/images/astronaut.png"))
        .context("the astronaut image from ../shared (or ROTRACK_SHARED)")?;
    let mut names = vec!["native"];
    let mut dets = vec![NativeLoader::new(NativeConfig { threads }).load(&model)?];
    if std::env::var_os("ORT_DYLIB_PATH").is_some() {
        names.push("ort");
        dets.push(
            OrtLoader::new(OrtConfig {
                spin_wait: None,
                threads,
                library: None,
                ..Default::default()
            })
            .load(&model)?,
        );
    } else {
        eprintln!("SKIP ort: ORT_DYLIB_PATH is not set");
    }
    names.push("tract");
    dets.push(TractLoader::new(TractConfig { threads }).load(&model)?);
    let mut dets: Vec<YoloxDetector> = dets
        .into_iter()
        .map(|b| YoloxDetector::new(b, None, &["person".into()], 0.1, 0.45))
        .collect::<Result<_, _>>()?;
    for d in &mut dets {
        d.preprocess(&image)?;
        for _ in 0..5 {
            d.infer()?;
        }
    }
    const BLOCK: usize = 12;
    const WARM: usize = 2;
    let blocks = runs.div_ceil(BLOCK - WARM);
    let mut times: Vec<Vec<f64>> = vec![Vec::with_capacity(runs); dets.len()];
    for r in 0..blocks {
        // Alternate the order too, so no backend always runs right after another one.
        let order: Vec<usize> = if r % 2 == 0 {
            (0..dets.len()).collect()
        } else {
            (0..dets.len()).rev().collect()
        };
        for i in order {
            std::thread::sleep(std::time::Duration::from_millis(20));
            let mut block = Vec::with_capacity(BLOCK);
            for _ in 0..BLOCK {
                let t = Instant::now();
                dets[i].infer()?;
                block.push(t.elapsed().as_secs_f64() * 1e3);
            }
            times[i].extend(&block[WARM..]);
        }
    }
    let runs = times[0].len();
    println!(
        "{runs} runs each in blocks, {threads} threads, {}",
        model.display()
    );
    let base = times[0].clone();
    for (name, t) in names.iter().zip(&times) {
        let mut ratio: Vec<f64> = base.iter().zip(t).map(|(a, b)| a / b).collect();
        let mut sorted = t.clone();
        let fastest = sorted.iter().cloned().fold(f64::MAX, f64::min);
        println!(
            "{name:>7}: median {:7.2} ms, fastest {:7.2} ms; native / {name}, median of paired runs: {:.2}x",
            median(&mut sorted),
            fastest,
            median(&mut ratio)
        );
    }
    Ok(())
}
