//! Observation layouts: named terms, each written from a [`Snapshot`] into a slice of `f32`.
//!
//! The seed's actor sees, for every link and in the root frame, position, orientation (quaternion
//! `w x y z`, `w ≥ 0`), linear and angular velocity, the tracking error (position difference,
//! rotation vector of `q ⊖ q_ref`), then the previous action. Its critic sees the same kinematics
//! noise-free plus the reference link poses and the errors. BeyondMimic's layouts are mjlab's, term
//! for term.

use std::collections::BTreeMap;

use crate::config::{NoiseConfig, ObservationSet};
use crate::geometry::{canonical_wxyz, rotation_difference, two_columns};
use crate::task::{RootRelative, Snapshot, TaskSpec};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObsTerm {
    /// Seed: root-relative link positions.
    BodyPos,
    BodyQuat,
    BodyLinVel,
    BodyAngVel,
    /// Seed: `p_rel − p_ref` per link.
    BodyPosError,
    /// Seed: rotation vector of `q_rel ⊖ q_ref` per link.
    BodyOriError,
    /// The action applied at the step just taken.
    LastAction,
    /// Seed critic: reference link positions and orientations, root-relative.
    RefBodyPos,
    RefBodyQuat,
    /// BeyondMimic: reference joint positions and velocities.
    Command,
    /// BeyondMimic: the reference anchor's position and orientation (6-D) in the robot anchor frame.
    MotionAnchorPos,
    MotionAnchorOri,
    /// BeyondMimic: the pelvis's linear and angular velocity in its own frame.
    BaseLinVel,
    BaseAngVel,
    /// BeyondMimic: joint positions minus the nominal pose, joint velocities.
    JointPos,
    JointVel,
    /// BeyondMimic critic: tracked bodies' positions and orientations (6-D) in the anchor frame.
    AnchorBodyPos,
    AnchorBodyOri,
}

impl ObsTerm {
    /// The name the noise config and the exported policy's metadata use (mjlab's, for BeyondMimic).
    pub fn name(self) -> &'static str {
        match self {
            Self::BodyPos => "body_pos",
            Self::BodyQuat => "body_quat",
            Self::BodyLinVel => "body_lin_vel",
            Self::BodyAngVel => "body_ang_vel",
            Self::BodyPosError => "body_pos_error",
            Self::BodyOriError => "body_ori_error",
            Self::LastAction => "actions",
            Self::RefBodyPos => "ref_body_pos",
            Self::RefBodyQuat => "ref_body_quat",
            Self::Command => "command",
            Self::MotionAnchorPos => "motion_anchor_pos_b",
            Self::MotionAnchorOri => "motion_anchor_ori_b",
            Self::BaseLinVel => "base_lin_vel",
            Self::BaseAngVel => "base_ang_vel",
            Self::JointPos => "joint_pos",
            Self::JointVel => "joint_vel",
            Self::AnchorBodyPos => "body_pos",
            Self::AnchorBodyOri => "body_ori",
        }
    }

    pub fn dim(self, spec: &TaskSpec) -> usize {
        let (n, j, k) = (spec.body_count, spec.joint_count, spec.tracked.len());
        match self {
            Self::BodyPos | Self::BodyLinVel | Self::BodyAngVel | Self::BodyPosError | Self::BodyOriError => 3 * n,
            Self::RefBodyPos => 3 * n,
            Self::BodyQuat | Self::RefBodyQuat => 4 * n,
            Self::LastAction | Self::JointPos | Self::JointVel => j,
            Self::Command => 2 * j,
            Self::MotionAnchorPos | Self::BaseLinVel | Self::BaseAngVel => 3,
            Self::MotionAnchorOri => 6,
            Self::AnchorBodyPos => 3 * k,
            Self::AnchorBodyOri => 6 * k,
        }
    }

    /// Default half-width of the uniform noise on this term of the actor's observation.
    fn default_noise(self) -> f64 {
        match self {
            Self::BodyPos | Self::BodyPosError => 0.01,
            Self::BodyQuat | Self::BodyOriError => 0.01,
            Self::BodyLinVel | Self::BodyAngVel => 0.1,
            Self::MotionAnchorPos => 0.25,
            Self::MotionAnchorOri => 0.05,
            Self::BaseLinVel => 0.5,
            Self::BaseAngVel => 0.2,
            Self::JointPos => 0.01,
            Self::JointVel => 0.5,
            _ => 0.0,
        }
    }
}

