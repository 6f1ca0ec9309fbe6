//! The IK recovers the robot's own configurations from its own forward kinematics, and never
//! leaves the joint position or velocity limits, whatever the targets.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use understudy_motion::{Quat, Vec3};
use understudy_retarget::{BodyTarget, IkConfig, IkSolver};
use understudy_robot::{Kinematics, Robot};

fn g1() -> Robot {
    Robot::from_name("g1").unwrap_or_else(|e| panic!("{e}\nhint: {}", e.hint()))
}

/// Joints drawn within the middle 80 % of their ranges around the default pose.
fn random_joints(robot: &Robot, rng: &mut ChaCha8Rng, spread: f64) -> Vec<f64> {
    robot
        .joints()
        .iter()
        .map(|j| {
            let [lo, hi] = j.range_rad;
            let margin = 0.1 * (hi - lo);
            (j.default_rad + rng.gen_range(-spread..spread)).clamp(lo + margin, hi - margin)
        })
        .collect()
}

/// Every body's pose under `joints`, as weight-1 targets.
fn fk_targets(robot: &Robot, root: Vec3, quat: Quat, joints: &[f64]) -> Vec<BodyTarget> {
    let mut kin = Kinematics::new(robot);
    kin.set_configuration(&root, &quat, joints);
    kin.forward();
    (0..robot.body_names().len())
        .map(|b| BodyTarget::at_origin(b, Some((kin.body_pos(b), 1.0)), Some((kin.body_quat(b), 1.0))))
        .collect()
}

fn qpos_of(robot: &Robot, root: Vec3, quat: Quat, joints: &[f64]) -> Vec<f64> {
    let mut kin = Kinematics::new(robot);
    kin.set_configuration(&root, &quat, joints);
    kin.qpos().to_vec()
}

#[test]
fn recovers_random_configurations_from_their_own_fk() {
    let robot = g1();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let config = IkConfig { max_iterations: 50, min_relative_improvement: 1e-9, ..IkConfig::default() };
    let mut solver = IkSolver::new(&robot, config);
    for case in 0..20 {
        let truth = random_joints(&robot, &mut rng, 0.6);
        let root = Vec3::new(rng.gen_range(-0.5..0.5), rng.gen_range(-0.5..0.5), 0.75);
        let quat =
            Quat::from_euler_angles(rng.gen_range(-0.3..0.3), rng.gen_range(-0.3..0.3), rng.gen_range(-3.0..3.0));
        let targets = fk_targets(&robot, root, quat, &truth);
        // A retarget starts each clip from the default pose with the root on the pelvis target.
        let mut qpos = qpos_of(&robot, root, quat, &robot.default_joint_pos());
        solver.solve(&mut qpos, None, &targets);
        let worst = robot.joints().iter().zip(&truth).map(|(j, t)| (qpos[j.qpos_index] - t).abs()).fold(0.0, f64::max);
        let (name, _) = robot
            .joints()
            .iter()
            .zip(&truth)
            .map(|(j, t)| (&j.name, (qpos[j.qpos_index] - t).abs()))
            .fold((&robot.joints()[0].name, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        assert!(worst < 1e-3, "case {case}: joint error {worst} rad at {name}");
    }
}

#[test]
fn warm_started_tracking_of_a_smooth_trajectory_is_exact() {
    let robot = g1();
    let mut solver = IkSolver::new(&robot, IkConfig::default());
    let dt = 1.0 / 30.0;
    let default = robot.default_joint_pos();
    let pose_at = |t: f64| -> Vec<f64> {
        let swing = |j: usize| 0.3 * (1.5 * t + j as f64).sin() * (t / 2.0).min(1.0);
        // Inside the soft limits, the part of each range the IK uses by default.
        let fraction = robot.config().actuation.soft_limit_fraction;
        let within = |j: usize, q: f64| {
            let [low, high] = robot.joints()[j].soft_range(fraction);
            q.clamp(low + 0.01, high - 0.01)
        };
        default.iter().enumerate().map(|(j, d)| within(j, d + swing(j))).collect()
    };
    let mut qpos = qpos_of(&robot, robot.default_root_pos(), robot.default_root_quat(), &default);
    let mut previous = qpos.clone();
    let mut worst = 0.0_f64;
    for frame in 0..90 {
        let t = frame as f64 * dt;
        let truth = pose_at(t);
        let root = Vec3::new(0.3 * t, 0.0, 0.75);
        let targets = fk_targets(&robot, root, Quat::from_euler_angles(0.0, 0.0, 0.2 * t), &truth);
        solver.solve(&mut qpos, (frame > 0).then_some((&previous[..], dt)), &targets);
        for (j, truth) in robot.joints().iter().zip(&truth) {
            worst = worst.max((qpos[j.qpos_index] - truth).abs());
        }
        previous.copy_from_slice(&qpos);
    }
    assert!(worst < 1e-3, "tracking error {worst} rad");
}

/// Tracks targets far beyond reach that jump every frame, checking every frame's joints against
/// their position and velocity limits.
fn track_jumping_targets(robot: &Robot, smoothing: f64, position_limit_fraction: Option<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut solver = IkSolver::new(robot, IkConfig { smoothing, position_limit_fraction, ..IkConfig::default() });
    let fraction = position_limit_fraction.unwrap_or(robot.config().actuation.soft_limit_fraction);
    // How close the joints came to the edges of the allowed part of their ranges.
    let mut closest = f64::INFINITY;
    let dt = 1.0 / 30.0;
    let mut qpos = qpos_of(robot, robot.default_root_pos(), robot.default_root_quat(), &robot.default_joint_pos());
    let mut history: Vec<Vec<f64>> = vec![qpos.clone()];
    let mut previous = qpos.clone();
    for frame in 0..40 {
        let n = history.len();
        solver.set_history((n >= 2).then(|| (&history[n - 2][..], &history[n - 1][..], dt)));
        // Targets far beyond reach that jump every frame: the solver must saturate, not violate.
        let targets: Vec<BodyTarget> = (0..robot.body_names().len())
            .map(|b| BodyTarget {
                body: b,
                point_in_body: Vec3::zeros(),
                position: Some((
                    Vec3::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0), rng.gen_range(-1.0..3.0)),
                    1.0,
                )),
                orientation: Some((
                    Quat::from_euler_angles(
                        rng.gen_range(-3.0..3.0),
                        rng.gen_range(-1.5..1.5),
                        rng.gen_range(-3.0..3.0),
                    ),
                    1.0,
                )),
                relative_to: None,
            })
            .collect();
        solver.solve(&mut qpos, (frame > 0).then_some((&previous[..], dt)), &targets);
        for j in robot.joints() {
            let q = qpos[j.qpos_index];
            let [low, high] = j.soft_range(fraction);
            assert!(q >= low - 1e-12 && q <= high + 1e-12, "frame {frame}: {} at {q} outside [{low}, {high}]", j.name);
            closest = closest.min((q - low).min(high - q));
            if frame > 0 {
                let speed = (q - previous[j.qpos_index]).abs() / dt;
                assert!(
                    speed <= j.velocity_limit_rad_per_sec * (1.0 + 1e-9),
                    "frame {frame}: {} at {speed} rad/s",
                    j.name
                );
            }
        }
        previous.copy_from_slice(&qpos);
        history.push(qpos.clone());
    }
    // The unreachable targets drive joints onto those edges: the bound is what stops them.
    assert!(closest < 1e-9, "no joint reached its limit (closest {closest} rad)");
}

