//! MediaPipe's BlazePose landmark model, converted from its TFLite file, computes what the
//! tf2onnx conversion in `../shared/data/models` computes.

use std::path::PathBuf;

use ort::session::Session;
use ort::value::TensorRef;
use proptest::prelude::*;
use understudy_onnx::tflite_to_onnx;

fn deps_dir() -> PathBuf {
    std::env::var_os("UNDERSTUDY_DEPS_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("UNDERSTUDY_DEPS_DIR")))
}

fn lite_tflite() -> Vec<u8> {
    let path = deps_dir().join("models/pose_landmark_lite.tflite");
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}; run `cargo xtask setup`", path.display()))
}

fn session_from(bytes: &[u8]) -> Session {
    static INIT: std::sync::Once = std::sync::Once::new();
    INIT.call_once(|| {
        ort::init_from(deps_dir().join("onnxruntime/libonnxruntime.so").display().to_string()).commit().unwrap();
    });
    Session::builder().unwrap().with_intra_threads(1).unwrap().commit_from_memory(bytes).unwrap()
}

const OUTPUTS: [&str; 5] = ["Identity", "Identity_1", "Identity_2", "Identity_3", "Identity_4"];

fn run(session: &mut Session, image: &[f32]) -> Vec<Vec<f32>> {
    let input = TensorRef::from_array_view(([1usize, 256, 256, 3], image)).unwrap();
    let outputs = session.run(ort::inputs!["input_1" => input]).unwrap();
    OUTPUTS.iter().map(|name| outputs[*name].try_extract_tensor::<f32>().unwrap().1.to_vec()).collect()
}

/// A crop with structure (gradients and a bright blob) and one of seeded noise.
fn images() -> Vec<Vec<f32>> {
    let structured: Vec<f32> = (0..256 * 256)
        .flat_map(|i| {
            let (y, x) = ((i / 256) as f32 / 255.0, (i % 256) as f32 / 255.0);
            let blob = (-((x - 0.5).powi(2) + (y - 0.4).powi(2)) * 30.0).exp();
            [x, y, (0.3 + 0.7 * blob).min(1.0)]
        })
        .collect();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let noise: Vec<f32> = (0..256 * 256 * 3)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        })
        .collect();
    vec![structured, noise]
}

#[test]
fn the_converted_lite_model_computes_what_tf2onnx_computes() {
    let converted = tflite_to_onnx(&lite_tflite()).unwrap();
    let reference = std::fs::read(understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx")).unwrap();
    let (mut ours, mut theirs) = (session_from(&converted), session_from(&reference));
    for (ours_i, theirs_i) in ours.inputs.iter().zip(&theirs.inputs) {
        assert_eq!(ours_i.name, theirs_i.name);
        assert_eq!(format!("{:?}", ours_i.input_type), format!("{:?}", theirs_i.input_type));
    }
    for name in OUTPUTS {
        let shape = |s: &Session| s.outputs.iter().find(|o| o.name == name).map(|o| format!("{:?}", o.output_type));
        assert_eq!(shape(&ours), shape(&theirs), "output {name}");
    }
    for (k, image) in images().iter().enumerate() {
        let (a, b) = (run(&mut ours, image), run(&mut theirs, image));
        for ((name, a), b) in OUTPUTS.iter().zip(&a).zip(&b) {
            assert_eq!(a.len(), b.len(), "{name}");
            let scale = b.iter().fold(1.0f32, |m, v| m.max(v.abs()));
            let worst = a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
            eprintln!("image {k} {name}: {} values up to {scale:.3}, largest difference {worst:.2e}", a.len());
            assert!(worst <= 2e-5 * scale, "image {k} {name}: differs by {worst} (values up to {scale})");
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    /// A damaged file is an error (or, where the damage hits only weights, a model), never a panic.
    #[test]
    fn damaged_files_are_errors_not_panics(cut in 0usize..2_000_000, flips in proptest::collection::vec((0usize..120_000, any::<u8>()), 1..6)) {
        let mut bytes = lite_tflite();
        for (at, value) in flips {
            let at = at % bytes.len();
            bytes[at] = value;
        }
        bytes.truncate(cut.max(8).min(bytes.len()));
        let _ = tflite_to_onnx(&bytes);
    }
}

#[test]
fn a_truncated_file_names_the_byte_it_ran_out_at() {
    let bytes = lite_tflite();
    let err = tflite_to_onnx(&bytes[..4096]).unwrap_err().to_string();
    assert!(err.contains("corrupt TFLite flatbuffer at byte") && err.contains("past the end"), "{err}");
    let err = tflite_to_onnx(b"\x10\0\0\0ONNX and something else").unwrap_err().to_string();
    assert!(err.contains("not a TFLite model"), "{err}");
}
