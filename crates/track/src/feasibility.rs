//! Whether the robot could perform a reference at all: per frame, the reference's inverse
//! dynamics with the floor's support ([`InverseDynamics::demand`]) against the joints' effort
//! limits, and the part of the floating base's need that no floor forces inside their friction
//! cones can supply. A policy cannot track what the motors or the floor cannot give, however long
//! it trains; this says where, before the hours are spent.

use rayon::prelude::*;
use serde::Serialize;
use understudy_robot::Robot;

use crate::action_base::{Demand, InverseDynamics};
use crate::reference::TrackingReference;

/// A frame the floor cannot carry leaves more than this share of the robot's weight unsupplied.
pub const UNSUPPORTED_FORCE_SHARE: f64 = 0.1;
/// ... or more than the weight's moment at this lever (metres): the centre of pressure would have
/// to lie this far outside the support.
pub const UNSUPPORTED_LEVER_M: f64 = 0.05;

/// A joint asked for more torque than its motor gives.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OverEffort {
    pub joint: String,
    pub effort_limit_nm: f64,
    pub frames: usize,
    pub first_frame: usize,
    /// The largest demand over the limit (2.0: twice the motor's effort).
    pub worst_ratio: f64,
    pub worst_frame: usize,
}

/// What a reference asks of the robot, over all its frames (at the control rate).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Feasibility {
    pub frames: usize,
    /// Joints whose demand exceeds their effort limit somewhere, most frames first.
    pub over_effort: Vec<OverEffort>,
    /// The largest demand of any joint as a share of its limit, and where.
    pub peak_effort_ratio: f64,
    pub peak_effort_joint: String,
    pub peak_effort_frame: usize,
    /// Frames the floor cannot carry ([`UNSUPPORTED_FORCE_SHARE`], [`UNSUPPORTED_LEVER_M`]).
    pub unsupported_frames: usize,
    pub first_unsupported_frame: Option<usize>,
    /// The largest force and torque left unsupplied (N, N·m) and the frames they occur at.
    pub worst_unsupported_force_n: f64,
    pub worst_unsupported_force_frame: usize,
    pub worst_unsupported_torque_nm: f64,
    pub worst_unsupported_torque_frame: usize,
}

impl Feasibility {
    /// Whether every frame is within the motors' limits and carried by the floor.
    pub fn is_feasible(&self) -> bool {
        self.over_effort.is_empty() && self.unsupported_frames == 0
    }
}

/// Every frame's demand (computed in parallel; the same result whatever the thread count),
/// summarized.
pub fn feasibility(robot: &Robot, reference: &TrackingReference) -> Feasibility {
    let demands: Vec<Demand> = (0..reference.frames())
        .into_par_iter()
        .map_init(|| InverseDynamics::new(robot), |dynamics, f| dynamics.demand(reference, f))
        .collect();
    summarize(robot, &demands)
}

fn summarize(robot: &Robot, demands: &[Demand]) -> Feasibility {
    let model = robot.model();
    let weight = model.body_subtreemass()[0] * -model.opt().gravity[2];
    let joints = robot.joints();
    let mut over: Vec<Option<OverEffort>> = vec![None; joints.len()];
    let (mut peak, mut peak_joint, mut peak_frame) = (0.0, 0, 0);
    let mut report = Feasibility {
        frames: demands.len(),
        over_effort: Vec::new(),
        peak_effort_ratio: 0.0,
        peak_effort_joint: String::new(),
        peak_effort_frame: 0,
        unsupported_frames: 0,
        first_unsupported_frame: None,
        worst_unsupported_force_n: 0.0,
        worst_unsupported_force_frame: 0,
        worst_unsupported_torque_nm: 0.0,
        worst_unsupported_torque_frame: 0,
    };
    for (f, demand) in demands.iter().enumerate() {
        for ((k, joint), tau) in joints.iter().enumerate().zip(&demand.joint_torques) {
            let ratio = tau.abs() / joint.effort_limit_nm;
            if ratio > peak {
                (peak, peak_joint, peak_frame) = (ratio, k, f);
            }
            if ratio <= 1.0 {
                continue;
            }
            let entry = over[k].get_or_insert_with(|| OverEffort {
                joint: joint.name.clone(),
                effort_limit_nm: joint.effort_limit_nm,
                frames: 0,
                first_frame: f,
                worst_ratio: 0.0,
                worst_frame: f,
            });
            entry.frames += 1;
            if ratio > entry.worst_ratio {
                (entry.worst_ratio, entry.worst_frame) = (ratio, f);
            }
        }
        let (force, torque) = (demand.unsupported_force.norm(), demand.unsupported_torque.norm());
        if force > report.worst_unsupported_force_n {
            (report.worst_unsupported_force_n, report.worst_unsupported_force_frame) = (force, f);
        }
        if torque > report.worst_unsupported_torque_nm {
            (report.worst_unsupported_torque_nm, report.worst_unsupported_torque_frame) = (torque, f);
        }
        if force > UNSUPPORTED_FORCE_SHARE * weight || torque > UNSUPPORTED_LEVER_M * weight {
            report.unsupported_frames += 1;
            report.first_unsupported_frame.get_or_insert(f);
        }
    }
    report.over_effort = over.into_iter().flatten().collect();
    report.over_effort.sort_by_key(|o| std::cmp::Reverse(o.frames));
    report.peak_effort_ratio = peak;
    report.peak_effort_joint = joints.get(peak_joint).map(|j| j.name.clone()).unwrap_or_default();
    report.peak_effort_frame = peak_frame;
    report
}

