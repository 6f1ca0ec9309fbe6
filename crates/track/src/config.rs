//! The environment's configuration, as typed data. Every field has the published default (the seed
//! paper's where it defines one, BeyondMimic/mjlab's otherwise), so an empty TOML file is a valid
//! config; `EnvConfig::beyond_mimic()` selects BeyondMimic's observation and reward sets together.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::TrackError;

/// Which observation set the actor and critic see.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ObservationSet {
    /// The seed paper's: root-relative poses and velocities of every link, per-link tracking
    /// errors, the previous action; the critic adds the reference link poses.
    Seed,
    /// BeyondMimic's 160-dimensional actor / 286-dimensional critic.
    BeyondMimic,
}

/// Which reward the environment pays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RewardSet {
    Seed,
    BeyondMimic,
}

/// The frame the seed's "root-relative" quantities are expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RootFrame {
    /// Origin at the pelvis, rotated by the pelvis's heading (yaw) only, as in DeepMimic: the
    /// pelvis's tilt stays observable and rewarded.
    Heading,
    /// The full pelvis frame: the pelvis's own orientation is the identity by construction.
    Pelvis,
}

/// What an action is an offset from: each joint's PD target is `base + action_scale · a`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActionBase {
    /// The default pose (BeyondMimic's): the policy produces the whole motion.
    Default,
    /// The reference's joint positions at the frame the step is heading to: the policy learns the
    /// correction that keeps the robot up and on the reference, starting from the feed-forward
    /// pose. The exported graph adds the offset back, so a deployer still applies
    /// `default + scale · a`.
    Reference,
    /// The reference base plus what the PD controllers need to follow it: each joint's reference
    /// velocity times `kd / kp` (the controllers damp toward zero velocity, so a moving joint
    /// otherwise lags by `kd / kp · q̇`, 0.064 s on every G1 joint: 0.6 rad in a 10 rad/s punch),
    /// and for joints that carry no foot, gravity's torque on what they carry at the reference pose
    /// over `kp` (the G1's waist pitch holds the leaning torso of the boxing clip with up to 31 N·m
    /// on 28.5 N·m/rad: 1.1 rad of sag otherwise). What the legs hold depends on how the weight is
    /// shared between the feet, so that stays the policy's.
    Feedforward,
    /// The reference base plus the PD feed-forward of the reference's inverse dynamics, legs
    /// included: the joint torques that give the reference its accelerations (`M q̈ + c`, with
    /// the rotor inertia and joint damping) while the floor carries the body through the
    /// collision geoms the reference puts on it, the contact forces shared by a small conic
    /// program inside friction cones (feet in stance, and hands, knees or back when the motion
    /// lies on the floor). Each joint's torque, within its effort limit, over `kp` moves the
    /// target, so at the reference state the controllers exert exactly it.
    #[serde(rename = "inverse_dynamics")]
    InverseDynamics,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    pub observations: ObservationSet,
    pub reward: RewardSet,
    pub root_frame: RootFrame,
    pub action_base: ActionBase,
    /// Physics steps per control step (200 Hz physics, 50 Hz control).
    pub decimation: usize,
    /// Truncation: an episode ends after this long even without a failure.
    pub episode_secs: f64,
    pub seed_reward: SeedReward,
    pub beyond_mimic_reward: BeyondMimicReward,
    pub noise: NoiseConfig,
    pub init: InitNoise,
    pub termination: Termination,
    pub sampling: Sampling,
    pub randomization: Randomization,
    /// Masses added to bodies, e.g. 0.5 kg in a hand (the seed's loaded experiments).
    pub payload: Vec<Payload>,
    /// Pairs of body groups (or body names) whose contact the seed's contact penalty counts.
    pub forbidden_contacts: Vec<[String; 2]>,
    /// Bodies whose floor or self contact BeyondMimic's undesired-contact penalty ignores.
    pub contact_exempt_bodies: Vec<String>,
    /// A contact counts when its normal force exceeds this.
    pub contact_force_threshold_n: f64,
    /// Seed of every random draw; instance `i` draws from its own stream.
    pub seed: u64,
}

