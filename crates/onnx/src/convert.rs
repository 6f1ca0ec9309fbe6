//! TFLite → ONNX for the operators MediaPipe's BlazePose models use.
//!
//! The converted graph takes and gives what the TFLite file does — the same tensor names, NHWC
//! image tensors — and runs NCHW inside (ONNX's convolution layout): a Transpose after each 4-D
//! input, before each 4-D output and around a Reshape of a 4-D tensor. Weights are folded at
//! conversion: fp16 constants behind DEQUANTIZE become fp32 initializers, convolution filters are
//! reordered (OHWI → OIHW, depthwise 1HWC → C1HW), TFLite's SAME padding becomes explicit pads
//! (the extra row or column at the end, as TensorFlow does), and fused activations become their
//! own nodes. An operator outside the supported set is an error naming it and its index.

use std::collections::HashMap;

use onnx_protobuf::GraphProto;
use onnx_protobuf::tensor_proto::DataType;

use crate::graph::{
    float_tensor, int_attribute, int64_tensor, ints_attribute, model_bytes, node, string_attribute, value_info,
};
use crate::tflite::{Model, Operator, TfliteError, tensor_type};

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConvertError {
    #[error(transparent)]
    Tflite(#[from] TfliteError),
    #[error(
        "operator {index} is {op}, which the converter does not handle (it converts ADD, CONV_2D, DEPTHWISE_CONV_2D, \
         DEQUANTIZE, LOGISTIC, MAX_POOL_2D, PAD, RESHAPE, RESIZE_BILINEAR: MediaPipe's pose landmark models)"
    )]
    Unsupported { index: usize, op: String },
    #[error("operator {index} ({op}): {what}")]
    Invalid { index: usize, op: String, what: String },
    #[error("the model: {0}")]
    Model(String),
}

/// Builtin operator codes (`BuiltinOperator` in the TFLite schema).
mod op {
    pub const ADD: i32 = 0;
    pub const CONV_2D: i32 = 3;
    pub const DEPTHWISE_CONV_2D: i32 = 4;
    pub const DEQUANTIZE: i32 = 6;
    pub const LOGISTIC: i32 = 14;
    pub const MAX_POOL_2D: i32 = 17;
    pub const RESHAPE: i32 = 22;
    pub const RESIZE_BILINEAR: i32 = 23;
    pub const PAD: i32 = 34;
    pub const CUSTOM: i32 = 32;

    pub fn name(code: i32) -> String {
        let known = [
            (ADD, "ADD"),
            (1, "AVERAGE_POOL_2D"),
            (2, "CONCATENATION"),
            (CONV_2D, "CONV_2D"),
            (DEPTHWISE_CONV_2D, "DEPTHWISE_CONV_2D"),
            (DEQUANTIZE, "DEQUANTIZE"),
            (9, "FULLY_CONNECTED"),
            (LOGISTIC, "LOGISTIC"),
            (MAX_POOL_2D, "MAX_POOL_2D"),
            (18, "MUL"),
            (19, "RELU"),
            (RESHAPE, "RESHAPE"),
            (RESIZE_BILINEAR, "RESIZE_BILINEAR"),
            (25, "SOFTMAX"),
            (28, "TANH"),
            (PAD, "PAD"),
            (39, "TRANSPOSE"),
            (40, "MEAN"),
            (54, "PRELU"),
        ];
        known.iter().find(|(c, _)| *c == code).map_or_else(|| format!("builtin operator {code}"), |(_, n)| (*n).into())
    }
}

/// Fused activations (`ActivationFunctionType` in the TFLite schema).
mod activation {
    pub const NONE: i8 = 0;
    pub const RELU: i8 = 1;
    pub const RELU_N1_TO_1: i8 = 2;
    pub const RELU6: i8 = 3;
    pub const TANH: i8 = 4;
}

/// A tensor of the TFLite graph as the ONNX graph has it.
#[derive(Debug, Clone)]
enum Value {
    /// Computed at run time: its ONNX name, its TFLite (NHWC) shape, and whether the ONNX tensor
    /// is the NCHW transpose.
    Dynamic {
        name: String,
        shape: Vec<usize>,
        nchw: bool,
    },
    /// Known at conversion: float (fp32, or fp16 widened) or integer data, TFLite shape.
    Floats {
        shape: Vec<usize>,
        data: Vec<f32>,
    },
    Ints {
        data: Vec<i64>,
    },
}

