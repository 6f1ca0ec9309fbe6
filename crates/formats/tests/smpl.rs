//! SMPL-X forward kinematics on a small invented body model of the real schema (the licensed
//! models are never shipped), checked against hand-computed joint positions.

use std::f64::consts::FRAC_PI_2;
use std::path::{Path, PathBuf};

use understudy_formats::npz::NpzOut;
use understudy_formats::smpl::{BODY_JOINTS, BodyModel, SMPLX_BODY_PARENTS, read_amass, read_gvhmr};
use understudy_motion::Vec3;

/// Rest vertex (and, through an identity regressor, joint) positions of a stick person, metres, Z-up.
fn rest_joint(j: usize) -> Vec3 {
    let side = |left: bool| if left { 0.1 } else { -0.1 };
    match j {
        0 => Vec3::new(0.0, 0.0, 1.0),
        1 | 2 => Vec3::new(0.0, side(j == 1), 0.95),
        4 | 5 => Vec3::new(0.0, side(j == 4), 0.5),
        7 | 8 => Vec3::new(0.0, side(j == 7), 0.1),
        10 | 11 => Vec3::new(0.1, side(j == 10), 0.0),
        _ => Vec3::new(0.0, 0.0, 1.0 + 0.05 * j as f64),
    }
}

/// Writes the invented model: 22 vertices, identity `J_regressor` padded to 55 joints as in
/// SMPL-X, and one shape direction that stretches every vertex's height by 10 % per unit β₀.
fn write_model(dir: &Path) -> PathBuf {
    let vertices = BODY_JOINTS;
    let joints = 55;
    let betas = 2;
    let mut template = Vec::new();
    let mut shapedirs = vec![0.0; vertices * 3 * betas];
    for v in 0..vertices {
        let p = rest_joint(v);
        template.extend([p.x, p.y, p.z]);
        shapedirs[(v * 3 + 2) * betas] = 0.1 * p.z;
    }
    let mut regressor = vec![0.0; joints * vertices];
    for j in 0..joints {
        regressor[j * vertices + j.min(vertices - 1)] = 1.0;
    }
    let mut kintree = vec![0i64; 2 * joints];
    for j in 0..joints {
        kintree[j] = if j == 0 {
            4294967295
        } else if j < BODY_JOINTS {
            i64::from(SMPLX_BODY_PARENTS[j])
        } else {
            20
        };
        kintree[joints + j] = j as i64;
    }
    let path = dir.join("invented_smplx.npz");
    let mut out = NpzOut::new(&path);
    out.f64("v_template", &[vertices, 3], template)
        .f64("shapedirs", &[vertices, 3, betas], shapedirs)
        .f64("J_regressor", &[joints, vertices], regressor)
        .i64("kintree_table", &[2, joints], kintree);
    out.finish().unwrap();
    path
}

/// Two frames: rest pose, then the left hip turned 90° about z; translation (1, 2, 3) then (1, 2, 4).
fn poses() -> (Vec<f64>, Vec<f64>) {
    let mut axis_angles = vec![0.0; 2 * 3 * BODY_JOINTS];
    axis_angles[3 * BODY_JOINTS + 3 + 2] = FRAC_PI_2; // frame 1, joint 1 (left_hip), z component
    (axis_angles, vec![1.0, 2.0, 3.0, 1.0, 2.0, 4.0])
}

