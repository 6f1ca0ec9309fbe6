//! Every skeleton family in the shared mocap set is recognised by its joint names.

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_retarget::{SkeletonPreset, detect_preset};

#[test]
fn every_shared_clip_matches_a_preset() {
    let mut families = std::collections::BTreeSet::new();
    for path in understudy_testdata::mocap_files() {
        let motion = read_bvh(&path, BvhOptions::default()).unwrap().motion;
        let preset = detect_preset(motion.skeleton()).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(preset.joint_indices(motion.skeleton()).is_some());
        families.insert(preset.family);
    }
    let expected = ["bandai", "cmu_cgspeed", "daz", "lafan1", "motionbuilder", "optitrack", "reallusion", "xsens"];
    assert_eq!(families.into_iter().collect::<Vec<_>>(), expected);
}

#[test]
fn an_unknown_skeleton_gets_the_closest_preset_and_what_it_lacks() {
    let path = understudy_testdata::shared_data().join("mocap/lafan1/walk4_subject1.bvh");
    let motion = read_bvh(&path, BvhOptions::default()).unwrap().motion;
    // Rename one joint: LAFAN1 minus `LeftToe`.
    let mut joints = motion.skeleton().joints().to_vec();
    let toe = joints.iter().position(|j| j.name == "LeftToe").unwrap();
    joints[toe].name = "LeftToeTip".into();
    let skeleton = understudy_motion::Skeleton::new(joints).unwrap();
    let err = detect_preset(&skeleton).unwrap_err();
    let text = err.to_string();
    assert!(text.contains("`lafan1`") && text.contains("LeftToe"), "{text}");
    assert!(err.hint().contains("preset"));
    assert!(SkeletonPreset::builtin().iter().any(|p| p.family == "smplx"));
}
