//! Every BVH clip in the shared mocap set retargets onto the G1 within its joint position and
//! velocity limits, on the floor, with its feet still while they are down and, on the walking,
//! boxing and dance clips, without self-collision.

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_retarget::{RetargetMap, detect_preset, retarget};
use understudy_robot::Robot;

#[test]
fn every_shared_clip_retargets_within_limits() {
    let robot = Robot::from_name("g1").unwrap();
    let map = RetargetMap::resolve("g1", &robot).unwrap();
    for path in understudy_testdata::mocap_files() {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let human = read_bvh(&path, BvhOptions::default()).unwrap().motion;
        let preset = detect_preset(human.skeleton()).unwrap();
        let result = retarget(&robot, &map, &preset, &human).unwrap_or_else(|e| panic!("{name}: {e}"));
        let r = &result.report;
        eprintln!(
            "{name:<40} {:>5} fr {:>4} fps {:<13} margin {:>6.3} speed/limit {:>5.2} kp err {:.3}/{:.3} m pen {:.4} contact {:.2} slide {:.3} m/s float {:.3} m it {:.1} held {} p99 acc {:.0} rad/s²",
            r.frames,
            r.fps,
            r.preset,
            r.joints.joint_limit_margin_rad,
            r.joints.max_speed_to_limit,
            r.keypoint_error_mean_m,
            r.keypoint_error_max_m,
            r.penetration_m,
            r.feet.foot_contact_fraction,
            r.feet.foot_slide_median_m_per_sec,
            r.feet.foot_float_median_m,
            r.ik_iterations_per_frame,
            r.collision_held_frames,
            r.joints.p99_joint_acc_rad_per_sec2
        );
        assert_eq!(result.motion.frames(), human.frames(), "{name}");
        assert!(r.joints.joint_limit_margin_rad >= -1e-9, "{name}: {} outside its range", r.joints.tightest_joint);
        assert!(
            r.joints.max_speed_to_limit <= 1.0 + 1e-6,
            "{name}: a joint exceeds its velocity limit ({})",
            r.joints.max_speed_to_limit
        );
        assert!(r.penetration_m <= 0.005, "{name}: penetration {} m", r.penetration_m);
        assert!(
            r.feet.foot_slide_median_m_per_sec <= 0.02,
            "{name}: feet slide {} m/s in contact",
            r.feet.foot_slide_median_m_per_sec
        );
        let lower = name.to_ascii_lowercase();
        if ["walk", "boxing", "dance"].iter().any(|kind| lower.contains(kind)) {
            // Every touch is undone within its frame (LAFAN1 walk4's hands brushing its hips take
            // up to 10 rounds of separation), or the frame holds the last untouched pose.
            assert!(r.self_collisions.is_empty(), "{name}: self-collisions {:?}", r.self_collisions);
            // A frame whose contact could not be separated holds the last pose; that stays rare.
            assert!(r.collision_held_frames * 100 <= r.frames, "{name}: {} frames held", r.collision_held_frames);
            // No joint-speed spikes: without the IK's smoothing the p99 joint acceleration on these
            // clips reached 770–8,880 rad/s² (chatter between the velocity limits); with it,
            // 100–860 over the full joint ranges, the most on the 120 Hz Xsens boxing clip, whose
            // punches the arms follow since the bone targets (GMR's method: 845 on the same clip).
            // Within the soft limits the IK keeps by default (90 % of each range), joints stop at
            // a limit sooner and more often: 103–1,076 (Xsens boxing 857 → 1,076, walk4 101 → 235).
            assert!(
                r.joints.p99_joint_acc_rad_per_sec2 <= 1100.0,
                "{name}: p99 joint acceleration {} rad/s²",
                r.joints.p99_joint_acc_rad_per_sec2
            );
        }
    }
}

/// Lying on the floor, the human's arm is under the body: the robot's thicker arm, pushed out of
/// the torso, goes into the floor; kneeling, its knee does. The IK lifts the limb out (mean
/// keypoint error 0.058 m, the pelvis at most 1.0 m/s up or down); lifting the whole robot instead
/// throws the pelvis up and down at 3 m/s and leaves it 0.16 m off its target.
#[test]
fn a_body_lying_down_stays_down_while_its_limbs_are_lifted_out_of_the_floor() {
    let robot = Robot::from_name("g1").unwrap();
    let path = understudy_testdata::shared_data().join("mocap/lafan1/CLIP_fallAndGetUp1_subject1_680_800.bvh");
    let human = read_bvh(&path, BvhOptions::default()).unwrap().motion;
    let preset = detect_preset(human.skeleton()).unwrap();
    let dt = human.fps().frame_time_secs();
    let run = |floor_tolerance_m: f64| {
        let mut map = RetargetMap::resolve("g1", &robot).unwrap();
        map.contact.floor_tolerance_m = floor_tolerance_m;
        let result = retarget(&robot, &map, &preset, &human).unwrap();
        let root = result.motion.root_pos();
        let rise = root.windows(2).map(|w| (w[1].z - w[0].z).abs() / dt).fold(0.0, f64::max);
        (result.report, rise)
    };
    let pelvis_error = |r: &understudy_retarget::QualityReport| {
        r.keypoint_errors.iter().find(|k| k.keypoint == "pelvis").map_or(f64::NAN, |k| k.mean_m)
    };
    let default = RetargetMap::resolve("g1", &robot).unwrap().contact.floor_tolerance_m;
    let (lifted_limbs, limb_rise) = run(default);
    let (lifted_body, body_rise) = run(f64::INFINITY);
    eprintln!(
        "keypoint error {:.3} m, pelvis {:.3} m, pelvis vertical speed ≤ {limb_rise:.2} m/s (whole-body lift only: {:.3} m, {:.3} m, {body_rise:.2} m/s)",
        lifted_limbs.keypoint_error_mean_m,
        pelvis_error(&lifted_limbs),
        lifted_body.keypoint_error_mean_m,
        pelvis_error(&lifted_body),
    );
    assert!(lifted_limbs.penetration_m <= 0.005, "penetration {} m", lifted_limbs.penetration_m);
    assert!(lifted_limbs.keypoint_error_mean_m <= 0.09, "keypoint error {} m", lifted_limbs.keypoint_error_mean_m);
    assert!(
        lifted_limbs.keypoint_error_mean_m + 0.04 <= lifted_body.keypoint_error_mean_m,
        "{} m against {} m with the whole-body lift alone",
        lifted_limbs.keypoint_error_mean_m,
        lifted_body.keypoint_error_mean_m
    );
    assert!(limb_rise <= 1.5, "the pelvis moves up or down at {limb_rise} m/s");
}
