use std::path::Path;

use serde::Serialize;
use understudy_robot::Robot;

use crate::failure::{Failure, Outcome};

#[derive(Serialize)]
struct RobotReport<'a> {
    robot: &'a str,
    description: &'a str,
    nq: usize,
    nv: usize,
    nu: usize,
    total_mass_kg: f64,
    timestep_secs: f64,
    control_hz_at_decimation_4: f64,
    bodies: &'a [String],
    joints: Vec<JointReport<'a>>,
    end_effectors: &'a std::collections::BTreeMap<String, String>,
    joint_groups: &'a std::collections::BTreeMap<String, Vec<String>>,
    body_groups: &'a std::collections::BTreeMap<String, Vec<String>>,
}

#[derive(Serialize)]
struct JointReport<'a> {
    name: &'a str,
    motor: &'a str,
    range_rad: [f64; 2],
    default_rad: f64,
    armature_kg_m2: f64,
    kp: f64,
    kd: f64,
    effort_limit_nm: f64,
    velocity_limit_rad_per_sec: f64,
    action_scale: f64,
}

pub fn show(name: &str, json: bool) -> Outcome {
    let robot = Robot::from_name(name)?;
    let config = robot.config();
    let timestep = robot.model().opt().timestep;
    let report = RobotReport {
        robot: robot.name(),
        description: &config.description,
        nq: robot.nq(),
        nv: robot.nv(),
        nu: robot.nu(),
        total_mass_kg: robot.total_mass_kg(),
        timestep_secs: timestep,
        control_hz_at_decimation_4: 1.0 / (4.0 * timestep),
        bodies: robot.body_names(),
        joints: robot
            .joints()
            .iter()
            .map(|j| JointReport {
                name: &j.name,
                motor: &j.motor,
                range_rad: j.range_rad,
                default_rad: j.default_rad,
                armature_kg_m2: j.armature_kg_m2,
                kp: j.stiffness,
                kd: j.damping,
                effort_limit_nm: j.effort_limit_nm,
                velocity_limit_rad_per_sec: j.velocity_limit_rad_per_sec,
                action_scale: j.action_scale,
            })
            .collect(),
        end_effectors: &config.end_effectors,
        joint_groups: &config.joint_groups,
        body_groups: &config.body_groups,
    };
    if json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::new(e.to_string(), ""))?;
        println!("{text}");
        return Ok(());
    }
    println!("robot {} — {}", report.robot, report.description);
    println!(
        "  nq {}  nv {}  nu {}  bodies {}  mass {:.2} kg",
        report.nq,
        report.nv,
        report.nu,
        report.bodies.len(),
        report.total_mass_kg
    );
    println!(
        "  physics step {} s, {} Hz control at decimation 4",
        report.timestep_secs, report.control_hz_at_decimation_4
    );
    println!();
    println!(
        "  {:<2} {:<28} {:>16} {:>8} {:<8} {:>7} {:>6} {:>6} {:>6} {:>6}",
        "#", "joint", "range rad", "default", "motor", "kp", "kd", "N·m", "rad/s", "scale"
    );
    for (i, j) in report.joints.iter().enumerate() {
        println!(
            "  {:<2} {:<28} {:>7.3} … {:>6.3} {:>8.3} {:<8} {:>7.2} {:>6.3} {:>6.0} {:>6.0} {:>6.3}",
            i,
            j.name,
            j.range_rad[0],
            j.range_rad[1],
            j.default_rad,
            j.motor,
            j.kp,
            j.kd,
            j.effort_limit_nm,
            j.velocity_limit_rad_per_sec,
            j.action_scale
        );
    }
    println!();
    let effectors: Vec<String> = report.end_effectors.iter().map(|(role, body)| format!("{role}={body}")).collect();
    println!("  end effectors: {}", effectors.join(", "));
    for (group, joints) in report.joint_groups {
        println!("  joint group {group}: {} joints", joints.len());
    }
    for (group, bodies) in report.body_groups {
        println!("  body group {group}: {}", bodies.join(", "));
    }
    println!("  bodies: {}", report.bodies.join(", "));
    Ok(())
}

pub fn mjcf(name: &str, output: &Path) -> Outcome {
    let robot = Robot::from_name(name)?;
    write_mjcf(&robot, output)?;
    println!("wrote {} ({} bytes): load it with MuJoCo as it is", output.display(), robot.mjcf().len());
    Ok(())
}

/// Writes the robot's composed MJCF, atomically.
pub fn write_mjcf(robot: &Robot, path: &Path) -> Outcome {
    understudy_formats::atomic::write_atomically(path, |w| std::io::Write::write_all(w, robot.mjcf().as_bytes()))?;
    Ok(())
}
