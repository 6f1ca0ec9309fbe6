//! Per-instance physics models: domain randomization of the model (floor and foot friction,
//! restitution, torso centre of mass) and payloads. Instances share one model when nothing about
//! the model is randomized.

use std::sync::Arc;

use mujoco_rs::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use understudy_robot::Robot;

use crate::TrackError;
use crate::config::EnvConfig;

/// MuJoCo's contact damping ratio giving a coefficient of restitution `e` for a mass–spring–damper
/// contact: `e = exp(−ζπ / √(1 − ζ²))`, so `ζ = −ln e / √(π² + ln² e)`; `e = 0` is critical damping.
pub fn damping_ratio_for_restitution(e: f64) -> f64 {
    if e <= 0.0 {
        return 1.0;
    }
    let l = e.min(1.0).ln();
    -l / (std::f64::consts::PI.powi(2) + l * l).sqrt()
}

/// One model per instance, randomized from the instance's own stream of `config.seed`.
pub fn instance_models(
    robot: &Robot,
    base: &MjModel,
    config: &EnvConfig,
    num_envs: usize,
) -> Result<Vec<Arc<MjModel>>, TrackError> {
    let dr = &config.randomization;
    let varies = dr.friction.is_some() || dr.restitution.is_some() || dr.torso_com_m.is_some();
    let payload_bodies = config
        .payload
        .iter()
        .map(|p| {
            let body = robot.end_effector(&p.body).or_else(|| robot.body_index(&p.body)).ok_or_else(|| {
                TrackError::Config {
                    origin: "payload".into(),
                    message: format!("`{}` is neither an end-effector role nor a body of {}", p.body, robot.name()),
                }
            })?;
            if !(p.mass_kg.is_finite() && p.mass_kg >= 0.0) {
                return Err(TrackError::Config {
                    origin: "payload".into(),
                    message: format!("mass {} kg on `{}` is not a non-negative number", p.mass_kg, p.body),
                });
            }
            Ok((body, p.mass_kg))
        })
        .collect::<Result<Vec<_>, _>>()?;

    let mut loaded = base.clone();
    for &(body, mass) in &payload_bodies {
        loaded.body_mass_mut()[body + 1] += mass;
    }
    if !payload_bodies.is_empty() {
        set_const(&mut loaded);
    }
    if !varies {
        let shared = Arc::new(loaded);
        return Ok(vec![shared; num_envs]);
    }

    let floor = base.name_to_id(MjtObjBase::mjOBJ_GEOM, "floor");
    let contact_geoms: Vec<usize> = floor
        .into_iter()
        .chain(robot.config().floor.foot_geoms.iter().filter_map(|g| base.name_to_id(MjtObjBase::mjOBJ_GEOM, g)))
        .collect();
    let torso = robot.body_index(&robot.config().model.anchor_body).map(|b| b + 1);
    Ok((0..num_envs)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
            rng.set_stream(u64::MAX - i as u64);
            let mut model = loaded.clone();
            if let Some([lo, hi]) = dr.friction {
                let mu = if hi > lo { rng.gen_range(lo..hi) } else { lo };
                for &g in &contact_geoms {
                    model.geom_friction_mut()[g][0] = mu;
                }
            }
            if let Some([lo, hi]) = dr.restitution {
                let e = if hi > lo { rng.gen_range(lo..hi) } else { lo };
                let zeta = damping_ratio_for_restitution(e);
                for &g in &contact_geoms {
                    model.geom_solref_mut()[g][1] = zeta;
                }
            }
            if let (Some(range), Some(torso)) = (dr.torso_com_m, torso) {
                for (k, r) in range.iter().enumerate() {
                    if *r > 0.0 {
                        model.body_ipos_mut()[torso][k] += rng.gen_range(-r..=*r);
                    }
                }
            }
            set_const(&mut model);
            Arc::new(model)
        })
        .collect())
}

/// Recomputes the model constants that depend on masses and inertias (`mj_setConst`).
fn set_const(model: &mut MjModel) {
    let mut data = MjData::new(&mut *model);
    data.set_const();
}

/// `mask[a · n + b]`: bodies `a` and `b` are a forbidden contact pair. Each side of a pair is a body
/// group of the robot config or a body name.
pub fn forbidden_mask(robot: &Robot, pairs: &[[String; 2]]) -> Result<Vec<bool>, String> {
    let n = robot.body_names().len();
    let resolve = |name: &String| -> Result<Vec<usize>, String> {
        if let Some(group) = robot.config().body_groups.get(name) {
            return Ok(group.iter().filter_map(|b| robot.body_index(b)).collect());
        }
        robot.body_index(name).map(|b| vec![b]).ok_or_else(|| {
            let groups: Vec<&String> = robot.config().body_groups.keys().collect();
            format!(
                "forbidden_contacts names `{name}`, neither a body group ({}) nor a body of {}",
                groups.iter().map(|g| g.as_str()).collect::<Vec<_>>().join(", "),
                robot.name()
            )
        })
    };
    let mut mask = vec![false; n * n];
    for [a, b] in pairs {
        for &x in &resolve(a)? {
            for &y in &resolve(b)? {
                if x != y {
                    mask[x * n + y] = true;
                    mask[y * n + x] = true;
                }
            }
        }
    }
    Ok(mask)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn restitution_maps_onto_the_damping_ratio() {
        assert_eq!(damping_ratio_for_restitution(0.0), 1.0);
        for e in [0.1, 0.3, 0.5, 0.9] {
            let z = damping_ratio_for_restitution(e);
            let back = (-z * std::f64::consts::PI / (1.0 - z * z).sqrt()).exp();
            assert!((back - e).abs() < 1e-12, "e {e} → ζ {z} → {back}");
        }
    }
}
