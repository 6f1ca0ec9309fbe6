//! The crop the pose model sees: a rotated square around the person, sampled bilinearly into the
//! model's 256 × 256 RGB input in [0, 1]. Outside the frame is black.

use serde::Serialize;

use crate::video::Frame;

/// A rotated square in working-frame pixels. `rotation` turns the crop's axes into the image's
/// (clockwise on screen, since image y points down): 0 for an upright person.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Roi {
    pub center: [f64; 2],
    pub size: f64,
    pub rotation: f64,
}

impl Roi {
    /// Image position of a point given in crop pixels of a `side`-pixel crop.
    pub fn to_image(&self, x: f64, y: f64, side: f64) -> [f64; 2] {
        let (s, c) = self.rotation.sin_cos();
        let (u, v) = ((x / side - 0.5) * self.size, (y / side - 0.5) * self.size);
        [self.center[0] + c * u - s * v, self.center[1] + s * u + c * v]
    }

    /// Rotates a vector from crop axes to image axes.
    pub fn rotate(&self, x: f64, y: f64) -> [f64; 2] {
        let (s, c) = self.rotation.sin_cos();
        [c * x - s * y, s * x + c * y]
    }

    /// MediaPipe's tracking rule: centred on the body centre point, rotated so the centre → top
    /// point direction is up, sized to 2.5 × their distance (the circle through the top point,
    /// enlarged by 1.25), given both in image pixels.
    pub fn from_alignment_points(center: [f64; 2], top: [f64; 2]) -> Self {
        let (dx, dy) = (top[0] - center[0], top[1] - center[1]);
        let rotation = dx.atan2(-dy);
        Self { center, size: 2.5 * dx.hypot(dy), rotation }
    }

    /// The axis-aligned square of side `size` centred at `center`.
    pub fn square(center: [f64; 2], size: f64) -> Self {
        Self { center, size, rotation: 0.0 }
    }
}

/// Fills `out` (`side × side × 3`, row-major RGB in [0, 1]) with the crop `roi` of `frame`.
pub fn crop_into(frame: &Frame, roi: &Roi, side: usize, out: &mut [f32]) {
    debug_assert_eq!(out.len(), side * side * 3);
    let (w, h) = (frame.width as i64, frame.height as i64);
    let (s, c) = roi.rotation.sin_cos();
    let step = roi.size / side as f64;
    // Image position of crop pixel (0, 0)'s centre and the steps along a crop row and column.
    let origin = roi.to_image(0.5, 0.5, side as f64);
    let (du, dv) = ([c * step, s * step], [-s * step, c * step]);
    let rgb = &frame.rgb;
    let stride = 3 * frame.width as usize;
    for row in 0..side {
        let mut x = origin[0] + dv[0] * row as f64 - 0.5;
        let mut y = origin[1] + dv[1] * row as f64 - 0.5;
        let line = &mut out[row * side * 3..(row + 1) * side * 3];
        for px in line.chunks_exact_mut(3) {
            let (x0, y0) = (x.floor(), y.floor());
            let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
            let (x0, y0) = (x0 as i64, y0 as i64);
            let mut acc = [0f32; 3];
            for (yy, wy) in [(y0, 1.0 - fy), (y0 + 1, fy)] {
                if yy < 0 || yy >= h || wy == 0.0 {
                    continue;
                }
                for (xx, wx) in [(x0, 1.0 - fx), (x0 + 1, fx)] {
                    if xx < 0 || xx >= w || wx == 0.0 {
                        continue;
                    }
                    let i = yy as usize * stride + 3 * xx as usize;
                    let weight = wx * wy;
                    acc[0] += weight * f32::from(rgb[i]);
                    acc[1] += weight * f32::from(rgb[i + 1]);
                    acc[2] += weight * f32::from(rgb[i + 2]);
                }
            }
            px[0] = acc[0] / 255.0;
            px[1] = acc[1] / 255.0;
            px[2] = acc[2] / 255.0;
            x += du[0];
            y += du[1];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gradient(width: u32, height: u32) -> Frame {
        let mut rgb = Vec::new();
        for y in 0..height {
            for x in 0..width {
                rgb.extend([x as u8, y as u8, 7]);
            }
        }
        Frame { index: 0, width, height, rgb }
    }

    #[test]
    fn an_unrotated_crop_of_the_frame_size_copies_pixels() {
        let frame = gradient(16, 16);
        let mut out = vec![0.0; 16 * 16 * 3];
        crop_into(&frame, &Roi::square([8.0, 8.0], 16.0), 16, &mut out);
        for (y, x) in [(0, 0), (3, 11), (15, 15)] {
            let i = 3 * (y * 16 + x);
            assert!((out[i] * 255.0 - x as f32).abs() < 1e-3, "x at ({x},{y}): {}", out[i] * 255.0);
            assert!((out[i + 1] * 255.0 - y as f32).abs() < 1e-3);
            assert!((out[i + 2] * 255.0 - 7.0).abs() < 1e-3);
        }
    }

    #[test]
    fn a_quarter_turn_maps_crop_right_to_image_down_and_outside_is_black() {
        let frame = gradient(16, 16);
        let roi = Roi { center: [8.0, 8.0], size: 16.0, rotation: std::f64::consts::FRAC_PI_2 };
        // Crop pixel (x = 12, y = 8) sits 4 px right of the centre in the crop: 4 px down in the image.
        let p = roi.to_image(12.5, 8.5, 16.0);
        assert!((p[0] - 7.5).abs() < 1e-9 && (p[1] - 12.5).abs() < 1e-9, "{p:?}");
        let mut out = vec![0.0; 16 * 16 * 3];
        crop_into(&frame, &roi, 16, &mut out);
        let i = 3 * (8 * 16 + 12);
        assert!((out[i + 1] * 255.0 - 12.0).abs() < 1e-3, "image row {}", out[i + 1] * 255.0);
        let mut wide = vec![1.0; 8 * 8 * 3];
        crop_into(&frame, &Roi::square([8.0, 8.0], 64.0), 8, &mut wide);
        assert_eq!(wide[0], 0.0);
    }

    #[test]
    fn alignment_points_give_an_upright_roi_for_a_standing_person() {
        let roi = Roi::from_alignment_points([100.0, 200.0], [100.0, 120.0]);
        assert!(roi.rotation.abs() < 1e-12);
        assert!((roi.size - 200.0).abs() < 1e-9);
        let lying = Roi::from_alignment_points([100.0, 200.0], [180.0, 200.0]);
        assert!((lying.rotation - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // The crop's up direction lands on the top point.
        let top = lying.to_image(128.0, 128.0 - 128.0 / 2.5 * 2.0, 256.0);
        assert!((top[0] - 180.0).abs() < 1e-6 && (top[1] - 200.0).abs() < 1e-6, "{top:?}");
    }
}
