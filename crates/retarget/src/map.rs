//! A retarget mapping (canonical keypoints → robot), as data: see `crates/retarget/maps/g1.toml`.

use serde::Deserialize;
use understudy_motion::{Quat, Vec3};
use understudy_robot::{Kinematics, Robot};

use crate::IkConfig;
use crate::contact::{ContactConfig, ContactPoint};
use crate::preset::KEYPOINTS;

/// IK stages (GMR's two-stage scheme).
pub const STAGES: usize = 2;

const BUILTIN: &[(&str, &str)] = &[("g1", include_str!("../maps/g1.toml"))];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RetargetMapConfig {
    pub robot: String,
    #[serde(default)]
    pub ik: IkConfig,
    #[serde(default)]
    pub scaling: Scaling,
    #[serde(default)]
    pub contact: ContactConfig,
    pub keypoints: Vec<KeypointConfig>,
    #[serde(default)]
    pub frames: Vec<FrameConfig>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeypointConfig {
    /// A canonical keypoint name ([`KEYPOINTS`]).
    pub name: String,
    pub body: String,
    /// The point in the body frame, metres (default: the body origin).
    #[serde(default)]
    pub point_m: [f64; 3],
    /// Position weight per IK stage.
    pub weights: [f64; STAGES],
    /// Weight per IK stage of the bone from this keypoint's parent ([`KEYPOINT_PARENTS`]) to it:
    /// the robot's bone pointing along the human's, its residual measured at the robot's bone
    /// length (default 0: none).
    /// Position targets alone let the IK trade limb directions for reach where the human's
    /// proportions differ from the robot's; a bone target keeps the limb pointing the same way.
    #[serde(default)]
    pub bone_weights: [f64; STAGES],
    /// Per-body factor on the stature ratio (uniform scaling), default 1.
    #[serde(default = "one")]
    pub scale: f64,
}

fn one() -> f64 {
    1.0
}

/// How human keypoints become robot targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scaling {
    /// GMR's scheme with a measured height: `p' = p'_pelvis + f_k · r · (p − p_pelvis)`, `r` the
    /// robot's stature over the human's, both measured the same way on the keypoints.
    #[default]
    Uniform,
    /// The human's bone directions with the robot's bone lengths: every target is at the robot's
    /// own distance from its parent keypoint.
    Chain,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameConfig {
    pub body: String,
    /// Keypoints `[from, to]` giving the primary axis.
    pub primary: [String; 2],
    pub primary_axis: Axis,
    /// Keypoints `[from, to]` giving the secondary direction.
    pub secondary: [String; 2],
    pub secondary_axis: Axis,
    /// Keypoints giving the secondary direction instead on a skeleton where `secondary` lies
    /// within [`MIN_SECONDARY_ANGLE_DEG`] of the primary axis over most of the clip (a pelvis
    /// joint level with the hips).
    #[serde(default)]
    pub secondary_fallback: Option<[String; 2]>,
    /// Orientation weight per IK stage.
    pub weights: [f64; STAGES],
}

/// A frame's secondary direction closer than this (degrees, median over the clip) to its
/// primary axis fixes the rotation about it too poorly; the frame's fallback is used.
pub const MIN_SECONDARY_ANGLE_DEG: f64 = 20.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

/// A mapping validated against a robot.
#[derive(Debug, Clone)]
pub struct RetargetMap {
    pub ik: IkConfig,
    pub scaling: Scaling,
    pub contact: ContactConfig,
    /// Left ankle, left toe, right ankle, right toe, with their flat-foot heights.
    pub contact_points: [ContactPoint; 4],
    /// Per canonical keypoint ([`KEYPOINTS`] order): robot body, point in it, weights.
    pub keypoints: Vec<(usize, Vec3, [f64; STAGES])>,
    /// Per canonical keypoint, the weight per stage of the bone from its parent (see
    /// `KeypointConfig::bone_weights`).
    pub bone_weights: Vec<[f64; STAGES]>,
    /// Per canonical keypoint, its factor on the stature ratio.
    pub scale_factors: Vec<f64>,
    /// [`stature`] of the robot's keypoints.
    pub stature_m: f64,
    /// Robot distance from each keypoint to its parent in [`KEYPOINT_PARENTS`], at the zero pose.
    pub bone_lengths_m: Vec<f64>,
    pub frames: Vec<Frame>,
}

/// An orientation target built from keypoints.
#[derive(Debug, Clone)]
pub struct Frame {
    pub body: usize,
    pub primary: [usize; 2],
    pub primary_axis: Axis,
    pub secondary: [usize; 2],
    pub secondary_axis: Axis,
    pub weights: [f64; STAGES],
    /// `R_body⁻¹ · R_constructed` on the robot at the zero pose: target `R_body = R_constructed · offset⁻¹`.
    pub offset: Quat,
    /// The secondary keypoints and offset used where `secondary` is too close to the primary.
    pub fallback: Option<([usize; 2], Quat)>,
}

impl Frame {
    /// This frame with its fallback secondary in place of the secondary (itself without one).
    pub fn with_fallback(&self) -> Self {
        match self.fallback {
            Some((secondary, offset)) => Self { secondary, offset, fallback: None, ..self.clone() },
            None => self.clone(),
        }
    }
}

/// Parent of each canonical keypoint in the chain used for scaling (`None`: the root).
pub const KEYPOINT_PARENTS: [Option<usize>; 18] = [
    None,     // pelvis
    Some(0),  // left_hip
    Some(1),  // left_knee
    Some(2),  // left_ankle
    Some(3),  // left_toe
    Some(0),  // right_hip
    Some(5),  // right_knee
    Some(6),  // right_ankle
    Some(7),  // right_toe
    Some(0),  // chest
    Some(9),  // neck
    Some(10), // head
    Some(9),  // left_shoulder
    Some(12), // left_elbow
    Some(13), // left_wrist
    Some(9),  // right_shoulder
    Some(15), // right_elbow
    Some(16), // right_wrist
];

/// A height-like measure that needs no standing pose: mean leg (hip→knee→ankle) plus the trunk
/// (pelvis→chest→neck→head), from bone lengths in [`KEYPOINT_PARENTS`] order.
pub fn stature(bone_lengths_m: &[f64]) -> f64 {
    let leg = 0.5 * (bone_lengths_m[2] + bone_lengths_m[3] + bone_lengths_m[6] + bone_lengths_m[7]);
    leg + bone_lengths_m[9] + bone_lengths_m[10] + bone_lengths_m[11]
}

fn keypoint_index(name: &str) -> Result<usize, String> {
    KEYPOINTS.iter().position(|k| *k == name).ok_or_else(|| format!("`{name}` is not a canonical keypoint"))
}

/// Orthonormal frame whose `primary_axis` is along `primary` and whose `secondary_axis` is as close
/// to `secondary` as orthogonality allows. `None` when the two are (nearly) parallel.
pub fn construct_frame(primary: Vec3, primary_axis: Axis, secondary: Vec3, secondary_axis: Axis) -> Option<Quat> {
    let a = primary.try_normalize(1e-9)?;
    let b = (secondary - a * a.dot(&secondary)).try_normalize(1e-6)?;
    let c = a.cross(&b);
    // Columns x, y, z of the rotation, placed by axis; the third completes a right-handed frame.
    let mut columns = [Vec3::zeros(); 3];
    let index = |axis: Axis| match axis {
        Axis::X => 0,
        Axis::Y => 1,
        Axis::Z => 2,
    };
    let (i, j) = (index(primary_axis), index(secondary_axis));
    if i == j {
        return None;
    }
    let k = 3 - i - j;
    columns[i] = a;
    columns[j] = b;
    // (i, j, k) cyclic → k = i × j; otherwise k = j × i.
    columns[k] = if (i + 1) % 3 == j { c } else { -c };
    let matrix = nalgebra::Matrix3::from_columns(&columns);
    Some(Quat::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(matrix)))
}

