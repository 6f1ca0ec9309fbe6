//! The run report: what went in, which clips were kept and why the others were not, how well they
//! retargeted, how training went and how well the policy tracks — one HTML page with its figures
//! drawn as inline SVG, so it opens anywhere (a browser, a CI artefact viewer) with no other file;
//! and the figures themselves, as SVG or PNG, for the commands that write them one by one.
//!
//! The crate knows only the plain data below; the pipeline and the commands fill it. It prints
//! nothing and reads no file but the system's fonts (to draw a PNG's text).

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod figures;
mod html;
mod png;

use serde::{Deserialize, Serialize};

pub use figures::{
    CurveSeries, ErrorBarItem, FigureError, Line, Panel, TRAINING_SERIES, error_bars, small_multiples, training_panels,
};
pub use html::render_html;
pub use png::{png, system_fonts_found};

/// One pipeline run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RunReport {
    pub title: String,
    /// The command line that made the run.
    pub command: String,
    /// The tasks file, as given, and its text.
    pub tasks_file: String,
    pub tasks_toml: String,
    pub robot: String,
    /// Wall-clock seconds of the run that wrote the report (stages done earlier count zero).
    pub wall_secs: f64,
    pub tasks: Vec<TaskReport>,
    /// Lines shown at the top (e.g. how the training budget compares to a real run).
    pub notes: Vec<String>,
}

/// One task: a prompt and its clips, through to a policy.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TaskReport {
    pub name: String,
    pub prompt: String,
    pub clips: Vec<ClipReport>,
    pub sequence: Option<SequenceReport>,
    pub training: Option<TrainingReport>,
    pub evaluation: Option<EvaluationReport>,
    /// Files of the task's results: (label, path relative to the report).
    pub artefacts: Vec<(String, String)>,
    /// Why the task stopped before a policy, when it did.
    pub stopped: Option<String>,
}

impl TaskReport {
    pub fn kept(&self) -> usize {
        self.clips.iter().filter(|c| c.kept).count()
    }
}

/// One video or human motion of a task.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ClipReport {
    pub name: String,
    /// Where it came from: a generated video, a given video or a given human motion.
    pub source: String,
    pub kept: bool,
    /// Why it was rejected (empty when kept), each naming the measurement and its limit.
    pub reasons: Vec<String>,
    pub frames: usize,
    pub duration_secs: f64,
    /// Retargeting quality, when the clip got that far.
    pub retarget: Option<RetargetSummary>,
    /// Share of frames with a person, for clips from video.
    pub person_fraction: Option<f64>,
    pub artefacts: Vec<(String, String)>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct RetargetSummary {
    pub keypoint_error_mean_m: f64,
    pub keypoint_error_max_m: f64,
    pub joint_limit_margin_rad: f64,
    pub max_speed_to_limit: f64,
    pub penetration_m: f64,
    pub foot_slide_median_m_per_sec: f64,
    pub self_collision_frames: usize,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SequenceReport {
    pub frames: usize,
    pub fps: f64,
    pub duration_secs: f64,
    pub seams: Vec<SeamRow>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SeamRow {
    pub from: String,
    pub to: String,
    pub transition_secs: f64,
    pub max_speed_to_limit: f64,
    pub limits_respected: bool,
    /// Transition frames where the interpolation took the robot's bodies into each other, and
    /// those left so once the transition was bent clear (with the deepest left, metres).
    #[serde(default)]
    pub self_collision_frames_interpolated: usize,
    #[serde(default)]
    pub self_collision_frames: usize,
    #[serde(default)]
    pub self_collision_depth_m: f64,
    /// The stitcher's words for the limits and the self-collisions (`SeamReport`'s summaries);
    /// empty in reports written before they were kept.
    #[serde(default)]
    pub limits: String,
    #[serde(default)]
    pub self_collision: String,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TrainingReport {
    pub iterations: u64,
    pub samples: u64,
    pub envs: usize,
    pub curve: Vec<CurvePoint>,
}

/// One training iteration's numbers.
#[derive(Debug, Clone, Copy, Default, Serialize, Deserialize)]
pub struct CurvePoint {
    pub iteration: u64,
    pub mean_step_reward: f64,
    pub episode_length: Option<f64>,
    pub body_pos_error_m: Option<f64>,
    #[serde(default)]
    pub joint_pos_error_rad: Option<f64>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct EvaluationReport {
    pub episodes: usize,
    pub success_rate: f64,
    pub body_pos_m: f64,
    /// Standard deviation of the per-episode body-position error.
    #[serde(default)]
    pub body_pos_std_m: f64,
    pub upper_body_pos_m: f64,
    pub lower_body_pos_m: f64,
    pub joint_pos_rad: f64,
    pub end_effector_pos_m: f64,
    /// The body error with the reference moved onto the robot's anchor (BeyondMimic's measure:
    /// drift over the floor left out).
    #[serde(default)]
    pub anchored_body_pos_m: f64,
    /// One joint of the first episode, reference against policy.
    pub trace: Option<JointTrace>,
    /// A stitched sequence's segments, each evaluated from its own first frame.
    #[serde(default)]
    pub segments: Vec<SegmentEvaluation>,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct SegmentEvaluation {
    pub name: String,
    /// Control steps.
    pub steps: usize,
    pub success_rate: f64,
    pub body_pos_m: f64,
}

#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct JointTrace {
    pub joint: String,
    pub dt_secs: f64,
    pub reference_rad: Vec<f64>,
    pub policy_rad: Vec<f64>,
}
