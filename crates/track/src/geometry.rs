//! Small rotation helpers shared by observations, rewards and terminations.

use understudy_motion::{Quat, Vec3};

/// The rotation about world z with the same heading as `q` (where `q` points its x axis).
pub fn heading(q: &Quat) -> Quat {
    let x = q * Vec3::x();
    Quat::from_axis_angle(&Vec3::z_axis(), x.y.atan2(x.x))
}

/// Angle of the rotation taking `a` to `b`, in `[0, π]`.
pub fn angle_between(a: &Quat, b: &Quat) -> f64 {
    a.angle_to(b)
}

/// `a ⊖ b`: the rotation vector (axis × angle, angle in `[0, π]`) of `a · b⁻¹`.
pub fn rotation_difference(a: &Quat, b: &Quat) -> Vec3 {
    (a * b.inverse()).scaled_axis()
}

/// `w x y z` with `w ≥ 0` (one of the two equal quaternions, chosen so observations are continuous
/// away from half turns).
pub fn canonical_wxyz(q: &Quat) -> [f64; 4] {
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// The first two columns of the rotation matrix, row by row: `[r00, r01, r10, r11, r20, r21]`
/// (BeyondMimic's 6-D orientation).
pub fn two_columns(q: &Quat) -> [f64; 6] {
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    [m[(0, 0)], m[(0, 1)], m[(1, 0)], m[(1, 1)], m[(2, 0)], m[(2, 1)]]
}

/// z component of gravity's direction seen from a frame of orientation `q`.
pub fn projected_gravity_z(q: &Quat) -> f64 {
    (q.inverse() * Vec3::new(0.0, 0.0, -1.0)).z
}

/// Rotation from roll, pitch, yaw (extrinsic x, y, z).
pub fn from_rpy(rpy: [f64; 3]) -> Quat {
    Quat::from_euler_angles(rpy[0], rpy[1], rpy[2])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn heading_keeps_only_the_yaw() {
        let q = Quat::from_euler_angles(0.3, -0.2, 1.1);
        let h = heading(&q);
        let (r, p, y) = h.euler_angles();
        assert!(r.abs() < 1e-12 && p.abs() < 1e-12);
        let x = q * Vec3::x();
        assert!((y - x.y.atan2(x.x)).abs() < 1e-12);
    }

    #[test]
    fn rotation_difference_is_the_angle_between() {
        let a = Quat::from_euler_angles(0.1, 0.2, 0.3);
        let b = Quat::from_euler_angles(-0.4, 0.1, 0.9);
        assert!((rotation_difference(&a, &b).norm() - angle_between(&a, &b)).abs() < 1e-12);
        assert!(rotation_difference(&a, &a).norm() < 1e-12);
    }

    #[test]
    fn two_columns_of_the_identity_and_gravity_upright() {
        assert_eq!(two_columns(&Quat::identity()), [1.0, 0.0, 0.0, 1.0, 0.0, 0.0]);
        assert_eq!(projected_gravity_z(&Quat::identity()), -1.0);
        let lying = Quat::from_euler_angles(0.0, std::f64::consts::FRAC_PI_2, 0.0);
        assert!(projected_gravity_z(&lying).abs() < 1e-12);
    }

    #[test]
    fn canonical_quaternions_have_non_negative_w() {
        let q = Quat::from_quaternion(nalgebra::Quaternion::new(-0.5, 0.5, 0.5, 0.5));
        assert_eq!(canonical_wxyz(&q), [0.5, -0.5, -0.5, -0.5]);
    }
}