#[test]
fn amass_poses_match_hand_computed_joints() {
    let dir = understudy_testdata::scratch_dir("smpl_amass");
    let model = BodyModel::load(&write_model(&dir)).unwrap();
    let (axis_angles, trans) = poses();
    // AMASS SMPL-X: 165 values per frame, the body first.
    let mut poses_165 = vec![0.0; 2 * 165];
    for t in 0..2 {
        poses_165[t * 165..t * 165 + 66].copy_from_slice(&axis_angles[t * 66..(t + 1) * 66]);
    }
    let file = dir.join("clip.npz");
    let mut out = NpzOut::new(&file);
    out.f64("poses", &[2, 165], poses_165).f64("trans", &[2, 3], trans).f64("betas", &[16], vec![0.0; 16]).f64(
        "mocap_framerate",
        &[],
        vec![120.0],
    );
    out.finish().unwrap();

    let motion = read_amass(&file, &model).unwrap();
    assert_eq!((motion.frames(), motion.fps().get(), motion.skeleton().len()), (2, 120.0, 22));
    let knee = motion.skeleton().index_of("left_knee").unwrap();
    // Frame 0: pelvis = J0 + trans = (1, 2, 4); knee = pelvis + (J4 − J0) = (1, 2.1, 3.5).
    assert!((motion.position(0, 0) - Vec3::new(1.0, 2.0, 4.0)).norm() < 1e-12);
    assert!((motion.position(0, knee) - Vec3::new(1.0, 2.1, 3.5)).norm() < 1e-12);
    // Frame 1: hip at pelvis + (0, 0.1, −0.05) = (1, 2.1, 4.95); the thigh (0, 0, −0.45) does not
    // move under a rotation about z, so the knee is at (1, 2.1, 4.5).
    assert!((motion.position(1, knee) - Vec3::new(1.0, 2.1, 4.5)).norm() < 1e-12);
    // The foot offset (0.1, 0, −0.1) from the ankle does turn: x → y.
    let ankle = motion.skeleton().index_of("left_ankle").unwrap();
    let foot = motion.skeleton().index_of("left_foot").unwrap();
    let foot_from_ankle = motion.position(1, foot) - motion.position(1, ankle);
    assert!((foot_from_ankle - Vec3::new(0.0, 0.1, -0.1)).norm() < 1e-12, "{foot_from_ankle}");
    assert!((motion.orientation(1, foot).angle() - FRAC_PI_2).abs() < 1e-12);
}

#[test]
fn betas_stretch_the_rest_skeleton() {
    let dir = understudy_testdata::scratch_dir("smpl_betas");
    let model = BodyModel::load(&write_model(&dir)).unwrap();
    let tall = model.rest_joints(&[1.0]);
    // β₀ = 1 adds 10 % to every height: the pelvis goes from 1.0 to 1.1 m.
    assert!((tall[0].z - 1.1).abs() < 1e-12);
    assert!((tall[4].z - 0.55).abs() < 1e-12);
}

#[test]
fn gvhmr_y_up_becomes_z_up() {
    let dir = understudy_testdata::scratch_dir("smpl_gvhmr");
    let model = BodyModel::load(&write_model(&dir)).unwrap();
    let (axis_angles, _) = poses();
    let file = dir.join("gvhmr.npz");
    let mut out = NpzOut::new(&file);
    let orient: Vec<f64> = (0..2).flat_map(|t| axis_angles[t * 66..t * 66 + 3].to_vec()).collect();
    let body: Vec<f64> = (0..2).flat_map(|t| axis_angles[t * 66 + 3..(t + 1) * 66].to_vec()).collect();
    // In GVHMR's Y-up world a translation up by 0.5 m is +y.
    out.f64("world_global_orient", &[2, 3], orient)
        .f64("world_body_pose", &[2, 63], body)
        .f64("world_betas", &[2, 10], vec![0.0; 20])
        .f64("world_transl", &[2, 3], vec![0.0, 0.5, 0.0, 0.0, 0.5, 0.0])
        .i64("fps", &[], vec![30]);
    out.finish().unwrap();
    let motion = read_gvhmr(&file, &model).unwrap();
    assert_eq!(motion.fps().get(), 30.0);
    // Rest pelvis (0, 0, 1) in the source frame is y = 0 → its source "z" becomes −y in Z-up, and
    // the +0.5 m source y becomes +z.
    assert!((motion.position(0, 0) - Vec3::new(0.0, -1.0, 0.5)).norm() < 1e-12, "{}", motion.position(0, 0));
}

#[test]
fn a_file_that_is_not_a_body_model_says_so() {
    let dir = understudy_testdata::scratch_dir("smpl_bad_model");
    let path = dir.join("not_a_model.npz");
    let mut out = NpzOut::new(&path);
    out.f64("v_template", &[3, 3], vec![0.0; 9]);
    out.finish().unwrap();
    let err = BodyModel::load(&path).unwrap_err();
    assert!(err.to_string().contains("`shapedirs`"), "{err}");
    assert!(!err.hint.is_empty());
}
