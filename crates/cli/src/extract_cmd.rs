//! `understudy extract`: a video → a human motion (.bvh or .umotion) through the built-in
//! BlazePose estimator, with an optional landmark overlay video and a plausibility report; and
//! `understudy bench extract`.

use std::path::{Path, PathBuf};

use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use understudy_formats::{bvh, native};
use understudy_vision::extract::ExtractOptions;
use understudy_vision::{PlausibilityReport, PoseModel, VisionError, extract, resolve_model};

use crate::failure::{Failure, Outcome};

impl From<VisionError> for Failure {
    fn from(e: VisionError) -> Self {
        Self { hint: e.hint(), message: e.to_string() }
    }
}

#[derive(Debug, Args)]
pub struct ExtractArgs {
    /// The video (mp4, webm, mov, mkv; any frame rate).
    video: PathBuf,
    /// Output motion: .bvh (Blender, the retargeter) or .umotion (keeps landmark confidences).
    #[arg(short, long)]
    output: PathBuf,
    /// Pose model: lite, full, heavy (from `cargo xtask setup`), or the path of an .onnx or MediaPipe .tflite file.
    #[arg(long, default_value = "full")]
    model: String,
    /// Output frame rate (frames are decoded at this rate or the video's, whichever is lower).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Field of view of the camera along the image's long side, degrees (sets the root's depth).
    #[arg(long, default_value_t = 60.0)]
    fov_deg: f64,
    /// Long side of the working frames ffmpeg delivers, pixels (larger videos are scaled down
    /// before tracking; smaller ones are kept as they are).
    #[arg(long, default_value_t = ExtractOptions::default().max_side)]
    max_side: u32,
    /// ONNX Runtime threads (default: one per core but one, which decodes).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Also write this .mp4 with the landmarks and skeleton drawn on the frames.
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Write the plausibility report here as JSON (default: OUTPUT with `.report.json`).
    #[arg(long)]
    report: Option<PathBuf>,
    /// Print the report as JSON instead of text.
    #[arg(long)]
    json: bool,
}

enum Writer {
    Bvh,
    Native,
}

fn writer_for(output: &Path) -> Result<Writer, Failure> {
    match output.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("bvh") => Ok(Writer::Bvh),
        Some("umotion") => Ok(Writer::Native),
        _ => Err(Failure::new(
            format!("{}: cannot tell the output format", output.display()),
            "name the output .bvh or .umotion",
        )),
    }
}

pub fn options(fps: f64, fov_deg: f64, max_side: u32) -> Result<ExtractOptions, Failure> {
    if !(fps.is_finite() && fps > 0.0 && fps <= 240.0) {
        return Err(Failure::new(format!("--fps {fps} is not a frame rate"), "give 1 to 240, e.g. --fps 30"));
    }
    if !(fov_deg > 10.0 && fov_deg < 170.0) {
        return Err(Failure::new(
            format!("--fov-deg {fov_deg} is not a camera's field of view"),
            "phones film at 60 to 80",
        ));
    }
    if !(64..=8192).contains(&max_side) {
        return Err(Failure::new(
            format!("--max-side {max_side} is not a frame size"),
            "give 64 to 8192 pixels, e.g. --max-side 1920",
        ));
    }
    let mut options = ExtractOptions { fps, max_side, ..ExtractOptions::default() };
    options.fit.fov_deg = fov_deg;
    Ok(options)
}

pub fn run(args: &ExtractArgs) -> Outcome {
    let writer = writer_for(&args.output)?;
    let options = options(args.fps, args.fov_deg, args.max_side)?;
    let model_path = resolve_model(&args.model)?;
    let mut model = PoseModel::load(&model_path, args.threads)?;
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} frames {per_sec} eta {eta}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let extraction = extract(&args.video, &mut model, &options, &mut |done, expected| {
        if let Some(total) = expected {
            bar.set_length(total.max(done) as u64);
        }
        bar.set_position(done as u64);
    })?;
    bar.finish_and_clear();
    // Each file is written whole or not at all; the overlay (the one that can fail late) first.
    if let Some(overlay) = &args.overlay {
        understudy_vision::overlay::write_overlay(&args.video, &extraction.plan, &extraction.detections, overlay)?;
    }
    let report_path = args.report.clone().unwrap_or_else(|| args.output.with_extension("report.json"));
    let text = serde_json::to_string_pretty(&extraction.report).map_err(|e| Failure::new(e.to_string(), ""))?;
    match writer {
        Writer::Bvh => bvh::write_bvh(&args.output, &extraction.motion)?,
        Writer::Native => native::write_native_human(&args.output, &extraction.motion)?,
    }
    understudy_formats::atomic::write_atomically(&report_path, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    if args.json {
        println!("{text}");
    } else {
        print_report(&extraction.report, &args.output, &report_path, extraction.timings.total_secs);
    }
    Ok(())
}