impl Default for EnvConfig {
    fn default() -> Self {
        Self {
            observations: ObservationSet::Seed,
            reward: RewardSet::Seed,
            root_frame: RootFrame::Heading,
            action_base: ActionBase::Default,
            decimation: 4,
            episode_secs: 10.0,
            seed_reward: SeedReward::default(),
            beyond_mimic_reward: BeyondMimicReward::default(),
            noise: NoiseConfig::default(),
            init: InitNoise::default(),
            termination: Termination::default(),
            sampling: Sampling::default(),
            randomization: Randomization::default(),
            payload: Vec::new(),
            forbidden_contacts: vec![
                ["arms".into(), "trunk".into()],
                ["arms".into(), "legs".into()],
                ["left_leg".into(), "right_leg".into()],
                ["left_arm".into(), "right_arm".into()],
            ],
            contact_exempt_bodies: vec![
                "left_ankle_roll_link".into(),
                "right_ankle_roll_link".into(),
                "left_wrist_yaw_link".into(),
                "right_wrist_yaw_link".into(),
            ],
            contact_force_threshold_n: 1.0,
            seed: 0,
        }
    }
}

impl EnvConfig {
    /// BeyondMimic's observation and reward sets, everything else as the default.
    pub fn beyond_mimic() -> Self {
        Self { observations: ObservationSet::BeyondMimic, reward: RewardSet::BeyondMimic, ..Self::default() }
    }

    /// For evaluation and tests: no observation noise, no start noise, no randomization, no pushes.
    pub fn without_noise(mut self) -> Self {
        self.noise.enabled = false;
        self.init = InitNoise::none();
        self.randomization = Randomization::none();
        self
    }