/// The terms of one observation vector, in order, with the noise on each.
#[derive(Debug, Clone)]
pub struct ObservationLayout {
    pub terms: Vec<ObsTerm>,
    pub noise: Vec<f64>,
    pub dim: usize,
}

impl ObservationLayout {
    pub fn actor(set: ObservationSet, spec: &TaskSpec, noise: &NoiseConfig) -> Result<Self, String> {
        use ObsTerm::*;
        let terms = match set {
            ObservationSet::Seed => {
                vec![BodyPos, BodyQuat, BodyLinVel, BodyAngVel, BodyPosError, BodyOriError, LastAction]
            }
            ObservationSet::BeyondMimic => {
                vec![Command, MotionAnchorPos, MotionAnchorOri, BaseLinVel, BaseAngVel, JointPos, JointVel, LastAction]
            }
        };
        Self::with_noise(terms, spec, noise.enabled.then_some(&noise.terms))
    }

    pub fn critic(set: ObservationSet, spec: &TaskSpec) -> Self {
        use ObsTerm::*;
        let terms = match set {
            ObservationSet::Seed => {
                vec![BodyPos, BodyQuat, BodyLinVel, BodyAngVel, RefBodyPos, RefBodyQuat, BodyPosError, BodyOriError]
            }
            ObservationSet::BeyondMimic => vec![
                Command,
                MotionAnchorPos,
                MotionAnchorOri,
                AnchorBodyPos,
                AnchorBodyOri,
                BaseLinVel,
                BaseAngVel,
                JointPos,
                JointVel,
                LastAction,
            ],
        };
        let dim = terms.iter().map(|t| t.dim(spec)).sum();
        Self { noise: vec![0.0; terms.len()], terms, dim }
    }

    fn with_noise(
        terms: Vec<ObsTerm>,
        spec: &TaskSpec,
        overrides: Option<&BTreeMap<String, f64>>,
    ) -> Result<Self, String> {
        if let Some(unknown) = overrides.and_then(|o| o.keys().find(|k| !terms.iter().any(|t| t.name() == *k))) {
            let names: Vec<&str> = terms.iter().map(|t| t.name()).collect();
            return Err(format!("noise names unknown term `{unknown}`; this observation set has {}", names.join(", ")));
        }
        let noise = terms
            .iter()
            .map(|t| match overrides {
                None => 0.0,
                Some(o) => o.get(t.name()).copied().unwrap_or_else(|| t.default_noise()),
            })
            .collect();
        let dim = terms.iter().map(|t| t.dim(spec)).sum();
        Ok(Self { terms, noise, dim })
    }

    /// One name per dimension (`body_pos[3]`, …), for exported policies and debugging.
    pub fn names(&self, spec: &TaskSpec) -> Vec<String> {
        self.terms.iter().flat_map(|t| (0..t.dim(spec)).map(move |i| format!("{}[{i}]", t.name()))).collect()
    }

    /// Where `term` starts in the observation vector, if the layout has it.
    pub fn start_of(&self, term: ObsTerm, spec: &TaskSpec) -> Option<usize> {
        let k = self.terms.iter().position(|&t| t == term)?;
        Some(self.terms[..k].iter().map(|t| t.dim(spec)).sum())
    }

    /// Writes the observation, noise-free.
    pub fn write(&self, ctx: &ObsContext<'_>, out: &mut [f32]) {
        let mut at = 0;
        for term in &self.terms {
            let dim = term.dim(ctx.spec);
            write_term(*term, ctx, &mut out[at..at + dim]);
            at += dim;
        }
    }