fn print_report(r: &PlausibilityReport, output: &Path, report: &Path, secs: f64) {
    println!(
        "{} → {}: {} frames at {} fps ({:.1} s of motion, extracted in {secs:.1} s)",
        r.video.display(),
        output.display(),
        r.motion_frames,
        r.motion_fps,
        (r.motion_frames.max(1) - 1) as f64 / r.motion_fps,
    );
    println!(
        "  person on {}/{} frames ({:.1} %), longest gap {:.2} s",
        r.frames_with_person,
        r.decoded_frames,
        100.0 * r.person_fraction,
        r.longest_gap_secs
    );
    println!(
        "  measured bone length spread ≤ {:.1} %, jitter {:.1} mm, feet down {:.0} % sliding {:.3} m/s (median)",
        100.0 * r.max_bone_variation,
        r.jitter_mm,
        100.0 * r.foot_contact_fraction,
        r.foot_slide_median_m_per_sec
    );
    println!(
        "  fastest: pelvis {:.2} m/s, {} {:.2} m/s",
        r.max_root_speed_m_per_sec, r.fastest_joint, r.max_joint_speed_m_per_sec
    );
    for warning in &r.warnings {
        println!("  warning: {warning}");
    }
    println!("  report: {}", report.display());
}

/// How `bench extract` runs: ONNX Runtime threads, rate, working size, and whether the tracker
/// may use a spare session.
pub struct BenchSetup {
    pub threads: usize,
    pub fps: f64,
    pub max_side: u32,
    pub spare: bool,
}

pub fn bench(video: &Path, model: &str, setup: BenchSetup, json: bool) -> Outcome {
    let BenchSetup { threads, fps, max_side, spare } = setup;
    let mut options = options(fps, 60.0, max_side)?;
    options.tracker.spare_session = spare;
    let model_path = resolve_model(model)?;
    let b = understudy_vision::bench::run(video, &model_path, threads, &options)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&b).map_err(|e| Failure::new(e.to_string(), ""))?);
        return Ok(());
    }
    let threads = b.threads;
    println!(
        "{} with {} ({threads} threads), {} frames at {} fps:",
        video.display(),
        model_path.display(),
        b.frames,
        options.fps
    );
    println!(
        "  extraction   {:>7.1} frames/s ({} model runs, {:.2} per frame)",
        b.extract_frames_per_sec,
        b.inferences,
        b.inferences as f64 / b.frames.max(1) as f64
    );
    println!(
        "               runs: {} tracked, {} near a lost person, {} searching the frame, {} refining; \
         {} more answered beside them on the spare session and not needed",
        b.runs.tracked, b.runs.nearby, b.runs.search, b.runs.refine, b.runs.spare_unused
    );
    println!("  bare model   {:>7.1} frames/s", b.model_frames_per_sec);
    println!(
        "  ratio        {:>7.3} (after the first frame {:.3}; ceiling {:.3}: ffmpeg's start and every model run, nothing else)",
        b.ratio, b.steady_ratio, b.ceiling
    );
    println!(
        "  time: first frame {:.2} s, tracking {:.2} s (crops {:.2} s, model {:.2} s), waiting for frames {:.2} s, \
         fit {:.3} s, total {:.2} s",
        b.timings.first_frame_secs,
        b.timings.tracking_secs,
        b.timings.crop_secs,
        b.timings.model_secs,
        b.timings.decode_wait_secs,
        b.timings.fit_secs,
        b.timings.total_secs
    );
    Ok(())
}
