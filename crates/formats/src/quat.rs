//! Quaternion component orders at the file boundary. Inside understudy a rotation is a
//! `UnitQuaternion`; files store `w x y z` (MuJoCo, mjlab npz, native) or `x y z w` (Unitree CSV,
//! GMR pickle). These two functions are the only places components are reordered.

use understudy_motion::Quat;

/// Quaternions this close to unit length are kept exactly as stored (so float32 files round-trip);
/// others are normalized.
const UNIT_TOLERANCE: f64 = 1e-5;
/// Shorter than this is not a rotation at all.
const MIN_NORM: f64 = 1e-3;

/// From `[w, x, y, z]`; `None` for a zero or non-finite quaternion.
pub fn from_wxyz([w, x, y, z]: [f64; 4]) -> Option<Quat> {
    let q = nalgebra::Quaternion::new(w, x, y, z);
    let norm = q.norm();
    if !norm.is_finite() || norm < MIN_NORM {
        None
    } else if (norm - 1.0).abs() < UNIT_TOLERANCE {
        Some(Quat::new_unchecked(q))
    } else {
        Some(Quat::new_normalize(q))
    }
}

/// From `[x, y, z, w]`.
pub fn from_xyzw([x, y, z, w]: [f64; 4]) -> Option<Quat> {
    from_wxyz([w, x, y, z])
}

pub fn to_wxyz(q: &Quat) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

pub fn to_xyzw(q: &Quat) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}
