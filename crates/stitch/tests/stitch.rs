//! Stitching on the G1: a hand-computed two-clip case, two retargeted clips from different mocap
//! sources, and mirroring.

use std::f64::consts::FRAC_PI_2;

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_motion::{Fps, Quat, RobotMotion, Vec3};
use understudy_retarget::{RetargetMap, detect_preset, retarget};
use understudy_robot::{Kinematics, Robot};
use understudy_stitch::{Clip, Quintic, SegmentKind, StitchOptions, TransitionLength, mirror, stitch, trim};

fn g1() -> Robot {
    Robot::from_name("g1").unwrap()
}

/// `frames` identical frames of one pose.
fn still(robot: &Robot, fps: f64, frames: usize, root: Vec3, quat: Quat, joints: &[f64]) -> RobotMotion {
    RobotMotion::new(
        Fps::new(fps).unwrap(),
        robot.joint_names().clone(),
        vec![root; frames],
        vec![quat; frames],
        joints.iter().copied().cycle().take(frames * joints.len()).collect(),
    )
    .unwrap()
}

#[test]
fn worked_example_two_still_clips() {
    let robot = g1();
    let default = robot.default_joint_pos();
    let knee = robot.joints().iter().position(|j| j.name == "left_knee_joint").unwrap();
    let mut bent = default.clone();
    bent[knee] += 0.3;
    // A stands at the origin facing +x; B stands elsewhere facing +y, knee bent.
    let a = still(&robot, 10.0, 3, Vec3::new(0.0, 0.0, 0.76), Quat::identity(), &default);
    let b = still(&robot, 10.0, 3, Vec3::new(5.0, 5.0, 0.74), Quat::from_axis_angle(&Vec3::z_axis(), FRAC_PI_2), &bent);
    let options = StitchOptions { transition: TransitionLength::Secs(0.2), ..StitchOptions::default() };
    let (sequence, seams) =
        stitch(&robot, &[Clip { name: "a".into(), motion: a }, Clip { name: "b".into(), motion: b }], &options)
            .unwrap();
    let m = &sequence.motion;
    assert_eq!(m.frames(), 8);
    let kinds: Vec<(SegmentKind, usize, usize)> =
        sequence.segments.iter().map(|s| (s.kind, s.start_frame, s.end_frame)).collect();
    assert_eq!(kinds, vec![(SegmentKind::Clip, 0, 3), (SegmentKind::Transition, 3, 5), (SegmentKind::Clip, 5, 8)]);
    // Transition frames at t = 0.1, 0.2 of T = 0.3 s: s(1/3) = 51/243, s(2/3) = 192/243.
    for (frame, s) in [(3, 51.0 / 243.0), (4, 192.0 / 243.0)] {
        assert!((m.joint_pos_at(frame)[knee] - (default[knee] + 0.3 * s)).abs() < 1e-12);
        // The root stays put in x, y (both clips still) and lowers by 2 cm along the same profile.
        let p = m.root_pos()[frame];
        assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12, "{p}");
        assert!((p.z - (0.76 - 0.02 * s)).abs() < 1e-12);
    }
    // B is turned to face +x and placed where A stood.
    for frame in 5..8 {
        assert!((m.root_pos()[frame] - Vec3::new(0.0, 0.0, 0.74)).norm() < 1e-12);
        assert!(m.root_quat()[frame].angle() < 1e-12);
        assert!((m.joint_pos_at(frame)[knee] - bent[knee]).abs() < 1e-12);
    }
    assert!(seams[0].root_position_gap_m < 1e-12 && seams[0].heading_gap_deg < 1e-9);
    assert!(seams[0].limits_respected);
}

fn retargeted(robot: &Robot, clip: &str) -> RobotMotion {
    let path = understudy_testdata::shared_data().join("mocap").join(clip);
    let human = read_bvh(&path, BvhOptions::default()).unwrap().motion;
    let map = RetargetMap::resolve("g1", robot).unwrap();
    retarget(robot, &map, &detect_preset(human.skeleton()).unwrap(), &human).unwrap().motion
}

