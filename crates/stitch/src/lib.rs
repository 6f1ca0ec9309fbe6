//! Stitching robot motions into one continuous sequence (the seed paper's motion chaining).
//!
//! Clips from independent videos live in their own frames. [`stitch`] puts each next clip where the
//! previous one ended — same root position in x and y and same heading (yaw only; roll, pitch and
//! height stay the clip's own, so it stays on the ground) — and inserts a transition whose joint
//! angles make a minimum-jerk move between the clips, with each end's velocity carried across its
//! seam and faded out within the time the acceleration allowance needs ([`SeamCurve`]), and whose
//! root follows quintics, its orientation slerped. Where the interpolated joints would take the
//! robot's bodies into each other (a hand through the pelvis), the transition is bent clear, and
//! where a joint would run past its soft limit it is pulled back in, with the seams left as they
//! were. The transition's length is chosen from the robot's joint velocity and
//! acceleration limits unless given. The result is a [`MotionSequence`] that keeps every clip's name
//! and frame range, so training can sample start times per clip and evaluation can score per
//! segment. [`mirror`] swaps left and right (a data augmentation), with the robot's mirror table from
//! its config.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod clearance;
mod limits;
mod mirror;
mod quintic;
mod sequence;
mod stitch;

pub use mirror::{MirrorError, mirror};
pub use quintic::{Quintic, SeamCurve};
pub use sequence::{MotionSequence, Segment, SegmentKind};
pub use stitch::{Clip, SeamReport, StitchError, StitchOptions, TransitionLength, stitch, trim};
