//! The G1 as understudy composes it: model facts, actuation, physics sanity, and kinematics checked
//! against an independent implementation.

use std::process::Command;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use understudy_motion::{Fps, Quat, RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

fn g1() -> Robot {
    Robot::from_name("g1").unwrap_or_else(|e| panic!("{e}\nhint: {}", e.hint()))
}

/// A random configuration: root anywhere nearby, any orientation, joints uniform within range.
fn random_configuration(robot: &Robot, rng: &mut ChaCha8Rng) -> (Vec3, Quat, Vec<f64>) {
    let root = Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), rng.gen_range(0.3..1.2));
    let quat = Quat::new_normalize(nalgebra::Quaternion::new(
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
        rng.gen_range(-1.0..1.0),
    ));
    let joints = robot.joints().iter().map(|j| rng.gen_range(j.range_rad[0]..j.range_rad[1])).collect();
    (root, quat, joints)
}

#[test]
fn model_sizes_match_the_g1() {
    let robot = g1();
    assert_eq!((robot.nq(), robot.nv(), robot.nu()), (36, 35, 29));
    assert_eq!(robot.body_names().len(), 30);
    assert_eq!(robot.body_names()[0], "pelvis");
    assert!((robot.total_mass_kg() - 33.34).abs() < 0.1, "mass {}", robot.total_mass_kg());
}

#[test]
fn sim_options_armature_and_gains_reach_mujoco() {
    let robot = g1();
    let model = robot.model();
    let opt = model.opt();
    assert_eq!(opt.timestep, 0.005);
    assert_eq!(opt.iterations, 10);
    assert_eq!(opt.ls_iterations, 20);
    let knee = robot.joints().iter().find(|j| j.name == "left_knee_joint").unwrap();
    assert_eq!(model.dof_armature()[knee.dof_index], 0.025102);
    let actuator = robot.joints().iter().position(|j| j.name == "left_knee_joint").unwrap();
    let kp = model.actuator_gainprm()[actuator][0];
    let kv = -model.actuator_biasprm()[actuator][2];
    assert!((kp - 99.10).abs() < 0.01, "kp {kp}");
    assert!((kv - 6.309).abs() < 0.001, "kv {kv}");
    assert_eq!(model.actuator_forcerange()[actuator], [-139.0, 139.0]);
}

#[test]
fn default_pose_stands_on_the_floor_and_holds() {
    let robot = g1();
    let model = robot.model();
    let mut data = model.make_data();
    data.reset_keyframe(0).unwrap();
    data.forward();
    // The lowest point of the foot capsules (radius 0.01) is near the floor in the default pose.
    let lowest = (0..model.ffi().ngeom as usize)
        .filter(|&g| model.geom_bodyid()[g] != 0 && model.geom_contype()[g] != 0)
        .map(|g| data.geom_xpos()[g][2] - model.geom_size()[g][0])
        .fold(f64::INFINITY, f64::min);
    assert!(lowest.abs() < 0.03, "lowest collision point at {lowest} m");
    // Half a second of PD control toward the default pose: the feet carry the robot (it settles by
    // a few centimetres) and it has not begun to topple; with no balance policy it would later.
    for _ in 0..100 {
        data.step();
    }
    let pelvis_height = data.xpos()[1][2];
    assert!(pelvis_height > 0.70 && pelvis_height < 0.77, "pelvis at {pelvis_height} m");
}

#[test]
fn actuators_apply_the_pd_law_with_the_effort_limit() {
    let robot = g1();
    let model = robot.model();
    let mut data = model.make_data();
    data.reset_keyframe(0).unwrap();
    let knee = robot.joints().iter().position(|j| j.name == "left_knee_joint").unwrap();
    let elbow = robot.joints().iter().position(|j| j.name == "left_elbow_joint").unwrap();
    let (knee_j, elbow_j) = (&robot.joints()[knee], &robot.joints()[elbow]);
    data.ctrl_mut()[knee] = knee_j.default_rad + 0.1;
    data.qvel_mut()[knee_j.dof_index] = 0.5;
    // An error so large the torque saturates at the motor's effort limit.
    data.ctrl_mut()[elbow] = elbow_j.default_rad + 3.0;
    data.forward();
    let knee_torque = data.actuator_force()[knee];
    let expected = knee_j.stiffness * 0.1 - knee_j.damping * 0.5;
    assert!((knee_torque - expected).abs() < 1e-9, "{knee_torque} vs {expected}");
    assert_eq!(data.actuator_force()[elbow], elbow_j.effort_limit_nm);
}