struct Converter<'a> {
    model: &'a Model<'a>,
    values: HashMap<i32, Value>,
    graph: GraphProto,
    /// The operator being converted, for errors.
    index: usize,
    code: i32,
}

/// Converts a TFLite model (the file's bytes) to a serialized ONNX model.
pub fn tflite_to_onnx(bytes: &[u8]) -> Result<Vec<u8>, ConvertError> {
    convert_model(&Model::parse(bytes)?)
}

/// Converts a parsed TFLite model to a serialized ONNX model.
pub fn convert_model(model: &Model<'_>) -> Result<Vec<u8>, ConvertError> {
    let subgraph = match model.subgraphs.as_slice() {
        [one] => one,
        more => return Err(ConvertError::Model(format!("{} subgraphs; only single-graph models convert", more.len()))),
    };
    let mut c = Converter { model, values: HashMap::new(), graph: GraphProto::new(), index: 0, code: -1 };
    c.graph.name = if subgraph.name.is_empty() { "tflite".into() } else { subgraph.name.clone() };
    c.inputs()?;
    for (index, operator) in subgraph.operators.iter().enumerate() {
        c.index = index;
        c.code = model.operator_codes.get(operator.opcode).map_or(-1, |code| code.builtin);
        c.operator(operator)?;
    }
    c.outputs()?;
    model_bytes(c.graph, "understudy tflite converter", &[]).map_err(ConvertError::Model)
}

fn dims(shape: &[i32]) -> Result<Vec<usize>, String> {
    shape.iter().map(|&d| usize::try_from(d).map_err(|_| format!("a dimension {d} in {shape:?}"))).collect()
}

fn nhwc_to_nchw<T: Copy>(data: &[T], shape: &[usize]) -> Vec<T> {
    let (n, h, w, c) = (shape[0], shape[1], shape[2], shape[3]);
    let mut out = Vec::with_capacity(data.len());
    for b in 0..n {
        for ch in 0..c {
            for y in 0..h {
                for x in 0..w {
                    out.push(data[((b * h + y) * w + x) * c + ch]);
                }
            }
        }
    }
    out
}

/// TFLite's SAME padding along one axis: `(begin, end)`, the odd one at the end.
fn same_padding(input: usize, kernel: usize, stride: usize, dilation: usize) -> (i64, i64) {
    let out = input.div_ceil(stride.max(1));
    let span = (kernel - 1) * dilation + 1;
    let total = ((out.saturating_sub(1)) * stride + span).saturating_sub(input) as i64;
    (total / 2, total - total / 2)
}

