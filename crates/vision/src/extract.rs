//! The whole extraction of one video: decode → track → fit, and the plausibility report.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::{Deserialize, Serialize};
use understudy_motion::{Fps, HumanMotion};

use crate::fit::{BoneSpread, FitOptions, Fitted, Observations, fit, percentile};
use crate::model::PoseModel;
use crate::tracker::{Detection, Tracker, TrackerOptions};
use crate::video::{DecodePlan, VideoInfo, open_planned};
use crate::{Result, VisionError};

#[derive(Debug, Clone, Copy)]
pub struct ExtractOptions {
    /// Output rate; frames are decoded at this rate or the video's, whichever is lower, and the
    /// motion is resampled to it.
    pub fps: f64,
    /// Long side of the working frames, pixels.
    pub max_side: u32,
    /// ffmpeg's decoding threads (0: ffmpeg's choice). One keeps decoding on the core the model
    /// leaves free (see [`crate::model::default_threads`]).
    pub decode_threads: usize,
    pub tracker: TrackerOptions,
    pub fit: FitOptions,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        Self {
            fps: 30.0,
            max_side: 1920,
            decode_threads: 1,
            tracker: TrackerOptions::default(),
            fit: FitOptions::default(),
        }
    }
}

/// Where the time went.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Timings {
    pub total_secs: f64,
    /// From the start until the first frame was in hand: ffmpeg's start, the probe beside it, and
    /// the first decode (nothing else can run before it).
    pub first_frame_secs: f64,
    /// Waiting for ffmpeg's frames after the first (decoding that did not overlap inference).
    pub decode_wait_secs: f64,
    /// Cropping plus model runs, and the two parts.
    pub tracking_secs: f64,
    pub crop_secs: f64,
    pub model_secs: f64,
    pub fit_secs: f64,
}

pub struct Extraction {
    pub info: VideoInfo,
    pub plan: DecodePlan,
    pub motion: HumanMotion,
    pub detections: Vec<Option<Detection>>,
    pub report: PlausibilityReport,
    pub timings: Timings,
    pub inferences: usize,
    pub runs: crate::tracker::RunCounts,
}

/// Limits of human motion beyond which a frame is suspect.
pub const MAX_ROOT_SPEED_M_PER_S: f64 = 10.0;
pub const MAX_JOINT_SPEED_M_PER_S: f64 = 25.0;

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PlausibilityReport {
    pub video: PathBuf,
    pub model: PathBuf,
    pub decoded_frames: usize,
    pub decoded_fps: f64,
    pub motion_frames: usize,
    pub motion_fps: f64,
    pub frames_with_person: usize,
    pub person_fraction: f64,
    /// Decoded-frame ranges (inclusive) with no person; the motion interpolates the inner ones and
    /// starts and ends at the first and last frame with one.
    pub frames_missing: Vec<[usize; 2]>,
    pub longest_gap_secs: f64,
    /// Measured landmark distances (before the constant-length fit).
    pub bones: Vec<BoneSpread>,
    pub max_bone_variation: f64,
    /// (Frame, body part) left/right swaps of the model undone.
    pub swapped_sides: usize,
    /// Mean distance of a joint from the midpoint of its neighbours in time, millimetres.
    pub jitter_mm: f64,
    pub foot_contact_fraction: f64,
    /// Horizontal speed of the lowest foot point while a foot is down.
    pub foot_slide_median_m_per_sec: f64,
    pub foot_slide_p95_m_per_sec: f64,
    pub max_root_speed_m_per_sec: f64,
    pub max_joint_speed_m_per_sec: f64,
    pub fastest_joint: String,
    pub warnings: Vec<String>,
}