#[test]
fn limits_hold_for_unreachable_and_jumping_targets() {
    // By default within the robot's soft limits (those the tracking reward does not penalize);
    // the full range when asked.
    track_jumping_targets(&g1(), 0.0, None);
    track_jumping_targets(&g1(), 1e-4, None);
    track_jumping_targets(&g1(), 1e-4, Some(1.0));
}

/// Tracks a standing pose whose hand, foot and head targets jitter by up to 2 cm every frame (as
/// noisy keypoints do); returns the joints' mean absolute acceleration (rad/s²) and mean distance
/// to the pose (rad).
fn track_jittering_pose(robot: &Robot, smoothing: f64) -> (f64, f64) {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut solver = IkSolver::new(robot, IkConfig { smoothing, ..IkConfig::default() });
    let dt = 1.0 / 30.0;
    let truth = random_joints(robot, &mut rng, 0.4);
    let (root, quat) = (robot.default_root_pos(), robot.default_root_quat());
    let clean = fk_targets(robot, root, quat, &truth);
    let mut qpos = qpos_of(robot, root, quat, &truth);
    let mut history: Vec<Vec<f64>> = vec![qpos.clone()];
    let (mut off_pose, mut samples) = (0.0, 0);
    for _ in 0..60 {
        let targets: Vec<BodyTarget> = clean
            .iter()
            .map(|t| {
                let jitter =
                    Vec3::new(rng.gen_range(-0.02..0.02), rng.gen_range(-0.02..0.02), rng.gen_range(-0.02..0.02));
                BodyTarget { position: t.position.map(|(p, w)| (p + jitter, w)), orientation: None, ..*t }
            })
            .collect();
        let n = history.len();
        solver.set_history((n >= 2).then(|| (&history[n - 2][..], &history[n - 1][..], dt)));
        solver.solve(&mut qpos, Some((&history[n - 1][..], dt)), &targets);
        for (j, truth) in robot.joints().iter().zip(&truth) {
            off_pose += (qpos[j.qpos_index] - truth).abs();
            samples += 1;
        }
        history.push(qpos.clone());
    }
    let mut acceleration = 0.0;
    let mut count = 0;
    for w in history.windows(3) {
        for j in robot.joints() {
            let i = j.qpos_index;
            acceleration += (w[2][i] - 2.0 * w[1][i] + w[0][i]).abs() / (dt * dt);
            count += 1;
        }
    }
    (acceleration / count as f64, off_pose / samples as f64)
}

