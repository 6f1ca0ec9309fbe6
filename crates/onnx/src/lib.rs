//! ONNX graphs built from Rust.
//!
//! - [`graph`]: the protobuf building blocks (tensors, value infos, nodes, attributes, the model)
//!   that understudy's policy export and the converter share.
//! - [`tflite`]: a bounds-checked reader of TFLite flatbuffers (the tables a converted model needs;
//!   a corrupt file is an error naming the byte offset, never a panic).
//! - [`convert`]: a TFLite model → an ONNX model, for the operators MediaPipe's BlazePose models
//!   use (convolutions, depthwise convolutions, additions, padding, max pooling, bilinear
//!   resizing, reshapes, the logistic, fp16 weights). The graph keeps the TFLite file's NHWC
//!   inputs and outputs and its tensor names, and runs NCHW inside.

pub mod convert;
pub mod graph;
pub mod tflite;

pub use convert::{ConvertError, tflite_to_onnx};
pub use onnx_protobuf;
pub use tflite::TfliteError;
