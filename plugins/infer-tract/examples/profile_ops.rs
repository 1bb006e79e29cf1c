//! Where tract spends its time on a model: wall time per operator kind, summed over runs.
//!
//! `cargo run --release -p rotrack-infer-tract --example profile_ops -- <model.onnx> [threads] [runs]`
//! (inputs are zeros of the model's fixed input shapes).

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Instant;

use tract_onnx::prelude::*;
use tract_onnx::tract_core::internal::DimLike;
use tract_onnx::tract_core::plan::{eval, SimpleState};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args
        .first()
        .ok_or_else(|| anyhow::anyhow!("usage: profile_ops <model.onnx> [threads] [runs]"))?;
    let threads: usize = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let runs: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(20);
    // Experiment knobs: tract's thresholds for threading a matrix product or a row loop.
    let knob = |name: &str| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse::<usize>().ok())
    };
    if let Some(v) = knob("PANEL_T") {
        tract_linalg::multithread::set_threading_panel_threshold(v);
    }
    if let Some(v) = knob("MAC_T") {
        tract_linalg::multithread::set_threading_mac_threshold(v);
    }
    if let Some(v) = knob("ELEM_T") {
        tract_linalg::multithread::set_threading_element_threshold(v);
    }
    let model = tract_onnx::onnx().model_for_path(path)?.into_optimized()?;
    let mut options = RunOptions::default();
    if threads > 1 {
        options.executor = Some(tract_linalg::multithread::Executor::MultiThread(Arc::new(
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()?,
        )));
    }
    let plan = model.into_runnable_with_options(&options)?;
    let inputs: TVec<TValue> = plan
        .model()
        .input_outlets()?
        .iter()
        .map(|o| {
            let fact = plan.model().outlet_fact(*o).unwrap();
            let shape: Vec<usize> = fact.shape.iter().map(|d| d.to_usize().unwrap()).collect();
            Tensor::zero_dt(fact.datum_type, &shape)
                .unwrap()
                .into_tvalue()
        })
        .collect();
    let mut state = SimpleState::new(&plan)?;
    state.run(inputs.clone())?;
    let mut per_op: HashMap<String, (f64, usize)> = HashMap::new();
    let mut per_node: HashMap<usize, f64> = HashMap::new();
    let t0 = Instant::now();
    for _ in 0..runs {
        state.run_plan_with_eval(inputs.clone(), |session, op_state, node, input| {
            let t = Instant::now();
            let out = eval(session, op_state, node, input);
            let e = per_op.entry(node.op().name().to_string()).or_default();
            e.0 += t.elapsed().as_secs_f64();
            e.1 += 1;
            *per_node.entry(node.id).or_default() += t.elapsed().as_secs_f64();
            out
        })?;
    }
    let total = t0.elapsed().as_secs_f64() / runs as f64;
    let mut rows: Vec<_> = per_op.into_iter().collect();
    rows.sort_by(|a, b| b.1 .0.total_cmp(&a.1 .0));
    println!(
        "{threads} threads, {runs} runs: {:.2} ms per run",
        1e3 * total
    );
    for (op, (s, n)) in rows.iter().take(15) {
        println!(
            "{op:>24} {:8.2} ms/run  {:5} nodes",
            1e3 * s / runs as f64,
            n / runs
        );
    }
    if std::env::var_os("NODES").is_some() {
        let mut nodes: Vec<_> = per_node.into_iter().collect();
        nodes.sort_by(|a, b| b.1.total_cmp(&a.1));
        for (id, s) in nodes.iter().take(30) {
            let node = plan.model().node(*id);
            let shape = plan
                .model()
                .outlet_fact(OutletId::new(*id, 0))?
                .shape
                .clone();
            println!(
                "{:8.3} ms  {:>14} {:?}  {}",
                1e3 * s / runs as f64,
                node.op().name(),
                shape,
                node.op().info()?.join("; ")
            );
        }
    }
    Ok(())
}