    /// Reads a TOML file; unknown keys and values out of their range are errors.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, TrackError> {
        let fail = |message: String| TrackError::Config { origin: origin.to_owned(), message };
        let config: Self = toml::from_str(text).map_err(|e| fail(e.to_string()))?;
        config.validate().map_err(fail)?;
        Ok(config)
    }

    /// Checks every number is one the environment can use; the message names the key.
    pub fn validate(&self) -> Result<(), String> {
        if self.decimation == 0 {
            return Err("`decimation` must be at least 1".into());
        }
        let open = f64::INFINITY;
        let mut ranges: Vec<(String, f64, f64, f64)> = vec![
            ("episode_secs".into(), self.episode_secs, 1e-3, open),
            ("contact_force_threshold_n".into(), self.contact_force_threshold_n, 0.0, open),
            ("sampling.bin_secs".into(), self.sampling.bin_secs, 1e-3, open),
            ("sampling.alpha".into(), self.sampling.alpha, 1e-12, 1.0),
            ("sampling.uniform_ratio".into(), self.sampling.uniform_ratio, 0.0, open),
            ("sampling.kernel_lambda".into(), self.sampling.kernel_lambda, 0.0, 1.0),
            ("init.joint_pos_rad".into(), self.init.joint_pos_rad, 0.0, open),
        ];
        let triples = [
            ("init.root_pos_m", self.init.root_pos_m),
            ("init.root_rot_rad", self.init.root_rot_rad),
            ("init.root_lin_vel", self.init.root_lin_vel),
            ("init.root_ang_vel", self.init.root_ang_vel),
        ];
        for (key, values) in triples {
            ranges.extend(values.iter().map(|&v| (key.to_owned(), v, 0.0, open)));
        }
        let thresholds = [
            ("termination.anchor_height_m", self.termination.anchor_height_m),
            ("termination.anchor_tilt", self.termination.anchor_tilt),
            ("termination.end_effector_height_m", self.termination.end_effector_height_m),
            ("randomization.joint_offset_rad", self.randomization.joint_offset_rad),
        ];
        ranges.extend(thresholds.iter().filter_map(|(key, v)| v.map(|v| (key.to_string(), v, 0.0, open))));
        let r = &self.randomization;
        for (key, range, hi) in
            [("randomization.friction", r.friction, open), ("randomization.restitution", r.restitution, 1.0)]
        {
            if let Some([lo, up]) = range {
                ranges.push((format!("{key}[0]"), lo, 0.0, hi));
                ranges.push((format!("{key}[1]"), up, lo, hi));
            }
        }
        if let Some(shift) = r.torso_com_m {
            ranges.extend(shift.iter().map(|&v| ("randomization.torso_com_m".to_owned(), v, 0.0, open)));
        }
        if let Some(push) = &r.push {
            let [lo, up] = push.interval_secs;
            ranges.push(("randomization.push.interval_secs[0]".into(), lo, 1e-3, open));
            ranges.push(("randomization.push.interval_secs[1]".into(), up, lo, open));
            for (key, values) in
                [("randomization.push.lin_vel", push.lin_vel), ("randomization.push.ang_vel", push.ang_vel)]
            {
                ranges.extend(values.iter().map(|&v| (key.to_owned(), v, 0.0, open)));
            }
        }
        for (term, &v) in &self.noise.terms {
            ranges.push((format!("noise.terms.{term}"), v, 0.0, open));
        }
        for payload in &self.payload {
            ranges.push((format!("payload.mass_kg (on {})", payload.body), payload.mass_kg, 0.0, open));
        }
        let sr = &self.seed_reward;
        let bm = &self.beyond_mimic_reward;
        let scales = [
            ("seed_reward.alpha_pose", sr.alpha_pose, 0.0),
            ("seed_reward.alpha_velocity", sr.alpha_velocity, 0.0),
            ("seed_reward.alpha_end_effector", sr.alpha_end_effector, 0.0),
            ("seed_reward.alpha_com", sr.alpha_com, 0.0),
            ("beyond_mimic_reward.sigma_anchor_pos_m", bm.sigma_anchor_pos_m, 1e-9),
            ("beyond_mimic_reward.sigma_anchor_ori_rad", bm.sigma_anchor_ori_rad, 1e-9),
            ("beyond_mimic_reward.sigma_body_pos_m", bm.sigma_body_pos_m, 1e-9),
            ("beyond_mimic_reward.sigma_body_ori_rad", bm.sigma_body_ori_rad, 1e-9),
            ("beyond_mimic_reward.sigma_body_lin_vel", bm.sigma_body_lin_vel, 1e-9),
            ("beyond_mimic_reward.sigma_body_ang_vel", bm.sigma_body_ang_vel, 1e-9),
            ("beyond_mimic_reward.sigma_body_pos_fine_m", bm.sigma_body_pos_fine_m, 1e-9),
            ("beyond_mimic_reward.fine_from_s", bm.fine_from_s, 0.0),
        ];
        ranges.extend(scales.iter().map(|&(key, v, lo)| (key.to_owned(), v, lo, open)));
        // The weights may take either sign (a penalty is a negative weight); they need only be numbers.
        let weights = [
            sr.w_pose,
            sr.w_velocity,
            sr.w_end_effector,
            sr.w_com,
            sr.w_limit,
            sr.w_smooth,
            sr.w_contact,
            bm.w_anchor_pos,
            bm.w_anchor_ori,
            bm.w_body_pos,
            bm.w_body_ori,
            bm.w_body_lin_vel,
            bm.w_body_ang_vel,
            bm.w_action_rate,
            bm.w_joint_limit,
            bm.w_undesired_contacts,
            bm.w_body_pos_fine,
        ];
        if weights.iter().any(|w| !w.is_finite()) {
            return Err("every reward weight must be a finite number".into());
        }
        for (key, value, lo, hi) in ranges {
            if !(lo..=hi).contains(&value) {
                return Err(format!("`{key}` = {value} is outside [{lo}, {hi}]"));
            }
        }
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }
}

/// The seed paper's reward: `r = w_p r_p + w_v r_v + w_e r_e + w_c r_c − r_limit − r_smooth −
/// r_contact`, each `r_x = exp(−α_x · squared error)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SeedReward {
    pub w_pose: f64,
    pub w_velocity: f64,
    pub w_end_effector: f64,
    pub w_com: f64,
    pub alpha_pose: f64,
    pub alpha_velocity: f64,
    pub alpha_end_effector: f64,
    pub alpha_com: f64,
    pub w_limit: f64,
    pub w_smooth: f64,
    pub w_contact: f64,
}