impl RetargetMap {
    /// A built-in map by robot name, or a TOML file by path.
    pub fn resolve(name_or_path: &str, robot: &Robot) -> Result<Self, String> {
        let (text, origin) = match BUILTIN.iter().find(|(n, _)| *n == name_or_path) {
            Some((_, text)) => ((*text).to_owned(), format!("built-in map {name_or_path}")),
            None => (
                std::fs::read_to_string(name_or_path)
                    .map_err(|e| format!("cannot read retarget map {name_or_path}: {e}"))?,
                name_or_path.to_owned(),
            ),
        };
        let config: RetargetMapConfig = toml::from_str(&text).map_err(|e| format!("{origin}: {e}"))?;
        Self::build(config, robot).map_err(|e| format!("{origin}: {e}"))
    }

    pub fn build(config: RetargetMapConfig, robot: &Robot) -> Result<Self, String> {
        let body =
            |name: &str| robot.body_index(name).ok_or_else(|| format!("robot `{}` has no body `{name}`", robot.name()));
        let mut keypoints = vec![None; KEYPOINTS.len()];
        let mut scale_factors = vec![1.0; KEYPOINTS.len()];
        let mut bone_weights = vec![[0.0; STAGES]; KEYPOINTS.len()];
        for k in &config.keypoints {
            let index = keypoint_index(&k.name)?;
            keypoints[index] = Some((body(&k.body)?, Vec3::from(k.point_m), k.weights));
            scale_factors[index] = k.scale;
            if k.bone_weights.iter().any(|w| *w > 0.0) && KEYPOINT_PARENTS[index].is_none() {
                return Err(format!("keypoint `{}` has no parent, so no bone to weigh", k.name));
            }
            bone_weights[index] = k.bone_weights;
        }
        let keypoints: Vec<(usize, Vec3, [f64; STAGES])> = keypoints
            .into_iter()
            .enumerate()
            .map(|(i, k)| k.ok_or_else(|| format!("keypoint `{}` is not placed on the robot", KEYPOINTS[i])))
            .collect::<Result<_, _>>()?;

        // Robot keypoints at the zero pose give bone lengths and frame offsets.
        let mut kin = Kinematics::new(robot);
        let zeros = vec![0.0; robot.joints().len()];
        kin.set_configuration(&robot.default_root_pos(), &Quat::identity(), &zeros);
        kin.forward();
        let at: Vec<Vec3> = keypoints.iter().map(|(b, p, _)| kin.body_pos(*b) + kin.body_quat(*b) * p).collect();
        let bone_lengths_m: Vec<f64> =
            KEYPOINT_PARENTS.iter().enumerate().map(|(i, p)| p.map_or(0.0, |p| (at[i] - at[p]).norm())).collect();
        let stature_m = stature(&bone_lengths_m);
        // Flat-foot heights: each foot keypoint above the lowest point of its own body at the zero pose.
        let point = |keypoint: usize| -> ContactPoint {
            let sole = kin.lowest_collision_point_of(Some(keypoints[keypoint].0));
            ContactPoint { keypoint, flat_height_m: at[keypoint].z - sole }
        };
        let contact_points = [point(3), point(4), point(7), point(8)];
        let frames = config
            .frames
            .iter()
            .map(|f| {
                let pick = |pair: &[String; 2]| -> Result<[usize; 2], String> {
                    Ok([keypoint_index(&pair[0])?, keypoint_index(&pair[1])?])
                };
                let (primary, secondary) = (pick(&f.primary)?, pick(&f.secondary)?);
                let body = body(&f.body)?;
                let offset = |secondary: [usize; 2]| -> Result<Quat, String> {
                    let constructed = construct_frame(
                        at[primary[1]] - at[primary[0]],
                        f.primary_axis,
                        at[secondary[1]] - at[secondary[0]],
                        f.secondary_axis,
                    )
                    .ok_or_else(|| format!("frame of `{}` is degenerate on the robot", f.body))?;
                    Ok(kin.body_quat(body).inverse() * constructed)
                };
                let fallback = match &f.secondary_fallback {
                    Some(pair) => {
                        let keys = pick(pair)?;
                        Some((keys, offset(keys)?))
                    }
                    None => None,
                };
                Ok(Frame {
                    body,
                    primary,
                    primary_axis: f.primary_axis,
                    secondary,
                    secondary_axis: f.secondary_axis,
                    weights: f.weights,
                    offset: offset(secondary)?,
                    fallback,
                })
            })
            .collect::<Result<_, String>>()?;
        Ok(Self {
            ik: config.ik,
            scaling: config.scaling,
            contact: config.contact,
            contact_points,
            keypoints,
            bone_weights,
            scale_factors,
            stature_m,
            bone_lengths_m,
            frames,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constructed_frames_are_right_handed() {
        let q = construct_frame(Vec3::new(0.0, 2.0, 0.0), Axis::Y, Vec3::new(0.3, 0.0, 1.0), Axis::Z).unwrap();
        // y along the primary, z the secondary made orthogonal, x = y × z.
        assert!((q * Vec3::y() - Vec3::y()).norm() < 1e-12);
        let z = Vec3::new(0.3, 0.0, 1.0).normalize();
        assert!((q * Vec3::z() - z).norm() < 1e-12);
        assert!((q * Vec3::x() - Vec3::y().cross(&z)).norm() < 1e-12);
        let p = construct_frame(Vec3::x(), Axis::X, Vec3::new(0.0, 0.0, 1.0), Axis::Z).unwrap();
        assert!(p.angle() < 1e-12);
        assert!(construct_frame(Vec3::x(), Axis::X, Vec3::x(), Axis::Z).is_none());
    }
}
