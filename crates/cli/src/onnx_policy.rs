//! An exported policy (`understudy export`'s ONNX) run by ONNX Runtime the way a deployer runs it:
//! raw `obs` and `time_step` in, `actions` out, applied as `default + scale · a` and fed back as
//! the next observation's previous action. `understudy eval policy.onnx MOTION` closes that loop
//! in the tracking environment, so what reaches hardware is measured, not only the checkpoint.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ort::session::Session;
use ort::value::Tensor;

use crate::failure::Failure;

/// Metadata key holding the environment config the policy was trained in (`env.toml`'s text).
pub const ENV_CONFIG_KEY: &str = "understudy_env_config";

pub struct OnnxPolicy {
    path: PathBuf,
    session: Session,
    obs_dim: usize,
    action_dim: usize,
    timed: bool,
    metadata: BTreeMap<String, String>,
}

/// A file to evaluate as an exported policy rather than a run folder.
pub fn is_onnx_file(path: &Path) -> bool {
    path.is_file() && path.extension().is_some_and(|e| e.eq_ignore_ascii_case("onnx"))
}

impl OnnxPolicy {
    /// Loads `path` on one ONNX Runtime thread, checking it has the export's inputs and output.
    pub fn load(path: &Path) -> Result<Self, Failure> {
        let fail = |detail: String, hint: &str| Failure::new(format!("{}: {detail}", path.display()), hint);
        understudy_vision::model::init_runtime()
            .map_err(|e| fail(e.to_string(), "run `cargo xtask setup`, or set ORT_DYLIB_PATH"))?;
        let hint = "pass a policy written by `understudy export`";
        let session = Session::builder()
            .and_then(|b| b.with_intra_threads(1))
            .and_then(|b| b.commit_from_file(path))
            .map_err(|e| fail(format!("ONNX Runtime cannot load it: {e}"), hint))?;
        let width = |shape: Option<&[i64]>| match shape {
            Some(&[_, w]) if w > 0 => Some(w as usize),
            _ => None,
        };
        let input = |name: &str| session.inputs.iter().find(|i| i.name == name);
        let obs_dim = input("obs")
            .and_then(|i| width(i.input_type.tensor_shape().map(|s| &s[..])))
            .ok_or_else(|| fail("it has no input `obs` of shape [batch, n]".into(), hint))?;
        let timed = input("time_step").is_some();
        let action_dim = session
            .outputs
            .iter()
            .find(|o| o.name == "actions")
            .and_then(|o| width(o.output_type.tensor_shape().map(|s| &s[..])))
            .ok_or_else(|| fail("it has no output `actions` of shape [batch, n]".into(), hint))?;
        let mut metadata = BTreeMap::new();
        if let Ok(meta) = session.metadata() {
            for key in meta.custom_keys().unwrap_or_default() {
                if let Ok(Some(value)) = meta.custom(&key) {
                    metadata.insert(key, value);
                }
            }
        }
        Ok(Self { path: path.to_owned(), session, obs_dim, action_dim, timed, metadata })
    }

    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// A metadata string, if the file has it.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.metadata.get(key).map(String::as_str)
    }

    /// A metadata string the evaluation needs; its absence is an error naming the key.
    pub fn require(&self, key: &str) -> Result<&str, Failure> {
        self.get(key).ok_or_else(|| {
            Failure::new(
                format!("{}: no metadata `{key}`", self.path.display()),
                "evaluate a policy written by this version's `understudy export`, or its run folder",
            )
        })
    }

    /// The actions for `obs` (rows of [`Self::obs_dim`]) at reference steps `time`, one per row.
    pub fn actions(&mut self, obs: &[f32], time: &[f32]) -> Result<Vec<f32>, Failure> {
        let rows = time.len();
        let file = self.path.display().to_string();
        let fail =
            |e: ort::Error| Failure::new(format!("{file}: inference failed: {e}"), "this is a bug in understudy");
        let obs = Tensor::from_array(([rows, self.obs_dim], obs.to_vec())).map_err(fail)?;
        let outputs = if self.timed {
            let time = Tensor::from_array(([rows, 1], time.to_vec())).map_err(fail)?;
            self.session.run(ort::inputs!["obs" => obs, "time_step" => time])
        } else {
            self.session.run(ort::inputs!["obs" => obs])
        }
        .map_err(fail)?;
        let (_, actions) = outputs["actions"].try_extract_tensor::<f32>().map_err(fail)?;
        Ok(actions.to_vec())
    }
}
