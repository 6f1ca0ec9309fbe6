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
            "{name:<40} {:>5} fr {:>4} fps {:<13} margin {:>6.3} speed/limit {:>5.2} kp err {:.3}/{:.3} m pen {:.4} contact {:.2} slide {:.3} m/s float {:.3} m it {:.1} held {}",
            r.frames,
            r.fps,
            r.preset,
            r.joint_limit_margin_rad,
            r.max_speed_to_limit,
            r.keypoint_error_mean_m,
            r.keypoint_error_max_m,
            r.penetration_m,
            r.foot_contact_fraction,
            r.foot_slide_median_m_per_sec,
            r.foot_float_median_m,
            r.ik_iterations_per_frame,
            r.collision_held_frames
        );
        assert_eq!(result.motion.frames(), human.frames(), "{name}");
        assert!(r.joint_limit_margin_rad >= -1e-9, "{name}: {} outside its range", r.tightest_joint);
        assert!(
            r.max_speed_to_limit <= 1.0 + 1e-6,
            "{name}: a joint exceeds its velocity limit ({})",
            r.max_speed_to_limit
        );
        assert!(r.penetration_m <= 0.005, "{name}: penetration {} m", r.penetration_m);
        assert!(
            r.foot_slide_median_m_per_sec <= 0.02,
            "{name}: feet slide {} m/s in contact",
            r.foot_slide_median_m_per_sec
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
            // 170–670.
            assert!(
                r.p99_joint_acc_rad_per_sec2 <= 800.0,
                "{name}: p99 joint acceleration {} rad/s²",
                r.p99_joint_acc_rad_per_sec2
            );
        }
    }
}
