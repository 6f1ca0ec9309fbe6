//! A trained policy as an ONNX graph, in the layout BeyondMimic's deployers read.
//!
//! Inputs `obs` `[batch, obs_dim]` and (when there are tables) `time_step` `[batch, 1]`, float.
//! Outputs `actions` `[batch, action_dim]` — the raw network output; the deployer applies
//! `default + scale · a` — and one output per [`TimeTable`], the table's row at `time_step` (cast to an
//! integer and clamped to the table), e.g. the reference `joint_pos` at that step. A policy whose
//! actions are relative to something that moves with time (the reference's pose) carries that as
//! [`PolicyGraph::action_offset`], added inside the graph, so `actions` keeps the deployer's
//! `default + scale · a` meaning; the previous action a deployer feeds back in `obs` is then its
//! previous output, offset included, and the graph subtracts that offset before the network (see
//! [`PolicyGraph::last_action_at`]). The observation
//! normalizer is inside the graph (`(obs − shift) · scale`), so the deployer feeds raw observations.
//! Metadata strings ride in the model's `metadata_props`.
//!
//! ONNX has no Rust exporter for libtorch networks, so the graph is built from the weights
//! ([`MlpWeights`]) with the ONNX protobuf types: Sub, Mul, Gemm and Elu for the policy; Cast,
//! Reshape, Max, Min and Gather for the tables. Opset 17.

use std::path::Path;

use understudy_onnx::graph::{
    float_attribute, float_tensor, int_attribute, int64_tensor, model_bytes, node, value_info,
};
use understudy_onnx::onnx_protobuf::GraphProto;
use understudy_onnx::onnx_protobuf::tensor_proto::DataType;

use crate::{LearnError, MlpWeights};

pub use understudy_onnx::graph::OPSET;

/// Per-time-step data baked into the graph: `frames` rows of shape `row_shape`, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct TimeTable {
    pub name: String,
    pub row_shape: Vec<usize>,
    pub data: Vec<f32>,
}

impl TimeTable {
    pub fn frames(&self) -> usize {
        let row: usize = self.row_shape.iter().product();
        self.data.len().checked_div(row).unwrap_or(0)
    }
}

/// `table` as a constant of `frames` rows and a Gather of its row at `index` into `output`.
fn gather_row(graph: &mut GraphProto, table: &TimeTable, frames: usize, output: &str, index: &str) {
    let constant = format!("table.{}", table.name);
    let mut dims = vec![frames];
    dims.extend(&table.row_shape);
    graph.initializer.push(float_tensor(&constant, &dims, &table.data));
    graph.node.push(node("Gather", &[&constant, index], output, vec![int_attribute("axis", 0)]));
}

/// Everything an exported policy holds.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyGraph {
    pub actor: MlpWeights,
    /// `(shift, scale)`: the observation normalizer as `(obs − shift) · scale`; `None` for none.
    pub normalizer: Option<(Vec<f32>, Vec<f32>)>,
    pub tables: Vec<TimeTable>,
    /// Added to the network's output at `time_step` (rows of `action_dim`); `None` for none.
    pub action_offset: Option<TimeTable>,
    /// Where the previous action starts in `obs`, when the observation holds it: with an
    /// `action_offset`, the graph takes the deployer's previous `actions` back to the network's.
    pub last_action_at: Option<usize>,
    pub metadata: Vec<(String, String)>,
}

impl PolicyGraph {
    pub fn obs_dim(&self) -> usize {
        self.actor.inputs()
    }

    /// The serialized ONNX model.
    pub fn to_bytes(&self) -> Result<Vec<u8>, LearnError> {
        let obs_dim = self.obs_dim();
        let mut graph = GraphProto::new();
        graph.name = "understudy_policy".into();
        graph.input.push(value_info("obs", DataType::FLOAT, &[None, Some(obs_dim)]));

        let frames = self.time_index(&mut graph)?;
        let mut h = "obs".to_owned();
        if let (Some(offset), Some(at), Some(frames)) = (&self.action_offset, self.last_action_at, frames) {
            self.previous_action_to_policy(&mut graph, offset, at, frames)?;
            h = "obs.policy".into();
        }
        if let Some((shift, scale)) = &self.normalizer {
            graph.initializer.push(float_tensor("normalizer.shift", &[obs_dim], shift));
            graph.initializer.push(float_tensor("normalizer.scale", &[obs_dim], scale));
            graph.node.push(node("Sub", &[&h, "normalizer.shift"], "obs_centred", vec![]));
            graph.node.push(node("Mul", &["obs_centred", "normalizer.scale"], "obs_normalized", vec![]));
            h = "obs_normalized".into();
        }
        let layers = self.actor.layers.len();
        let network_out = if self.action_offset.is_some() { "actions.policy" } else { "actions" };
        for (k, layer) in self.actor.layers.iter().enumerate() {
            let (w, b) = (format!("actor.{k}.weight"), format!("actor.{k}.bias"));
            graph.initializer.push(float_tensor(&w, &[layer.outputs, layer.inputs], &layer.weight));
            graph.initializer.push(float_tensor(&b, &[layer.outputs], &layer.bias));
            let last = k + 1 == layers;
            let linear = if last { network_out.to_owned() } else { format!("actor.{k}.linear") };
            graph.node.push(node("Gemm", &[&h, &w, &b], &linear, vec![int_attribute("transB", 1)]));
            if last {
                break;
            }
            let activated = format!("actor.{k}.elu");
            graph.node.push(node("Elu", &[&linear], &activated, vec![float_attribute("alpha", 1.0)]));
            h = activated;
        }
        graph.output.push(value_info("actions", DataType::FLOAT, &[None, Some(self.actor.outputs())]));

        if let Some(frames) = frames {
            for table in &self.tables {
                gather_row(&mut graph, table, frames, &table.name, "time.index");
                let mut out_dims = vec![None];
                out_dims.extend(table.row_shape.iter().map(|&d| Some(d)));
                graph.output.push(value_info(&table.name, DataType::FLOAT, &out_dims));
            }
            if let Some(offset) = &self.action_offset {
                gather_row(&mut graph, offset, frames, "actions.offset", "time.index");
                graph.node.push(node("Add", &["actions.policy", "actions.offset"], "actions", vec![]));
            }
        }

        model_bytes(graph, "understudy", &self.metadata).map_err(LearnError::Backend)
    }

