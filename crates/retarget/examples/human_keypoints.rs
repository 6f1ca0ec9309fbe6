//! Writes a BVH clip's retargeting keypoints as an npz, for the GMR-method peer benchmark
//! (`benches/gmr_method.py`), so both retargeters start from the same parse, units and axes.
//!
//! `cargo run --release -p understudy-retarget --example human_keypoints -- CLIP.bvh OUT.npz`
//!
//! Arrays: `fps` (1), `keypoints` (18 canonical names), `positions` (frames, 18, 3) and `quats`
//! (frames, 18, 4; w x y z, the joint frame's rotation to the world): the global pose of the
//! joint each keypoint is read from, Z-up world, metres. `rest_positions` (18, 3) and
//! `rest_quat` (4): the skeleton at its rest pose (every joint rotation zero), in the same world.

use std::path::PathBuf;

use understudy_formats::bvh::{BvhOptions, read_bvh, z_up_from_y_up};
use understudy_formats::npz::NpzOut;
use understudy_motion::Vec3;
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

    // Rest pose: every rotation zero, so positions are the offsets summed down each chain.
    let mut rest = vec![Vec3::zeros(); skeleton.len()];
    for (j, joint) in skeleton.joints().iter().enumerate() {
        rest[j] = joint.parent.map_or(Vec3::zeros(), |p| rest[p]) + joint.rest_offset;
    }
    let world = z_up_from_y_up();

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
    let rest_positions: Vec<f64> =
        joints.iter().flat_map(|&j| (world * rest[j]).iter().copied().collect::<Vec<_>>()).collect();
    let names: Vec<String> = KEYPOINTS.iter().map(|s| (*s).to_owned()).collect();
    let mut out = NpzOut::new(&PathBuf::from(output));
    out.f64("fps", &[1], vec![motion.fps().get()])
        .strings("keypoints", &names)
        .f64("positions", &[frames, k, 3], positions)
        .f64("quats", &[frames, k, 4], quats)
        .f64("rest_positions", &[k, 3], rest_positions)
        .f64("rest_quat", &[4], vec![world.w, world.i, world.j, world.k]);
    out.finish().map_err(|e| e.to_string())?;
    eprintln!("{input}: {frames} frames, preset {}", preset.family);
    Ok(())
}
