//! BlazePose GHUM's landmark model (MediaPipe Pose, Apache-2.0) through ONNX Runtime.
//!
//! Input `input_1` [1, 256, 256, 3]: an RGB crop in [0, 1]. Outputs read: `Identity` [1, 195]
//! (39 landmarks × x, y, z, visibility, presence in crop pixels; the last two are logits),
//! `Identity_1` [1, 1] (pose presence) and `Identity_4` [1, 117] (39 × 3 world landmarks in metres,
//! hip-centred, y down, in the crop's axes). The contract is checked when the file is loaded.
//!
//! The model file is an `.onnx`, or MediaPipe's own `.tflite` (from the npm package
//! `@mediapipe/pose`), converted in memory by `understudy_onnx` when it is loaded.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use ort::session::Session;
use ort::session::builder::GraphOptimizationLevel;
use ort::value::TensorRef;

use crate::{Result, VisionError};

/// Side of the model's square input, pixels.
pub const INPUT_SIDE: usize = 256;
/// Landmarks per output row: 33 body points and 6 auxiliary ones (33, 34: body centre and top,
/// which place the next frame's crop).
pub const LANDMARKS: usize = 39;
pub const BODY_LANDMARKS: usize = 33;

const INPUT: &str = "input_1";
const LANDMARKS_OUT: (&str, usize) = ("Identity", LANDMARKS * 5);
const PRESENCE_OUT: (&str, usize) = ("Identity_1", 1);
const WORLD_OUT: (&str, usize) = ("Identity_4", LANDMARKS * 3);

/// The three sizes MediaPipe ships; the file names `cargo xtask setup` writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelSize {
    Lite,
    Full,
    Heavy,
}

impl ModelSize {
    pub fn name(self) -> &'static str {
        match self {
            Self::Lite => "lite",
            Self::Full => "full",
            Self::Heavy => "heavy",
        }
    }

    pub fn file_name(self) -> String {
        format!("pose_landmark_{}.onnx", self.name())
    }

    pub fn parse(name: &str) -> Option<Self> {
        [Self::Lite, Self::Full, Self::Heavy].into_iter().find(|s| s.name() == name)
    }
}

/// Where the named models live: `UNDERSTUDY_MODELS_DIR`, else `models/` in the setup's folder.
pub fn models_dir() -> Option<PathBuf> {
    std::env::var_os("UNDERSTUDY_MODELS_DIR").map(PathBuf::from).or_else(|| deps_dir().map(|d| d.join("models")))
}

/// The setup's folder (`.deps`): `UNDERSTUDY_DEPS_DIR` at run time, else the one the build saw.
pub fn deps_dir() -> Option<PathBuf> {
    std::env::var_os("UNDERSTUDY_DEPS_DIR")
        .map(PathBuf::from)
        .or_else(|| option_env!("UNDERSTUDY_DEPS_DIR").map(PathBuf::from))
}

/// `--model` as given: a size name, or a path to an `.onnx` file.
pub fn resolve_model(spec: &str) -> Result<PathBuf> {
    if let Some(size) = ModelSize::parse(spec) {
        let path = models_dir().unwrap_or_else(|| PathBuf::from("models")).join(size.file_name());
        return if path.is_file() { Ok(path) } else { Err(VisionError::ModelMissing { name: spec.to_owned(), path }) };
    }
    let path = PathBuf::from(spec);
    if path.is_file() { Ok(path) } else { Err(VisionError::ModelMissing { name: spec.to_owned(), path }) }
}

/// The ONNX Runtime library: `ORT_DYLIB_PATH`, else the one `cargo xtask setup` unpacked.
pub fn runtime_library() -> PathBuf {
    std::env::var_os("ORT_DYLIB_PATH")
        .map(PathBuf::from)
        .or_else(|| deps_dir().map(|d| d.join("onnxruntime/libonnxruntime.so")))
        .unwrap_or_else(|| PathBuf::from("libonnxruntime.so"))
}

/// Loads ONNX Runtime once per process.
pub fn init_runtime() -> Result<()> {
    static INIT: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    let library = runtime_library();
    INIT.get_or_init(|| {
        if !library.is_file() {
            return Err(library.display().to_string());
        }
        ort::init_from(library.display().to_string()).commit().map(|_| ()).map_err(|e| e.to_string())
    })
    .clone()
    .map_err(|_| VisionError::RuntimeMissing { path: library })
}

/// The model's answer for one crop, in crop pixels (landmarks) and metres (world).
#[derive(Debug, Clone)]
pub struct RawPose {
    /// Per landmark: x, y, z (crop pixels; z relative depth on x's scale), visibility, presence (0..1).
    pub landmarks: [[f32; 5]; LANDMARKS],
    /// Probability that a person is in the crop.
    pub presence: f32,
    /// Per landmark, metres, hip-centred, crop axes (x right, y down, z away from the camera).
    pub world: [[f32; 3]; LANDMARKS],
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// A loaded landmark model.
pub struct PoseModel {
    path: PathBuf,
    session: Session,
    threads: usize,
    /// A second session of the same file on one thread, for the tracker's candidate crops on the
    /// decoder's core (extraction loads it, [`PoseModel::give_spare`]); kept for the next clip.
    spare: Option<Box<PoseModel>>,
}

/// Inference threads when none are asked for: one per core but one, which ffmpeg decodes on.
/// Tracking is sequential (each crop comes from the last landmarks), so decoding the next frame
/// on its own core while the model runs beats giving the model every core.
pub fn default_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).max(1))
}

