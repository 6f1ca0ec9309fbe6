//! Extraction speed against its floor: the bare landmark model run back to back on one crop, with
//! the same ONNX Runtime threads. Everything else (decoding, cropping, tracking searches, the fit)
//! is what the ratio charges to understudy.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::extract::{ExtractOptions, Timings, extract};
use crate::model::{INPUT_SIDE, PoseModel};
use crate::roi::{Roi, crop_into};
use crate::video::{DecodePlan, FrameReader, PixelFormat, probe};
use crate::{Result, VisionError};

/// Timed runs of each side; the fastest counts.
pub const REPEATS: usize = 3;

#[derive(Debug, Clone, Serialize)]
pub struct ExtractBench {
    pub video: PathBuf,
    pub model: PathBuf,
    /// ONNX Runtime intra-op threads.
    pub threads: usize,
    pub frames: usize,
    pub inferences: usize,
    pub runs: crate::tracker::RunCounts,
    pub extract_frames_per_sec: f64,
    pub model_frames_per_sec: f64,
    pub ratio: f64,
    /// The ratio over the frames after the first: extraction once ffmpeg has started.
    pub steady_ratio: f64,
    /// The ratio extraction would reach if cropping, tracking and decoding after the first frame cost
    /// nothing: the bare model's time for every frame over ffmpeg's start plus the bare model's time
    /// for every run extraction made (tracking searches and refinements included).
    pub ceiling: f64,
    pub timings: Timings,
}

/// Times `extract` on `video` and the bare model on a crop of its first frame, the same number of
/// model runs as the video has frames, alternately, [`REPEATS`] times each.
pub fn run(video: &Path, model_path: &Path, threads: usize, options: &ExtractOptions) -> Result<ExtractBench> {
    let mut model = PoseModel::load(model_path, threads)?;
    let info = probe(video)?;
    let plan = DecodePlan::new(&info, options.fps, options.max_side);
    let first = FrameReader::open(video, &plan, PixelFormat::Yuv420p, 0)?
        .next_frame()?
        .ok_or_else(|| VisionError::EmptyVideo { path: video.to_path_buf() })?;
    let mut crop = vec![0.0; INPUT_SIDE * INPUT_SIDE * 3];
    let roi = Roi::square(
        [f64::from(first.width) / 2.0, f64::from(first.height) / 2.0],
        f64::from(first.width.max(first.height)),
    );
    crop_into(&first, &roi, INPUT_SIDE, &mut crop);
    for _ in 0..5 {
        model.infer(&crop, 0)?;
    }

    // Best of `REPEATS` for both sides: shared cores make single timings noisy.
    let mut best: Option<crate::extract::Extraction> = None;
    let mut model_secs = f64::INFINITY;
    let mut runs = 0;
    for _ in 0..REPEATS {
        let extraction = extract(video, &mut model, options, &mut |_, _| {})?;
        runs = extraction.report.decoded_frames.max(30);
        let started = Instant::now();
        for _ in 0..runs {
            model.infer(&crop, 0)?;
        }
        model_secs = model_secs.min(started.elapsed().as_secs_f64());
        if best.as_ref().is_none_or(|b| extraction.timings.total_secs < b.timings.total_secs) {
            best = Some(extraction);
        }
    }
    let Some(extraction) = best else {
        return Err(VisionError::EmptyVideo { path: video.to_path_buf() });
    };
    let frames = extraction.report.decoded_frames;
    let model_fps = runs as f64 / model_secs;
    let extract_fps = frames as f64 / extraction.timings.total_secs;
    let t = &extraction.timings;
    let steady_fps = frames.saturating_sub(1) as f64 / (t.total_secs - t.first_frame_secs).max(1e-9);
    let ceiling = ceiling(frames, extraction.inferences, t.first_frame_secs, model_fps);
    Ok(ExtractBench {
        video: video.to_path_buf(),
        model: model_path.to_path_buf(),
        threads: model.threads(),
        frames,
        inferences: extraction.inferences,
        runs: extraction.runs,
        extract_frames_per_sec: extract_fps,
        model_frames_per_sec: model_fps,
        ratio: extract_fps / model_fps,
        steady_ratio: steady_fps / model_fps,
        ceiling,
        timings: extraction.timings,
    })
}

/// The ratio of `frames` at the bare `model_fps` to an extraction that waited `first_frame_secs` for
/// ffmpeg and then spent only the bare model's time on each of its `runs`.
fn ceiling(frames: usize, runs: usize, first_frame_secs: f64, model_fps: f64) -> f64 {
    (frames as f64 / model_fps) / (first_frame_secs + runs as f64 / model_fps)
}

#[cfg(test)]
mod tests {
    use super::ceiling;

    #[test]
    fn the_ceiling_charges_ffmpegs_start_and_every_extra_run() {
        // 50 frames at 76 runs/s are 0.658 s of model; 0.1 s of start and 52 runs make 0.784 s.
        assert!((ceiling(50, 52, 0.1, 76.0) - 0.8389).abs() < 1e-3);
        // One run a frame and no start: the model's own speed.
        assert!((ceiling(230, 230, 0.0, 70.0) - 1.0).abs() < 1e-12);
        // Sports2D with lite: 287 runs for 230 frames alone leave 0.80; ffmpeg's 0.15 s start
        // takes it to 0.77, whatever else is free.
        assert!((ceiling(230, 287, 0.0, 76.4) - 0.8014).abs() < 1e-3);
        assert!((ceiling(230, 287, 0.15, 76.4) - 0.7703).abs() < 1e-3);
    }
}