#[test]
fn fk_matches_python_mujoco_on_the_menagerie_g1() {
    let robot = g1();
    let mut kin = Kinematics::new(&robot);
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let dir = understudy_testdata::scratch_dir("fk_menagerie");
    let mut rows = String::new();
    let mut ours = Vec::new();
    for _ in 0..100 {
        let (root, quat, joints) = random_configuration(&robot, &mut rng);
        kin.set_configuration(&root, &quat, &joints);
        kin.forward();
        let qpos: Vec<String> = kin.qpos().iter().map(|x| format!("{x:?}")).collect();
        rows.push_str(&qpos.join(" "));
        rows.push('\n');
        ours.extend((0..robot.body_names().len()).map(|b| kin.body_pos(b)));
    }
    let qpos_path = dir.join("qpos.txt");
    std::fs::write(&qpos_path, rows).unwrap();
    let scene = understudy_testdata::shared_data().join("robots/unitree_g1/scene.xml");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/fk_menagerie.py");
    let output = Command::new(understudy_testdata::check_python())
        .args([script, scene.to_str().unwrap(), qpos_path.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = String::from_utf8(output.stdout).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), ours.len());
    let mut worst = 0.0_f64;
    for (i, line) in lines.iter().enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(fields[0], robot.body_names()[i % 30], "body order differs at row {i}");
        let theirs = Vec3::new(fields[1].parse().unwrap(), fields[2].parse().unwrap(), fields[3].parse().unwrap());
        worst = worst.max((theirs - ours[i]).norm());
    }
    assert!(worst < 1e-9, "largest body position difference {worst} m");
}

#[test]
fn jacobian_matches_finite_differences_of_fk() {
    let robot = g1();
    let mut kin = Kinematics::new(&robot);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let (root, quat, joints) = random_configuration(&robot, &mut rng);
    let hand = robot.end_effector("left_hand").unwrap();
    kin.set_configuration(&root, &quat, &joints);
    kin.forward();
    let (jacp, _) = kin.body_jacobian(hand);
    let nv = robot.nv();
    let base = kin.body_pos(hand);
    let step = 1e-7;
    for (j, joint) in robot.joints().iter().enumerate().filter(|(_, j)| j.name.starts_with("left_")) {
        let mut moved = joints.clone();
        moved[j] += step;
        kin.set_configuration(&root, &quat, &moved);
        kin.forward();
        let numeric = (kin.body_pos(hand) - base) / step;
        let analytic = Vec3::new(jacp[joint.dof_index], jacp[nv + joint.dof_index], jacp[2 * nv + joint.dof_index]);
        assert!((numeric - analytic).norm() < 1e-5, "{}: {numeric} vs {analytic}", joint.name);
    }
}

#[test]
fn centre_of_mass_is_the_mass_weighted_mean() {
    let robot = g1();
    let model = robot.model();
    let mut data = model.make_data();
    data.reset_keyframe(0).unwrap();
    data.kinematics();
    data.com_pos();
    let mut weighted = Vec3::zeros();
    for b in 1..model.ffi().nbody as usize {
        weighted += Vec3::from(data.xipos()[b]) * model.body_mass()[b];
    }
    weighted /= robot.total_mass_kg();
    let mut kin = Kinematics::new(&robot);
    kin.set_configuration(&robot.default_root_pos(), &robot.default_root_quat(), &robot.default_joint_pos());
    kin.forward();
    assert!((kin.center_of_mass() - weighted).norm() < 1e-12);
    // Standing: the CoM is above the feet, about at pelvis height.
    assert!(kin.center_of_mass().z > 0.55 && kin.center_of_mass().z < 0.8);
}

