//! Reading any motion file the way every command does.

use std::path::Path;

use understudy_formats::any::{AnyMotion, Format, Loaded, ReadContext, detect, read_any};
use understudy_formats::bvh::{BvhOptions, Units};
use understudy_motion::Fps;
use understudy_robot::{Kinematics, Robot};

use crate::failure::Failure;
use crate::{BvhUnits, ReadArgs};

/// Stored body positions may differ from our forward kinematics by float32 rounding; more than
/// this means the file's body order or robot differs.
const BODY_POSITION_TOLERANCE_M: f64 = 1e-3;

/// A loaded motion and, for robot motion, its robot.
pub struct Input {
    pub loaded: Loaded,
    pub robot: Option<Robot>,
}

pub fn read(path: &Path, args: &ReadArgs) -> Result<Input, Failure> {
    let format = detect(path)?;
    if format == Format::Keyframes {
        return read_keyframes(path, args);
    }
    let needs_robot = format.is_robot() || format == Format::Native;
    let robot = if needs_robot { Some(Robot::from_name(&args.robot)?) } else { None };
    let no_names: Vec<String> = Vec::new();
    let csv_fps = Fps::new(args.input_fps).map_err(|e| Failure::new(e.to_string(), "--input-fps must be positive"))?;
    let units = match args.bvh_units {
        BvhUnits::Auto => Units::Auto,
        BvhUnits::Cm => Units::Centimetres,
        BvhUnits::M => Units::Metres,
        BvhUnits::Cmu => Units::Scale(understudy_formats::bvh::CMU_ASF_METRES_PER_UNIT),
    };
    let context = ReadContext {
        joints: robot.as_ref().map_or(&no_names[..], |r| &r.joint_names()[..]),
        bodies: robot.as_ref().map_or(&no_names[..], |r| &r.body_names()[..]),
        csv_fps,
        bvh: BvhOptions { units, ..BvhOptions::default() },
        body_model: args.body_model.as_deref(),
    };
    let mut loaded = read_any(path, format, &context)?;
    if let (Some(robot), AnyMotion::Robot(motion)) = (&robot, &loaded.motion) {
        robot.check_joint_names(motion.joint_names())?;
        if let Some(stored) = &loaded.kinematics {
            let worst = worst_body_position_error(robot, motion, &stored.body_pos);
            if worst > BODY_POSITION_TOLERANCE_M {
                let message = format!(
                    "{}: stored body positions differ from {}'s forward kinematics by up to {worst:.3} m",
                    path.display(),
                    robot.name()
                );
                if !loaded.names_checked {
                    return Err(Failure::new(
                        message,
                        "the file's body order or robot differs (Isaac Lab writes bodies breadth-first, MuJoCo depth-first); re-export it in MuJoCo order",
                    ));
                }
                loaded.warnings.push(message);
            }
        }
    }
    Ok(Input { loaded, robot })
}

/// Authored keyframes: robot keyframes name their robot (`examples/g1_wave.toml`), human ones do
/// not (`examples/human/*.toml`).
fn read_keyframes(path: &Path, args: &ReadArgs) -> Result<Input, Failure> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Failure::new(format!("cannot read {}: {e}", path.display()), "check the path"))?;
    let origin = path.display().to_string();
    let names_robot = text.parse::<toml::Table>().is_ok_and(|t| t.contains_key("robot"));
    let loaded = |motion| Loaded {
        format: Format::Keyframes,
        motion,
        kinematics: None,
        robot: None,
        names_checked: false,
        warnings: Vec::new(),
    };
    if names_robot {
        let clip = crate::keyframes::KeyframeClip::from_toml(&text, &origin)?;
        let robot = Robot::from_name(if clip.robot.is_empty() { &args.robot } else { &clip.robot })?;
        let motion = clip.sample(&robot)?;
        Ok(Input { loaded: loaded(AnyMotion::Robot(motion)), robot: Some(robot) })
    } else {
        let motion = crate::human_example::HumanKeyframes::from_toml(&text, &origin)?.sample()?;
        Ok(Input { loaded: loaded(AnyMotion::Human(motion)), robot: None })
    }
}

/// Largest distance between stored body positions and our forward kinematics of the same frames.
pub fn worst_body_position_error(
    robot: &Robot,
    motion: &understudy_motion::RobotMotion,
    stored: &[understudy_motion::Vec3],
) -> f64 {
    let mut kin = Kinematics::new(robot);
    let bodies = robot.body_names().len();
    let mut worst = 0.0_f64;
    for t in 0..motion.frames() {
        kin.set_configuration(&motion.root_pos()[t], &motion.root_quat()[t], motion.joint_pos_at(t));
        kin.forward();
        for b in 0..bodies {
            worst = worst.max((kin.body_pos(b) - stored[t * bodies + b]).norm());
        }
    }
    worst
}
