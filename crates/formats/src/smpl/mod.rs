//! SMPL-family poses (AMASS, GVHMR) turned into a [`understudy_motion::HumanMotion`] of the 22
//! SMPL-X body joints, through forward kinematics of a user-supplied body model.
//!
//! The rest joint positions exist only in the licensed body-model files (`SMPLX_NEUTRAL.npz` and
//! friends). understudy never ships or downloads them: the user passes their own file, which
//! [`BodyModel::load`] reads (`v_template`, `shapedirs`, `J_regressor`, `kintree_table`).
//!
//! Forward kinematics (SMPL, Loper et al. 2015): rest joints `J = J_regressor · (v_template +
//! shapedirs · β)`; per frame, with axis-angle `θ_j` relative to the parent,
//! `R_j = R_parent · exp(θ_j)`, `p_j = p_parent + R_parent · (J_j − J_parent)`, and the pelvis at
//! `p_0 = J_0 + transl`. Joint orientations are those `R_j` (identity = the SMPL rest frame).

mod amass;
mod body_model;
mod gvhmr;

pub use amass::read_amass;
pub use body_model::{BODY_JOINTS, BodyModel, SMPLX_BODY_JOINT_NAMES, SMPLX_BODY_PARENTS};
pub use gvhmr::read_gvhmr;

/// Poses of one clip before forward kinematics.
#[derive(Debug, Clone)]
pub struct SmplPoses {
    pub fps: f64,
    /// Shape coefficients for the whole clip.
    pub betas: Vec<f64>,
    /// Per frame, `3 · BODY_JOINTS` axis-angle values: root orientation then the 21 body joints.
    pub axis_angles: Vec<f64>,
    /// Per frame, the root translation.
    pub transl: Vec<[f64; 3]>,
    /// Whether the poses are in a Y-up world (GVHMR) rather than Z-up (AMASS).
    pub y_up: bool,
}