#[cfg(test)]
mod tests {
    use understudy_motion::{Fps, RobotMotion, Vec3};

    use super::*;

    fn robot() -> Robot {
        Robot::from_name("g1").unwrap()
    }

    fn moved(reference: &TrackingReference, shift: impl Fn(usize) -> Vec3) -> TrackingReference {
        let motion = reference.motion();
        let root: Vec<Vec3> = motion.root_pos().iter().enumerate().map(|(t, p)| p + shift(t)).collect();
        let motion = RobotMotion::new(
            motion.fps(),
            motion.joint_names().clone(),
            root,
            motion.root_quat().to_vec(),
            (0..motion.frames()).flat_map(|t| motion.joint_pos_at(t).to_vec()).collect(),
        )
        .unwrap();
        TrackingReference::new(&robot(), &motion, &[], motion.fps()).unwrap()
    }

    #[test]
    fn standing_still_is_within_every_limit() {
        let robot = robot();
        let reference = TrackingReference::standing(&robot, 1.0, Fps::new(50.0).unwrap()).unwrap();
        let report = feasibility(&robot, &reference);
        assert_eq!(report.frames, reference.frames());
        assert!(report.is_feasible(), "{report:#?}");
        // Standing asks a little of the legs and nothing near a limit of them.
        assert!(report.peak_effort_ratio > 0.01 && report.peak_effort_ratio < 0.5, "{report:#?}");
        assert!(report.worst_unsupported_force_n < 1.0, "{report:#?}");
    }

    #[test]
    fn floating_in_the_air_is_carried_by_nothing() {
        let robot = robot();
        let standing = TrackingReference::standing(&robot, 1.0, Fps::new(50.0).unwrap()).unwrap();
        let lifted = moved(&standing, |_| Vec3::new(0.0, 0.0, 0.5));
        let report = feasibility(&robot, &lifted);
        let weight = robot.model().body_subtreemass()[0] * -robot.model().opt().gravity[2];
        // With no floor in reach the whole weight is left over, in every frame.
        assert_eq!(report.unsupported_frames, report.frames);
        assert_eq!(report.first_unsupported_frame, Some(0));
        assert!((report.worst_unsupported_force_n - weight).abs() < 0.01 * weight, "{report:#?}");
        assert!(!report.is_feasible());
    }

    #[test]
    fn a_lunge_no_friction_could_give_is_unsupported() {
        // Standing, then the whole body shoved sideways at 2 g for a few frames: more than the
        // floor's friction (0.6) can give without a foot leaving the floor.
        let robot = robot();
        let fps = Fps::new(50.0).unwrap();
        let standing = TrackingReference::standing(&robot, 1.0, fps).unwrap();
        let dt = 1.0 / fps.get();
        let acceleration = 2.0 * 9.81;
        let shove = |t: usize| {
            let s = (t.clamp(20, 26) - 20) as f64 * dt;
            Vec3::new(0.0, 0.5 * acceleration * s * s, 0.0)
        };
        let report = feasibility(&robot, &moved(&standing, shove));
        let first = report.first_unsupported_frame.expect("the shove is unsupported");
        assert!((19..=21).contains(&first), "first unsupported frame {first}");
        assert!(report.worst_unsupported_force_n > 0.5 * 33.0 * 9.81, "{report:#?}");
    }

    #[test]
    fn a_joint_over_its_effort_is_named_with_its_worst_frame() {
        let robot = robot();
        let joints = robot.joints();
        let zero = Demand {
            joint_torques: vec![0.0; joints.len()],
            unsupported_force: Vec3::zeros(),
            unsupported_torque: Vec3::zeros(),
            contacts: 8,
        };
        let mut demands = vec![zero; 5];
        let limit = joints[3].effort_limit_nm;
        demands[1].joint_torques[3] = 1.5 * limit;
        demands[3].joint_torques[3] = -2.5 * limit;
        demands[4].joint_torques[0] = 0.9 * joints[0].effort_limit_nm;
        let report = summarize(&robot, &demands);
        assert_eq!(report.over_effort.len(), 1);
        let over = &report.over_effort[0];
        assert_eq!(
            (over.joint.as_str(), over.frames, over.first_frame, over.worst_frame),
            (joints[3].name.as_str(), 2, 1, 3)
        );
        assert!((over.worst_ratio - 2.5).abs() < 1e-12);
        assert_eq!((report.peak_effort_joint.as_str(), report.peak_effort_frame), (joints[3].name.as_str(), 3));
        assert_eq!(report.unsupported_frames, 0);
    }
}