    /// Adds each term's noise to a written observation; `noise(half_width)` draws one uniform sample.
    pub fn add_noise(&self, spec: &TaskSpec, out: &mut [f32], mut noise: impl FnMut(f64) -> f64) {
        let mut at = 0;
        for (term, &amplitude) in self.terms.iter().zip(&self.noise) {
            let dim = term.dim(spec);
            if amplitude > 0.0 {
                for x in &mut out[at..at + dim] {
                    *x += noise(amplitude) as f32;
                }
            }
            at += dim;
        }
    }

    pub fn has_noise(&self) -> bool {
        self.noise.iter().any(|&n| n > 0.0)
    }
}

/// What a term reads.
pub struct ObsContext<'a> {
    pub spec: &'a TaskSpec,
    pub snapshot: &'a Snapshot<'a>,
    pub robot: &'a RootRelative,
    pub reference: &'a RootRelative,
}

fn put(out: &mut [f32], at: &mut usize, values: &[f64]) {
    for v in values {
        out[*at] = *v as f32;
        *at += 1;
    }
}

fn write_term(term: ObsTerm, ctx: &ObsContext<'_>, out: &mut [f32]) {
    let (spec, s) = (ctx.spec, ctx.snapshot);
    let (rb, fb) = (&ctx.robot.bodies, &ctx.reference.bodies);
    let mut at = 0;
    let at = &mut at;
    match term {
        ObsTerm::BodyPos => rb.pos.iter().for_each(|p| put(out, at, p.as_slice())),
        ObsTerm::BodyQuat => rb.quat.iter().for_each(|q| put(out, at, &canonical_wxyz(q))),
        ObsTerm::BodyLinVel => rb.lin_vel.iter().for_each(|v| put(out, at, v.as_slice())),
        ObsTerm::BodyAngVel => rb.ang_vel.iter().for_each(|v| put(out, at, v.as_slice())),
        ObsTerm::RefBodyPos => fb.pos.iter().for_each(|p| put(out, at, p.as_slice())),
        ObsTerm::RefBodyQuat => fb.quat.iter().for_each(|q| put(out, at, &canonical_wxyz(q))),
        ObsTerm::BodyPosError => rb.pos.iter().zip(&fb.pos).for_each(|(p, r)| put(out, at, (p - r).as_slice())),
        ObsTerm::BodyOriError => {
            rb.quat.iter().zip(&fb.quat).for_each(|(q, r)| put(out, at, rotation_difference(q, r).as_slice()))
        }
        ObsTerm::LastAction => put(out, at, s.action),
        ObsTerm::Command => {
            put(out, at, s.reference_joint_pos);
            put(out, at, s.reference_joint_vel);
        }
        ObsTerm::MotionAnchorPos => {
            let a = spec.anchor;
            let p = s.robot.quat[a].inverse() * (s.reference.pos[a] - s.robot.pos[a]);
            put(out, at, p.as_slice());
        }
        ObsTerm::MotionAnchorOri => {
            let a = spec.anchor;
            put(out, at, &two_columns(&(s.robot.quat[a].inverse() * s.reference.quat[a])));
        }
        ObsTerm::BaseLinVel => {
            put(out, at, (s.robot.quat[spec.root].inverse() * s.robot.lin_vel[spec.root]).as_slice())
        }
        ObsTerm::BaseAngVel => {
            put(out, at, (s.robot.quat[spec.root].inverse() * s.robot.ang_vel[spec.root]).as_slice())
        }
        ObsTerm::JointPos => {
            for (q, nominal) in s.joint_pos.iter().zip(s.nominal_joint_pos) {
                put(out, at, &[q - nominal]);
            }
        }
        ObsTerm::JointVel => put(out, at, s.joint_vel),
        ObsTerm::AnchorBodyPos => {
            let a = spec.anchor;
            let inverse = s.robot.quat[a].inverse();
            spec.tracked.iter().for_each(|&b| put(out, at, (inverse * (s.robot.pos[b] - s.robot.pos[a])).as_slice()));
        }
        ObsTerm::AnchorBodyOri => {
            let inverse = s.robot.quat[spec.anchor].inverse();
            spec.tracked.iter().for_each(|&b| put(out, at, &two_columns(&(inverse * s.robot.quat[b]))));
        }
    }
}
