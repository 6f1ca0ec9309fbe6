//! Property: retargeting a "human" that is the G1's own forward kinematics (a skeleton of the
//! robot's keypoints, with the robot's bone lengths) gives back the robot's joint angles.

use std::collections::BTreeMap;

use proptest::prelude::*;
use understudy_motion::{Fps, HumanMotion, Quat, Skeleton, SkeletonJoint, Vec3};
use understudy_retarget::map::KEYPOINT_PARENTS;
use understudy_retarget::{KEYPOINTS, RetargetMap, SkeletonPreset, retarget};
use understudy_robot::{Kinematics, Robot};

/// Joints the keypoints cannot see: wrist rotations (no keypoint beyond the wrist) and ankle roll
/// (two foot keypoints fix the foot's direction, not its roll about it). The motion keeps them at
/// the default pose, where the retarget starts.
fn is_unobservable(name: &str) -> bool {
    name.contains("wrist") || name.contains("ankle_roll")
}

fn keypoint_positions(kin: &Kinematics<'_>, map: &RetargetMap) -> Vec<Vec3> {
    map.keypoints.iter().map(|(b, p, _)| kin.body_pos(*b) + kin.body_quat(*b) * p).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn the_robots_own_fk_retargets_to_its_joint_angles(
        amplitudes in proptest::collection::vec(0.0..0.25f64, 29),
        phases in proptest::collection::vec(0.0..std::f64::consts::TAU, 29),
        yaw_rate in -0.5..0.5f64,
    ) {
        let robot = Robot::from_name("g1").unwrap();
        let mut map = RetargetMap::resolve("g1", &robot).unwrap();
        map.ik.max_iterations = 60;
        map.ik.min_relative_improvement = 1e-12;
        // Foot locking moves targets on purpose (it is tested on its own); here it is off.
        map.contact.height_m = -1.0;
        // The random swings can put a foot below the floor, which the IK would rightly lift out
        // (tested in retarget_real_data); here the whole-body lift alone keeps it above.
        map.contact.floor_tolerance_m = f64::INFINITY;
        // So is the temporal smoothing, which trades a small lag for calm (tested below, and in
        // tests/ik.rs).
        let smoothing = map.ik.smoothing;
        map.ik.smoothing = 0.0;
        let fps = 30.0;
        let frames = 45;
        let default = robot.default_joint_pos();
        // A slow, smooth motion within the limits (speed ≤ 0.25 · 2 rad/s, far below any limit).
        let truth: Vec<Vec<f64>> = (0..frames)
            .map(|f| {
                let t = f as f64 / fps;
                robot.joints().iter().enumerate().map(|(j, joint)| {
                    if is_unobservable(&joint.name) { return default[j]; }
                    let ramp = (t / 0.5).min(1.0);
                    let q = default[j] + amplitudes[j] * ramp * (2.0 * t + phases[j]).sin();
                    q.clamp(joint.range_rad[0] + 0.05, joint.range_rad[1] - 0.05)
                }).collect()
            })
            .collect();

        // The "human": keypoints where the robot's are, bones as long as the robot's at rest.
        let mut kin = Kinematics::new(&robot);
        kin.set_configuration(&robot.default_root_pos(), &Quat::identity(), &vec![0.0; 29]);
        kin.forward();
        let rest = keypoint_positions(&kin, &map);
        let skeleton = Skeleton::new(
            KEYPOINTS.iter().enumerate().map(|(i, name)| SkeletonJoint {
                name: (*name).to_owned(),
                parent: KEYPOINT_PARENTS[i],
                rest_offset: KEYPOINT_PARENTS[i].map_or(Vec3::zeros(), |p| rest[i] - rest[p]),
                is_end_site: false,
            }).collect(),
        ).unwrap();
        let mut positions = Vec::new();
        let mut touches = false;
        for (f, joints) in truth.iter().enumerate() {
            let t = f as f64 / fps;
            kin.set_configuration(&Vec3::new(0.2 * t, 0.0, 0.76), &Quat::from_euler_angles(0.0, 0.0, yaw_rate * t), joints);
            kin.forward();
            positions.extend(keypoint_positions(&kin, &map));
            touches |= !kin.self_collisions().is_empty();
        }
        // A motion that collides with itself is (rightly) changed by the retargeter.
        prop_assume!(!touches);
        let orientations = vec![Quat::identity(); positions.len()];
        let human = HumanMotion::new(skeleton, Fps::new(fps).unwrap(), positions, orientations, None).unwrap();
        let preset = SkeletonPreset {
            family: "g1-self".into(),
            description: String::new(),
            keypoints: KEYPOINTS.iter().map(|k| ((*k).to_owned(), (*k).to_owned())).collect::<BTreeMap<_, _>>(),
        };

        let result = retarget(&robot, &map, &preset, &human).unwrap();
        prop_assert!((result.report.stature_ratio - 1.0).abs() < 1e-12, "ratio {}", result.report.stature_ratio);
        let mut worst = (0.0_f64, String::new(), 0);
        for (f, joints) in truth.iter().enumerate() {
            for (j, joint) in robot.joints().iter().enumerate() {
                let error = (result.motion.joint_pos_at(f)[j] - joints[j]).abs();
                if error > worst.0 { worst = (error, joint.name.clone(), f); }
            }
        }
        prop_assert!(worst.0 < 1e-3, "joint error {} rad at {} frame {}", worst.0, worst.1, worst.2);
        // Smoothed, the keypoints stay near their targets (within 2.5 cm on average, 4.5 cm at
        // most): the lag shows mostly in the joints the keypoints barely see (a shoulder's yaw,
        // 0.033 rad at worst), less in where the body goes. Over 150 random motions the worst
        // were 1.5 cm mean and 3.2 cm max; a swinging leg (CI's case, in the regressions file)
        // gave 1.8 cm mean.
        map.ik.smoothing = smoothing;
        let smoothed = retarget(&robot, &map, &preset, &human).unwrap().report;
        prop_assert!(
            smoothed.keypoint_error_mean_m < 0.025 && smoothed.keypoint_error_max_m < 0.045,
            "smoothed: keypoint error {} m mean, {} m max",
            smoothed.keypoint_error_mean_m,
            smoothed.keypoint_error_max_m
        );
    }
}
