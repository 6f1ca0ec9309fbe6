//! The crop against the model it feeds: `cargo bench -p understudy-vision --bench crop`.
//!
//! Every tracked frame costs one crop and one model run on the same thread, so the crop's share of
//! a lite model run is what it takes from extraction's throughput. The frames are portrait Full HD
//! (the pose2sim clips) and landscape 1768 × 994 (Sports2D), YUV 4:2:0 as the decoder gives them;
//! the crops are a standing person's (upright) and a flipping one's (turned 0.6 rad).

use std::hint::black_box;

use criterion::Criterion;
use understudy_vision::PoseModel;
use understudy_vision::model::INPUT_SIDE;
use understudy_vision::roi::{Roi, crop_into};
use understudy_vision::video::{Frame, PixelFormat};

/// A textured YUV frame (deterministic), so the bilinear reads are of real bytes.
fn frame(width: u32, height: u32) -> Frame {
    let bytes = PixelFormat::Yuv420p.frame_bytes(width, height);
    let data = (0..bytes).map(|i| ((i * 2_654_435_761) >> 13) as u8).collect();
    Frame { index: 0, width, height, format: PixelFormat::Yuv420p, data }
}

fn main() {
    let mut criterion = Criterion::default().configure_from_args().sample_size(30);
    let mut out = vec![0.0f32; INPUT_SIDE * INPUT_SIDE * 3];
    let cases = [
        ("portrait 1080x1920, upright 1200 px", frame(1080, 1920), Roi::square([540.0, 1000.0], 1200.0)),
        (
            "portrait 1080x1920, turned 1200 px",
            frame(1080, 1920),
            Roi { center: [540.0, 1000.0], size: 1200.0, rotation: 0.6 },
        ),
        (
            "landscape 1768x994, turned 700 px",
            frame(1768, 994),
            Roi { center: [900.0, 500.0], size: 700.0, rotation: 0.6 },
        ),
        ("landscape 1768x994, half outside", frame(1768, 994), Roi::square([1700.0, 900.0], 900.0)),
    ];
    let mut crop_secs = Vec::new();
    for (name, frame, roi) in &cases {
        let mut group = criterion.benchmark_group("crop");
        group.bench_function(*name, |b| b.iter(|| crop_into(black_box(frame), black_box(roi), INPUT_SIDE, &mut out)));
        group.finish();
        let reps = 200;
        let started = std::time::Instant::now();
        for _ in 0..reps {
            crop_into(black_box(frame), black_box(roi), INPUT_SIDE, &mut out);
        }
        crop_secs.push((*name, started.elapsed().as_secs_f64() / reps as f64));
    }
    let model_path = understudy_testdata::shared_data().join("models/pose_landmark_lite.onnx");
    let mut model = PoseModel::load(&model_path, 1).expect("the lite model in ../shared/data/models");
    for _ in 0..5 {
        model.infer(&out, 0).expect("inference");
    }
    let reps = 50;
    let started = std::time::Instant::now();
    for _ in 0..reps {
        black_box(model.infer(&out, 0).expect("inference"));
    }
    let model_secs = started.elapsed().as_secs_f64() / reps as f64;
    println!("\nlite model run, one thread: {:.2} ms", 1e3 * model_secs);
    for (name, secs) in crop_secs {
        println!("crop {name}: {:.2} ms = {:.1} % of a model run", 1e3 * secs, 100.0 * secs / model_secs);
    }
}
