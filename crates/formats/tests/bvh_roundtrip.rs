//! BVH write → read keeps every joint's global pose, whatever rotation orders the source used.

use std::fmt::Write as _;
use std::path::Path;

use proptest::prelude::*;
use understudy_formats::bvh::{BvhOptions, Units, bvh_text, parse_bvh};

const ORDERS: [&str; 6] = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"];

/// A random chain-and-branch skeleton as BVH text: joint `i > 0` hangs off a random earlier joint.
fn random_bvh(parents: &[usize], offsets: &[[f64; 3]], orders: &[usize], frames: &[Vec<f64>]) -> String {
    fn block(j: usize, depth: usize, parents: &[usize], offsets: &[[f64; 3]], orders: &[usize], out: &mut String) {
        let pad = "  ".repeat(depth);
        let keyword = if j == 0 { "ROOT" } else { "JOINT" };
        let [x, y, z] = offsets[j];
        let axes: String = ORDERS[orders[j]].chars().map(|a| format!(" {a}rotation")).collect();
        let position = if j == 0 { "6 Xposition Yposition Zposition" } else { "3" };
        let _ =
            write!(out, "{pad}{keyword} j{j}\n{pad}{{\n{pad}  OFFSET {x} {y} {z}\n{pad}  CHANNELS {position}{axes}\n");
        let children: Vec<usize> = (1..parents.len()).filter(|&c| parents[c] == j).collect();
        for c in &children {
            block(*c, depth + 1, parents, offsets, orders, out);
        }
        if children.is_empty() {
            let _ = write!(out, "{pad}  End Site\n{pad}  {{\n{pad}    OFFSET 0 5 0\n{pad}  }}\n");
        }
        let _ = writeln!(out, "{pad}}}");
    }
    let mut out = String::from("HIERARCHY\n");
    block(0, 0, parents, offsets, orders, &mut out);
    let _ = write!(out, "MOTION\nFrames: {}\nFrame Time: 0.02\n", frames.len());
    // Values are written in depth-first block order, which is what the reader expects.
    for row in frames {
        let line: Vec<String> = row.iter().map(|v| format!("{v}")).collect();
        out.push_str(&line.join(" "));
        out.push('\n');
    }
    out
}

/// Parents, offsets, rotation-order indices and channel values per frame.
type RandomClip = (Vec<usize>, Vec<[f64; 3]>, Vec<usize>, Vec<Vec<f64>>);

fn skeleton_strategy() -> impl Strategy<Value = RandomClip> {
    (2usize..7, 1usize..5).prop_flat_map(|(joints, frames)| {
        let parents = (0..joints).map(|i| if i == 0 { Just(0).boxed() } else { (0..i).boxed() }).collect::<Vec<_>>();
        let offsets = proptest::collection::vec(proptest::array::uniform3(-30.0..30.0f64), joints);
        let orders = proptest::collection::vec(0usize..6, joints);
        let values = proptest::collection::vec(proptest::collection::vec(-170.0..170.0f64, 3 + 3 * joints), frames);
        (parents, offsets, orders, values)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn write_then_read_keeps_global_poses((parents, offsets, orders, frames) in skeleton_strategy()) {
        // Depth-first relabelling is done by the reader; compare by joint name.
        let source = random_bvh(&parents, &offsets, &orders, &frames);
        let options = BvhOptions { units: Units::Centimetres, ..BvhOptions::default() };
        let first = parse_bvh(&source, Path::new("random.bvh"), options).unwrap().motion;
        let written = bvh_text(&first).unwrap();
        let second = parse_bvh(&written, Path::new("written.bvh"), options).unwrap().motion;
        prop_assert_eq!(first.frames(), second.frames());
        prop_assert!((first.fps().get() - second.fps().get()).abs() < 1e-9);
        for (j, name) in first.skeleton().names().enumerate() {
            let k = second.skeleton().index_of(name).unwrap();
            for t in 0..first.frames() {
                let dp = (first.position(t, j) - second.position(t, k)).norm();
                let dq = first.orientation(t, j).angle_to(&second.orientation(t, k));
                prop_assert!(dp < 1e-6, "{} frame {}: position off by {} m", name, t, dp);
                prop_assert!(dq < 1e-6, "{} frame {}: orientation off by {} rad", name, t, dq);
            }
        }
    }
}

#[test]
fn a_real_clip_survives_write_and_read() {
    let path = understudy_testdata::shared_data().join("mocap/lafan1/CLIP_fallAndGetUp1_subject1_680_800.bvh");
    let first = understudy_formats::bvh::read_bvh(&path, BvhOptions::default()).unwrap().motion;
    let dir = understudy_testdata::scratch_dir("bvh_real_roundtrip");
    let out = dir.join("clip.bvh");
    understudy_formats::bvh::write_bvh(&out, &first).unwrap();
    let second = understudy_formats::bvh::read_bvh(&out, BvhOptions::default()).unwrap().motion;
    let worst = first.positions().iter().zip(second.positions()).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    assert!(worst < 1e-6, "worst position difference {worst} m");
}