#[test]
fn derived_body_velocities_agree_with_finite_differences() {
    let robot = g1();
    let fps = Fps::new(50.0).unwrap();
    let frames = 60;
    let default = robot.default_joint_pos();
    let mut root_pos = Vec::new();
    let mut root_quat = Vec::new();
    let mut joint_pos = Vec::new();
    for t in 0..frames {
        let time = t as f64 / 50.0;
        root_pos.push(Vec3::new(0.3 * time, 0.05 * (2.0 * time).sin(), 0.76));
        root_quat.push(Quat::from_euler_angles(0.05 * time.sin(), 0.0, 0.4 * time));
        joint_pos.extend(default.iter().enumerate().map(|(j, d)| d + 0.2 * (time * (1.0 + j as f64 * 0.1)).sin()));
    }
    let motion = RobotMotion::new(fps, robot.joint_names().clone(), root_pos, root_quat, joint_pos).unwrap();
    let derived = Kinematics::new(&robot).derive(&motion).unwrap();
    assert_eq!(derived.frames(), frames);
    let bodies = derived.body_count();
    let dt = 1.0 / 50.0;
    let mut worst_lin = 0.0_f64;
    let mut worst_ang = 0.0_f64;
    for t in 1..frames - 1 {
        for b in 0..bodies {
            let fd = (derived.body_pos[(t + 1) * bodies + b] - derived.body_pos[(t - 1) * bodies + b]) / (2.0 * dt);
            worst_lin = worst_lin.max((fd - derived.body_lin_vel[t * bodies + b]).norm());
            let q_next = derived.body_quat[(t + 1) * bodies + b];
            let q_prev = derived.body_quat[(t - 1) * bodies + b];
            let omega = (q_next * q_prev.inverse()).scaled_axis() / (2.0 * dt);
            worst_ang = worst_ang.max((omega - derived.body_ang_vel[t * bodies + b]).norm());
        }
    }
    // Central differences of a smooth motion at 50 fps agree to O(dt²) with the exact velocity.
    assert!(worst_lin < 0.02, "linear velocity off by {worst_lin} m/s");
    assert!(worst_ang < 0.05, "angular velocity off by {worst_ang} rad/s");
}

#[test]
fn a_motion_for_another_robot_is_refused() {
    let robot = g1();
    let names: std::sync::Arc<[String]> = (0..23).map(|i| format!("j{i}")).collect();
    let motion =
        RobotMotion::new(Fps::new(30.0).unwrap(), names, vec![Vec3::zeros()], vec![Quat::identity()], vec![0.0; 23])
            .unwrap();
    let err = Kinematics::new(&robot).derive(&motion).unwrap_err();
    assert!(err.to_string().contains("23"), "{err}");
}

#[test]
fn the_default_pose_has_no_self_collision_and_a_crossed_arm_does() {
    let robot = g1();
    let mut kin = Kinematics::new(&robot);
    kin.set_configuration(&robot.default_root_pos(), &robot.default_root_quat(), &robot.default_joint_pos());
    kin.forward();
    let pairs = kin.self_collisions();
    assert!(
        pairs.is_empty(),
        "{:?}",
        pairs.iter().map(|(a, b, d)| (&robot.body_names()[*a], &robot.body_names()[*b], d)).collect::<Vec<_>>()
    );
    // Left arm swung across the body: shoulder roll far negative (inward), elbow bent.
    let mut joints = robot.default_joint_pos();
    let index = |name: &str| robot.joints().iter().position(|j| j.name == name).unwrap();
    joints[index("left_shoulder_roll_joint")] = -1.5;
    joints[index("left_shoulder_pitch_joint")] = -0.3;
    joints[index("left_elbow_joint")] = 0.2;
    kin.set_configuration(&robot.default_root_pos(), &robot.default_root_quat(), &joints);
    kin.forward();
    let pairs = kin.self_collisions();
    assert!(!pairs.is_empty(), "a crossed arm must touch the torso");
}

#[test]
fn the_physics_model_keeps_the_dynamics_and_drops_the_meshes() {
    let robot = g1();
    let full = robot.model();
    let physics = robot.compile_physics_model().unwrap();
    let (f, p) = (full.ffi(), physics.ffi());
    assert_eq!((p.nq, p.nv, p.nu, p.nbody, p.njnt), (f.nq, f.nv, f.nu, f.nbody, f.njnt));
    assert_eq!(p.nmesh, 0);
    assert_eq!(physics.body_mass(), full.body_mass());
    assert_eq!(physics.body_inertia(), full.body_inertia());
    assert_eq!(physics.body_ipos(), full.body_ipos());
    assert_eq!(physics.actuator_gainprm(), full.actuator_gainprm());
    let collides = |m: &mujoco_rs::prelude::MjModel| -> Vec<[f64; 3]> {
        (0..m.ffi().ngeom as usize)
            .filter(|&g| m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0)
            .map(|g| m.geom_size()[g])
            .collect()
    };
    assert_eq!(collides(&physics), collides(full));
    assert!(p.nbuffer * 20 < f.nbuffer, "physics model {} bytes, full {}", p.nbuffer, f.nbuffer);
}