#[test]
fn a_walk_then_boxing_from_different_sources_is_continuous_and_within_limits() {
    let robot = g1();
    let walk = retargeted(&robot, "bandai/dataset-1_walk_normal_001.bvh");
    let boxing = trim("boxing", &retargeted(&robot, "cmu/Boxing_Toes.bvh"), 2.0, 6.0).unwrap();
    let walk_again = trim("walk", &walk, 0.0, 3.0).unwrap();
    let clips = [
        Clip { name: "walk".into(), motion: walk },
        Clip { name: "boxing".into(), motion: boxing },
        Clip { name: "walk again".into(), motion: walk_again },
    ];
    let (sequence, seams) = stitch(&robot, &clips, &StitchOptions::default()).unwrap();
    assert_eq!(sequence.clips().count(), 3);
    assert_eq!(seams.len(), 2);
    for seam in &seams {
        assert!(seam.root_position_gap_m <= 1e-3, "{seam:?}");
        assert!(seam.heading_gap_deg <= 0.1, "{seam:?}");
        assert!(seam.limits_respected && seam.max_speed_to_limit <= 1.0, "{seam:?}");
        assert!(seam.transition_secs >= 0.2, "{seam:?}");
        // Smooth: no jump of the root at the seam (a raw concatenation of these clips jumps metres).
        assert!(seam.root_acceleration_at_seam_m_per_sec2 < 20.0, "{seam:?}");
    }
    let joints = robot.joints();
    for seg in sequence.segments.iter().filter(|s| s.kind == SegmentKind::Transition) {
        for t in seg.start_frame.max(1)..seg.end_frame + 1 {
            for (j, joint) in joints.iter().enumerate() {
                let v = (sequence.motion.joint_pos_at(t)[j] - sequence.motion.joint_pos_at(t - 1)[j])
                    * sequence.motion.fps().get();
                assert!(v.abs() <= joint.velocity_limit_rad_per_sec, "{} at {v} rad/s in {}", joint.name, seg.name);
            }
        }
    }
}

/// A right-arm raise: shoulder roll out, elbow bent.
fn right_wave(robot: &Robot) -> RobotMotion {
    let index = |name: &str| robot.joints().iter().position(|j| j.name == name).unwrap();
    let default = robot.default_joint_pos();
    let frames = 30;
    let mut joint_pos = Vec::new();
    for t in 0..frames {
        let s = t as f64 / (frames - 1) as f64;
        let mut q = default.clone();
        q[index("right_shoulder_roll_joint")] = -0.2 - 1.2 * s;
        q[index("right_elbow_joint")] = 0.6 - 0.5 * s;
        q[index("waist_yaw_joint")] = 0.2 * s;
        joint_pos.extend(q);
    }
    let root = (0..frames).map(|t| Vec3::new(0.01 * t as f64, 0.02 * t as f64, 0.76)).collect();
    let quat = (0..frames).map(|t| Quat::from_euler_angles(0.02, 0.01, 0.03 * t as f64)).collect();
    RobotMotion::new(Fps::new(30.0).unwrap(), robot.joint_names().clone(), root, quat, joint_pos).unwrap()
}

#[test]
fn mirroring_twice_is_the_identity() {
    let robot = g1();
    let wave = right_wave(&robot);
    let back = mirror(&robot, &mirror(&robot, &wave).unwrap()).unwrap();
    assert_eq!(back.joint_pos(), wave.joint_pos());
    assert_eq!(back.root_pos(), wave.root_pos());
    for (a, b) in back.root_quat().iter().zip(wave.root_quat()) {
        assert!(a.angle_to(b) < 1e-15);
    }
}

#[test]
fn a_mirrored_right_wave_is_a_left_wave() {
    let robot = g1();
    let wave = right_wave(&robot);
    let mirrored = mirror(&robot, &wave).unwrap();
    let (left, right) = (robot.end_effector("left_hand").unwrap(), robot.end_effector("right_hand").unwrap());
    let mut kin = Kinematics::new(&robot);
    let hands = |kin: &mut Kinematics<'_>, m: &RobotMotion, t: usize| {
        kin.set_configuration(&m.root_pos()[t], &m.root_quat()[t], m.joint_pos_at(t));
        kin.forward();
        (kin.body_pos(left), kin.body_pos(right))
    };
    for t in [0, 15, 29] {
        let (ol, or) = hands(&mut kin, &wave, t);
        let (ml, mr) = hands(&mut kin, &mirrored, t);
        // Heights swap sides; lateral positions reflect (the G1 is left–right symmetric to < 1 mm).
        assert!((ml.z - or.z).abs() < 1e-3 && (mr.z - ol.z).abs() < 1e-3, "frame {t}");
        assert!((ml.y + or.y).abs() < 1e-3 && (ml.x - or.x).abs() < 1e-3, "frame {t}");
    }
    let (lowered, raised) = hands(&mut kin, &wave, 29);
    let (mirrored_left, mirrored_right) = hands(&mut kin, &mirrored, 29);
    assert!(raised.z > lowered.z + 0.2, "the original raises its right hand");
    assert!(mirrored_left.z > mirrored_right.z + 0.2, "the mirror raises its left hand");
}

