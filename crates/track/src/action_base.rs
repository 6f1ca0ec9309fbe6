//! What an action of zero means: per reference frame, each joint's PD-target offset from the
//! default pose under an [`ActionBase`]. The environment adds it to `default + scale · a`, and the
//! export bakes the same table into the graph, so the two cannot disagree.

use mujoco_rs::prelude::MjtObjBase;
use understudy_robot::Robot;

use crate::config::ActionBase;
use crate::reference::TrackingReference;

/// Offsets from the default pose (radians), `frames × joints`, row `f` for the step heading to
/// reference frame `f`; `None` for [`ActionBase::Default`].
pub fn action_base_offsets(robot: &Robot, reference: &TrackingReference, base: ActionBase) -> Option<Vec<f64>> {
    if base == ActionBase::Default {
        return None;
    }
    let joints = robot.joints();
    let model = robot.model();
    let mut feedforward = (base == ActionBase::Feedforward).then(|| (joints_carrying_a_foot(robot), model.make_data()));
    let mut table = Vec::with_capacity(reference.frames() * joints.len());
    for f in 0..reference.frames() {
        let row = table.len();
        table.extend(reference.joint_pos(f).iter().zip(joints).map(|(q, j)| q - j.default_rad));
        let Some((carries_a_foot, data)) = feedforward.as_mut() else { continue };
        // The reference pose at rest: qfrc_bias is then gravity's generalized force alone.
        robot.write_qpos(data.qpos_mut(), &reference.root_pos(f), &reference.root_quat(f), reference.joint_pos(f));
        data.qvel_mut().iter_mut().for_each(|v| *v = 0.0);
        data.forward();
        let qd = reference.joint_vel(f);
        for (k, (offset, j)) in table[row..].iter_mut().zip(joints).enumerate() {
            let gravity = if carries_a_foot[k] { 0.0 } else { data.qfrc_bias()[j.dof_index] };
            *offset += (j.damping * qd[k] + gravity) / j.stiffness;
        }
    }
    Some(table)
}

/// Per joint, whether a foot hangs below it (a leg joint), from the robot's foot collision geoms:
/// what such a joint must hold depends on how the weight is shared between the feet.
fn joints_carrying_a_foot(robot: &Robot) -> Vec<bool> {
    let model = robot.model();
    let parents = model.body_parentid();
    let mut leg = vec![false; parents.len()];
    for geom in &robot.config().floor.foot_geoms {
        let Some(g) = model.name_to_id(MjtObjBase::mjOBJ_GEOM, geom) else { continue };
        let mut body = model.geom_bodyid()[g] as usize;
        while body != 0 && !leg[body] {
            leg[body] = true;
            body = parents[body] as usize;
        }
    }
    robot
        .joints()
        .iter()
        .map(|j| {
            let body = model.name_to_id(MjtObjBase::mjOBJ_JOINT, &j.name).map(|id| model.jnt_bodyid()[id]);
            body.is_some_and(|b| leg[b as usize])
        })
        .collect()
}
