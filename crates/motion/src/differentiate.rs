//! Time derivatives of sampled motion, by the rules the tracking trainers use
//! (BeyondMimic's `csv_to_npz`, mjlab):
//!
//! * values: central differences `(x[t+1] − x[t−1]) / (2·dt)` inside, one-sided first differences
//!   at the two ends (as `torch.gradient`);
//! * rotations: `ω[t] = axis_angle(q[t+1] · q[t−1]⁻¹) / (2·dt)` in the world frame inside, the end
//!   frames repeating their neighbour's value.

use crate::{Quat, Vec3};

/// Derivative of a frame-major array holding `per_frame` scalars per frame.
pub fn central_differences(values: &[f64], per_frame: usize, dt_secs: f64) -> Vec<f64> {
    let frames = values.len().checked_div(per_frame).unwrap_or(0);
    let mut out = vec![0.0; values.len()];
    if frames < 2 {
        return out;
    }
    let at = |t: usize, i: usize| values[t * per_frame + i];
    for t in 0..frames {
        let (before, after, span) = match t {
            0 => (0, 1, dt_secs),
            t if t == frames - 1 => (t - 1, t, dt_secs),
            t => (t - 1, t + 1, 2.0 * dt_secs),
        };
        for i in 0..per_frame {
            out[t * per_frame + i] = (at(after, i) - at(before, i)) / span;
        }
    }
    out
}

/// World-frame angular velocity of each of `per_frame` rotations over time, rad/s.
pub fn angular_velocities(rotations: &[Quat], per_frame: usize, dt_secs: f64) -> Vec<Vec3> {
    let frames = rotations.len().checked_div(per_frame).unwrap_or(0);
    let mut out = vec![Vec3::zeros(); rotations.len()];
    if frames < 2 {
        return out;
    }
    if frames == 2 {
        for i in 0..per_frame {
            let omega = (rotations[per_frame + i] * rotations[i].inverse()).scaled_axis() / dt_secs;
            out[i] = omega;
            out[per_frame + i] = omega;
        }
        return out;
    }
    for t in 1..frames - 1 {
        for i in 0..per_frame {
            let next = rotations[(t + 1) * per_frame + i];
            let prev = rotations[(t - 1) * per_frame + i];
            out[t * per_frame + i] = (next * prev.inverse()).scaled_axis() / (2.0 * dt_secs);
        }
    }
    for i in 0..per_frame {
        out[i] = out[per_frame + i];
        out[(frames - 1) * per_frame + i] = out[(frames - 2) * per_frame + i];
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_differences() {
        // x = t² sampled at dt = 0.5: 0, 0.25, 1, 2.25.
        let x = [0.0, 0.25, 1.0, 2.25];
        let v = central_differences(&x, 1, 0.5);
        // ends one-sided: (0.25-0)/0.5 = 0.5, (2.25-1)/0.5 = 2.5; inside: (1-0)/1 = 1, (2.25-0.25)/1 = 2.
        assert_eq!(v, vec![0.5, 1.0, 2.0, 2.5]);
    }

    #[test]
    fn constant_spin_gives_its_rate() {
        let rate = 2.0; // rad/s about z
        let dt = 0.02;
        let q: Vec<Quat> = (0..10).map(|t| Quat::from_axis_angle(&Vec3::z_axis(), rate * dt * t as f64)).collect();
        for w in angular_velocities(&q, 1, dt) {
            assert!((w - Vec3::new(0.0, 0.0, rate)).norm() < 1e-12);
        }
    }

    #[test]
    fn spin_is_in_the_world_frame() {
        // Pitched by 90° about y, spinning about world x: the body-frame rate would be about body z.
        let tilt = Quat::from_axis_angle(&Vec3::y_axis(), std::f64::consts::FRAC_PI_2);
        let dt = 0.01;
        let q: Vec<Quat> = (0..5).map(|t| Quat::from_axis_angle(&Vec3::x_axis(), 0.5 * dt * t as f64) * tilt).collect();
        let w = angular_velocities(&q, 1, dt)[2];
        assert!((w - Vec3::new(0.5, 0.0, 0.0)).norm() < 1e-12);
    }
}
