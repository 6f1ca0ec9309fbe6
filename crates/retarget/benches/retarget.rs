//! Whole-clip retargeting speed, one thread: `cargo bench -p understudy-retarget --bench retarget`.
//! Prints frames/s per clip and the ratio to the floor of one FK plus one Jacobian per mapped body
//! per frame. Each figure is the fastest of three runs (the cores are shared).

use std::time::Instant;

use understudy_formats::bvh::{BvhOptions, read_bvh};
use understudy_retarget::{RetargetMap, detect_preset, retarget};
use understudy_robot::{Kinematics, Robot};

const CLIPS: &[&str] = &[
    "mocap/lafan1/walk4_subject1.bvh",
    "mocap/lafan1/dance1_subject1.bvh",
    "mocap/xsens/251021_04_boxing_120Hz_cm_3DsMax.bvh",
];

/// Timed runs per measurement; the fastest counts.
const ROUNDS: usize = 3;

fn main() {
    let robot = Robot::from_name("g1").expect("run `cargo xtask setup` first");
    let map = RetargetMap::resolve("g1", &robot).expect("built-in map");
    let data = understudy_testdata::shared_data();
    let nv = robot.nv();
    let mut kin = Kinematics::new(&robot);
    let (mut jacp, mut jacr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
    let bodies: Vec<usize> = map.keypoints.iter().map(|(b, _, _)| *b).collect();
    // Shared cores: each side is timed `ROUNDS` times and the fastest counts.
    let reps = 2000;
    let floor = (0..ROUNDS)
        .map(|_| {
            let start = Instant::now();
            for _ in 0..reps {
                kin.forward();
                for &b in &bodies {
                    kin.body_jacobian_into(b, &mut jacp, &mut jacr);
                }
            }
            start.elapsed().as_secs_f64() / reps as f64
        })
        .fold(f64::INFINITY, f64::min);
    println!("{:<40} {:>7} {:>10} {:>9} {:>8} {:>9}", "clip", "frames", "frames/s", "× floor", "it/frame", "err m");
    for clip in CLIPS {
        let human = read_bvh(&data.join(clip), BvhOptions::default()).expect("clip").motion;
        let preset = detect_preset(human.skeleton()).expect("preset");
        let mut per_frame = f64::INFINITY;
        let mut result = None;
        for _ in 0..ROUNDS {
            let start = Instant::now();
            result = Some(retarget(&robot, &map, &preset, &human).expect("retarget"));
            per_frame = per_frame.min(start.elapsed().as_secs_f64() / human.frames() as f64);
        }
        let result = result.expect("ROUNDS > 0");
        let name = clip.rsplit('/').next().unwrap_or(clip);
        println!(
            "{name:<40} {:>7} {:>10.0} {:>9.1} {:>8.1} {:>9.3}",
            human.frames(),
            1.0 / per_frame,
            per_frame / floor,
            result.report.ik_iterations_per_frame,
            result.report.keypoint_error_mean_m
        );
    }
}
