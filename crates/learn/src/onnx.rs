//! A trained policy as an ONNX graph, in the layout BeyondMimic's deployers read.
//!
//! Inputs `obs` `[batch, obs_dim]` and (when there are tables) `time_step` `[batch, 1]`, float.
//! Outputs `actions` `[batch, action_dim]` — the raw network output; the deployer applies
//! `default + scale · a` — and one output per [`TimeTable`], the table's row at `time_step` (cast to an
//! integer and clamped to the table), e.g. the reference `joint_pos` at that step. The observation
//! normalizer is inside the graph (`(obs − shift) · scale`), so the deployer feeds raw observations.
//! Metadata strings ride in the model's `metadata_props`.
//!
//! ONNX has no Rust exporter for libtorch networks, so the graph is built from the weights
//! ([`MlpWeights`]) with the ONNX protobuf types: Sub, Mul, Gemm and Elu for the policy; Cast,
//! Reshape, Max, Min and Gather for the tables. Opset 17.

use std::path::Path;

use onnx_protobuf::tensor_proto::DataType;
use onnx_protobuf::tensor_shape_proto::{Dimension, dimension};
use onnx_protobuf::type_proto::{self, Value};
use onnx_protobuf::{
    AttributeProto, GraphProto, Message, ModelProto, NodeProto, OperatorSetIdProto, StringStringEntryProto,
    TensorProto, TensorShapeProto, TypeProto, ValueInfoProto, attribute_proto::AttributeType,
};

use crate::{LearnError, MlpWeights};

pub const OPSET: i64 = 17;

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

/// Everything an exported policy holds.
#[derive(Debug, Clone, PartialEq)]
pub struct PolicyGraph {
    pub actor: MlpWeights,
    /// `(shift, scale)`: the observation normalizer as `(obs − shift) · scale`; `None` for none.
    pub normalizer: Option<(Vec<f32>, Vec<f32>)>,
    pub tables: Vec<TimeTable>,
    pub metadata: Vec<(String, String)>,
}

fn float_tensor(name: &str, dims: &[usize], data: &[f32]) -> TensorProto {
    let mut t = TensorProto::new();
    t.name = name.into();
    t.dims = dims.iter().map(|&d| d as i64).collect();
    t.data_type = DataType::FLOAT as i32;
    t.raw_data = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    t
}

fn int64_tensor(name: &str, data: &[i64]) -> TensorProto {
    let mut t = TensorProto::new();
    t.name = name.into();
    t.dims = vec![data.len() as i64];
    t.data_type = DataType::INT64 as i32;
    t.raw_data = data.iter().flat_map(|v| v.to_le_bytes()).collect();
    t
}

fn value_info(name: &str, elem: DataType, dims: &[Option<usize>]) -> ValueInfoProto {
    let mut shape = TensorShapeProto::new();
    shape.dim = dims
        .iter()
        .map(|d| {
            let mut dim = Dimension::new();
            dim.value = Some(match d {
                Some(n) => dimension::Value::DimValue(*n as i64),
                None => dimension::Value::DimParam("batch".into()),
            });
            dim
        })
        .collect();
    let mut tensor = type_proto::Tensor::new();
    tensor.elem_type = elem as i32;
    tensor.shape = Some(shape).into();
    let mut ty = TypeProto::new();
    ty.value = Some(Value::TensorType(tensor));
    let mut info = ValueInfoProto::new();
    info.name = name.into();
    info.type_ = Some(ty).into();
    info
}

fn node(op: &str, inputs: &[&str], output: &str, attributes: Vec<AttributeProto>) -> NodeProto {
    let mut n = NodeProto::new();
    n.op_type = op.into();
    n.name = format!("{op}_{output}");
    n.input = inputs.iter().map(|s| (*s).to_owned()).collect();
    n.output = vec![output.to_owned()];
    n.attribute = attributes;
    n
}

fn int_attribute(name: &str, value: i64) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::INT.into();
    a.i = value;
    a
}

