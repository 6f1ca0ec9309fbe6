//! IK speed: `cargo bench -p understudy-retarget --bench ik` — frames/s of warm-started IK on every
//! body of the G1, against the floor of one forward kinematics plus the Jacobians it needs.

use std::hint::black_box;
use std::time::Instant;

use understudy_motion::{Quat, Vec3};
use understudy_retarget::{BodyTarget, IkConfig, IkSolver};
use understudy_robot::{Kinematics, Robot};

const FRAMES: usize = 300;

fn main() {
    let robot = Robot::from_name("g1").expect("run `cargo xtask setup` first");
    let bodies = robot.body_names().len();
    let default = robot.default_joint_pos();
    let dt = 1.0 / 30.0;
    let mut kin = Kinematics::new(&robot);
    let frames: Vec<Vec<BodyTarget>> = (0..FRAMES)
        .map(|f| {
            let t = f as f64 * dt;
            let joints: Vec<f64> =
                default.iter().enumerate().map(|(j, d)| d + 0.3 * (1.5 * t + j as f64).sin()).collect();
            kin.set_configuration(&Vec3::new(0.3 * t, 0.0, 0.75), &Quat::from_euler_angles(0.0, 0.0, 0.2 * t), &joints);
            kin.forward();
            (0..bodies)
                .map(|b| BodyTarget::at_origin(b, Some((kin.body_pos(b), 1.0)), Some((kin.body_quat(b), 1.0))))
                .collect()
        })
        .collect();

    // Floor: per frame, one FK and one Jacobian per target body.
    let nv = robot.nv();
    let (mut jacp, mut jacr) = (vec![0.0; 3 * nv], vec![0.0; 3 * nv]);
    let start = Instant::now();
    let reps = 5;
    for _ in 0..reps {
        for _ in 0..FRAMES {
            kin.forward();
            for b in 0..bodies {
                kin.body_jacobian_into(b, &mut jacp, &mut jacr);
                black_box(&jacp);
            }
        }
    }
    let floor = start.elapsed().as_secs_f64() / (reps * FRAMES) as f64;

    let mut solver = IkSolver::new(&robot, IkConfig::default());
    let mut kin0 = Kinematics::new(&robot);
    kin0.set_configuration(&robot.default_root_pos(), &robot.default_root_quat(), &default);
    let start_qpos = kin0.qpos().to_vec();
    let mut iterations = 0;
    let start = Instant::now();
    for _ in 0..reps {
        let mut qpos = start_qpos.clone();
        let mut previous = qpos.clone();
        for (f, targets) in frames.iter().enumerate() {
            iterations += solver.solve(&mut qpos, (f > 0).then_some((&previous[..], dt)), targets).iterations;
            previous.copy_from_slice(&qpos);
        }
    }
    let ik = start.elapsed().as_secs_f64() / (reps * FRAMES) as f64;
    println!("{:<44} {:>10} {:>9}", "G1, 30 body targets, one core", "frames/s", "× floor");
    println!("{:<44} {:>10.0} {:>9.2}", "floor: FK + 30 Jacobians", 1.0 / floor, 1.0);
    println!(
        "{:<44} {:>10.0} {:>9.2}",
        format!("IK ({:.1} iterations/frame)", iterations as f64 / (reps * FRAMES) as f64),
        1.0 / ik,
        ik / floor
    );
}