/// Extracts the person in `video` with `model`; `progress(done, expected)` after each frame.
pub fn extract(
    video: &Path,
    model: &mut PoseModel,
    options: &ExtractOptions,
    progress: &mut dyn FnMut(usize, Option<usize>),
) -> Result<Extraction> {
    let start = Instant::now();
    // The spare session (see `TrackerOptions::spare_session`: the same file on one thread) loads
    // while ffmpeg starts; without it (it failed to load) the track is the same, only slower
    // where it searches.
    let path = model.path();
    let load_spare = options.tracker.spare_session && model.wants_spare() && !model.has_spare();
    let (opened, spare) = std::thread::scope(|scope| {
        let loading = load_spare.then(|| scope.spawn(|| PoseModel::load(path, 1)));
        let opened = open_planned(video, options.fps, options.max_side, options.decode_threads);
        (opened, loading.and_then(|loading| loading.join().ok()))
    });
    if let Some(Ok(spare)) = spare {
        model.give_spare(spare);
    }
    let (info, plan, mut reader) = opened?;
    let expected = plan.expected_frames(&info);
    let mut tracker = Tracker::new(model, options.tracker);
    let mut detections = Vec::new();
    let mut timings = Timings::default();
    loop {
        let waited = Instant::now();
        let Some(frame) = reader.next_frame()? else { break };
        if detections.is_empty() {
            timings.first_frame_secs = start.elapsed().as_secs_f64();
        } else {
            timings.decode_wait_secs += waited.elapsed().as_secs_f64();
        }
        let tracked = Instant::now();
        detections.push(tracker.step(&frame)?);
        reader.recycle(frame);
        timings.tracking_secs += tracked.elapsed().as_secs_f64();
        progress(detections.len(), expected);
    }
    let inferences = tracker.inferences();
    (timings.crop_secs, timings.model_secs) = tracker.crop_and_model_secs();
    let runs = tracker.run_counts();
    drop(tracker);
    let decoded = detections.len();
    let with_person = detections.iter().flatten().count();
    if with_person == 0 {
        return Err(VisionError::NoPerson { path: video.to_path_buf(), frames: decoded });
    }
    if with_person < 4 {
        return Err(VisionError::TooFewFrames { path: video.to_path_buf(), found: with_person, frames: decoded });
    }
    let fitted = Instant::now();
    let observations = Observations { fps: plan.fps, width: plan.width, height: plan.height, detections: &detections };
    let Some(result) = fit(&observations, &options.fit) else {
        return Err(VisionError::NoPerson { path: video.to_path_buf(), frames: decoded });
    };
    let fitted_motion = result?;
    let mut report = report(video, model.path().to_path_buf(), &plan, &detections, &fitted_motion);
    let mut motion = fitted_motion.motion;
    if (options.fps - plan.fps).abs() > 1e-9 {
        motion = motion.resample(Fps::new(options.fps)?);
    }
    timings.fit_secs = fitted.elapsed().as_secs_f64();
    timings.total_secs = start.elapsed().as_secs_f64();
    report.motion_frames = motion.frames();
    report.motion_fps = motion.fps().get();
    Ok(Extraction { info, plan, motion, detections, report, timings, inferences, runs })
}

