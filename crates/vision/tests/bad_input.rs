//! Inputs that are not what extraction needs: each a clear error that names the file.

use std::path::{Path, PathBuf};
use std::process::Command;

use understudy_vision::{ExtractOptions, PoseModel, VisionError, extract};

fn lite_model() -> PathBuf {
    understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx")
}

fn ffmpeg(args: &[&str], out: &Path) {
    let status = Command::new("ffmpeg").args(["-v", "error", "-y"]).args(args).arg(out).status().unwrap();
    assert!(status.success(), "ffmpeg could not make {}", out.display());
}

fn extract_error(video: &Path) -> VisionError {
    let mut model = PoseModel::load(&lite_model(), 1).unwrap();
    match extract(video, &mut model, &ExtractOptions::default(), &mut |_, _| {}) {
        Ok(_) => panic!("{} extracted", video.display()),
        Err(e) => e,
    }
}

#[test]
fn a_text_file_is_not_a_video() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("clip.mp4");
    std::fs::write(&path, "not a video at all").unwrap();
    let e = extract_error(&path);
    assert!(matches!(e, VisionError::NotAVideo { .. }), "{e}");
    assert!(e.to_string().contains("clip.mp4"), "{e}");
    assert!(e.hint().contains("ffprobe"));
}

#[test]
fn a_video_without_frames_is_empty() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.mp4");
    ffmpeg(&["-f", "lavfi", "-i", "color=c=black:s=64x64:d=1", "-frames:v", "0", "-c:v", "libx264"], &path);
    let e = extract_error(&path);
    assert!(matches!(e, VisionError::EmptyVideo { .. }), "{e}");
}

#[test]
fn a_test_pattern_and_a_fractal_hold_no_person() {
    let dir = tempfile::tempdir().unwrap();
    let pattern = dir.path().join("pattern.mp4");
    ffmpeg(&["-f", "lavfi", "-i", "testsrc=s=320x240:d=1:r=10", "-pix_fmt", "yuv420p"], &pattern);
    let e = extract_error(&pattern);
    assert!(matches!(e, VisionError::NoPerson { frames: 10, .. }), "{e}");
    // The model reports high presence on a fractal; the body-proportion check keeps it out of all
    // but at most a frame, too few to make a motion from.
    let fractal = dir.path().join("fractal.mp4");
    ffmpeg(&["-f", "lavfi", "-i", "mandelbrot=s=320x240:r=10", "-t", "1", "-pix_fmt", "yuv420p"], &fractal);
    let e = extract_error(&fractal);
    assert!(matches!(e, VisionError::NoPerson { .. } | VisionError::TooFewFrames { .. }), "{e}");
}

/// Protobuf field `number` as a length-delimited value.
fn field(number: u32, bytes: &[u8]) -> Vec<u8> {
    let mut out = varint(u64::from(number << 3 | 2));
    out.extend(varint(bytes.len() as u64));
    out.extend_from_slice(bytes);
    out
}

fn int_field(number: u32, value: u64) -> Vec<u8> {
    let mut out = varint(u64::from(number << 3));
    out.extend(varint(value));
    out
}

fn varint(mut v: u64) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let byte = (v & 0x7f) as u8;
        v >>= 7;
        if v == 0 {
            out.push(byte);
            return out;
        }
        out.push(byte | 0x80);
    }
}

/// A valid ONNX model, `y = Identity(x)` on float [1, 3]: loads, but is no pose model.
fn identity_model() -> Vec<u8> {
    let value_info = |name: &str| {
        let dims: Vec<u8> = [1u64, 3].iter().flat_map(|&d| field(1, &int_field(1, d))).collect();
        let tensor = [int_field(1, 1), field(2, &dims)].concat();
        [field(1, name.as_bytes()), field(2, &field(1, &tensor))].concat()
    };
    let node = [field(1, b"x"), field(2, b"y"), field(4, b"Identity")].concat();
    let graph = [field(1, &node), field(2, b"g"), field(11, &value_info("x")), field(12, &value_info("y"))].concat();
    [int_field(1, 8), field(7, &graph), field(8, &int_field(2, 13))].concat()
}

#[test]
fn a_model_with_other_inputs_and_outputs_is_refused_at_load() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.onnx");
    std::fs::write(&path, identity_model()).unwrap();
    let e = match PoseModel::load(&path, 1) {
        Ok(_) => panic!("an identity model loaded as a pose model"),
        Err(e) => e,
    };
    assert!(matches!(e, VisionError::WrongModel { .. }), "{e}");
    assert!(e.to_string().contains("policy.onnx") && e.to_string().contains("[1, 256, 256, 3]"), "{e}");
    let garbage = dir.path().join("garbage.onnx");
    std::fs::write(&garbage, b"\x00\x01 not protobuf").unwrap();
    let e = match PoseModel::load(&garbage, 1) {
        Ok(_) => panic!("garbage loaded"),
        Err(e) => e,
    };
    assert!(matches!(e, VisionError::ModelLoad { .. }), "{e}");
}

#[test]
fn a_damaged_tflite_model_is_refused_with_the_byte_it_broke_at() {
    let deps = understudy_vision::model::deps_dir().expect("the setup's folder");
    let whole = std::fs::read(deps.join("models/pose_landmark_lite.tflite")).expect("run `cargo xtask setup`");
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pose_landmark_lite.tflite");
    std::fs::write(&path, &whole[..200_000]).unwrap();
    let e = match PoseModel::load(&path, 1) {
        Ok(_) => panic!("a truncated TFLite file loaded"),
        Err(e) => e,
    };
    assert!(matches!(e, VisionError::ModelLoad { .. }), "{e}");
    let text = e.to_string();
    assert!(text.contains("pose_landmark_lite.tflite") && text.contains("past the end"), "{text}");
    assert!(e.hint().contains(".tflite"), "{}", e.hint());
}