/// The deepest interpenetration of two of the robot's bodies at one frame, metres (0: none).
fn deepest_self_contact(kinematics: &mut Kinematics<'_>, motion: &RobotMotion, frame: usize) -> f64 {
    kinematics.set_configuration(&motion.root_pos()[frame], &motion.root_quat()[frame], motion.joint_pos_at(frame));
    kinematics.forward();
    kinematics.self_collisions().iter().map(|p| p.2).fold(0.0, f64::max)
}

#[test]
fn a_transition_that_would_pass_a_hand_through_the_pelvis_is_bent_clear_of_it() {
    // Getting up from the floor ends with the right hand by the hip; the boxer starts in guard.
    // Interpolated joint by joint, the hand goes through the pelvis on the way up.
    let robot = g1();
    let fps = Fps::new(50.0).unwrap();
    let getup = retargeted(&robot, "lafan1/CLIP_fallAndGetUp1_subject1_680_800.bvh").resample(fps).smoothed(0.04);
    let boxing = trim("boxing", &retargeted(&robot, "xsens/251021_04_boxing_120Hz_cm_3DsMax.bvh"), 0.0, 3.0)
        .unwrap()
        .resample(fps)
        .smoothed(0.04);
    let clips =
        [Clip { name: "getup".into(), motion: getup.clone() }, Clip { name: "boxing".into(), motion: boxing.clone() }];
    let plain = StitchOptions { clear_self_collisions: false, ..StitchOptions::default() };
    let (_, seams) = stitch(&robot, &clips, &plain).unwrap();
    let seam = &seams[0];
    assert!(seam.self_collision_frames_interpolated >= 5, "{seam:?}");
    assert!(seam.self_collision_depth_interpolated_m > 0.03, "{seam:?}");
    assert_eq!(seam.self_collision_frames, seam.self_collision_frames_interpolated);

    let (sequence, seams) = stitch(&robot, &clips, &StitchOptions::default()).unwrap();
    let seam = &seams[0];
    assert!(seam.self_collision_frames_interpolated > 0, "{seam:?}");
    assert_eq!(seam.self_collision_frames, 0, "{seam:?}");
    let cleared = format!(
        "cleared ({} frames, up to {:.0} mm)",
        seam.self_collision_frames_interpolated,
        1000.0 * seam.self_collision_depth_interpolated_m
    );
    assert_eq!(seam.self_collision_summary(), cleared);
    assert!(seam.limits_respected && seam.max_speed_to_limit <= 0.5, "{seam:?}");
    assert!(seam.root_acceleration_at_seam_m_per_sec2 < 20.0, "{seam:?}");
    // Measured independently, frame by frame: nothing deeper than at the clips' ends, 2 mm given.
    let mut kinematics = Kinematics::new(&robot);
    let transition = sequence.segments.iter().find(|s| s.kind == SegmentKind::Transition).unwrap();
    let (last, next) = (transition.start_frame - 1, transition.end_frame);
    let allowed = deepest_self_contact(&mut kinematics, &sequence.motion, last).max(deepest_self_contact(
        &mut kinematics,
        &sequence.motion,
        next,
    ));
    for frame in transition.start_frame..transition.end_frame {
        let depth = deepest_self_contact(&mut kinematics, &sequence.motion, frame);
        assert!(depth <= allowed + 0.002, "frame {frame}: {depth} m deep");
    }
    // The clips' own frames are untouched; only the transition moved.
    assert_eq!(&sequence.motion.joint_pos()[..getup.joint_pos().len()], getup.joint_pos());
    assert_eq!(&sequence.motion.joint_pos()[next * getup.joint_count()..], boxing.joint_pos());
}