impl PoseModel {
    /// Loads `path` with `threads` intra-op threads (0: [`default_threads`]), checking the I/O.
    pub fn load(path: &Path, threads: usize) -> Result<Self> {
        let threads = if threads == 0 { default_threads() } else { threads };
        init_runtime()?;
        if !path.is_file() {
            return Err(VisionError::ModelMissing { name: path.display().to_string(), path: path.to_path_buf() });
        }
        let load = |e: ort::Error| VisionError::ModelLoad { path: path.to_path_buf(), detail: e.to_string() };
        let mut builder = Session::builder().map_err(load)?;
        builder = builder.with_optimization_level(GraphOptimizationLevel::Level3).map_err(load)?;
        builder = builder.with_intra_threads(threads).map_err(load)?;
        let bytes = std::fs::read(path).map_err(|e| VisionError::unreadable(path, e))?;
        let session = if understudy_onnx::tflite::is_tflite(&bytes) {
            let onnx = understudy_onnx::tflite_to_onnx(&bytes)
                .map_err(|e| VisionError::ModelLoad { path: path.to_path_buf(), detail: e.to_string() })?;
            builder.commit_from_memory(&onnx).map_err(load)?
        } else {
            builder.commit_from_memory(&bytes).map_err(load)?
        };
        check_contract(path, &session)?;
        Ok(Self { path: path.to_path_buf(), session, threads, spare: None })
    }

    /// Whether a spare session pays here: this one runs on one thread and another core is free
    /// of it (on two cores, the decoder's, idle while the tracker searches: it reads only a few
    /// frames ahead).
    pub fn wants_spare(&self) -> bool {
        self.threads == 1 && std::thread::available_parallelism().is_ok_and(|n| n.get() >= 2)
    }

    pub fn has_spare(&self) -> bool {
        self.spare.is_some()
    }

    /// The spare session, if loaded, lent out until [`PoseModel::give_spare`].
    pub fn take_spare(&mut self) -> Option<PoseModel> {
        self.spare.take().map(|spare| *spare)
    }

    /// Keeps `spare` as this model's spare session: the same file loaded on one thread, which
    /// answers every crop exactly as this session does on one thread.
    pub fn give_spare(&mut self, spare: PoseModel) {
        self.spare = Some(Box::new(spare));
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// ONNX Runtime's intra-op threads.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs the model on one crop (`INPUT_SIDE² × 3` values in [0, 1]). `frame` names errors.
    pub fn infer(&mut self, crop: &[f32], frame: usize) -> Result<RawPose> {
        let fail = |e: ort::Error| VisionError::Inference { path: self.path.clone(), frame, detail: e.to_string() };
        let input = TensorRef::from_array_view(([1usize, INPUT_SIDE, INPUT_SIDE, 3], crop)).map_err(fail)?;
        let outputs = self.session.run(ort::inputs![INPUT => input]).map_err(fail)?;
        let read = |name: &str| outputs[name].try_extract_tensor::<f32>().map(|(_, data)| data).map_err(fail);
        let (landmarks, presence, world) = (read(LANDMARKS_OUT.0)?, read(PRESENCE_OUT.0)?, read(WORLD_OUT.0)?);
        let mut pose =
            RawPose { landmarks: [[0.0; 5]; LANDMARKS], presence: presence[0], world: [[0.0; 3]; LANDMARKS] };
        for i in 0..LANDMARKS {
            let l = &landmarks[i * 5..i * 5 + 5];
            pose.landmarks[i] = [l[0], l[1], l[2], sigmoid(l[3]), sigmoid(l[4])];
            pose.world[i] = [world[i * 3], world[i * 3 + 1], world[i * 3 + 2]];
        }
        if !pose.presence.is_finite() {
            pose.presence = 0.0;
        }
        Ok(pose)
    }
}

fn check_contract(path: &Path, session: &Session) -> Result<()> {
    let wrong = |problem: String| VisionError::WrongModel { path: path.to_path_buf(), problem };
    let shape_of = |t: &ort::value::ValueType| t.tensor_shape().map(|s| s.iter().copied().collect::<Vec<i64>>());
    match session.inputs.as_slice() {
        [input] => {
            let shape = shape_of(&input.input_type);
            let fits = shape.as_deref().is_some_and(|s| {
                s.len() == 4 && s[1..] == [INPUT_SIDE as i64, INPUT_SIDE as i64, 3] && (s[0] == 1 || s[0] < 0)
            });
            let float = input.input_type.tensor_type() == Some(ort::tensor::TensorElementType::Float32);
            if !fits || !float {
                return Err(wrong(format!(
                    "its input `{}` is {:?} {shape:?}, expected float32 [1, 256, 256, 3]",
                    input.name,
                    input.input_type.tensor_type()
                )));
            }
        }
        inputs => return Err(wrong(format!("it takes {} inputs, expected one 256 × 256 RGB crop", inputs.len()))),
    }
    for (name, width) in [LANDMARKS_OUT, PRESENCE_OUT, WORLD_OUT] {
        let Some(output) = session.outputs.iter().find(|o| o.name == name) else {
            let names: Vec<&str> = session.outputs.iter().map(|o| o.name.as_str()).collect();
            return Err(wrong(format!("it has no output `{name}` (it has {names:?})")));
        };
        let shape = shape_of(&output.output_type);
        if shape.as_deref().is_none_or(|s| s.len() != 2 || s[1] != width as i64) {
            return Err(wrong(format!("output `{name}` is {shape:?}, expected [1, {width}]")));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_name_their_files() {
        assert_eq!(ModelSize::parse("heavy").map(ModelSize::file_name).as_deref(), Some("pose_landmark_heavy.onnx"));
        assert_eq!(ModelSize::parse("huge"), None);
    }
}
