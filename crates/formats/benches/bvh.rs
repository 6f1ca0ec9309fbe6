//! BVH parse speed on real mocap (MB/s): `cargo bench -p understudy-formats --bench bvh`.
//!
//! The floor is reading the same bytes and splitting them into numbers with `str::parse::<f64>`
//! (the unavoidable tokenize-and-convert cost); the ratio says what hierarchy handling, forward
//! kinematics and the Z-up conversion add on top.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use understudy_formats::bvh::{BvhOptions, parse_bvh};

const CLIPS: &[&str] = &["mocap/lafan1/walk4_subject1.bvh", "mocap/cmu/01_01.bvh", "mocap/mass/walk.bvh"];

fn floor(text: &str) -> f64 {
    text.split_ascii_whitespace().filter_map(|t| t.parse::<f64>().ok()).sum()
}

fn main() {
    let data = understudy_testdata::shared_data();
    let mut criterion = Criterion::default().sample_size(10).configure_from_args();
    let mut summary = Vec::new();
    for clip in CLIPS {
        let text = std::fs::read_to_string(data.join(clip)).expect("shared mocap clip");
        let name = Path::new(clip).file_name().and_then(|n| n.to_str()).unwrap_or(clip).to_owned();
        let mut group = criterion.benchmark_group("bvh_parse");
        group.throughput(Throughput::Bytes(text.len() as u64));
        group.bench_function(&name, |b| {
            b.iter(|| parse_bvh(black_box(&text), Path::new(clip), BvhOptions::default()).expect("parses"))
        });
        group.bench_function(format!("{name}/floor_tokenize_f64"), |b| b.iter(|| floor(black_box(&text))));
        group.finish();

        let reps = 5;
        let start = Instant::now();
        for _ in 0..reps {
            black_box(parse_bvh(&text, Path::new(clip), BvhOptions::default()).expect("parses"));
        }
        let ours = start.elapsed().as_secs_f64() / reps as f64;
        let start = Instant::now();
        for _ in 0..reps {
            black_box(floor(&text));
        }
        let base = start.elapsed().as_secs_f64() / reps as f64;
        summary.push((name, text.len() as f64 / 1e6, ours, base));
    }
    println!("\n{:<40} {:>8} {:>10} {:>12} {:>8}", "clip", "MB", "MB/s", "floor MB/s", "ratio");
    for (name, mb, ours, base) in summary {
        println!("{name:<40} {mb:>8.2} {:>10.1} {:>12.1} {:>8.2}", mb / ours, mb / base, ours / base);
    }
}
