//! Retargeting human motion onto a robot.
//!
//! This crate holds the pieces the retargeter is built from:
//!
//! * [`preset`]: skeleton families as data — which joint of a skeleton is the pelvis, the left
//!   knee, … — with detection by joint names and a hint when nothing fits;
//! * [`assess`]: the physical measures of any robot motion (limits, speed, floor, feet, self-
//!   collision), the same the retargeter reports, for motions from other tools too;
//! * [`box_qp`]: the dense box-constrained QP each IK iteration solves;
//! * [`ik`]: damped differential IK over body position and orientation targets, through MuJoCo
//!   Jacobians, whose joint position limits **and** joint velocity limits are hard bounds of the QP
//!   (GMR's velocity limits never act: issues #83, #138), warm-started from the previous frame.
//!
//! Design decision: limits are enforced as bounds on the step, not as penalties, so no solution can
//! leave them: the step `Δq` of joint `i` lies in
//! `[max(lo − q, q_prev − v_max·dt − q), min(hi − q, q_prev + v_max·dt − q)]`.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

pub mod assess;
pub mod box_qp;
pub mod contact;
pub mod ik;
pub mod map;
pub mod preset;
pub mod retarget;

pub use assess::{FeetDown, FootSlide, JointStats, Plausibility, SelfCollision, assess, foot_slides};
pub use ik::{BodyTarget, IkConfig, IkReport, IkSolver, Separation};
pub use map::RetargetMap;
pub use preset::{KEYPOINTS, SkeletonPreset, detect_preset};
pub use retarget::{QualityReport, RetargetError, Retargeted, retarget};