fn float_attribute(name: &str, value: f32) -> AttributeProto {
    let mut a = AttributeProto::new();
    a.name = name.into();
    a.type_ = AttributeType::FLOAT.into();
    a.f = value;
    a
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

        let mut h = "obs".to_owned();
        if let Some((shift, scale)) = &self.normalizer {
            graph.initializer.push(float_tensor("normalizer.shift", &[obs_dim], shift));
            graph.initializer.push(float_tensor("normalizer.scale", &[obs_dim], scale));
            graph.node.push(node("Sub", &["obs", "normalizer.shift"], "obs_centred", vec![]));
            graph.node.push(node("Mul", &["obs_centred", "normalizer.scale"], "obs_normalized", vec![]));
            h = "obs_normalized".into();
        }
        let layers = self.actor.layers.len();
        for (k, layer) in self.actor.layers.iter().enumerate() {
            let (w, b) = (format!("actor.{k}.weight"), format!("actor.{k}.bias"));
            graph.initializer.push(float_tensor(&w, &[layer.outputs, layer.inputs], &layer.weight));
            graph.initializer.push(float_tensor(&b, &[layer.outputs], &layer.bias));
            let last = k + 1 == layers;
            let linear = if last { "actions".to_owned() } else { format!("actor.{k}.linear") };
            graph.node.push(node("Gemm", &[&h, &w, &b], &linear, vec![int_attribute("transB", 1)]));
            if last {
                break;
            }
            let activated = format!("actor.{k}.elu");
            graph.node.push(node("Elu", &[&linear], &activated, vec![float_attribute("alpha", 1.0)]));
            h = activated;
        }
        graph.output.push(value_info("actions", DataType::FLOAT, &[None, Some(self.actor.outputs())]));

        if !self.tables.is_empty() {
            let frames = self.tables.iter().map(TimeTable::frames).min().unwrap_or(0);
            if frames == 0 || self.tables.iter().any(|t| t.frames() != frames) {
                return Err(LearnError::Backend(format!(
                    "every exported table needs the same number of frames (≥ 1); got {:?}",
                    self.tables.iter().map(|t| (&t.name, t.frames())).collect::<Vec<_>>()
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
            for table in &self.tables {
                let constant = format!("table.{}", table.name);
                let mut dims = vec![frames];
                dims.extend(&table.row_shape);
                graph.initializer.push(float_tensor(&constant, &dims, &table.data));
                graph.node.push(node(
                    "Gather",
                    &[&constant, "time.index"],
                    &table.name,
                    vec![int_attribute("axis", 0)],
                ));
                let mut out_dims = vec![None];
                out_dims.extend(table.row_shape.iter().map(|&d| Some(d)));
                graph.output.push(value_info(&table.name, DataType::FLOAT, &out_dims));
            }
        }

        let mut model = ModelProto::new();
        model.ir_version = 8;
        model.producer_name = "understudy".into();
        model.producer_version = env!("CARGO_PKG_VERSION").into();
        let mut opset = OperatorSetIdProto::new();
        opset.version = OPSET;
        model.opset_import.push(opset);
        model.metadata_props = self
            .metadata
            .iter()
            .map(|(k, v)| {
                let mut e = StringStringEntryProto::new();
                e.key = k.clone();
                e.value = v.clone();
                e
            })
            .collect();
        model.graph = Some(graph).into();
        model.write_to_bytes().map_err(|e| LearnError::Backend(format!("cannot serialize the ONNX model: {e}")))
    }

    /// Writes the model through a temporary file and a rename.
    pub fn write(&self, path: &Path) -> Result<(), LearnError> {
        let bytes = self.to_bytes()?;
        let tmp = path.with_extension("onnx.partial");
        std::fs::write(&tmp, bytes).map_err(|e| LearnError::io(&tmp, e))?;
        std::fs::rename(&tmp, path).map_err(|e| LearnError::io(path, e))
    }
}