#[test]
fn smoothing_calms_the_chatter_of_noisy_targets() {
    let robot = g1();
    let (chatter, error) = track_jittering_pose(&robot, 0.0);
    let (calm, smoothed_error) = track_jittering_pose(&robot, 1e-4);
    assert!(calm * 3.0 < chatter, "mean |acceleration| {calm:.1} rad/s² smoothed against {chatter:.1} without");
    // And it stays on the pose: the smoothed motion is no farther from it than the jittering one.
    assert!(smoothed_error <= error * 1.1, "{smoothed_error:.4} rad off the pose against {error:.4} without");
}

#[test]
fn smoothing_follows_a_smooth_trajectory_closely() {
    let robot = g1();
    let config = IkConfig { smoothing: 1e-4, ..IkConfig::default() };
    let mut solver = IkSolver::new(&robot, config);
    let dt = 1.0 / 30.0;
    let default = robot.default_joint_pos();
    let mut qpos = qpos_of(&robot, robot.default_root_pos(), robot.default_root_quat(), &default);
    let mut history: Vec<Vec<f64>> = vec![qpos.clone()];
    let mut worst = 0.0_f64;
    for frame in 0..90 {
        let t = frame as f64 * dt;
        // Every joint swings at 1.5 rad/s peak speed, ramping in over the first two seconds.
        let truth: Vec<f64> = default
            .iter()
            .enumerate()
            .map(|(j, d)| {
                let [lo, hi] = robot.joints()[j].range_rad;
                (d + 0.3 * (1.5 * t + j as f64).sin() * (t / 2.0).min(1.0)).clamp(lo + 0.01, hi - 0.01)
            })
            .collect();
        let targets =
            fk_targets(&robot, Vec3::new(0.3 * t, 0.0, 0.75), Quat::from_euler_angles(0.0, 0.0, 0.2 * t), &truth);
        let n = history.len();
        solver.set_history((n >= 2).then(|| (&history[n - 2][..], &history[n - 1][..], dt)));
        solver.solve(&mut qpos, (frame > 0).then_some((&history[n - 1][..], dt)), &targets);
        for (j, truth) in robot.joints().iter().zip(&truth) {
            worst = worst.max((qpos[j.qpos_index] - truth).abs());
        }
        history.push(qpos.clone());
    }
    // The smoothing lags where the velocity changes, by a little.
    assert!(worst < 0.02, "tracking error {worst} rad");
}

/// A direction target turns a bone (here the left thigh, hip to knee) along the given direction,
/// whatever the vector's length, and leaves the point's position free: the pelvis stays put.
#[test]
fn a_direction_target_points_a_bone_and_ignores_its_length() {
    let robot = g1();
    let names = robot.body_names();
    let body = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (hip, knee, pelvis) = (body("left_hip_pitch_link"), body("left_knee_link"), body("pelvis"));
    let config = IkConfig { max_iterations: 60, min_relative_improvement: 1e-12, ..IkConfig::default() };
    let mut solver = IkSolver::new(&robot, config);
    let root = Vec3::new(0.0, 0.0, 0.75);
    let start = qpos_of(&robot, root, Quat::identity(), &robot.default_joint_pos());
    // Forward and a little out: a thigh swung 40° up and 15° aside, reachable by the hip.
    let direction = Vec3::new(0.64, 0.26, -0.72).normalize();
    for length in [0.05, 0.3, 2.0] {
        let mut qpos = start.clone();
        let targets = [
            BodyTarget::at_origin(pelvis, Some((root, 100.0)), Some((Quat::identity(), 100.0))),
            BodyTarget {
                body: knee,
                point_in_body: Vec3::zeros(),
                position: Some((direction * length, 10.0)),
                orientation: None,
                relative_to: Some((hip, Vec3::zeros())),
            },
        ];
        solver.solve(&mut qpos, None, &targets);
        let kin = solver.kinematics();
        let bone = kin.body_pos(knee) - kin.body_pos(hip);
        let angle = bone.normalize().dot(&direction).clamp(-1.0, 1.0).acos();
        assert!(angle < 2e-3, "length {length}: thigh {angle} rad off the direction");
        assert!((kin.body_pos(pelvis) - root).norm() < 1e-3, "length {length}: the pelvis moved");
    }
}
