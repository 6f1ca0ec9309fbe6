//! Every BVH clip in the shared public mocap set loads, with the right frame counts, units and axes.

use std::path::Path;

use understudy_formats::bvh::{BvhOptions, read_bvh};

/// Data rows per file (counted with `grep`), which the reader must trust over the headers.
const EXPECTED_ROWS: &[(&str, usize)] = &[
    ("Boxing_Toes.bvh", 3070),
    ("fallAndGetUp1_subject1.bvh", 5046),
    ("dataset-1_walk_normal_001.bvh", 195),
    ("01_01.bvh", 2752),
    ("60_12_scaled.bvh", 1690),
    ("walk.bvh", 132),
    ("251021_04_boxing_120Hz_cm_3DsMax.bvh", 4249),
];

fn name(path: &Path) -> String {
    path.file_name().unwrap().to_string_lossy().into_owned()
}

#[test]
fn every_shared_clip_loads_in_metres_z_up() {
    let files = understudy_testdata::mocap_files();
    assert!(files.len() >= 25, "expected the whole shared mocap set, found {}", files.len());
    for path in files {
        let clip = read_bvh(&path, BvhOptions::default()).unwrap_or_else(|e| panic!("{e}\nhint: {}", e.hint));
        assert!(
            !clip.warnings.iter().any(|w| w.contains("assuming cm")),
            "{}: units not detected: {:?}",
            name(&path),
            clip.warnings
        );
        let motion = &clip.motion;
        let bones = motion.bone_lengths(0);
        let joints = motion.skeleton().joints();
        let mut zero_length = Vec::new();
        for (joint, length) in joints.iter().zip(&bones) {
            // The link from a root to its first child is a translation (Bandai's joint_Root stays on
            // the floor while Hips walks away); every other link is a bone.
            let Some(parent) = joint.parent else { continue };
            if joints[parent].parent.is_none() {
                continue;
            }
            let reported = clip.warnings.iter().any(|w| w.contains(&joint.name));
            assert!(
                length.is_finite() && (*length < 1.0 || reported),
                "{}: bone {} is {length} m",
                name(&path),
                joint.name
            );
            if *length < 1e-6 && !joint.is_end_site {
                zero_length.push(joint.name.clone());
            }
        }
        assert!(zero_length.len() * 4 < joints.len(), "{}: zero-length bones {zero_length:?}", name(&path));
        let mut nonzero: Vec<f64> = bones.iter().copied().filter(|l| *l > 1e-6).collect();
        nonzero.sort_by(f64::total_cmp);
        let median = nonzero[nonzero.len() / 2];
        assert!(median > 0.01 && median < 0.4, "{}: median bone {median} m — units wrong?", name(&path));
        // Z-up: the head is above the feet when standing, so the vertical extent of the skeleton
        // over the first frames is person-sized (a fall clip is still > 0.3 m tall at its start).
        let (lo, hi) = (0..motion.skeleton().len())
            .filter(|&j| !joints[j].is_end_site)
            .map(|j| motion.position(0, j).z)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| (lo.min(z), hi.max(z)));
        eprintln!(
            "{}: {} frames at {} fps, {:.2} m tall, {:?}",
            name(&path),
            motion.frames(),
            motion.fps(),
            hi - lo,
            clip.rotation_orders
        );
        assert!(hi - lo > 0.3 && hi - lo < 2.3, "{}: vertical extent {} m at frame 0", name(&path), hi - lo);
        if let Some((_, rows)) = EXPECTED_ROWS.iter().find(|(n, _)| *n == name(&path)) {
            assert_eq!(motion.frames(), *rows, "{}", name(&path));
        }
    }
}

#[test]
fn header_mismatches_are_reported_and_the_rows_win() {
    let cmu = understudy_testdata::shared_data().join("mocap/cmu/Boxing_Toes.bvh");
    let clip = read_bvh(&cmu, BvhOptions::default()).unwrap();
    assert_eq!((clip.declared_frames, clip.motion.frames()), (3069, 3070));
    assert!(clip.warnings.iter().any(|w| w.contains("3069") && w.contains("3070")), "{:?}", clip.warnings);
}

#[test]
fn units_are_detected_per_file() {
    let data = understudy_testdata::shared_data();
    let metres = read_bvh(&data.join("mocap/cmu/60_12_scaled.bvh"), BvhOptions::default()).unwrap();
    assert_eq!(metres.metres_per_unit, 1.0);
    let centimetres = read_bvh(&data.join("mocap/lafan1/walk4_subject1.bvh"), BvhOptions::default()).unwrap();
    assert_eq!(centimetres.metres_per_unit, 0.01);
    assert_eq!(centimetres.motion.fps().get(), 30.0);
    // LAFAN1's rest pose has its bones along x: the height comes from the posed clip.
    let fall = read_bvh(&data.join("mocap/lafan1/fallAndGetUp1_subject1.bvh"), BvhOptions::default()).unwrap();
    assert_eq!(fall.metres_per_unit, 0.01);
    let cmu = read_bvh(&data.join("mocap/cmu/01_01.bvh"), BvhOptions::default()).unwrap();
    assert_eq!(cmu.metres_per_unit, understudy_formats::bvh::CMU_ASF_METRES_PER_UNIT);
}

#[test]
fn bandai_position_channels_do_not_double_bones() {
    let path = understudy_testdata::shared_data().join("mocap/bandai/dataset-1_walk_normal_001.bvh");
    let motion = read_bvh(&path, BvhOptions::default()).unwrap().motion;
    let skeleton = motion.skeleton();
    let hips = skeleton.index_of("Hips").unwrap();
    // Bandai's Hips carry the motion: about 0.9 m above the floor, not 1.8 m.
    let height = motion.position(0, hips).z;
    assert!(height > 0.8 && height < 1.0, "hips at {height} m");
    // Spine OFFSET is 15.7357 cm; with the position channel read as absolute the bone stays that long.
    let spine = skeleton.index_of("Spine").unwrap();
    let length = motion.bone_lengths(0)[spine];
    assert!((length - 0.157357).abs() < 1e-4, "spine {length} m");
}