impl Default for SeedReward {
    fn default() -> Self {
        Self {
            w_pose: 0.65,
            w_velocity: 0.1,
            w_end_effector: 0.15,
            w_com: 0.1,
            alpha_pose: 2.0,
            alpha_velocity: 0.1,
            alpha_end_effector: 40.0,
            alpha_com: 10.0,
            w_limit: 1.0,
            w_smooth: 0.1,
            w_contact: 0.1,
        }
    }
}

/// BeyondMimic's reward: `exp(−error/σ²)` terms plus penalties, each weighted, the sum times the
/// control step (as mjlab's reward manager does).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BeyondMimicReward {
    pub w_anchor_pos: f64,
    pub sigma_anchor_pos_m: f64,
    pub w_anchor_ori: f64,
    pub sigma_anchor_ori_rad: f64,
    pub w_body_pos: f64,
    pub sigma_body_pos_m: f64,
    pub w_body_ori: f64,
    pub sigma_body_ori_rad: f64,
    pub w_body_lin_vel: f64,
    pub sigma_body_lin_vel: f64,
    pub w_body_ang_vel: f64,
    pub sigma_body_ang_vel: f64,
    pub w_action_rate: f64,
    pub w_joint_limit: f64,
    pub w_undesired_contacts: f64,
    /// A second body-position term, the same error under a narrower kernel (not BeyondMimic's: off
    /// by default). BeyondMimic's σ 0.3 m pays almost nothing for the last centimetres (a body 5 cm
    /// off still earns 97 % of the term), while a narrower σ alone leaves no slope to a start
    /// 20–30 cm off; the two together keep the slope (`docs/RESULTS.md` has what it cost the noisy
    /// starts).
    pub w_body_pos_fine: f64,
    pub sigma_body_pos_fine_m: f64,
    /// Seconds into an episode before the second term pays, so that a start's noise is caught on
    /// BeyondMimic's reward alone (0: from the first step). No episode starts before the clip, so
    /// the clip's first `fine_from_s` never pays it (on pick-and-place it saved no start:
    /// `docs/RESULTS.md`).
    pub fine_from_s: f64,
    /// Multiply the weighted sum by the control step (mjlab: yes).
    pub scale_by_dt: bool,
}

impl Default for BeyondMimicReward {
    // BeyondMimic's σ for angular velocity is the literal 3.14, not π.
    #[allow(clippy::approx_constant)]
    fn default() -> Self {
        Self {
            w_anchor_pos: 0.5,
            sigma_anchor_pos_m: 0.3,
            w_anchor_ori: 0.5,
            sigma_anchor_ori_rad: 0.4,
            w_body_pos: 1.0,
            sigma_body_pos_m: 0.3,
            w_body_ori: 1.0,
            sigma_body_ori_rad: 0.4,
            w_body_lin_vel: 1.0,
            sigma_body_lin_vel: 1.0,
            w_body_ang_vel: 1.0,
            sigma_body_ang_vel: 3.14,
            w_action_rate: -0.1,
            w_joint_limit: -10.0,
            w_undesired_contacts: -0.1,
            w_body_pos_fine: 0.0,
            sigma_body_pos_fine_m: 0.1,
            fine_from_s: 0.0,
            scale_by_dt: true,
        }
    }
}

/// Uniform observation noise, half-widths per term name (see the observation layouts for the
/// names). Missing terms take the set's default; `enabled = false` turns all noise off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseConfig {
    pub enabled: bool,
    pub terms: BTreeMap<String, f64>,
}

impl Default for NoiseConfig {
    fn default() -> Self {
        Self { enabled: true, terms: BTreeMap::new() }
    }
}

