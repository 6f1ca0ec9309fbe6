//! Robot forward-kinematics throughput (frames/s) against raw MuJoCo:
//! `cargo bench -p understudy-robot --bench kinematics`.
//!
//! * floor — `mj_kinematics` on a prepared `qpos`, nothing else;
//! * `Kinematics::forward` — write the configuration, `mj_kinematics` + `mj_comPos`, read every body;
//! * `Kinematics::derive` — everything a motion npz needs per frame (finite differences, `qvel`,
//!   `mj_comVel`, body velocities).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput};
use understudy_motion::{Fps, Quat, RobotMotion, Vec3};
use understudy_robot::{Kinematics, Robot};

const FRAMES: usize = 500;

fn motion(robot: &Robot) -> RobotMotion {
    let default = robot.default_joint_pos();
    let mut joint_pos = Vec::with_capacity(FRAMES * default.len());
    for t in 0..FRAMES {
        joint_pos.extend(default.iter().enumerate().map(|(j, d)| d + 0.2 * (0.05 * t as f64 + j as f64).sin()));
    }
    let root: Vec<Vec3> = (0..FRAMES).map(|t| Vec3::new(0.01 * t as f64, 0.0, 0.76)).collect();
    let quat: Vec<Quat> = (0..FRAMES).map(|t| Quat::from_euler_angles(0.0, 0.0, 0.01 * t as f64)).collect();
    RobotMotion::new(Fps::new(50.0).expect("fps"), robot.joint_names().clone(), root, quat, joint_pos).expect("motion")
}

fn time_per_frame(reps: usize, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    for _ in 0..reps {
        f();
    }
    start.elapsed().as_secs_f64() / (reps * FRAMES) as f64
}

fn main() {
    let robot = Robot::from_name("g1").expect("run `cargo xtask setup` first");
    let clip = motion(&robot);
    let qpos: Vec<Vec<f64>> = (0..FRAMES)
        .map(|t| {
            let mut kin = Kinematics::new(&robot);
            kin.set_configuration(&clip.root_pos()[t], &clip.root_quat()[t], clip.joint_pos_at(t));
            kin.qpos().to_vec()
        })
        .collect();
    let model = robot.model();
    let mut data = model.make_data();
    let bodies = robot.body_names().len();

    let mut raw = || {
        for q in &qpos {
            data.qpos_mut().copy_from_slice(q);
            data.kinematics();
            black_box(data.xpos()[bodies]);
        }
    };
    let mut kin = Kinematics::new(&robot);
    let mut ours = || {
        for t in 0..FRAMES {
            kin.set_configuration(&clip.root_pos()[t], &clip.root_quat()[t], clip.joint_pos_at(t));
            kin.forward();
            for b in 0..bodies {
                black_box(kin.body_pos(b));
                black_box(kin.body_quat(b));
            }
        }
    };
    let mut derive_kin = Kinematics::new(&robot);

    let mut criterion = Criterion::default().sample_size(20).configure_from_args();
    let mut group = criterion.benchmark_group("g1_fk");
    group.throughput(Throughput::Elements(FRAMES as u64));
    group.bench_function("floor_mj_kinematics", |b| b.iter(&mut raw));
    group.bench_function("kinematics_forward", |b| b.iter(&mut ours));
    group.bench_function("derive_body_kinematics", |b| b.iter(|| black_box(derive_kin.derive(&clip).expect("derive"))));
    group.finish();

    let reps = 20;
    let floor = time_per_frame(reps, &mut raw);
    let forward = time_per_frame(reps, &mut ours);
    let mut derive_again = Kinematics::new(&robot);
    let derive = time_per_frame(reps, || {
        black_box(derive_again.derive(&clip).expect("derive"));
    });
    println!("\n{:<28} {:>12} {:>10}", "G1, one core", "frames/s", "× floor");
    for (name, secs) in
        [("raw mj_kinematics (floor)", floor), ("Kinematics::forward", forward), ("Kinematics::derive", derive)]
    {
        println!("{name:<28} {:>12.0} {:>10.2}", 1.0 / secs, secs / floor);
    }
}