#[test]
fn a_wrist_that_opens_the_next_clip_fast_does_not_swing_through_its_range() {
    // Three seconds of boxing, then the lie-and-stand clip, which opens mid-motion: its right
    // wrist starts at 5.5 rad/s, close to its soft limit. One quintic per joint with these ends
    // carries that speed over the transition: over 2.6 s it swings a joint by radians.
    let robot = g1();
    let fps = Fps::new(50.0).unwrap();
    let boxing = trim("boxing", &retargeted(&robot, "xsens/251021_04_boxing_120Hz_cm_3DsMax.bvh"), 0.0, 3.0)
        .unwrap()
        .resample(fps)
        .smoothed(0.04);
    let getup = retargeted(&robot, "lafan1/CLIP_fallAndGetUp1_subject1_680_800.bvh").resample(fps).smoothed(0.04);
    let clips = [Clip { name: "boxing".into(), motion: boxing.clone() }, Clip { name: "getup".into(), motion: getup }];
    let n = robot.joints().len();
    let dt = fps.frame_time_secs();
    let fraction = robot.config().actuation.soft_limit_fraction;
    for transition in [TransitionLength::Auto, TransitionLength::Secs(2.6)] {
        let options = StitchOptions { transition, ..StitchOptions::default() };
        let (sequence, seams) = stitch(&robot, &clips, &options).unwrap();
        let seam = &seams[0];
        assert!(seam.limits_respected && seam.self_collision_frames == 0, "{seam:?}");
        assert!(seam.beyond_soft_limits_interpolated_rad > 0.05, "{seam:?}");
        assert_eq!(seam.beyond_soft_limits_rad, 0.0, "{seam:?}");
        let pulled = format!("pulled in {:.2} rad", seam.beyond_soft_limits_interpolated_rad);
        assert_eq!(seam.limits_summary(), pulled);
        let motion = &sequence.motion;
        let segment = sequence.segments.iter().find(|s| s.kind == SegmentKind::Transition).unwrap();
        let (last, next) = (segment.start_frame - 1, segment.end_frame);
        let duration = (next - last) as f64 * dt;
        let q = |t: usize, j: usize| motion.joint_pos_at(t)[j];
        let mut quintic_swing = 0.0_f64;
        for (j, joint) in robot.joints().iter().enumerate() {
            let (low, high) = (q(last, j).min(q(next, j)), q(last, j).max(q(next, j)));
            let [soft_low, soft_high] = joint.soft_range(fraction);
            for t in last + 1..next {
                // Within the soft limits, no further past the ends than a quick stop allows,
                // and with the automatic length, accelerations (second differences, as the seam
                // report takes them) within a tenth of the allowance: the curves keep to it, and
                // bending the wrist clear of the body adds a little where no length keeps the
                // bent transition within it.
                let at = q(t, j);
                assert!((soft_low - 1e-9..=soft_high + 1e-9).contains(&at), "{} at frame {t}: {at}", joint.name);
                let swing = (at - high).max(low - at);
                assert!(swing <= 0.7, "{transition:?}: {} swings {swing} rad past its ends at frame {t}", joint.name);
                let acc = (q(t + 1, j) - 2.0 * at + q(t - 1, j)) / (dt * dt);
                if transition == TransitionLength::Auto {
                    let allowed = 1.1 * options.max_joint_acceleration_rad_per_sec2;
                    assert!(acc.abs() <= allowed, "{}: {acc} rad/s²", joint.name);
                }
            }
            // The single quintic through the same ends, speeds from the same three-frame slopes.
            let v_end = (q(last, j) - q(last - 2, j)) / (2.0 * dt);
            let v_start = (q(next + 2, j) - q(next, j)) / (2.0 * dt);
            let quintic = Quintic::new((q(last, j), v_end, 0.0), (q(next, j), v_start, 0.0), duration);
            for k in 1..100 {
                let p = quintic.position(duration * k as f64 / 100.0);
                quintic_swing = quintic_swing.max((p - high).max(low - p));
            }
        }
        if transition != TransitionLength::Auto {
            assert!(quintic_swing > 1.5, "{quintic_swing}");
        } else {
            // The seam report measures the transition as the test above does, and keeps the
            // lie-and-stand clip's own opening swing (its wrist's) apart from it.
            let allowed = 1.1 * options.max_joint_acceleration_rad_per_sec2;
            assert!(seam.max_joint_acc_rad_per_sec2 <= allowed, "{seam:?}");
            assert!(seam.clip_ends_joint_acc_rad_per_sec2 > 2.0 * allowed, "{seam:?}");
        }
        // The clips' own frames are untouched.
        assert_eq!(&motion.joint_pos()[..(last + 1) * n], boxing.joint_pos());
    }
}
