use std::path::{Path, PathBuf};

/// Everything that can go wrong between a video file and a human motion. Each names the file (and
/// the frame where there is one); [`VisionError::hint`] says what to do.
#[derive(Debug, thiserror::Error)]
pub enum VisionError {
    #[error("{tool} is not installed or does not run ({detail})")]
    ToolMissing { tool: &'static str, detail: String },
    #[error("{}: not a video ({detail})", path.display())]
    NotAVideo { path: PathBuf, detail: String },
    #[error("{}: holds no video stream", path.display())]
    NoVideoStream { path: PathBuf },
    #[error("{}: the video has no frames", path.display())]
    EmptyVideo { path: PathBuf },
    #[error("{}: decoding failed after frame {frames} ({detail})", path.display())]
    Decode { path: PathBuf, frames: usize, detail: String },
    #[error("ONNX Runtime is not at {}", path.display())]
    RuntimeMissing { path: PathBuf },
    #[error("{}: cannot load the pose model ({detail})", path.display())]
    ModelLoad { path: PathBuf, detail: String },
    #[error("{}: not a BlazePose GHUM landmark model: {problem}", path.display())]
    WrongModel { path: PathBuf, problem: String },
    #[error("the {name} pose model is not at {}", path.display())]
    ModelMissing { name: String, path: PathBuf },
    #[error("{}: pose model inference failed on frame {frame} ({detail})", path.display())]
    Inference { path: PathBuf, frame: usize, detail: String },
    #[error("{}: no person found in any of its {frames} frames", path.display())]
    NoPerson { path: PathBuf, frames: usize },
    #[error("{}: a person is seen on only {found} of {frames} frames, too few to fit a skeleton", path.display())]
    TooFewFrames { path: PathBuf, found: usize, frames: usize },
    #[error("{}: {detail}", path.display())]
    Unreadable { path: PathBuf, detail: String },
    #[error("{}: {detail}", path.display())]
    Io { path: PathBuf, detail: String },
    #[error("{0}")]
    Motion(#[from] understudy_motion::MotionError),
}

impl VisionError {
    pub fn hint(&self) -> String {
        match self {
            Self::ToolMissing { .. } => "install ffmpeg (`apt-get install -y ffmpeg`, or `cargo xtask setup`)".into(),
            Self::NotAVideo { .. } | Self::NoVideoStream { .. } => {
                "give a video file (mp4, webm, mov, mkv) that ffprobe can read".into()
            }
            Self::EmptyVideo { .. } => "the file decodes to nothing; generate or export the video again".into(),
            Self::Decode { .. } => "the file may be truncated; check it with `ffprobe -count_frames FILE`".into(),
            Self::RuntimeMissing { .. } => {
                "run `cargo xtask setup`, or point ORT_DYLIB_PATH at libonnxruntime.so (ONNX Runtime 1.2x)".into()
            }
            Self::ModelLoad { .. } | Self::WrongModel { .. } => {
                "expected MediaPipe Pose's pose_landmark_{lite,full,heavy}.tflite or its ONNX conversion (input \
                 [1,256,256,3], outputs Identity [1,195], Identity_1 [1,1], Identity_4 [1,117]); `cargo xtask setup` \
                 makes them in .deps/models"
                    .into()
            }
            Self::ModelMissing { .. } => {
                "run `cargo xtask setup`, or pass --model with the path of an .onnx or .tflite file".into()
            }
            Self::Inference { .. } => "the model file may be damaged; convert it again".into(),
            Self::NoPerson { .. } | Self::TooFewFrames { .. } => {
                "the video needs one person with the whole body in view; check it with --overlay".into()
            }
            Self::Unreadable { .. } => "check the path, and that the file is readable".into(),
            Self::Io { .. } => "check that the folder exists and is writable".into(),
            Self::Motion(_) => "this is a bug in understudy's skeleton fit; please report it with the video".into(),
        }
    }

    pub(crate) fn io(path: &Path, error: impl std::fmt::Display) -> Self {
        Self::Io { path: path.to_path_buf(), detail: error.to_string() }
    }

    /// An input file (a video, a model) that cannot be read, or is not there.
    pub(crate) fn unreadable(path: &Path, error: impl std::fmt::Display) -> Self {
        Self::Unreadable { path: path.to_path_buf(), detail: error.to_string() }
    }

    /// `Ok` when `path` is a file; otherwise says whether it is missing or a folder.
    pub(crate) fn require_file(path: &Path) -> Result<()> {
        if path.is_file() {
            Ok(())
        } else if path.is_dir() {
            Err(Self::unreadable(path, "a folder, not a file"))
        } else {
            Err(Self::unreadable(path, "no such file"))
        }
    }
}

pub type Result<T> = std::result::Result<T, VisionError>;
