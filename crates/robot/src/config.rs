//! The robot config file (TOML), as typed data. See `robots/g1.toml` for an annotated example.

use std::collections::BTreeMap;
use std::path::PathBuf;

use serde::Deserialize;

use crate::RobotError;

/// A robot as declared in its TOML file. [`crate::Robot::load`] validates it into a [`crate::Robot`].
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotConfig {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub model: ModelSource,
    pub sim: SimConfig,
    pub floor: FloorConfig,
    pub actuation: Actuation,
    pub motor_groups: Vec<MotorGroup>,
    pub default_root: DefaultRoot,
    /// In actuator (and qpos) order.
    pub joints: Vec<JointConfig>,
    /// Role (`left_foot`, `right_hand`, …) → body name.
    #[serde(default)]
    pub end_effectors: BTreeMap<String, String>,
    /// Group name → joint names.
    #[serde(default)]
    pub joint_groups: BTreeMap<String, Vec<String>>,
    /// Group name → body names.
    #[serde(default)]
    pub body_groups: BTreeMap<String, Vec<String>>,
    /// How to mirror a motion left↔right (absent: the robot cannot be mirrored).
    #[serde(default)]
    pub mirror: Option<MirrorConfig>,
}

/// Left–right mirror table: reflecting a motion across the robot's sagittal (x–z) plane swaps each
/// pair and negates the joints whose axes the reflection reverses (rolls and yaws).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MirrorConfig {
    /// `[left, right]` joint names.
    pub pairs: Vec<[String; 2]>,
    /// Joints whose angle changes sign under the reflection (after swapping).
    pub negate: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelSource {
    /// Folder of the MJCF and its meshes; relative paths are under the deps folder.
    pub asset_dir: PathBuf,
    /// MJCF file inside `asset_dir`.
    pub mjcf: PathBuf,
    /// The body carrying the floating base joint.
    pub root_body: String,
    /// The body whose pose anchors tracking.
    pub anchor_body: String,
    /// Default class of the render-only geoms, left out of the physics model.
    #[serde(default = "default_visual_class")]
    pub visual_class: String,
}

fn default_visual_class() -> String {
    "visual".into()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimConfig {
    pub timestep_secs: f64,
    /// MuJoCo integrator name: `euler`, `rk4`, `implicit` or `implicitfast`.
    pub integrator: String,
    /// MuJoCo solver keyword: `PGS`, `CG` or `Newton`.
    pub solver: String,
    pub iterations: u32,
    pub ls_iterations: u32,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorConfig {
    /// Sliding friction coefficient of the floor and the feet.
    pub friction: f64,
    /// Collision geoms of the feet, by exact name.
    #[serde(default)]
    pub foot_geoms: Vec<String>,
    pub foot_condim: u32,
}

/// How motor parameters become PD gains (see the formulas in `robots/g1.toml`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuation {
    pub natural_frequency_hz: f64,
    pub damping_ratio: f64,
    pub action_scale_effort_fraction: f64,
    pub soft_limit_fraction: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorGroup {
    pub name: String,
    pub armature_kg_m2: f64,
    pub effort_limit_nm: f64,
    pub velocity_limit_rad_per_sec: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DefaultRoot {
    pub pos_m: [f64; 3],
    pub quat_wxyz: [f64; 4],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    pub name: String,
    /// Name of a [`MotorGroup`].
    pub motor: String,
    pub range_rad: [f64; 2],
    /// Position in the default standing pose; 0 when omitted.
    #[serde(default)]
    pub default_rad: f64,
}

impl RobotConfig {
    /// Parses a config; `origin` names it in errors (a path, or `built-in g1`).
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, RobotError> {
        toml::from_str(text)
            .map_err(|e| RobotError::InvalidConfig { origin: origin.to_owned(), message: e.to_string() })
    }

    /// A built-in robot by name, or a TOML file by path.
    pub fn resolve(name_or_path: &str) -> Result<Self, RobotError> {
        if let Some((_, text)) = crate::BUILTIN_ROBOTS.iter().find(|(name, _)| *name == name_or_path) {
            return Self::from_toml(text, &format!("built-in {name_or_path}"));
        }
        let path = PathBuf::from(name_or_path);
        if path.extension().is_some_and(|e| e == "toml") || path.is_file() {
            let text = std::fs::read_to_string(&path)
                .map_err(|source| RobotError::ReadConfig { path: path.clone(), source })?;
            return Self::from_toml(&text, &path.display().to_string());
        }
        Err(RobotError::UnknownRobot {
            name: name_or_path.to_owned(),
            known: crate::BUILTIN_ROBOTS.iter().map(|(n, _)| (*n).to_owned()).collect(),
        })
    }

    pub fn motor(&self, name: &str) -> Option<&MotorGroup> {
        self.motor_groups.iter().find(|m| m.name == name)
    }
}

impl Actuation {
    /// ω = 2π·f, rad/s.
    pub fn natural_frequency_rad_per_sec(&self) -> f64 {
        2.0 * std::f64::consts::PI * self.natural_frequency_hz
    }

    /// kp = armature · ω², N·m/rad.
    pub fn stiffness(&self, motor: &MotorGroup) -> f64 {
        motor.armature_kg_m2 * self.natural_frequency_rad_per_sec().powi(2)
    }

    /// kd = 2 · ζ · armature · ω, N·m·s/rad.
    pub fn damping(&self, motor: &MotorGroup) -> f64 {
        2.0 * self.damping_ratio * motor.armature_kg_m2 * self.natural_frequency_rad_per_sec()
    }

    /// Action scale = fraction · effort / kp, rad per unit action.
    pub fn action_scale(&self, motor: &MotorGroup) -> f64 {
        self.action_scale_effort_fraction * motor.effort_limit_nm / self.stiffness(motor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn g1_gains_match_the_mjlab_table() {
        let config = RobotConfig::resolve("g1").unwrap();
        // (motor, kp, kd, scale) from shared/reference/g1.md.
        let table = [
            ("5020", 14.25, 0.907, 0.439),
            ("7520-14", 40.18, 2.558, 0.548),
            ("7520-22", 99.10, 6.309, 0.351),
            ("4010", 16.78, 1.068, 0.075),
            ("2x5020", 28.50, 1.814, 0.439),
        ];
        for (name, kp, kd, scale) in table {
            let motor = config.motor(name).unwrap();
            let a = &config.actuation;
            assert!((a.stiffness(motor) - kp).abs() < 0.01, "{name} kp {}", a.stiffness(motor));
            assert!((a.damping(motor) - kd).abs() < 0.001, "{name} kd {}", a.damping(motor));
            assert!((a.action_scale(motor) - scale).abs() < 0.001, "{name} scale {}", a.action_scale(motor));
        }
    }

    #[test]
    fn unknown_keys_are_refused_with_the_origin() {
        let err = RobotConfig::from_toml("name = 'x'\nbogus = 1\n", "my.toml").unwrap_err();
        let text = err.to_string();
        assert!(text.contains("my.toml"), "{text}");
    }

    #[test]
    fn unknown_robot_lists_the_known_ones() {
        let err = RobotConfig::resolve("h1").unwrap_err();
        assert!(err.hint().contains("g1"));
    }
}
