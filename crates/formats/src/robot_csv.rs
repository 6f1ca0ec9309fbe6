//! Unitree / LAFAN1-retargeted robot CSV (BeyondMimic's `csv_to_npz` input).
//!
//! No header; one row per frame: root `x y z` (m), root quaternion **`x y z w`**, then the joint
//! angles (rad) in the robot's order — 36 columns for the G1. The frame rate is not stored (30 fps
//! by convention), so readers are told it.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use understudy_motion::{Fps, RobotMotion, Vec3};

use crate::{FormatError, Result, atomic::write_atomically, quat};

/// The frame rate of the public retargeted-CSV datasets.
pub const CSV_DEFAULT_FPS: f64 = 30.0;

pub fn read_robot_csv(path: &Path, joint_names: Arc<[String]>, fps: Fps) -> Result<RobotMotion> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, &e))?;
    let columns = 7 + joint_names.len();
    let mut root_pos = Vec::new();
    let mut root_quat = Vec::new();
    let mut joint_pos = Vec::new();
    let mut row = Vec::with_capacity(columns);
    for (index, line) in text.lines().enumerate() {
        let number = index + 1;
        if line.trim().is_empty() {
            continue;
        }
        row.clear();
        for (k, field) in line.split(',').enumerate() {
            let value: f64 = field.trim().parse().ok().filter(|x: &f64| x.is_finite()).ok_or_else(|| {
                let hint =
                    if number == 1 { "the file must have no header row" } else { "every field must be a number" };
                FormatError::at_line(
                    path,
                    number,
                    format!("column {} is `{}`, expected a number", k + 1, field.trim()),
                    hint,
                )
            })?;
            row.push(value);
        }
        if row.len() != columns {
            return Err(FormatError::at_line(
                path,
                number,
                format!(
                    "row has {} columns, expected {columns} (root xyz, quaternion xyzw, {} joints)",
                    row.len(),
                    joint_names.len()
                ),
                "the CSV was written for another robot; pass --robot",
            ));
        }
        root_pos.push(Vec3::new(row[0], row[1], row[2]));
        root_quat.push(quat::from_xyzw([row[3], row[4], row[5], row[6]]).ok_or_else(|| {
            FormatError::at_line(path, number, "root quaternion is zero", "columns 4–7 are the root quaternion x y z w")
        })?);
        joint_pos.extend_from_slice(&row[7..]);
    }
    if root_pos.is_empty() {
        return Err(FormatError::new(path, None, "no data rows", "a robot CSV needs at least one row"));
    }
    RobotMotion::new(fps, joint_names, root_pos, root_quat, joint_pos)
        .map_err(|e| FormatError::new(path, None, e.to_string(), "the rows disagree"))
}

/// Writes every value with the shortest text that reads back to the same `f64`.
pub fn write_robot_csv(path: &Path, motion: &RobotMotion) -> Result<()> {
    let mut text = String::with_capacity(motion.frames() * (7 + motion.joint_count()) * 12);
    for t in 0..motion.frames() {
        let p = motion.root_pos()[t];
        let q = quat::to_xyzw(&motion.root_quat()[t]);
        let values = [p.x, p.y, p.z].into_iter().chain(q).chain(motion.joint_pos_at(t).iter().copied());
        for (k, value) in values.enumerate() {
            if k > 0 {
                text.push(',');
            }
            let _ = write!(text, "{value:?}");
        }
        text.push('\n');
    }
    write_atomically(path, |w| std::io::Write::write_all(w, text.as_bytes()))
}