impl Converter<'_> {
    fn subgraph(&self) -> &crate::tflite::Subgraph<'_> {
        &self.model.subgraphs[0]
    }

    fn invalid(&self, what: impl Into<String>) -> ConvertError {
        ConvertError::Invalid { index: self.index, op: op::name(self.code), what: what.into() }
    }

    fn tensor(&self, index: i32) -> Result<&crate::tflite::Tensor, ConvertError> {
        usize::try_from(index)
            .ok()
            .and_then(|i| self.subgraph().tensors.get(i))
            .ok_or_else(|| self.invalid(format!("names tensor {index}, which the graph does not have")))
    }

    /// A tensor's value: computed already, or read from its buffer.
    fn value(&self, index: i32) -> Result<Value, ConvertError> {
        if let Some(v) = self.values.get(&index) {
            return Ok(v.clone());
        }
        let tensor = self.tensor(index)?;
        let data = self.model.buffers.get(tensor.buffer).copied().unwrap_or(&[]);
        let shape = dims(&tensor.shape).map_err(|e| self.invalid(e))?;
        if data.is_empty() {
            return Err(self.invalid(format!("reads tensor `{}`, which nothing computed and has no data", tensor.name)));
        }
        let count: usize = shape.iter().product();
        let width = match tensor.element {
            tensor_type::FLOAT32 | tensor_type::INT32 => 4,
            tensor_type::FLOAT16 => 2,
            tensor_type::INT64 => 8,
            other => {
                return Err(self.invalid(format!(
                    "constant `{}` is {} (quantized models do not convert)",
                    tensor.name,
                    tensor_type::name(other)
                )));
            }
        };
        if data.len() != count * width {
            return Err(self.invalid(format!(
                "constant `{}` has {} bytes for shape {shape:?} of {}",
                tensor.name,
                data.len(),
                tensor_type::name(tensor.element)
            )));
        }
        Ok(match tensor.element {
            tensor_type::FLOAT32 => Value::Floats {
                shape,
                data: data.chunks_exact(4).map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]])).collect(),
            },
            tensor_type::FLOAT16 => Value::Floats {
                shape,
                data: data.chunks_exact(2).map(|b| half::f16::from_le_bytes([b[0], b[1]]).to_f32()).collect(),
            },
            tensor_type::INT32 => Value::Ints {
                data: data.chunks_exact(4).map(|b| i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))).collect(),
            },
            _ => Value::Ints {
                data: data.chunks_exact(8).map(|b| i64::from_le_bytes(b.try_into().unwrap_or([0; 8]))).collect(),
            },
        })
    }

    /// A run-time input's ONNX name, in NCHW when `nchw` (and the value is 4-D).
    fn dynamic(&self, index: i32) -> Result<(String, Vec<usize>, bool), ConvertError> {
        match self.value(index)? {
            Value::Dynamic { name, shape, nchw } => Ok((name, shape, nchw)),
            _ => Err(self.invalid(format!("expects tensor {index} computed at run time, not a constant"))),
        }
    }

    fn floats(&self, index: i32) -> Result<(Vec<usize>, Vec<f32>), ConvertError> {
        match self.value(index)? {
            Value::Floats { shape, data } => Ok((shape, data)),
            _ => Err(self.invalid(format!("expects tensor {index} to be a float constant"))),
        }
    }

    fn ints(&self, index: i32) -> Result<Vec<i64>, ConvertError> {
        match self.value(index)? {
            Value::Ints { data } => Ok(data),
            _ => Err(self.invalid(format!("expects tensor {index} to be an integer constant"))),
        }
    }

    fn input_at(&self, operator: &Operator<'_>, k: usize) -> Result<i32, ConvertError> {
        operator.inputs.get(k).copied().ok_or_else(|| self.invalid(format!("has no input {k}")))
    }

    fn output_shape(&self, operator: &Operator<'_>) -> Result<(i32, Vec<usize>), ConvertError> {
        let &[out] = operator.outputs.as_slice() else {
            return Err(self.invalid(format!("has {} outputs, expected one", operator.outputs.len())));
        };
        let shape = dims(&self.tensor(out)?.shape).map_err(|e| self.invalid(e))?;
        Ok((out, shape))
    }

    fn initializer(&mut self, name: &str, dims: &[usize], data: &[f32]) -> String {
        self.graph.initializer.push(float_tensor(name, dims, data));
        name.to_owned()
    }

    fn int64s(&mut self, name: &str, data: &[i64]) -> String {
        self.graph.initializer.push(int64_tensor(name, data));
        name.to_owned()
    }

    fn inputs(&mut self) -> Result<(), ConvertError> {
        let inputs = self.subgraph().inputs.clone();
        for index in inputs {
            let tensor = self.tensor(index)?.clone();
            if tensor.element != tensor_type::FLOAT32 {
                return Err(ConvertError::Model(format!(
                    "input `{}` is {}; only float inputs convert",
                    tensor.name,
                    tensor_type::name(tensor.element)
                )));
            }
            let shape = dims(&tensor.shape).map_err(ConvertError::Model)?;
            let io: Vec<Option<usize>> = shape.iter().map(|&d| Some(d)).collect();
            self.graph.input.push(value_info(&tensor.name, DataType::FLOAT, &io));
            let value = if shape.len() == 4 {
                let name = format!("tensor_{index}");
                self.graph.node.push(node(
                    "Transpose",
                    &[&tensor.name],
                    &name,
                    vec![ints_attribute("perm", &[0, 3, 1, 2])],
                ));
                Value::Dynamic { name, shape, nchw: true }
            } else {
                Value::Dynamic { name: tensor.name.clone(), shape, nchw: false }
            };
            self.values.insert(index, value);
        }
        Ok(())
    }

    fn outputs(&mut self) -> Result<(), ConvertError> {
        let outputs = self.subgraph().outputs.clone();
        for index in outputs {
            let tensor = self.tensor(index)?.clone();
            let Some(Value::Dynamic { name, shape, nchw }) = self.values.get(&index).cloned() else {
                return Err(ConvertError::Model(format!("output `{}` is not computed by the graph", tensor.name)));
            };
            if nchw {
                self.graph.node.push(node(
                    "Transpose",
                    &[&name],
                    &tensor.name,
                    vec![ints_attribute("perm", &[0, 2, 3, 1])],
                ));
            } else {
                self.graph.node.push(node("Identity", &[&name], &tensor.name, vec![]));
            }
            let io: Vec<Option<usize>> = shape.iter().map(|&d| Some(d)).collect();
            self.graph.output.push(value_info(&tensor.name, DataType::FLOAT, &io));
        }
        Ok(())
    }

    /// Emits `op_type` producing tensor `out`, then the fused activation; records the result.
    fn emit(
        &mut self,
        op_type: &str,
        inputs: &[&str],
        attributes: Vec<onnx_protobuf::AttributeProto>,
        (out, shape): (i32, Vec<usize>),
        nchw: bool,
        activation: i8,
    ) -> Result<(), ConvertError> {
        let name = format!("tensor_{out}");
        let raw = if activation == activation::NONE { name.clone() } else { format!("{name}_linear") };
        self.graph.node.push(node(op_type, inputs, &raw, attributes));
        match activation {
            activation::NONE => {}
            activation::RELU => self.graph.node.push(node("Relu", &[&raw], &name, vec![])),
            activation::RELU_N1_TO_1 | activation::RELU6 => {
                let (lo, hi) = if activation == activation::RELU6 { (0.0, 6.0) } else { (-1.0, 1.0) };
                let lo_name = self.initializer(&format!("{name}_min"), &[], &[lo]);
                let hi_name = self.initializer(&format!("{name}_max"), &[], &[hi]);
                self.graph.node.push(node("Clip", &[&raw, &lo_name, &hi_name], &name, vec![]));
            }
            activation::TANH => self.graph.node.push(node("Tanh", &[&raw], &name, vec![])),
            other => return Err(self.invalid(format!("a fused activation {other} the converter does not know"))),
        }
        self.values.insert(out, Value::Dynamic { name, shape, nchw });
        Ok(())
    }

    fn options<'b>(&self, operator: &Operator<'b>) -> Result<crate::tflite::Table<'b>, ConvertError> {
        operator.options.ok_or_else(|| self.invalid("has no options table"))
    }

    fn operator(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        match self.code {
            op::DEQUANTIZE => {
                let (shape, data) = self.floats(self.input_at(operator, 0)?)?;
                let (out, _) = self.output_shape(operator)?;
                self.values.insert(out, Value::Floats { shape, data });
                Ok(())
            }
            op::CONV_2D | op::DEPTHWISE_CONV_2D => self.convolution(operator),
            op::MAX_POOL_2D => self.max_pool(operator),
            op::ADD => self.add(operator),
            op::PAD => self.pad(operator),
            op::RESIZE_BILINEAR => self.resize(operator),
            op::RESHAPE => self.reshape(operator),
            op::LOGISTIC => {
                let (x, _, nchw) = self.dynamic(self.input_at(operator, 0)?)?;
                let out = self.output_shape(operator)?;
                self.emit("Sigmoid", &[&x], vec![], out, nchw, activation::NONE)
            }
            op::CUSTOM => {
                let custom = self.model.operator_codes.get(operator.opcode).map_or("", |c| c.custom.as_str());
                Err(ConvertError::Unsupported { index: self.index, op: format!("the custom operator `{custom}`") })
            }
            code => Err(ConvertError::Unsupported { index: self.index, op: op::name(code) }),
        }
    }

    /// A 4-D run-time input in NCHW, with its NHWC shape.
    fn image_input(&self, operator: &Operator<'_>) -> Result<(String, Vec<usize>), ConvertError> {
        let (x, shape, nchw) = self.dynamic(self.input_at(operator, 0)?)?;
        if !nchw || shape.len() != 4 {
            return Err(self.invalid(format!("expects a 4-D image tensor, got shape {shape:?}")));
        }
        Ok((x, shape))
    }

    /// Explicit ONNX pads `[top, left, bottom, right]` for TFLite's padding mode.
    fn pads(
        &self,
        padding: i8,
        input: &[usize],
        kernel: [usize; 2],
        stride: [usize; 2],
        dilation: [usize; 2],
    ) -> Vec<i64> {
        if padding != 0 {
            return vec![0; 4];
        }
        let (top, bottom) = same_padding(input[1], kernel[0], stride[0], dilation[0]);
        let (left, right) = same_padding(input[2], kernel[1], stride[1], dilation[1]);
        vec![top, left, bottom, right]
    }

    fn positive(&self, value: i32, what: &str) -> Result<usize, ConvertError> {
        usize::try_from(value).ok().filter(|&v| v > 0).ok_or_else(|| self.invalid(format!("{what} is {value}")))
    }

    fn convolution(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let depthwise = self.code == op::DEPTHWISE_CONV_2D;
        let (x, in_shape) = self.image_input(operator)?;
        let (w_shape, w) = self.floats(self.input_at(operator, 1)?)?;
        let o = self.options(operator)?;
        // Conv2DOptions: padding, stride_w, stride_h, fused_activation_function, dilation_w, dilation_h.
        // DepthwiseConv2DOptions: padding, stride_w, stride_h, depth_multiplier, fused, dilation_w, dilation_h.
        let skip = usize::from(depthwise);
        let padding = o.i8(0, 0)?;
        let stride = [
            self.positive(o.i32(2, 0)?, "the vertical stride")?,
            self.positive(o.i32(1, 0)?, "the horizontal stride")?,
        ];
        let activation = o.i8(3 + skip, 0)?;
        let dilation = [
            self.positive(o.i32(5 + skip, 1)?, "the vertical dilation")?,
            self.positive(o.i32(4 + skip, 1)?, "the horizontal dilation")?,
        ];
        if w_shape.len() != 4 {
            return Err(self.invalid(format!("a filter of shape {w_shape:?}, expected 4-D")));
        }
        let (kh, kw) = (w_shape[1], w_shape[2]);
        let channels = in_shape[3];
        let (outputs, group, weight) = if depthwise {
            // [1, kh, kw, C·m] → [C·m, 1, kh, kw]; group = C.
            let oc = w_shape[3];
            if w_shape[0] != 1 || channels == 0 || oc % channels != 0 {
                return Err(self.invalid(format!("a depthwise filter {w_shape:?} for {channels} channels")));
            }
            let mut reordered = vec![0.0f32; w.len()];
            for y in 0..kh {
                for xx in 0..kw {
                    for c in 0..oc {
                        reordered[(c * kh + y) * kw + xx] = w[(y * kw + xx) * oc + c];
                    }
                }
            }
            (oc, channels, reordered)
        } else {
            // [O, kh, kw, I] → [O, I, kh, kw].
            let (oc, ic) = (w_shape[0], w_shape[3]);
            if ic != channels {
                return Err(self.invalid(format!("a filter {w_shape:?} for an input of {channels} channels")));
            }
            let mut reordered = vec![0.0f32; w.len()];
            for out in 0..oc {
                for y in 0..kh {
                    for xx in 0..kw {
                        for c in 0..ic {
                            reordered[((out * ic + c) * kh + y) * kw + xx] = w[((out * kh + y) * kw + xx) * ic + c];
                        }
                    }
                }
            }
            (oc, 1, reordered)
        };
        let per_group = if depthwise { 1 } else { channels };
        let w_name =
            self.initializer(&format!("tensor_{}_filter", operator.outputs[0]), &[outputs, per_group, kh, kw], &weight);
        let mut inputs = vec![x, w_name];
        if let Some(&b) = operator.inputs.get(2).filter(|&&b| b >= 0) {
            let (_, bias) = self.floats(b)?;
            if bias.len() != outputs {
                return Err(self.invalid(format!("a bias of {} values for {outputs} channels", bias.len())));
            }
            inputs.push(self.initializer(&format!("tensor_{}_bias", operator.outputs[0]), &[outputs], &bias));
        }
        let (out, out_shape) = self.output_shape(operator)?;
        let attributes = vec![
            ints_attribute("kernel_shape", &[kh as i64, kw as i64]),
            ints_attribute("strides", &[stride[0] as i64, stride[1] as i64]),
            ints_attribute("dilations", &[dilation[0] as i64, dilation[1] as i64]),
            ints_attribute("pads", &self.pads(padding, &in_shape, [kh, kw], stride, dilation)),
            int_attribute("group", group as i64),
        ];
        let refs: Vec<&str> = inputs.iter().map(String::as_str).collect();
        self.emit("Conv", &refs, attributes, (out, out_shape), true, activation)
    }

    fn max_pool(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let (x, in_shape) = self.image_input(operator)?;
        let o = self.options(operator)?;
        // Pool2DOptions: padding, stride_w, stride_h, filter_width, filter_height, fused_activation_function.
        let stride = [
            self.positive(o.i32(2, 0)?, "the vertical stride")?,
            self.positive(o.i32(1, 0)?, "the horizontal stride")?,
        ];
        let kernel =
            [self.positive(o.i32(4, 0)?, "the filter height")?, self.positive(o.i32(3, 0)?, "the filter width")?];
        let pads = self.pads(o.i8(0, 0)?, &in_shape, kernel, stride, [1, 1]);
        let activation = o.i8(5, 0)?;
        let attributes = vec![
            ints_attribute("kernel_shape", &[kernel[0] as i64, kernel[1] as i64]),
            ints_attribute("strides", &[stride[0] as i64, stride[1] as i64]),
            ints_attribute("pads", &pads),
        ];
        let out = self.output_shape(operator)?;
        self.emit("MaxPool", &[&x], attributes, out, true, activation)
    }

    /// An ADD operand as an ONNX name that broadcasts against the other (NCHW when that one is).
    fn operand(&mut self, index: i32, nchw: bool, k: usize) -> Result<String, ConvertError> {
        match self.value(index)? {
            Value::Dynamic { name, nchw: n, .. } if n == nchw => Ok(name),
            Value::Dynamic { .. } => Err(self.invalid("adds an image tensor to a flat one")),
            Value::Floats { shape, data } => {
                let name = format!("tensor_{}_operand{k}", self.index);
                let (dims, data) = match (nchw, shape.len()) {
                    (true, 4) => (vec![shape[0], shape[3], shape[1], shape[2]], nhwc_to_nchw(&data, &shape)),
                    // A per-channel vector broadcasts over C of NCHW.
                    (true, 1) => (vec![1, shape[0], 1, 1], data),
                    _ => (shape, data),
                };
                Ok(self.initializer(&name, &dims, &data))
            }
            Value::Ints { .. } => Err(self.invalid("adds an integer constant")),
        }
    }

    fn add(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let (a, b) = (self.input_at(operator, 0)?, self.input_at(operator, 1)?);
        let nchw = [a, b]
            .iter()
            .find_map(|&i| match self.values.get(&i) {
                Some(Value::Dynamic { nchw, .. }) => Some(*nchw),
                _ => None,
            })
            .ok_or_else(|| self.invalid("adds two constants"))?;
        let (a, b) = (self.operand(a, nchw, 0)?, self.operand(b, nchw, 1)?);
        let activation = self.options(operator).map_or(Ok(activation::NONE), |o| o.i8(0, activation::NONE))?;
        let out = self.output_shape(operator)?;
        self.emit("Add", &[&a, &b], vec![], out, nchw, activation)
    }

    fn pad(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let (x, in_shape, nchw) = self.dynamic(self.input_at(operator, 0)?)?;
        let p = self.ints(self.input_at(operator, 1)?)?;
        if p.len() != 2 * in_shape.len() {
            return Err(self.invalid(format!("{} paddings for a {}-D tensor", p.len(), in_shape.len())));
        }
        // TFLite: [[begin, end] per axis] in NHWC. ONNX: all begins, then all ends, in its axis order.
        let axes: Vec<usize> = if nchw { vec![0, 3, 1, 2] } else { (0..in_shape.len()).collect() };
        let mut pads: Vec<i64> = axes.iter().map(|&a| p[2 * a]).collect();
        pads.extend(axes.iter().map(|&a| p[2 * a + 1]));
        let pads = self.int64s(&format!("tensor_{}_pads", operator.outputs[0]), &pads);
        let out = self.output_shape(operator)?;
        self.emit("Pad", &[&x, &pads], vec![string_attribute("mode", "constant")], out, nchw, activation::NONE)
    }

    fn resize(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let (x, in_shape) = self.image_input(operator)?;
        let size = self.ints(self.input_at(operator, 1)?)?;
        let &[h, w] = size.as_slice() else {
            return Err(self.invalid(format!("a size of {} values, expected [height, width]", size.len())));
        };
        // ResizeBilinearOptions: new_height and new_width (deprecated), align_corners, half_pixel_centers.
        let (align, half) = match operator.options {
            Some(o) => (o.bool(2)?, o.bool(3)?),
            None => (false, false),
        };
        let mode = if align {
            "align_corners"
        } else if half {
            "half_pixel"
        } else {
            "asymmetric"
        };
        let sizes = self
            .int64s(&format!("tensor_{}_sizes", operator.outputs[0]), &[in_shape[0] as i64, in_shape[3] as i64, h, w]);
        let attributes =
            vec![string_attribute("mode", "linear"), string_attribute("coordinate_transformation_mode", mode)];
        let out = self.output_shape(operator)?;
        self.emit("Resize", &[&x, "", "", &sizes], attributes, out, true, activation::NONE)
    }

    fn reshape(&mut self, operator: &Operator<'_>) -> Result<(), ConvertError> {
        let (mut x, _, nchw) = self.dynamic(self.input_at(operator, 0)?)?;
        let (out, out_shape) = self.output_shape(operator)?;
        if nchw {
            // Reshape reads elements in TFLite's (NHWC) order.
            let back = format!("tensor_{out}_nhwc");
            self.graph.node.push(node("Transpose", &[&x], &back, vec![ints_attribute("perm", &[0, 2, 3, 1])]));
            x = back;
        }
        let target: Vec<i64> = out_shape.iter().map(|&d| d as i64).collect();
        let shape = self.int64s(&format!("tensor_{out}_shape"), &target);
        if out_shape.len() == 4 {
            let flat = format!("tensor_{out}_reshaped");
            self.graph.node.push(node("Reshape", &[&x, &shape], &flat, vec![]));
            self.emit(
                "Transpose",
                &[&flat],
                vec![ints_attribute("perm", &[0, 3, 1, 2])],
                (out, out_shape),
                true,
                activation::NONE,
            )
        } else {
            self.emit("Reshape", &[&x, &shape], vec![], (out, out_shape), false, activation::NONE)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_padding_puts_the_odd_row_at_the_end() {
        // 256 → 128 with a 3×3 kernel, stride 2: one row of padding, at the end.
        assert_eq!(same_padding(256, 3, 2, 1), (0, 1));
        // Stride 1 keeps the size: one on each side.
        assert_eq!(same_padding(64, 3, 1, 1), (1, 1));
        assert_eq!(same_padding(8, 2, 2, 1), (0, 0));
        assert_eq!(same_padding(7, 5, 1, 2), (4, 4));
    }

    #[test]
    fn an_operator_outside_the_set_is_named_with_its_index() {
        use crate::tflite::{OperatorCode, Subgraph, Tensor};
        let tensor = |name: &str| Tensor { name: name.into(), shape: vec![1, 4], element: 0, buffer: 0 };
        let operator = |opcode| Operator { opcode, inputs: vec![0], outputs: vec![1], options: None };
        let model = Model {
            version: 3,
            description: String::new(),
            operator_codes: vec![
                OperatorCode { builtin: op::LOGISTIC, custom: String::new() },
                OperatorCode { builtin: 9, custom: String::new() },
            ],
            subgraphs: vec![Subgraph {
                tensors: vec![tensor("x"), tensor("y"), tensor("z")],
                inputs: vec![0],
                outputs: vec![2],
                operators: vec![operator(0), Operator { opcode: 1, inputs: vec![1], outputs: vec![2], options: None }],
                name: String::new(),
            }],
            buffers: vec![&[]],
        };
        let err = convert_model(&model).unwrap_err();
        assert_eq!(err, ConvertError::Unsupported { index: 1, op: "FULLY_CONNECTED".into() });
        assert!(err.to_string().contains("operator 1 is FULLY_CONNECTED"), "{err}");
        // Without the unsupported operator the two-node graph converts.
        let mut one = model.clone();
        one.subgraphs[0].operators.truncate(1);
        one.subgraphs[0].outputs = vec![1];
        assert!(convert_model(&one).is_ok());
    }

    #[test]
    fn nhwc_data_is_reordered_to_nchw() {
        // 1 × 2 × 2 × 3: value = 100·y + 10·x + c.
        let data: Vec<i32> =
            (0..2).flat_map(|y| (0..2).flat_map(move |x| (0..3).map(move |c| 100 * y + 10 * x + c))).collect();
        let out = nhwc_to_nchw(&data, &[1, 2, 2, 3]);
        assert_eq!(out, vec![0, 10, 100, 110, 1, 11, 101, 111, 2, 12, 102, 112]);
    }
}
