use understudy_motion::{Quat, Vec3};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn unit(self) -> nalgebra::Unit<Vec3> {
        match self {
            Self::X => Vec3::x_axis(),
            Self::Y => Vec3::y_axis(),
            Self::Z => Vec3::z_axis(),
        }
    }

    pub fn letter(self) -> char {
        match self {
            Self::X => 'X',
            Self::Y => 'Y',
            Self::Z => 'Z',
        }
    }

    pub fn index(self) -> usize {
        match self {
            Self::X => 0,
            Self::Y => 1,
            Self::Z => 2,
        }
    }
}

/// Intrinsic rotation order, as listed in a BVH `CHANNELS` line: `R = R(a₀) · R(a₁) · R(a₂)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RotationOrder(pub [Axis; 3]);

impl RotationOrder {
    /// The order understudy writes (CMU's): Z, then X, then Y.
    pub const ZXY: Self = Self([Axis::Z, Axis::X, Axis::Y]);

    pub fn compose(self, angles_rad: [f64; 3]) -> Quat {
        let [a, b, c] = self.0;
        Quat::from_axis_angle(&a.unit(), angles_rad[0])
            * Quat::from_axis_angle(&b.unit(), angles_rad[1])
            * Quat::from_axis_angle(&c.unit(), angles_rad[2])
    }

    pub fn name(self) -> String {
        self.0.iter().map(|a| a.letter()).collect()
    }
}

/// Angles `(z, x, y)` with `q = Rz(z) · Rx(x) · Ry(y)`.
///
/// With `R = Rz·Rx·Ry`: `R₂₁ = sin x`, `R₀₁ = −sin z·cos x`, `R₁₁ = cos z·cos x`,
/// `R₂₀ = −cos x·sin y`, `R₂₂ = cos x·cos y`. At gimbal lock (`cos x ≈ 0`) `y` is set to 0.
pub fn zxy_angles(q: &Quat) -> [f64; 3] {
    let r = q.to_rotation_matrix();
    let m = r.matrix();
    let x = m[(2, 1)].clamp(-1.0, 1.0).asin();
    if x.cos() > 1e-9 {
        [(-m[(0, 1)]).atan2(m[(1, 1)]), x, (-m[(2, 0)]).atan2(m[(2, 2)])]
    } else {
        // Rz(z)·Rx(±90°): the first column gives z.
        [m[(1, 0)].atan2(m[(0, 0)]), x, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn order_is_intrinsic_as_listed() {
        // Z 90° then X 90° (intrinsic): x axis goes to y, and the body's y axis ends up along world z.
        let q = RotationOrder::ZXY.compose([std::f64::consts::FRAC_PI_2, std::f64::consts::FRAC_PI_2, 0.0]);
        assert!((q * Vec3::x() - Vec3::y()).norm() < 1e-12);
        assert!((q * Vec3::y() - Vec3::z()).norm() < 1e-12);
    }

    proptest! {
        #[test]
        fn zxy_decomposition_recomposes(z in -3.1..3.1f64, x in -1.5..1.5f64, y in -3.1..3.1f64) {
            let q = RotationOrder::ZXY.compose([z, x, y]);
            let back = RotationOrder::ZXY.compose(zxy_angles(&q));
            prop_assert!(q.angle_to(&back) < 1e-9);
        }
    }
}