/// Reference state initialization noise (BeyondMimic's ranges): uniform half-widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitNoise {
    /// x, y, z of the root, metres.
    pub root_pos_m: [f64; 3],
    /// Roll, pitch, yaw of the root, radians.
    pub root_rot_rad: [f64; 3],
    pub joint_pos_rad: f64,
    /// Root linear velocity x, y, z (m/s) and angular roll, pitch, yaw rates (rad/s).
    pub root_lin_vel: [f64; 3],
    pub root_ang_vel: [f64; 3],
    /// Lift a start the noise moved into the floor by its deepest penetration. A body lying on the
    /// floor tips into it under the root's roll and pitch (0.1 rad moves the far end of a lying G1
    /// by 0.1 m), and MuJoCo then throws it out within a few steps; `false` keeps the raw noise
    /// (BeyondMimic's).
    pub clear_floor: bool,
}

impl Default for InitNoise {
    fn default() -> Self {
        Self {
            root_pos_m: [0.05, 0.05, 0.01],
            root_rot_rad: [0.1, 0.1, 0.2],
            joint_pos_rad: 0.1,
            root_lin_vel: [0.5, 0.5, 0.2],
            root_ang_vel: [0.52, 0.52, 0.78],
            clear_floor: true,
        }
    }
}

impl InitNoise {
    pub fn none() -> Self {
        Self {
            root_pos_m: [0.0; 3],
            root_rot_rad: [0.0; 3],
            joint_pos_rad: 0.0,
            root_lin_vel: [0.0; 3],
            root_ang_vel: [0.0; 3],
            clear_floor: true,
        }
    }

    /// Whether the noise moves the pose (not only the velocities).
    pub fn moves_pose(&self) -> bool {
        self.root_pos_m.iter().chain(&self.root_rot_rad).any(|&h| h > 0.0) || self.joint_pos_rad > 0.0
    }
}

/// Early termination on large deviation from the reference (BeyondMimic's thresholds). `false`
/// in TOML turns a test off.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Termination {
    /// |reference anchor height − anchor height|, metres (`None`: never).
    #[serde(with = "switch")]
    pub anchor_height_m: Option<f64>,
    /// |z of gravity in the reference anchor frame − z of gravity in the anchor frame|.
    #[serde(with = "switch")]
    pub anchor_tilt: Option<f64>,
    /// Any end effector's |reference height − height|, metres.
    #[serde(with = "switch")]
    pub end_effector_height_m: Option<f64>,
}

impl Default for Termination {
    fn default() -> Self {
        Self { anchor_height_m: Some(0.25), anchor_tilt: Some(0.8), end_effector_height_m: Some(0.25) }
    }
}

/// Failure-adaptive start sampling: the reference is cut into bins (per clip), each bin's failure
/// rate is an exponential moving average, and starts are drawn with `p ∝ smoothed failure +
/// uniform_ratio / bins`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Sampling {
    /// Every episode starts at the reference's first frame (evaluation).
    pub from_start: bool,
    pub adaptive: bool,
    pub bin_secs: f64,
    /// EMA rate of the per-bin failure counts.
    pub alpha: f64,
    pub uniform_ratio: f64,
    /// A failure in bin `b` also raises bins `b−1 … b−k` by `λ^j` (start a little before it).
    pub kernel_size: usize,
    pub kernel_lambda: f64,
}

impl Default for Sampling {
    fn default() -> Self {
        Self {
            from_start: false,
            adaptive: true,
            bin_secs: 1.0,
            alpha: 0.001,
            uniform_ratio: 0.1,
            kernel_size: 1,
            kernel_lambda: 0.8,
        }
    }
}

/// Domain randomization, drawn per instance when the environment is built (pushes: during
/// episodes). `None` (`false` in TOML) turns a term off. Ranges are BeyondMimic's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Sliding friction of the floor and feet, uniform in `[lo, hi]`.
    #[serde(with = "switch")]
    pub friction: Option<[f64; 2]>,
    /// Coefficient of restitution of floor contacts, uniform in `[lo, hi]` (mapped onto MuJoCo's
    /// contact damping ratio).
    #[serde(with = "switch")]
    pub restitution: Option<[f64; 2]>,
    /// Per-joint offset of the nominal (default) position, in actions and observations, ± radians.
    #[serde(with = "switch")]
    pub joint_offset_rad: Option<f64>,
    /// Torso centre-of-mass shift, ± metres per axis.
    #[serde(with = "switch")]
    pub torso_com_m: Option<[f64; 3]>,
    #[serde(with = "switch")]
    pub push: Option<Push>,
}

