use std::path::Path;

use understudy_motion::HumanMotion;

use super::{BODY_JOINTS, BodyModel, SmplPoses};
use crate::npz::NpzIn;
use crate::{FormatError, Location, Result};

/// Reads an AMASS npz (SMPL+H `poses` (N,156), SMPL-X `poses` (N,165), or the SMPL-X split keys
/// `root_orient` + `pose_body`) and poses it with `model`. AMASS is Z-up.
pub fn read_amass(path: &Path, model: &BodyModel) -> Result<HumanMotion> {
    let mut npz = NpzIn::open(path)?;
    let transl = npz.shaped("trans", &[None, Some(3)])?;
    let frames = transl.shape[0];
    let axis_angles = if npz.has("root_orient") && npz.has("pose_body") {
        let root = npz.shaped("root_orient", &[Some(frames), Some(3)])?;
        let body = npz.shaped("pose_body", &[Some(frames), Some(3 * (BODY_JOINTS - 1))])?;
        (0..frames)
            .flat_map(|t| {
                root.data[3 * t..3 * t + 3].iter().chain(&body.data[63 * t..63 * t + 63]).copied().collect::<Vec<_>>()
            })
            .collect()
    } else {
        let poses = npz.shaped("poses", &[Some(frames), None])?;
        let width = poses.shape[1];
        if width < 3 * BODY_JOINTS {
            return Err(FormatError::new(
                path,
                Some(Location::Key("poses".into())),
                format!("{width} pose values per frame, at least 66 expected"),
                "AMASS poses are (N,156) SMPL+H or (N,165) SMPL-X axis-angles",
            ));
        }
        (0..frames).flat_map(|t| poses.data[t * width..t * width + 3 * BODY_JOINTS].to_vec()).collect()
    };
    let fps = ["mocap_framerate", "mocap_frame_rate"]
        .iter()
        .find_map(|key| npz.numeric_opt(key).ok().flatten())
        .and_then(|a| a.data.first().copied())
        .ok_or_else(|| {
            FormatError::new(
                path,
                Some(Location::Key("mocap_framerate".into())),
                "frame rate missing",
                "AMASS files store mocap_framerate or mocap_frame_rate",
            )
        })?;
    let betas = npz.numeric_opt("betas")?.map(|a| a.data).unwrap_or_default();
    let poses = SmplPoses {
        fps,
        betas,
        axis_angles,
        transl: transl.data.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect(),
        y_up: false,
    };
    model.pose(&poses, path)
}
