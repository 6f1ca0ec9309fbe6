use std::fmt::Write as _;
use std::path::Path;

use understudy_motion::{HumanMotion, Vec3};

use super::euler::zxy_angles;
use super::z_up_from_y_up;
use crate::{FormatError, Result, atomic::write_atomically};

/// Files are written in centimetres, Y-up (what Blender, MotionBuilder and most mocap sets use).
const METRES_PER_UNIT: f64 = 0.01;
/// A joint whose local translation strays this far (metres) from its rest offset in some frame gets
/// position channels, so nothing is lost.
const TRANSLATION_TOLERANCE_M: f64 = 1e-6;

/// Writes `motion` as a BVH: Y-up centimetres, `Zrotation Xrotation Yrotation` channels, the root
/// with position channels, other joints with position channels only where their bone length
/// varies. End sites are written as `End Site` blocks. Written atomically.
pub fn write_bvh(path: &Path, motion: &HumanMotion) -> Result<()> {
    let text = bvh_text(motion).map_err(|message| FormatError::new(path, None, message, "end sites must be leaves"))?;
    write_atomically(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}

/// The BVH text of a motion.
pub fn bvh_text(motion: &HumanMotion) -> std::result::Result<String, String> {
    let skeleton = motion.skeleton();
    let joints = skeleton.joints();
    let n = joints.len();
    let file_from_world = z_up_from_y_up().inverse();
    let frames = motion.frames();

    // Local pose of every joint in every frame, file axes and units.
    let mut local_rot = Vec::with_capacity(frames * n);
    let mut local_pos = Vec::with_capacity(frames * n);
    for frame in 0..frames {
        for (j, joint) in joints.iter().enumerate() {
            let rot = file_from_world * motion.orientation(frame, j);
            let pos = file_from_world * motion.position(frame, j) / METRES_PER_UNIT;
            match joint.parent {
                Some(p) => {
                    let parent_rot = file_from_world * motion.orientation(frame, p);
                    let parent_pos = file_from_world * motion.position(frame, p) / METRES_PER_UNIT;
                    local_rot.push(parent_rot.inverse() * rot);
                    local_pos.push(parent_rot.inverse() * (pos - parent_pos));
                }
                None => {
                    local_rot.push(rot);
                    local_pos.push(pos);
                }
            }
        }
    }
    let rest: Vec<Vec3> = joints.iter().map(|j| j.rest_offset / METRES_PER_UNIT).collect();
    let with_position: Vec<bool> = (0..n)
        .map(|j| {
            joints[j].parent.is_none()
                || (0..frames)
                    .any(|t| (local_pos[t * n + j] - rest[j]).norm() * METRES_PER_UNIT > TRANSLATION_TOLERANCE_M)
        })
        .collect();

    let mut out = String::from("HIERARCHY\n");
    for root in (0..n).filter(|&j| joints[j].parent.is_none()) {
        write_joint(motion, root, 0, &rest, &with_position, &mut out)?;
    }
    let _ = write!(out, "MOTION\nFrames: {frames}\nFrame Time: {:.10}\n", motion.fps().frame_time_secs());
    let mut channel_order = Vec::new();
    collect_channel_order(motion, &mut channel_order);
    for frame in 0..frames {
        let mut first = true;
        for &j in &channel_order {
            if joints[j].is_end_site {
                continue;
            }
            let mut push = |x: f64| {
                if !first {
                    out.push(' ');
                }
                first = false;
                let _ = write!(out, "{x:.6}");
            };
            if with_position[j] {
                let p = local_pos[frame * n + j];
                push(p.x);
                push(p.y);
                push(p.z);
            }
            let [z, x, y] = zxy_angles(&local_rot[frame * n + j]);
            push(z.to_degrees());
            push(x.to_degrees());
            push(y.to_degrees());
        }
        out.push('\n');
    }
    Ok(out)
}

/// Joints in the order their blocks appear (depth-first), which is the order of their values.
fn collect_channel_order(motion: &HumanMotion, order: &mut Vec<usize>) {
    fn visit(motion: &HumanMotion, j: usize, order: &mut Vec<usize>) {
        order.push(j);
        for child in motion.skeleton().children(j) {
            visit(motion, child, order);
        }
    }
    for root in (0..motion.skeleton().len()).filter(|&j| motion.skeleton().joints()[j].parent.is_none()) {
        visit(motion, root, order);
    }
}

fn write_joint(
    motion: &HumanMotion,
    j: usize,
    depth: usize,
    rest: &[Vec3],
    with_position: &[bool],
    out: &mut String,
) -> std::result::Result<(), String> {
    let joint = &motion.skeleton().joints()[j];
    let indent = "  ".repeat(depth);
    let offset = rest[j];
    if joint.is_end_site {
        if motion.skeleton().children(j).next().is_some() {
            return Err(format!("end site `{}` has children", joint.name));
        }
        let _ = write!(
            out,
            "{indent}End Site\n{indent}{{\n{indent}  OFFSET {:.6} {:.6} {:.6}\n{indent}}}\n",
            offset.x, offset.y, offset.z
        );
        return Ok(());
    }
    let keyword = if joint.parent.is_none() { "ROOT" } else { "JOINT" };
    let _ = write!(out, "{indent}{keyword} {}\n{indent}{{\n", joint.name);
    let _ = writeln!(out, "{indent}  OFFSET {:.6} {:.6} {:.6}", offset.x, offset.y, offset.z);
    if with_position[j] {
        let _ = writeln!(out, "{indent}  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation");
    } else {
        let _ = writeln!(out, "{indent}  CHANNELS 3 Zrotation Xrotation Yrotation");
    }
    for child in motion.skeleton().children(j) {
        write_joint(motion, child, depth + 1, rest, with_position, out)?;
    }
    let _ = writeln!(out, "{indent}}}");
    Ok(())
}
