//! The motion-tracking environment of understudy: many robots in MuJoCo, each following a reference
//! motion, producing the observations and rewards a tracking policy learns from.
//!
//! * [`TrackingReference`] — a robot motion (or stitched sequence) at the control rate, with every
//!   body's pose and velocity derived once.
//! * [`TrackingEnv`] — N instances stepped in parallel (rayon): PD position targets
//!   `nominal + scale · action` (plus the reference's pose and feed-forward under an
//!   [`ActionBase`] other than the default), `decimation` physics steps per control step, the seed paper's or
//!   BeyondMimic's observations and rewards ([`EnvConfig`]), reference state initialization,
//!   failure-adaptive start sampling, termination vs truncation ([`Done`]), domain randomization,
//!   payloads, and reset-and-count of diverged instances.
//! * [`feasibility`] — whether the robot's motors and the floor could perform a reference at all
//!   (its inverse dynamics against the effort limits and the friction cones).
//! * [`bench`] — the environment's throughput against raw `mj_step` on the same scene and threads.
//!
//! Every observation, reward and termination term reads a plain [`Snapshot`], so each is tested on
//! hand-made states without physics.

#![cfg_attr(not(test), deny(clippy::unwrap_used))]

mod action_base;
pub mod bench;
mod config;
mod env;
mod error;
mod feasibility;
pub mod geometry;
mod observation;
mod randomize;
mod reference;
pub mod reward;
mod sampler;
mod task;

pub use action_base::{Demand, InverseDynamics, action_base_offsets};
pub use config::{
    ActionBase, BeyondMimicReward, EnvConfig, InitNoise, NoiseConfig, ObservationSet, Payload, Push, Randomization,
    RewardSet, RootFrame, Sampling, SeedReward, Termination,
};
pub use env::{Done, EnvSnapshot, EpisodeRecord, Failure, METRICS, PhaseTimes, TrackingEnv, Truncation};
pub use error::TrackError;
pub use feasibility::{Feasibility, OverEffort, UNSUPPORTED_FORCE_SHARE, UNSUPPORTED_LEVER_M, feasibility};
pub use observation::{ObsContext, ObsTerm, ObservationLayout};
pub use randomize::damping_ratio_for_restitution;
pub use reference::{Bodies, BodyBuffer, ReferenceClip, TrackingReference};
pub use sampler::StartSampler;
pub use task::{RootRelative, Snapshot, TaskSpec, reanchor};