impl Default for Randomization {
    fn default() -> Self {
        Self {
            friction: Some([0.3, 1.6]),
            restitution: Some([0.0, 0.5]),
            joint_offset_rad: Some(0.01),
            torso_com_m: Some([0.025, 0.05, 0.05]),
            push: Some(Push::default()),
        }
    }
}

impl Randomization {
    pub fn none() -> Self {
        Self { friction: None, restitution: None, joint_offset_rad: None, torso_com_m: None, push: None }
    }
}

/// Random velocity pushes of the root.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Push {
    /// Time between pushes, uniform in `[lo, hi]` seconds.
    pub interval_secs: [f64; 2],
    /// Added root linear velocity, ± m/s per axis.
    pub lin_vel: [f64; 3],
    /// Added root angular velocity (roll, pitch, yaw rates), ± rad/s.
    pub ang_vel: [f64; 3],
}

impl Default for Push {
    fn default() -> Self {
        Self { interval_secs: [1.0, 3.0], lin_vel: [0.5, 0.5, 0.2], ang_vel: [0.52, 0.52, 0.78] }
    }
}

/// A point mass added at a body's centre of mass (its inertia about that point is unchanged).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// An end-effector role (`right_hand`) or a body name.
    pub body: String,
    pub mass_kg: f64,
}

/// A term TOML can turn off: `false` stands for `None` (TOML has no null, and a missing key means
/// the default, which is on), anything else is the term's value, read with its own errors (an
/// unknown key inside `[randomization.push]` is still named).
mod switch {
    use serde::de::Error;
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<T: Serialize, S: Serializer>(value: &Option<T>, serializer: S) -> Result<S::Ok, S::Error> {
        match value {
            None => serializer.serialize_bool(false),
            Some(value) => value.serialize(serializer),
        }
    }

