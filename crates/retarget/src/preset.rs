//! Skeleton families as data: a preset names, for each canonical keypoint, the joint of a skeleton
//! family that plays its part. Built-in presets live in `crates/retarget/presets/*.toml`; a user adds
//! a family by writing one more such file.

use std::collections::BTreeMap;

use serde::Deserialize;
use understudy_motion::Skeleton;

/// The canonical keypoints every preset maps, in this order.
pub const KEYPOINTS: [&str; 18] = [
    "pelvis",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_toe",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_toe",
    "chest",
    "neck",
    "head",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
];

/// Built-in presets, most specific first (detection takes the first that fits).
const BUILTIN: &[(&str, &str)] = &[
    ("reallusion", include_str!("../presets/reallusion.toml")),
    ("motionbuilder", include_str!("../presets/motionbuilder.toml")),
    ("bandai", include_str!("../presets/bandai.toml")),
    ("xsens", include_str!("../presets/xsens.toml")),
    ("optitrack", include_str!("../presets/optitrack.toml")),
    ("daz", include_str!("../presets/daz.toml")),
    ("lafan1", include_str!("../presets/lafan1.toml")),
    ("cmu_cgspeed", include_str!("../presets/cmu_cgspeed.toml")),
    ("smplx", include_str!("../presets/smplx.toml")),
    ("blazepose", include_str!("../presets/blazepose.toml")),
];

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SkeletonPreset {
    pub family: String,
    #[serde(default)]
    pub description: String,
    /// Canonical keypoint → joint name in the skeleton.
    pub keypoints: BTreeMap<String, String>,
}

/// Why no preset could be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PresetError {
    #[error("preset `{origin}` is not valid: {message}")]
    Invalid { origin: String, message: String },
    #[error("no skeleton preset fits this skeleton; closest is `{closest}`, which lacks {missing:?}")]
    NoMatch { closest: String, missing: Vec<String> },
}

impl PresetError {
    pub fn hint(&self) -> String {
        match self {
            Self::Invalid { .. } => "a preset maps every canonical keypoint (see crates/retarget/presets/lafan1.toml)".into(),
            Self::NoMatch { .. } => "write a preset TOML for this skeleton family (copy crates/retarget/presets/lafan1.toml, rename the joints) and pass it with --preset".into(),
        }
    }
}

impl SkeletonPreset {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, PresetError> {
        let preset: Self = toml::from_str(text)
            .map_err(|e| PresetError::Invalid { origin: origin.to_owned(), message: e.to_string() })?;
        if let Some(missing) = KEYPOINTS.iter().find(|k| !preset.keypoints.contains_key(**k)) {
            return Err(PresetError::Invalid {
                origin: origin.to_owned(),
                message: format!("keypoint `{missing}` is not mapped"),
            });
        }
        if let Some(extra) = preset.keypoints.keys().find(|k| !KEYPOINTS.contains(&k.as_str())) {
            return Err(PresetError::Invalid {
                origin: origin.to_owned(),
                message: format!("`{extra}` is not a canonical keypoint"),
            });
        }
        Ok(preset)
    }

    /// Every built-in preset.
    pub fn builtin() -> Vec<Self> {
        BUILTIN.iter().filter_map(|(name, text)| Self::from_toml(text, name).ok()).collect()
    }

    /// Joints this preset needs that `skeleton` lacks.
    pub fn missing_in(&self, skeleton: &Skeleton) -> Vec<String> {
        self.keypoints.values().filter(|joint| skeleton.index_of(joint).is_none()).cloned().collect()
    }

    /// Skeleton joint index of each canonical keypoint, in [`KEYPOINTS`] order.
    pub fn joint_indices(&self, skeleton: &Skeleton) -> Option<Vec<usize>> {
        KEYPOINTS.iter().map(|k| self.keypoints.get(*k).and_then(|j| skeleton.index_of(j))).collect()
    }
}

/// The first built-in preset whose joints all exist in `skeleton`.
pub fn detect_preset(skeleton: &Skeleton) -> Result<SkeletonPreset, PresetError> {
    let presets = SkeletonPreset::builtin();
    let mut closest: Option<(usize, &SkeletonPreset, Vec<String>)> = None;
    for preset in &presets {
        let missing = preset.missing_in(skeleton);
        if missing.is_empty() {
            return Ok(preset.clone());
        }
        if closest.as_ref().is_none_or(|(n, _, _)| missing.len() < *n) {
            closest = Some((missing.len(), preset, missing));
        }
    }
    let (_, preset, missing) = closest.ok_or(PresetError::NoMatch { closest: String::new(), missing: Vec::new() })?;
    Err(PresetError::NoMatch { closest: preset.family.clone(), missing })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_preset_is_valid() {
        for (name, text) in BUILTIN {
            SkeletonPreset::from_toml(text, name).unwrap();
        }
        assert_eq!(SkeletonPreset::builtin().len(), BUILTIN.len());
    }

    #[test]
    fn a_preset_missing_a_keypoint_is_refused() {
        let err = SkeletonPreset::from_toml("family = 'x'\n[keypoints]\npelvis = 'Hips'\n", "x.toml").unwrap_err();
        assert!(err.to_string().contains("left_hip"), "{err}");
    }
}
