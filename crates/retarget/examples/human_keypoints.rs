//! Writes a BVH clip's retargeting keypoints as an npz, for the GMR-method peer benchmark
//! (`benches/gmr_method.py`), so both retargeters start from the same parse, units and axes.
//!
//! `cargo run --release -p understudy-retarget --example human_keypoints -- CLIP.bvh OUT.npz`
//!
//! Arrays: `fps` (1), `keypoints` (18 canonical names), `positions` (frames, 18, 3) and `quats`
//! (frames, 18, 4; w x y z, the joint frame's rotation to the world): the global pose of the
//! joint each keypoint is read from, Z-up world, metres.

use std::path::PathBuf;

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_formats::npz::NpzOut;
use understudy_retarget::{KEYPOINTS, detect_preset};

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [input, output] = args.as_slice() else {
        return Err("usage: human_keypoints CLIP.bvh OUT.npz".into());
    };
    let clip = read_bvh(&PathBuf::from(input), BvhOptions::default()).map_err(|e| e.to_string())?;
    let motion = clip.motion;
    let skeleton = motion.skeleton();
    let preset = detect_preset(skeleton).map_err(|e| format!("{e} ({})", e.hint()))?;
    let joints = preset.joint_indices(skeleton).ok_or("the preset names a joint the skeleton lacks")?;

    let k = KEYPOINTS.len();
    let frames = motion.frames();
    let mut positions = Vec::with_capacity(frames * k * 3);
    let mut quats = Vec::with_capacity(frames * k * 4);
    for t in 0..frames {
        for &j in &joints {
            positions.extend(motion.position(t, j).iter());
            let q = motion.orientation(t, j);
            quats.extend([q.w, q.i, q.j, q.k]);
        }
    }
    let names: Vec<String> = KEYPOINTS.iter().map(|s| (*s).to_owned()).collect();
    let mut out = NpzOut::new(&PathBuf::from(output));
    out.f64("fps", &[1], vec![motion.fps().get()])
        .strings("keypoints", &names)
        .f64("positions", &[frames, k, 3], positions)
        .f64("quats", &[frames, k, 4], quats);
    out.finish().map_err(|e| e.to_string())?;
    eprintln!("{input}: {frames} frames, preset {}", preset.family);
    Ok(())
}
