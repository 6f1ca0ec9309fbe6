use std::path::Path;

use understudy_motion::HumanMotion;

use super::{BODY_JOINTS, BodyModel, SmplPoses};
use crate::Result;
use crate::npz::NpzIn;

/// GVHMR resamples its input to this rate; files without `fps` are at it.
const GVHMR_FPS: f64 = 30.0;

/// Reads GVHMR's `MotionResult.save_npz()` output (`world_global_orient` (L,3), `world_body_pose`
/// (L,63), `world_betas` (L,10), `world_transl` (L,3), `fps`), world frame Y-up. The per-frame
/// shape estimates are averaged so bone lengths stay constant over the clip.
pub fn read_gvhmr(path: &Path, model: &BodyModel) -> Result<HumanMotion> {
    let mut npz = NpzIn::open(path)?;
    let orient = npz.shaped("world_global_orient", &[None, Some(3)])?;
    let frames = orient.shape[0];
    let body = npz.shaped("world_body_pose", &[Some(frames), Some(3 * (BODY_JOINTS - 1))])?;
    let transl = npz.shaped("world_transl", &[Some(frames), Some(3)])?;
    let betas = npz.shaped("world_betas", &[Some(frames), None])?;
    let width = betas.shape[1];
    let mean_betas: Vec<f64> = (0..width)
        .map(|k| (0..frames).map(|t| betas.data[t * width + k]).sum::<f64>() / frames.max(1) as f64)
        .collect();
    let fps = npz.numeric_opt("fps")?.and_then(|a| a.data.first().copied()).unwrap_or(GVHMR_FPS);
    let axis_angles = (0..frames)
        .flat_map(|t| {
            orient.data[3 * t..3 * t + 3].iter().chain(&body.data[63 * t..63 * t + 63]).copied().collect::<Vec<_>>()
        })
        .collect();
    let poses = SmplPoses {
        fps,
        betas: mean_betas,
        axis_angles,
        transl: transl.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        y_up: true,
    };
    model.pose(&poses, path)
}
