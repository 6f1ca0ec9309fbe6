//! Core motion types of understudy.
//!
//! One in-memory model of motion that every stage shares:
//!
//! * [`HumanMotion`]: a [`Skeleton`] plus, per frame, the **global** position and orientation of every
//!   joint — Z-up world, metres, radians. Whatever the source (BVH, SMPL-X, video keypoints), it is
//!   converted into this at the file boundary.
//! * [`RobotMotion`]: root position, root orientation and joint positions per frame, in the robot's
//!   joint order. Everything else (joint velocities, body poses and velocities) is *derived*, by the
//!   robot crate through forward kinematics, into a [`BodyKinematics`].
//!
//! Design decision: quaternions inside are nalgebra `UnitQuaternion<f64>`, whose storage order is
//! `(i, j, k, w)` but whose constructor `Quaternion::new(w, i, j, k)` and accessor `.w` make the
//! convention explicit. Every file format converts to and from this at its own boundary; no other
//! code reorders quaternion components. This crate knows nothing of files or simulators.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod differentiate;
mod error;
mod fps;
mod human;
mod kinematics;
mod resample;
mod robot;
mod runs;
mod skeleton;
pub mod smooth;
mod window;

pub use differentiate::{angular_velocities, central_differences};
pub use error::MotionError;
pub use fps::Fps;
pub use human::HumanMotion;
pub use kinematics::BodyKinematics;
pub use resample::ResamplePlan;
pub use robot::RobotMotion;
pub use runs::true_runs;
pub use skeleton::{Skeleton, SkeletonJoint};
pub use window::frames_between;

/// Positions are metres in the Z-up world frame.
pub type Vec3 = nalgebra::Vector3<f64>;
/// Orientations are unit quaternions, body-to-world.
pub type Quat = nalgebra::UnitQuaternion<f64>;
