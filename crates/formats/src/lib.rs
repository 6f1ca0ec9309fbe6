//! Motion file formats of understudy: the formats its users already have, read into and written
//! from the core motion types of `understudy-motion`.
//!
//! | format | read | write | module |
//! |---|---|---|---|
//! | BVH mocap (any rotation order, cm/m, Y/Z-up) | ✓ | ✓ | [`bvh`] |
//! | mjlab / BeyondMimic motion npz (wxyz, all bodies, names stored) | ✓ | ✓ | [`mjlab_npz`] |
//! | Unitree / LAFAN1-retargeted CSV (xyzw, no header) | ✓ | ✓ | [`robot_csv`] |
//! | GMR pickle (xyzw) | ✓ | ✓ | [`gmr_pickle`] |
//! | AMASS SMPL-X / SMPL+H npz, GVHMR `save_npz` | ✓ | – | [`smpl`] |
//! | understudy native (`.umotion`, lossless f64 npz) | ✓ | ✓ | [`native`] |
//!
//! Design decisions: each format converts units, axes and quaternion order **at its own
//! boundary** (the [`quat`] helpers are the only place components are reordered), so the rest of
//! understudy sees Z-up metres and one quaternion type. Every writer goes through
//! [`atomic::write_atomically`], so an interrupted write never leaves a half-written file. Errors
//! name the file, the line, frame or key, what was expected, and a hint.
//!
//! What this crate does not do: forward kinematics of robots (the robot crate derives the body
//! poses the npz writer stores) and anything with the network.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod any;
pub mod atomic;
pub mod bvh;
mod error;
pub mod gmr_pickle;
pub mod mjlab_npz;
pub mod native;
pub mod npz;
pub mod pickle;
pub mod quat;
pub mod robot_csv;
pub mod smpl;

pub use error::{FormatError, Location, Result};
