//! BVH motion capture: read any clip of the kinds in public mocap sets, write clips other tools open.
//!
//! Reading handles the traps found in real data: CRLF line endings and trailing spaces, `Frames:`
//! headers that disagree with the data rows (the rows win; the mismatch is reported), any rotation
//! channel order (applied intrinsically, in the order listed), 6-channel non-root joints (their
//! position channels are the joint's whole local translation, replacing `OFFSET`, as Blender reads
//! them), centimetre or metre units, and Y-up files. The result is a [`HumanMotion`] in Z-up metres.
//!
//! Joint frames keep the BVH's own local axes: orientation is `up_from_bvh · q_bvh`, where
//! `up_from_bvh` is the Y-up→Z-up rotation (+90° about x) when the file is Y-up.

mod euler;
mod read;
mod write;

pub use euler::{Axis, RotationOrder};
pub use read::{parse_bvh, read_bvh};
pub use write::{bvh_text, write_bvh};

use understudy_motion::{HumanMotion, Quat, Vec3};

/// Length unit of a BVH file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Units {
    /// Decide from the skeleton's rest height (see [`AUTO_UNIT_CANDIDATES`]).
    Auto,
    Centimetres,
    Metres,
    /// Metres per file unit.
    Scale(f64),
}

/// Metres per unit of the CMU ASF/AMC exports (`1 unit = 1 inch / 0.45`), still found in CMU BVHs.
pub const CMU_ASF_METRES_PER_UNIT: f64 = 0.0254 / 0.45;

/// Units tried, in this order, by [`Units::Auto`]: the first that makes the rest skeleton a
/// plausible person ([`PLAUSIBLE_HEIGHT_M`]) wins; centimetres when none does.
pub const AUTO_UNIT_CANDIDATES: &[(&str, f64)] =
    &[("cm", 0.01), ("m", 1.0), ("CMU ASF units", CMU_ASF_METRES_PER_UNIT), ("mm", 0.001), ("inch", 0.0254)];

/// Rest heights a person in a mocap set can have, metres (children to tall adults).
pub const PLAUSIBLE_HEIGHT_M: std::ops::RangeInclusive<f64> = 0.9..=2.3;

/// Which file axis points up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UpAxis {
    Y,
    Z,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvhOptions {
    pub units: Units,
    pub up: UpAxis,
}

impl Default for BvhOptions {
    /// Every public mocap set understudy has met is Y-up; units vary.
    fn default() -> Self {
        Self { units: Units::Auto, up: UpAxis::Y }
    }
}

/// A clip read from a BVH file, with what the reader noticed.
#[derive(Debug, Clone)]
pub struct BvhClip {
    pub motion: HumanMotion,
    /// Frame count in the header; may differ from `motion.frames()`.
    pub declared_frames: usize,
    /// Metres per file unit that was applied.
    pub metres_per_unit: f64,
    /// Rotation orders found, e.g. `["ZXY"]`.
    pub rotation_orders: Vec<String>,
    /// Problems that did not stop reading, as sentences.
    pub warnings: Vec<String>,
}

/// The rotation taking Y-up file coordinates to Z-up: +90° about x, i.e. `R = [[1,0,0],[0,0,−1],[0,1,0]]`.
pub fn z_up_from_y_up() -> Quat {
    Quat::from_axis_angle(&Vec3::x_axis(), std::f64::consts::FRAC_PI_2)
}
