//! Decoding: the probe and the speculatively started decoder agree with decoding on the probe's
//! plan, frame for frame, on a video faster than the asked rate, slower ones, and one scaled down,
//! and the decoder started beside the probe is the one kept (no second ffmpeg start) unless it
//! disagrees with the probe (a variable-rate video).

use std::path::Path;
use std::process::Command;

use understudy_vision::video::{DecodePlan, FrameReader, PixelFormat, open_planned, probe};

fn frames(mut reader: FrameReader) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    while let Some(frame) = reader.next_frame().unwrap() {
        out.push(frame.data);
    }
    out
}

fn agrees_with_the_probes_plan(video: &Path, fps: f64, max_side: u32) -> DecodePlan {
    decodes_on_the_probes_plan(video, fps, max_side, false)
}

/// Decodes `video` through `open_planned`, checks every frame against a decoder started on the
/// probe's plan, and whether a second decoder was started (`restarted`).
fn decodes_on_the_probes_plan(video: &Path, fps: f64, max_side: u32, restarted: bool) -> DecodePlan {
    let (info, plan, reader) = open_planned(video, fps, max_side, 1).unwrap();
    assert_eq!(reader.started_after_probe(), restarted, "{}: decoders started", video.display());
    assert_eq!(info, probe(video).unwrap());
    assert_eq!(plan, DecodePlan::new(&info, fps, max_side));
    let got = frames(reader);
    let expected = frames(FrameReader::open(video, &plan, PixelFormat::Yuv420p, 1).unwrap());
    assert_eq!(got.len(), expected.len(), "{}: frames", video.display());
    assert!(!got.is_empty());
    assert_eq!(got[0].len(), PixelFormat::Yuv420p.frame_bytes(plan.width, plan.height));
    for (t, (a, b)) in got.iter().zip(&expected).enumerate() {
        assert!(a == b, "{}: frame {t} differs", video.display());
    }
    plan
}

#[test]
fn a_faster_video_is_decoded_on_the_plan_while_it_is_probed() {
    let video = understudy_testdata::shared_data().join("video/sports2d_demo.mp4");
    // 1768 × 994 at 30 fps: asked for 15 fps at a long side of 960, every second frame, 960 × 540.
    let plan = agrees_with_the_probes_plan(&video, 15.0, 960);
    assert_eq!((plan.width, plan.height, plan.fps), (960, 540, 15.0));
}

#[test]
fn a_slower_or_odd_sized_video_is_decoded_on_the_probes_plan_by_the_first_decoder() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("slow.mp4");
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-f", "lavfi", "-i", "testsrc=s=322x242:d=1:r=12", "-pix_fmt", "yuv420p"])
        .arg(&video)
        .status()
        .unwrap();
    assert!(status.success());
    // 12 fps is slower than asked: the decoder keeps the source's rate rather than repeat frames.
    let plan = agrees_with_the_probes_plan(&video, 30.0, 1920);
    assert_eq!((plan.width, plan.height, plan.fps), (322, 242, 12.0));
    let scaled = agrees_with_the_probes_plan(&video, 6.0, 161);
    assert_eq!((scaled.width, scaled.height, scaled.fps), (162, 122, 6.0));
}

#[test]
fn a_variable_rate_video_below_the_asked_rate_is_decoded_again_on_the_probes_plan() {
    let dir = tempfile::tempdir().unwrap();
    let video = dir.path().join("vfr.mp4");
    // 30 frames a second for one second, then 15: ffmpeg's guessed rate is 30, the average 20.7.
    let status = Command::new("ffmpeg")
        .args(["-v", "error", "-y", "-f", "lavfi", "-i", "testsrc=s=160x120:d=2:r=30", "-vf"])
        .arg("setpts='if(lt(N,30),N,30+(N-30)*2)/(30*TB)'")
        .args(["-fps_mode", "vfr", "-pix_fmt", "yuv420p"])
        .arg(&video)
        .status()
        .unwrap();
    assert!(status.success());
    let plan = decodes_on_the_probes_plan(&video, 30.0, 1920, true);
    assert!((plan.fps - 600.0 / 29.0).abs() < 1e-9, "{}", plan.fps);
}

#[test]
fn a_real_five_fps_clip_keeps_its_rate_on_the_first_decoder() {
    let video = understudy_testdata::shared_data().join("video/mmpose_demo.mp4");
    let plan = agrees_with_the_probes_plan(&video, 30.0, 1920);
    assert_eq!((plan.width, plan.height, plan.fps), (960, 540, 5.0));
}