    pub fn deserialize<'de, T: Deserialize<'de>, D: Deserializer<'de>>(deserializer: D) -> Result<Option<T>, D::Error> {
        match toml::Value::deserialize(deserializer)? {
            toml::Value::Boolean(false) => Ok(None),
            toml::Value::Boolean(true) => Err(D::Error::custom(
                "`true` is not a value: give the term's value (as in the defaults), or `false` to turn it off",
            )),
            value => T::deserialize(value)
                .map(Some)
                .map_err(|e| D::Error::custom(format!("{} (or `false` to turn it off)", e.to_string().trim_end()))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_default_and_keys_override_it() {
        assert_eq!(EnvConfig::from_toml("", "empty.toml").unwrap(), EnvConfig::default());
        let text = r#"
            observations = "beyondmimic"
            reward = "beyondmimic"
            [noise.terms]
            joint_vel = 1.5
            [[payload]]
            body = "right_hand"
            mass_kg = 0.5
        "#;
        let config = EnvConfig::from_toml(text, "bm.toml").unwrap();
        assert_eq!((config.observations, config.reward), (ObservationSet::BeyondMimic, RewardSet::BeyondMimic));
        assert_eq!(config.noise.terms["joint_vel"], 1.5);
        assert_eq!(config.payload[0].mass_kg, 0.5);
        assert_eq!(config.seed_reward, SeedReward::default());
        let round_trip = EnvConfig::from_toml(&config.to_toml(), "round trip").unwrap();
        assert_eq!(round_trip, config);
    }

    #[test]
    fn false_turns_a_randomization_or_termination_term_off_and_survives_the_round_trip() {
        let text = "[randomization]\npush = false\nfriction = false\n[termination]\nanchor_tilt = false\n";
        let config = EnvConfig::from_toml(text, "gentle.toml").unwrap();
        assert!(config.randomization.push.is_none() && config.randomization.friction.is_none());
        assert_eq!(config.randomization.restitution, Randomization::default().restitution);
        assert_eq!(config.termination.anchor_tilt, None);
        assert_eq!(config.termination.anchor_height_m, Some(0.25));
        assert_eq!(EnvConfig::from_toml(&config.to_toml(), "round trip").unwrap(), config);
        for bad in ["[randomization]\npush = true", "[termination]\nanchor_tilt = \"off\""] {
            let e = EnvConfig::from_toml(bad, "gentle.toml").unwrap_err().to_string();
            assert!(e.contains("gentle.toml") && e.contains("`false` to turn it off"), "{e}");
        }
        // A term's own errors still name what is wrong inside it.
        let e = EnvConfig::from_toml("[randomization.push]\nintervals = [1.0, 2.0]", "gentle.toml").unwrap_err();
        assert!(e.to_string().contains("intervals") && e.to_string().contains("interval_secs"), "{e}");
    }

    #[test]
    fn unknown_keys_are_errors_naming_the_file() {
        let e = EnvConfig::from_toml("decimations = 4", "mine.toml").unwrap_err();
        assert!(e.to_string().contains("mine.toml") && e.to_string().contains("decimations"), "{e}");
    }

    #[test]
    fn values_out_of_range_are_errors_naming_the_key() {
        for (text, key) in [
            ("decimation = 0", "`decimation`"),
            ("episode_secs = -3.0", "`episode_secs` = -3"),
            ("[sampling]\nuniform_ratio = -1.0", "`sampling.uniform_ratio` = -1"),
            ("[sampling]\nbin_secs = 0.0", "`sampling.bin_secs` = 0"),
            ("[sampling]\nalpha = 2.0", "`sampling.alpha` = 2"),
            ("[sampling]\nalpha = nan", "`sampling.alpha` = NaN"),
            ("[termination]\nanchor_height_m = -0.25", "`termination.anchor_height_m` = -0.25"),
            ("[init]\nroot_rot_rad = [0.1, -0.1, 0.2]", "`init.root_rot_rad` = -0.1"),
            ("[randomization]\nfriction = [1.6, 0.3]", "`randomization.friction[1]` = 0.3 is outside [1.6, inf]"),
            ("[randomization]\nrestitution = [0.0, 1.5]", "`randomization.restitution[1]` = 1.5"),
            ("[randomization.push]\ninterval_secs = [0.0, 3.0]", "`randomization.push.interval_secs[0]` = 0"),
            ("[noise.terms]\njoint_vel = -1.5", "`noise.terms.joint_vel` = -1.5"),
            ("[[payload]]\nbody = \"right_hand\"\nmass_kg = -0.5", "`payload.mass_kg (on right_hand)` = -0.5"),
            ("[beyond_mimic_reward]\nsigma_body_pos_m = 0.0", "`beyond_mimic_reward.sigma_body_pos_m` = 0"),
            (
                "[beyond_mimic_reward]\nsigma_body_pos_fine_m = -0.1",
                "`beyond_mimic_reward.sigma_body_pos_fine_m` = -0.1",
            ),
            ("[beyond_mimic_reward]\nfine_from_s = -1.0", "`beyond_mimic_reward.fine_from_s` = -1"),
            ("[seed_reward]\nw_pose = inf", "every reward weight must be a finite number"),
        ] {
            let e = EnvConfig::from_toml(text, "mine.toml").unwrap_err().to_string();
            assert!(e.contains("mine.toml") && e.contains(key), "{text}: {e}");
        }
        // Turned-off terms, zero noise and negative penalty weights are fine.
        let fine = "[termination]\nanchor_tilt = false\n[init]\njoint_pos_rad = 0.0\n\
                    [beyond_mimic_reward]\nw_action_rate = -0.5\n[sampling]\nuniform_ratio = 0.0";
        assert!(EnvConfig::from_toml(fine, "mine.toml").is_ok());
        assert!(
            EnvConfig::default().validate().is_ok() && EnvConfig::beyond_mimic().without_noise().validate().is_ok()
        );
    }
}
