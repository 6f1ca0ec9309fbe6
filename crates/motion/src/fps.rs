use crate::MotionError;

/// A frame rate in frames per second: positive and finite by construction.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct Fps(f64);

/// Rates read from text snap to the nearest integer when within this fraction of it: frame times
/// printed with 6 decimals (`0.008333` for 120 fps) are off by up to 6e-5 relative.
const INTEGER_SNAP_RELATIVE_TOLERANCE: f64 = 1e-4;

impl Fps {
    pub fn new(frames_per_sec: f64) -> Result<Self, MotionError> {
        if frames_per_sec.is_finite() && frames_per_sec > 0.0 {
            Ok(Self(frames_per_sec))
        } else {
            Err(MotionError::InvalidFps(frames_per_sec))
        }
    }

    /// From a frame period, snapping `1/0.008333 = 120.0048` to 120 (see
    /// [`INTEGER_SNAP_RELATIVE_TOLERANCE`]).
    pub fn from_frame_time(frame_time_secs: f64) -> Result<Self, MotionError> {
        let raw = 1.0 / frame_time_secs;
        let rounded = raw.round();
        if rounded > 0.0 && (raw - rounded).abs() < INTEGER_SNAP_RELATIVE_TOLERANCE * rounded {
            Self::new(rounded)
        } else {
            Self::new(raw)
        }
    }

    pub fn get(self) -> f64 {
        self.0
    }

    pub fn frame_time_secs(self) -> f64 {
        1.0 / self.0
    }
}

impl std::fmt::Display for Fps {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let text = if self.0.fract() == 0.0 { format!("{}", self.0 as i64) } else { format!("{:.3}", self.0) };
        f.pad(&text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rejects_zero_negative_and_nan() {
        assert!(Fps::new(0.0).is_err());
        assert!(Fps::new(-30.0).is_err());
        assert!(Fps::new(f64::NAN).is_err());
        assert!(Fps::new(f64::INFINITY).is_err());
    }

    #[test]
    fn bvh_frame_times_snap_to_integers() {
        assert_eq!(Fps::from_frame_time(0.0333333).unwrap().get(), 30.0);
        assert_eq!(Fps::from_frame_time(0.0083333).unwrap().get(), 120.0);
        assert_eq!(Fps::from_frame_time(0.016667).unwrap().get(), 60.0);
        assert_eq!(Fps::from_frame_time(0.008333).unwrap().get(), 120.0);
        let odd = Fps::from_frame_time(0.037).unwrap().get();
        assert!((odd - 27.027027).abs() < 1e-5);
    }
}