fn report(
    video: &Path,
    model: PathBuf,
    plan: &DecodePlan,
    detections: &[Option<Detection>],
    fitted: &Fitted,
) -> PlausibilityReport {
    let motion = &fitted.motion;
    let (frames, n) = (motion.frames(), motion.skeleton().len());
    let dt = 1.0 / plan.fps;
    let mut missing = Vec::new();
    let mut run_start = None;
    for (t, d) in detections.iter().enumerate() {
        match (d.is_none(), run_start) {
            (true, None) => run_start = Some(t),
            (false, Some(s)) => {
                missing.push([s, t - 1]);
                run_start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = run_start {
        missing.push([s, detections.len() - 1]);
    }
    let longest = missing.iter().map(|r| r[1] - r[0] + 1).max().unwrap_or(0);
    let with_person = detections.iter().flatten().count();

    let mut jitter = 0.0;
    let mut count = 0usize;
    for t in 1..frames.saturating_sub(1) {
        for j in 0..n {
            let mid = 0.5 * (motion.position(t - 1, j) + motion.position(t + 1, j));
            jitter += (motion.position(t, j) - mid).norm();
            count += 1;
        }
    }
    let speed = |t: usize, j: usize| {
        let (a, b) = (t.saturating_sub(1), (t + 1).min(frames - 1));
        (motion.position(b, j) - motion.position(a, j)).norm() / (dt * (b - a).max(1) as f64)
    };
    let mut max_root: f64 = 0.0;
    let (mut max_joint, mut fastest) = (0.0f64, 0usize);
    for t in 0..frames {
        max_root = max_root.max(speed(t, 0));
        for j in 0..n {
            let s = speed(t, j);
            if s > max_joint {
                (max_joint, fastest) = (s, j);
            }
        }
    }
    let feet = [[4usize, 5usize], [9, 10]];
    let mut slides = Vec::new();
    for t in 0..frames {
        if !fitted.contact[t] {
            continue;
        }
        let lowest = feet
            .iter()
            .flatten()
            .copied()
            .min_by(|&a, &b| motion.position(t, a).z.total_cmp(&motion.position(t, b).z))
            .unwrap_or(4);
        let (a, b) = (t.saturating_sub(1), (t + 1).min(frames - 1));
        let d = motion.position(b, lowest) - motion.position(a, lowest);
        slides.push(d.xy().norm() / (dt * (b - a).max(1) as f64));
    }
    let max_bone_variation = fitted.bones.iter().map(|b| b.coefficient_of_variation).fold(0.0, f64::max);
    let person_fraction = with_person as f64 / detections.len().max(1) as f64;
    let mut report = PlausibilityReport {
        video: video.to_path_buf(),
        model,
        decoded_frames: detections.len(),
        decoded_fps: plan.fps,
        motion_frames: frames,
        motion_fps: plan.fps,
        frames_with_person: with_person,
        person_fraction,
        frames_missing: missing,
        longest_gap_secs: longest as f64 * dt,
        bones: fitted.bones.clone(),
        max_bone_variation,
        swapped_sides: fitted.swapped_sides,
        jitter_mm: if count > 0 { 1000.0 * jitter / count as f64 } else { 0.0 },
        foot_contact_fraction: fitted.contact.iter().filter(|&&c| c).count() as f64 / frames.max(1) as f64,
        foot_slide_median_m_per_sec: percentile(&slides, 0.5),
        foot_slide_p95_m_per_sec: percentile(&slides, 0.95),
        max_root_speed_m_per_sec: max_root,
        max_joint_speed_m_per_sec: max_joint,
        fastest_joint: motion.skeleton().joints()[fastest].name.clone(),
        warnings: Vec::new(),
    };
    report.warnings = warnings(&report);
    report
}

fn warnings(r: &PlausibilityReport) -> Vec<String> {
    let mut out = Vec::new();
    if r.person_fraction < 0.95 {
        out.push(format!(
            "the person is seen on {:.0} % of frames; {} frames missing in {} ranges",
            100.0 * r.person_fraction,
            r.decoded_frames - r.frames_with_person,
            r.frames_missing.len()
        ));
    }
    if r.longest_gap_secs > 0.5 {
        out.push(format!("a gap of {:.2} s is interpolated", r.longest_gap_secs));
    }
    if r.max_bone_variation > 0.05 {
        let worst = r.bones.iter().max_by(|a, b| a.coefficient_of_variation.total_cmp(&b.coefficient_of_variation));
        if let Some(b) = worst {
            out.push(format!(
                "measured {} length varies by {:.1} % (occlusion or a second person)",
                b.bone,
                100.0 * b.coefficient_of_variation
            ));
        }
    }
    if r.max_root_speed_m_per_sec > MAX_ROOT_SPEED_M_PER_S {
        out.push(format!(
            "the pelvis reaches {:.1} m/s, faster than a sprinter (> {MAX_ROOT_SPEED_M_PER_S} m/s)",
            r.max_root_speed_m_per_sec
        ));
    }
    if r.max_joint_speed_m_per_sec > MAX_JOINT_SPEED_M_PER_S {
        out.push(format!(
            "{} reaches {:.1} m/s (> {MAX_JOINT_SPEED_M_PER_S} m/s): a tracking jump",
            r.fastest_joint, r.max_joint_speed_m_per_sec
        ));
    }
    if r.foot_slide_median_m_per_sec > 0.1 {
        out.push(format!("feet slide {:.2} m/s while down (median)", r.foot_slide_median_m_per_sec));
    }
    if r.jitter_mm > 10.0 {
        out.push(format!("joints jitter {:.1} mm frame to frame", r.jitter_mm));
    }
    out
}
