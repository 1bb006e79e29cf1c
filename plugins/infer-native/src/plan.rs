//! A model prepared for fixed input shapes: every value's shape known, constants folded into the
//! steps that use them, SiLU (`x * sigmoid(x)`) fused into the convolution that produces `x`, and
//! one buffer per value kept across runs.
//!
//! - `build`: the builder state and the table from operator to builder, plus the fusions;
//! - `ops`: one builder per operator;
//! - `shape`: window geometry, broadcasting and axes;
//! - `memory`: the buffers the steps' slots live in;
//! - `exec`: one function per step kind.

mod build;
mod dispatch;
mod exec;
mod memory;
mod ops;
mod shape;
mod steps;

use crate::error::EngineError;
use crate::isa::Isa;
use crate::onnx::Model;
use crate::team::Team;

use build::{fuse_residuals, Builder};
pub(crate) use dispatch::SUPPORTED;
use exec::{exec, Ctx};
use memory::Memory;
use steps::{Step, Value};

/// A runnable plan.
#[derive(Debug)]
pub(crate) struct Plan {
    steps: Vec<Step>,
    mem: Memory,
    shapes: Vec<Vec<usize>>,
    inputs: Vec<usize>,
    outputs: Vec<usize>,
    scratch: Vec<f32>,
    /// The kernels the steps run.
    isa: Isa,
}

impl Plan {
    /// Prepares `model` for these input shapes (in the model's input order), to run the kernels
    /// of `isa`.
    pub(crate) fn build(
        model: &Model,
        shapes: &[Vec<usize>],
        isa: Isa,
    ) -> Result<Plan, EngineError> {
        let mut b = Builder::new(model, isa);
        let mut inputs = Vec::new();
        for (info, shape) in model.inputs.iter().zip(shapes) {
            let s = b.new_slot(shape.clone());
            b.values.insert(info.name.clone(), Value::Slot(s));
            inputs.push(s);
        }
        dispatch::build_nodes(&mut b)?;
        let mut outputs = Vec::new();
        for name in &model.outputs {
            let v =
                b.values.get(name).cloned().ok_or_else(|| {
                    EngineError::Model(format!("output `{name}` is never produced"))
                })?;
            outputs.push(b.slot(&v));
        }
        let mut steps = b.steps;
        fuse_residuals(&mut steps, &b.shapes, &outputs);
        let kept: Vec<usize> = inputs.iter().chain(&outputs).copied().collect();
        let mem = Memory::new(&b.shapes, &mut steps, b.consts, &kept);
        Ok(Plan {
            steps,
            mem,
            shapes: b.shapes,
            inputs,
            outputs,
            scratch: Vec::new(),
            isa,
        })
    }

    /// Runs like [`run`](Self::run) and returns the wall time of each step, labelled by its kind
    /// and output shape (for the `profile` example).
    pub(crate) fn run_timed(&mut self, inputs: &[&[f32]], team: &Team) -> Vec<(String, f64)> {
        for (&slot, data) in self.inputs.iter().zip(inputs) {
            self.mem.get_mut(slot).copy_from_slice(data);
        }
        let team = (team.size() > 1).then_some(team);
        let _open = team.map(Team::open);
        let mut cx = Ctx::new(team, self.isa, &mut self.scratch);
        let mut times = Vec::with_capacity(self.steps.len());
        for step in &self.steps {
            let t = std::time::Instant::now();
            exec(step, &mut self.mem, &mut cx);
            times.push((step.label(&self.shapes), t.elapsed().as_secs_f64()));
        }
        times
    }

    /// Output shapes, in graph order.
    pub(crate) fn output_shapes(&self) -> Vec<Vec<usize>> {
        self.outputs
            .iter()
            .map(|&s| self.shapes[s].clone())
            .collect()
    }

    /// Runs on `inputs` (model order, shapes as planned) and returns the outputs.
    pub(crate) fn run(&mut self, inputs: &[&[f32]], team: &Team) -> Vec<(Vec<usize>, Vec<f32>)> {
        for (&slot, data) in self.inputs.iter().zip(inputs) {
            self.mem.get_mut(slot).copy_from_slice(data);
        }
        let team = (team.size() > 1).then_some(team);
        let _open = team.map(Team::open);
        let mut cx = Ctx::new(team, self.isa, &mut self.scratch);
        for step in &self.steps {
            exec(step, &mut self.mem, &mut cx);
        }
        self.outputs
            .iter()
            .map(|&s| (self.shapes[s].clone(), self.mem.get(s).to_vec()))
            .collect()
    }
}