    /// With per-step tables: checks them, adds the `time_step` input and `time.index` (the step as
    /// an integer clamped to the tables' rows), and returns the tables' frame count.
    fn time_index(&self, graph: &mut GraphProto) -> Result<Option<usize>, LearnError> {
        let timed: Vec<&TimeTable> = self.tables.iter().chain(&self.action_offset).collect();
        if timed.is_empty() {
            return Ok(None);
        }
        let frames = timed.iter().map(|t| t.frames()).min().unwrap_or(0);
        if frames == 0 || timed.iter().any(|t| t.frames() != frames) {
            return Err(LearnError::Backend(format!(
                "every exported table needs the same number of frames (≥ 1); got {:?}",
                timed.iter().map(|t| (&t.name, t.frames())).collect::<Vec<_>>()
            )));
        }
        if let Some(offset) = &self.action_offset
            && offset.row_shape != [self.actor.outputs()]
        {
            return Err(LearnError::Backend(format!(
                "the action offset's rows are {:?}, the policy has {} actions",
                offset.row_shape,
                self.actor.outputs()
            )));
        }
        graph.input.push(value_info("time_step", DataType::FLOAT, &[None, Some(1)]));
        graph.initializer.push(int64_tensor("time.flat", &[-1]));
        graph.initializer.push(int64_tensor("time.first", &[0]));
        graph.initializer.push(int64_tensor("time.last", &[frames as i64 - 1]));
        let to_int = int_attribute("to", DataType::INT64 as i64);
        graph.node.push(node("Cast", &["time_step"], "time.int", vec![to_int]));
        graph.node.push(node("Reshape", &["time.int", "time.flat"], "time.row", vec![]));
        graph.node.push(node("Max", &["time.row", "time.first"], "time.above", vec![]));
        graph.node.push(node("Min", &["time.above", "time.last"], "time.index", vec![]));
        Ok(Some(frames))
    }

    /// `obs.policy`: `obs` with the previous action taken back to the network's own output. A
    /// deployer feeds its previous `actions` output, which holds the offset of the step before
    /// (`offset[t − 1]`, none at step 0, where both sides start from zero actions); the graph
    /// subtracts it, so the network sees what it saw in training.
    fn previous_action_to_policy(
        &self,
        graph: &mut GraphProto,
        offset: &TimeTable,
        at: usize,
        frames: usize,
    ) -> Result<(), LearnError> {
        let (obs_dim, actions) = (self.obs_dim(), self.actor.outputs());
        if at + actions > obs_dim {
            return Err(LearnError::Backend(format!(
                "the previous action at {at}..{} lies outside the {obs_dim} observations",
                at + actions
            )));
        }
        // Row t of the shifted table is offset[t − 1]; row 0 is zeros.
        let mut shifted = vec![0.0f32; actions];
        shifted.extend_from_slice(&offset.data);
        let shifted =
            TimeTable { name: "action_offset.previous".into(), row_shape: offset.row_shape.clone(), data: shifted };
        graph.initializer.push(int64_tensor("time.previous_last", &[frames as i64]));
        graph.node.push(node("Min", &["time.above", "time.previous_last"], "time.previous_index", vec![]));
        gather_row(graph, &shifted, frames + 1, "obs.previous_offset", "time.previous_index");
        let pads = [0, at as i64, 0, (obs_dim - at - actions) as i64];
        graph.initializer.push(int64_tensor("obs.previous_pads", &pads));
        graph.node.push(node("Pad", &["obs.previous_offset", "obs.previous_pads"], "obs.previous_correction", vec![]));
        graph.node.push(node("Sub", &["obs", "obs.previous_correction"], "obs.policy", vec![]));
        Ok(())
    }

    /// Writes the model through a temporary file and a rename.
    pub fn write(&self, path: &Path) -> Result<(), LearnError> {
        let bytes = self.to_bytes()?;
        let tmp = path.with_extension("onnx.partial");
        std::fs::write(&tmp, bytes).map_err(|e| LearnError::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
    }
}
