//! GMR's retargeted-motion pickle: a dict with `fps` (int), `root_pos` (N,3), `root_rot` (N,4)
//! **x y z w**, `dof_pos` (N,J), `local_body_pos` and `link_body_list` (`None` in single-clip output).

use std::path::Path;
use std::sync::Arc;

use understudy_motion::{Fps, RobotMotion, Vec3};

use crate::pickle::{self, Out, Value};
use crate::{FormatError, Location, Result, atomic::write_atomically, quat};

pub fn read_gmr_pickle(path: &Path, joint_names: Arc<[String]>) -> Result<RobotMotion> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::io(path, &e))?;
    let value = pickle::load(&bytes).map_err(|message| {
        FormatError::new(
            path,
            None,
            format!("not a readable pickle: {message}"),
            "GMR pickles are dicts of numpy arrays written by pickle.dump",
        )
    })?;
    let key_error = |key: &str, message: String| {
        FormatError::new(
            path,
            Some(Location::Key(key.to_owned())),
            message,
            "expected GMR's keys fps, root_pos, root_rot (xyzw), dof_pos",
        )
    };
    let array = |key: &str, columns: usize| -> Result<pickle::NdArray> {
        match value.get(key) {
            Some(Value::Array(a)) if a.shape.len() == 2 && a.shape[1] == columns => Ok(a.clone()),
            Some(Value::Array(a)) => Err(key_error(key, format!("shape {:?}, expected (N, {columns})", a.shape))),
            Some(_) => Err(key_error(key, "not a numpy array".into())),
            None => Err(key_error(key, "missing".into())),
        }
    };
    let fps_value =
        value.get("fps").and_then(Value::as_f64).ok_or_else(|| key_error("fps", "missing or not a number".into()))?;
    let fps = Fps::new(fps_value).map_err(|e| key_error("fps", e.to_string()))?;
    let root_pos = array("root_pos", 3)?;
    let root_rot = array("root_rot", 4)?;
    let dof_pos = array("dof_pos", joint_names.len()).map_err(|mut e| {
        e.hint =
            format!("the robot has {} joints; pass the robot the file was written for (--robot)", joint_names.len());
        e
    })?;
    let frames = root_pos.shape[0];
    if root_rot.shape[0] != frames || dof_pos.shape[0] != frames {
        return Err(FormatError::new(
            path,
            None,
            "root_pos, root_rot and dof_pos have different lengths",
            "the file is inconsistent",
        ));
    }
    let positions = root_pos.data.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    let rotations = root_rot
        .data
        .chunks_exact(4)
        .enumerate()
        .map(|(t, c)| {
            quat::from_xyzw([c[0], c[1], c[2], c[3]]).ok_or_else(|| {
                FormatError::new(path, Some(Location::Frame(t)), "zero root quaternion", "root_rot is x y z w")
            })
        })
        .collect::<Result<Vec<_>>>()?;
    RobotMotion::new(fps, joint_names, positions, rotations, dof_pos.data)
        .map_err(|e| FormatError::new(path, None, e.to_string(), "the arrays disagree"))
}

/// GMR stores an integer frame rate; other rates are rounded.
pub fn write_gmr_pickle(path: &Path, motion: &RobotMotion) -> Result<()> {
    let frames = motion.frames();
    let root_pos: Vec<f64> = motion.root_pos().iter().flat_map(|p| [p.x, p.y, p.z]).collect();
    let root_rot: Vec<f64> = motion.root_quat().iter().flat_map(quat::to_xyzw).collect();
    let bytes = pickle::Writer::dict(&[
        ("fps", Out::Int(motion.fps().get().round() as i64)),
        ("root_pos", Out::Array(&[frames, 3], &root_pos)),
        ("root_rot", Out::Array(&[frames, 4], &root_rot)),
        ("dof_pos", Out::Array(&[frames, motion.joint_count()], motion.joint_pos())),
        ("local_body_pos", Out::None),
        ("link_body_list", Out::None),
    ]);
    write_atomically(path, |w| std::io::Write::write_all(w, &bytes))
}
