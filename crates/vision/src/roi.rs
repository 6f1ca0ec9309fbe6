//! The crop the pose model sees: a rotated square around the person, sampled bilinearly into the
//! model's 256 × 256 RGB input in [0, 1]. Outside the frame is black.

use serde::Serialize;

use crate::video::{Frame, PixelFormat};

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

/// One 8-bit plane of a frame: `channels` interleaved values per pixel, `black` outside it.
struct Plane<'a> {
    data: &'a [u8],
    width: usize,
    height: usize,
    channels: usize,
    black: f32,
}

impl Plane<'_> {
    /// [`Plane::sample`] for a single-channel plane where `(x, y)` and its lower-right
    /// neighbour are known to be inside.
    #[inline]
    fn sample_inside(&self, x: f32, y: f32) -> f32 {
        // Through i32: one truncating conversion (a sample inside a frame is far below 2³¹),
        // where a cast to usize costs several instructions for its unsigned range.
        let (x0, y0) = (x as i32 as usize, y as i32 as usize);
        let (fx, fy) = (x - x0 as f32, y - y0 as f32);
        let i = y0 * self.width + x0;
        let d = &self.data[i..i + self.width + 2];
        let (a, b, c, e) = (f32::from(d[0]), f32::from(d[1]), f32::from(d[self.width]), f32::from(d[self.width + 1]));
        let top = a + fx * (b - a);
        top + fy * (c + fx * (e - c) - top)
    }

    /// [`Plane::sample_inside`] for [`BLOCK`] points at once, in two passes the compiler can
    /// vectorize around the byte reads: the same operations in the same order, so the same bits.
    #[inline]
    fn sample_block_inside(&self, xs: &[f32; BLOCK], ys: &[f32; BLOCK]) -> [f32; BLOCK] {
        // Whole pixels and fractions first (one vector pass), then the reads.
        let (mut x0, mut y0, mut fx, mut fy) = ([0i32; BLOCK], [0i32; BLOCK], [0.0f32; BLOCK], [0.0f32; BLOCK]);
        for k in 0..BLOCK {
            let ((xi, xf), (yi, yf)) = (whole_and_fraction(xs[k]), whole_and_fraction(ys[k]));
            (x0[k], y0[k], fx[k], fy[k]) = (xi, yi, xf, yf);
        }
        let [mut a, mut b, mut c, mut e] = [[0.0f32; BLOCK]; 4];
        for k in 0..BLOCK {
            let i = y0[k] as usize * self.width + x0[k] as usize;
            let d = &self.data[i..i + self.width + 2];
            (a[k], b[k], c[k], e[k]) =
                (f32::from(d[0]), f32::from(d[1]), f32::from(d[self.width]), f32::from(d[self.width + 1]));
        }
        std::array::from_fn(|k| {
            let top = a[k] + fx[k] * (b[k] - a[k]);
            top + fy[k] * (c[k] + fx[k] * (e[k] - c[k]) - top)
        })
    }

    /// Whether all four neighbours of `(x, y)` lie outside, so [`Plane::sample`] gives black
    /// (its whole pixel `⌊x⌋` below −1 or at the width or beyond, or the same for `y`).
    #[inline]
    fn far_outside(&self, x: f32, y: f32) -> bool {
        x < -1.0 || y < -1.0 || x >= self.width as f32 || y >= self.height as f32
    }

    /// Bilinear value of channel `c` at `(x, y)` (pixel centres at integers).
    #[inline]
    fn sample(&self, x: f32, y: f32, c: usize) -> f32 {
        // All four neighbours outside: black, exactly as their mix would give it.
        if self.far_outside(x, y) {
            return self.black;
        }
        let (x0, y0) = (floor(x), floor(y));
        let (fx, fy) = (x - x0, y - y0);
        let (x0, y0) = (x0 as isize, y0 as isize);
        let at = |xx: isize, yy: isize| -> f32 {
            if xx < 0 || yy < 0 || xx as usize >= self.width || yy as usize >= self.height {
                self.black
            } else {
                f32::from(self.data[(yy as usize * self.width + xx as usize) * self.channels + c])
            }
        };
        let top = at(x0, y0) + fx * (at(x0 + 1, y0) - at(x0, y0));
        let bottom = at(x0, y0 + 1) + fx * (at(x0 + 1, y0 + 1) - at(x0, y0 + 1));
        top + fy * (bottom - top)
    }
}

/// `v.floor()` without the library call that x86-64's baseline instructions need for it (no
/// `roundss` before SSE4.1): the truncation, one down for negative fractions. Exact wherever an
/// i32 holds the value; the library's elsewhere (NaN included).
#[inline]
fn floor(v: f32) -> f32 {
    if v.abs() < 2_147_483_648.0 {
        let t = v as i32 as f32;
        // The sign keeps −0 as −0 (the truncation's zero is +0).
        if t > v { t - 1.0 } else { t.copysign(v) }
    } else {
        v.floor()
    }
}

/// `(v as i32, v - (v as i32) as f32)` for `0 ≤ v < 2²²` (a frame's pixels), in operations that
/// vectorize (Rust's saturating `as i32` does not): adding 2²³ rounds `v` to the nearest whole
/// number, which the float's low bits then hold (the sum stays below 2²⁴); one less where that
/// rounded up. Both results exact.
#[inline]
fn whole_and_fraction(v: f32) -> (i32, f32) {
    const TWO_23: f32 = 8_388_608.0;
    debug_assert!((0.0..0.5 * TWO_23).contains(&v), "{v}");
    let shifted = v + TWO_23;
    let nearest = shifted - TWO_23;
    let up = i32::from(nearest > v);
    let whole = (shifted.to_bits() as i32 - TWO_23.to_bits() as i32) - up;
    (whole, v - whole as f32)
}

/// Crop pixels sampled together on the fast path.
const BLOCK: usize = 8;

/// One pixel of limited-range BT.601 YUV as RGB in [0, 1].
#[inline]
fn yuv_to_rgb(luma: f32, u: f32, v: f32) -> [f32; 3] {
    let (luma, u, v) = (1.164 * (luma - 16.0), u - 128.0, v - 128.0);
    [
        ((luma + 1.596 * v) * (1.0 / 255.0)).clamp(0.0, 1.0),
        ((luma - 0.392 * u - 0.813 * v) * (1.0 / 255.0)).clamp(0.0, 1.0),
        ((luma + 2.017 * u) * (1.0 / 255.0)).clamp(0.0, 1.0),
    ]
}

/// The columns `t` in `0..side` (first, last) with `lo ≤ p + q·t < hi`, one column of margin
/// each side for rounding; `None` when there are none.
fn inside_span(p: f32, q: f32, lo: f32, hi: f32, side: usize) -> Option<(usize, usize)> {
    let (mut first, mut last) = (0.0f32, side as f32 - 1.0);
    if q.abs() < 1e-9 {
        if p < lo || p >= hi {
            return None;
        }
    } else {
        let (a, b) = ((lo - p) / q, (hi - p) / q);
        first = first.max(a.min(b).ceil() + 1.0);
        last = last.min(a.max(b).floor() - 1.0);
    }
    (first <= last).then_some((first as usize, last as usize))
}

/// Fills `out` (`side × side × 3`, row-major RGB in [0, 1]) with the crop `roi` of `frame`.
/// YUV frames are converted (BT.601, limited range) only where the crop samples them.
pub fn crop_into(frame: &Frame, roi: &Roi, side: usize, out: &mut [f32]) {
    debug_assert_eq!(out.len(), side * side * 3);
    let sampler = Sampler::new(frame, roi, side);
    sampler.warm(0..side);
    for (row, line) in out.chunks_exact_mut(side * 3).enumerate() {
        sampler.row(row, line);
    }
}

/// [`crop_into`] with the rows shared out over `parts` threads (the calling one among them). Every
/// row is computed exactly as `crop_into` computes it, so the crop is the same to the bit; only the
/// time differs. Extraction shares it over the cores other than the decoder's
/// ([`crate::tracker::default_crop_threads`]).
pub fn crop_into_parallel(frame: &Frame, roi: &Roi, side: usize, out: &mut [f32], parts: usize) {
    debug_assert_eq!(out.len(), side * side * 3);
    if parts <= 1 {
        return crop_into(frame, roi, side, out);
    }
    let sampler = Sampler::new(frame, roi, side);
    let rows_per_part = side.div_ceil(parts);
    let crop_part = |part: usize, lines: &mut [f32]| {
        let first_row = part * rows_per_part;
        sampler.warm(first_row..first_row + lines.len() / (side * 3));
        for (k, line) in lines.chunks_exact_mut(side * 3).enumerate() {
            sampler.row(first_row + k, line);
        }
    };
    let mut chunks = out.chunks_mut(rows_per_part * side * 3).enumerate();
    let first = chunks.next();
    std::thread::scope(|scope| {
        for (part, lines) in chunks {
            scope.spawn(move || crop_part(part, lines));
        }
        if let Some((part, lines)) = first {
            crop_part(part, lines);
        }
    });
}

/// What every row of one crop shares: the frame's planes and where the crop's rows lie in it.
struct Sampler<'a> {
    side: usize,
    /// Image position of crop pixel (0, 0)'s centre and the steps along a crop row and column.
    origin: [f64; 2],
    du: [f32; 2],
    dv: [f32; 2],
    planes: Planes<'a>,
    /// Whether the inside blocks take the gathered path ([`gather::block`]).
    gather: bool,
}

enum Planes<'a> {
    Rgb(Plane<'a>),
    /// Luma, the two chroma planes, and the box inside which a sample and its neighbours (chroma
    /// included) need no bounds checks.
    Yuv {
        luma: Plane<'a>,
        u: Plane<'a>,
        v: Plane<'a>,
        inside: [f32; 4],
    },
}

impl<'a> Sampler<'a> {
    fn new(frame: &'a Frame, roi: &Roi, side: usize) -> Self {
        let (w, h) = (frame.width as usize, frame.height as usize);
        let (s, c) = roi.rotation.sin_cos();
        let step = roi.size / side as f64;
        let origin = roi.to_image(0.5, 0.5, side as f64);
        let (du, dv) = ([(c * step) as f32, (s * step) as f32], [(-s * step) as f32, (c * step) as f32]);
        let planes = match frame.format {
            PixelFormat::Rgb24 => {
                Planes::Rgb(Plane { data: &frame.data, width: w, height: h, channels: 3, black: 0.0 })
            }
            PixelFormat::Yuv420p => {
                let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
                let chroma = |k: usize| Plane {
                    data: &frame.data[w * h + k * cw * ch..w * h + (k + 1) * cw * ch],
                    width: cw,
                    height: ch,
                    channels: 1,
                    black: 128.0,
                };
                Planes::Yuv {
                    luma: Plane { data: &frame.data[..w * h], width: w, height: h, channels: 1, black: 16.0 },
                    u: chroma(0),
                    v: chroma(1),
                    // Five columns short of the right edge (three suffice for the bilinear
                    // neighbours): the gathered path reads four bytes from each whole pixel, and
                    // the chroma planes' last one ends the frame.
                    inside: [1.0, w as f32 - 8.0, 1.0, h as f32 - 3.0],
                }
            }
        };
        Self { side, origin, du, dv, planes, gather: gather_available() }
    }

    /// Image position (minus half a pixel: pixel centres at integers) of crop row `row`'s first pixel.
    fn start(&self, row: usize) -> (f32, f32) {
        (
            (self.origin[0] + f64::from(self.dv[0]) * row as f64 - 0.5) as f32,
            (self.origin[1] + f64::from(self.dv[1]) * row as f64 - 0.5) as f32,
        )
    }

    /// Reads one byte of every cache line in the frame rows that crop rows `rows` sample, whole
    /// rows at a time, in memory order. The frame has just been written by the reader thread on
    /// another core; the crop's own reads (two short runs of a row per plane and crop row, a few
    /// cache lines each) come from there one miss at a time, while a pass in memory order is what
    /// the hardware prefetcher streams. In the run it takes a pose2sim crop from 2.2 to 1.4 ms,
    /// the pass included (`docs/BENCHMARKS.md`). Reading changes nothing: the crop is the same.
    fn warm(&self, rows: std::ops::Range<usize>) {
        if rows.is_empty() {
            return;
        }
        // The image rows under the crop rows' four corners, a pixel of bilinear neighbour beyond.
        let (mut top, mut bottom) = (f32::INFINITY, f32::NEG_INFINITY);
        for row in [rows.start, rows.end] {
            let (_, y) = self.start(row);
            for y in [y, y + self.du[1] * self.side as f32] {
                (top, bottom) = (top.min(y), bottom.max(y));
            }
        }
        let (top, bottom) = (top - 1.0, bottom + 2.0);
        let touch = |plane: &Plane<'_>, scale: f32| {
            let stride = plane.width * plane.channels;
            let first = (top * scale).max(0.0) as usize;
            let end = ((bottom * scale).max(0.0) as usize + 1).min(plane.height);
            if first >= end {
                return;
            }
            let bytes = &plane.data[first * stride..end * stride];
            let sum = bytes.iter().step_by(64).fold(0u8, |sum, &b| sum.wrapping_add(b));
            std::hint::black_box(sum);
        };
        match &self.planes {
            Planes::Rgb(plane) => touch(plane, 1.0),
            Planes::Yuv { luma, u, v, .. } => {
                touch(luma, 1.0);
                touch(u, 0.5);
                touch(v, 0.5);
            }
        }
    }

    /// Crop row `row`'s columns (first, last) whose samples and neighbours lie inside the box
    /// without bounds checks; first > last when none do (and for RGB frames).
    fn inside_columns(&self, row: usize) -> (usize, usize) {
        let Planes::Yuv { inside: [lo_x, hi_x, lo_y, hi_y], .. } = self.planes else { return (1, 0) };
        let (x, y) = self.start(row);
        inside_span(x, self.du[0], lo_x, hi_x, self.side)
            .and_then(|(a, b)| {
                let (c, d) = inside_span(y, self.du[1], lo_y, hi_y, self.side)?;
                (a.max(c) <= b.min(d)).then_some((a.max(c), b.min(d)))
            })
            .unwrap_or((1, 0))
    }

    /// Fills `line` (`side × 3` values) with crop row `row`.
    fn row(&self, row: usize, line: &mut [f32]) {
        let (mut x, mut y) = self.start(row);
        let du = self.du;
        match &self.planes {
            Planes::Rgb(plane) => {
                for px in line.chunks_exact_mut(3) {
                    for (k, value) in px.iter_mut().enumerate() {
                        *value = plane.sample(x, y, k) * (1.0 / 255.0);
                    }
                    x += du[0];
                    y += du[1];
                }
            }
            Planes::Yuv { luma, u: u_plane, v: v_plane, .. } => {
                // The columns whose samples and neighbours are inside take the fast path; only
                // the crop's overhang checks bounds.
                let (first, last) = self.inside_columns(row);
                // Blocks of the inside columns, then one column at a time for the rest; `x` and
                // `y` step by the same additions either way.
                let blocks_end = first + (last + 1).saturating_sub(first) / BLOCK * BLOCK;
                let mut col = 0;
                while col < self.side {
                    if col >= first && col + BLOCK <= blocks_end {
                        let (mut xs, mut ys, mut cxs, mut cys) =
                            ([0.0f32; BLOCK], [0.0; BLOCK], [0.0; BLOCK], [0.0; BLOCK]);
                        for k in 0..BLOCK {
                            (xs[k], ys[k], cxs[k], cys[k]) = (x, y, 0.5 * x - 0.25, 0.5 * y - 0.25);
                            x += du[0];
                            y += du[1];
                        }
                        let out = &mut line[3 * col..3 * (col + BLOCK)];
                        #[cfg(target_arch = "x86_64")]
                        if self.gather {
                            // SAFETY: AVX2 is present (`gather_available`), and every sample of
                            // the block lies inside (`inside_span`), four bytes from each whole
                            // pixel and the next row's included.
                            unsafe { gather::block(luma, u_plane, v_plane, [&xs, &ys, &cxs, &cys], out) };
                            col += BLOCK;
                            continue;
                        }
                        let (l, u, v) = (
                            luma.sample_block_inside(&xs, &ys),
                            u_plane.sample_block_inside(&cxs, &cys),
                            v_plane.sample_block_inside(&cxs, &cys),
                        );
                        for (k, px) in out.chunks_exact_mut(3).enumerate() {
                            px.copy_from_slice(&yuv_to_rgb(l[k], u[k], v[k]));
                        }
                        col += BLOCK;
                        continue;
                    }
                    let (cx, cy) = (0.5 * x - 0.25, 0.5 * y - 0.25);
                    if luma.far_outside(x, y) && u_plane.far_outside(cx, cy) {
                        // Black in every plane (Y 16, U and V 128) is RGB zero, as converted below.
                        line[3 * col..3 * col + 3].fill(0.0);
                        x += du[0];
                        y += du[1];
                        col += 1;
                        continue;
                    }
                    let (l, u, v) = if (first..=last).contains(&col) {
                        (luma.sample_inside(x, y), u_plane.sample_inside(cx, cy), v_plane.sample_inside(cx, cy))
                    } else {
                        (luma.sample(x, y, 0), u_plane.sample(cx, cy, 0), v_plane.sample(cx, cy, 0))
                    };
                    line[3 * col..3 * col + 3].copy_from_slice(&yuv_to_rgb(l, u, v));
                    x += du[0];
                    y += du[1];
                    col += 1;
                }
            }
        }
    }
}

/// Whether this CPU gathers: AVX2's eight loads in one instruction (x86-64 only).
fn gather_available() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    return false;
}

/// The inside blocks with AVX2: one gather fetches a sample's two neighbours in a row (four bytes
/// from its whole pixel), so a block of eight takes two gathers a plane where the portable path
/// makes 32 byte reads. Every float operation is [`Plane::sample_block_inside`]'s and
/// [`yuv_to_rgb`]'s, in the same order and without fused multiply-adds, so the crop is the same to
/// the bit (`the_gathered_blocks_are_the_portable_ones_to_the_bit`).
#[cfg(target_arch = "x86_64")]
mod gather {
    use std::arch::x86_64::*;

    use super::{BLOCK, Plane};

    /// The bilinear values of `plane` at the block's points `(xs, ys)`, all inside.
    #[target_feature(enable = "avx2")]
    fn sample(plane: &Plane<'_>, xs: &[f32; BLOCK], ys: &[f32; BLOCK]) -> __m256 {
        // Whole pixels and fractions exactly as `whole_and_fraction`.
        let split = |v: __m256| {
            let two_23 = _mm256_set1_ps(8_388_608.0);
            let shifted = _mm256_add_ps(v, two_23);
            let nearest = _mm256_sub_ps(shifted, two_23);
            // All ones (−1) where the nearest whole number is above `v`.
            let up = _mm256_castps_si256(_mm256_cmp_ps::<_CMP_GT_OQ>(nearest, v));
            let whole =
                _mm256_add_epi32(_mm256_sub_epi32(_mm256_castps_si256(shifted), _mm256_castps_si256(two_23)), up);
            (whole, _mm256_sub_ps(v, _mm256_cvtepi32_ps(whole)))
        };
        // SAFETY: both arrays hold BLOCK = 8 floats.
        let (x, y) = unsafe { (_mm256_loadu_ps(xs.as_ptr()), _mm256_loadu_ps(ys.as_ptr())) };
        let ((x0, fx), (y0, fy)) = (split(x), split(y));
        let width = plane.width as i32;
        let at = _mm256_add_epi32(_mm256_mullo_epi32(y0, _mm256_set1_epi32(width)), x0);
        let below = _mm256_add_epi32(at, _mm256_set1_epi32(width));
        let base = plane.data.as_ptr().cast::<i32>();
        // SAFETY: the caller's block is inside, where the box keeps four bytes from each whole
        // pixel, in its row and the next, within the plane.
        let (row, next) = unsafe { (_mm256_i32gather_epi32::<1>(base, at), _mm256_i32gather_epi32::<1>(base, below)) };
        // The gathered word's low byte is the whole pixel's, the next its right neighbour's.
        let low = |v: __m256i| _mm256_cvtepi32_ps(_mm256_and_si256(v, _mm256_set1_epi32(0xff)));
        let second = |v: __m256i| low(_mm256_srli_epi32::<8>(v));
        let (a, b, c, e) = (low(row), second(row), low(next), second(next));
        let top = _mm256_add_ps(a, _mm256_mul_ps(fx, _mm256_sub_ps(b, a)));
        let bottom = _mm256_add_ps(c, _mm256_mul_ps(fx, _mm256_sub_ps(e, c)));
        _mm256_add_ps(top, _mm256_mul_ps(fy, _mm256_sub_ps(bottom, top)))
    }

    /// RGB of the block's eight pixels into `out` (24 values, interleaved), as `yuv_to_rgb`.
    #[target_feature(enable = "avx2")]
    pub(super) fn block(
        luma: &Plane<'_>,
        u: &Plane<'_>,
        v: &Plane<'_>,
        [xs, ys, cxs, cys]: [&[f32; BLOCK]; 4],
        out: &mut [f32],
    ) {
        let set = _mm256_set1_ps;
        let l = _mm256_mul_ps(set(1.164), _mm256_sub_ps(sample(luma, xs, ys), set(16.0)));
        let u = _mm256_sub_ps(sample(u, cxs, cys), set(128.0));
        let v = _mm256_sub_ps(sample(v, cxs, cys), set(128.0));
        // `clamp(0, 1)`: the operand order keeps what `f32::clamp` keeps where the two are equal.
        let unit = |c: __m256| _mm256_min_ps(set(1.0), _mm256_max_ps(set(0.0), _mm256_mul_ps(c, set(1.0 / 255.0))));
        let r = unit(_mm256_add_ps(l, _mm256_mul_ps(set(1.596), v)));
        let g = unit(_mm256_sub_ps(_mm256_sub_ps(l, _mm256_mul_ps(set(0.392), u)), _mm256_mul_ps(set(0.813), v)));
        let b = unit(_mm256_add_ps(l, _mm256_mul_ps(set(2.017), u)));
        let mut channels = [[0.0f32; BLOCK]; 3];
        // SAFETY: each array holds BLOCK = 8 floats.
        unsafe {
            _mm256_storeu_ps(channels[0].as_mut_ptr(), r);
            _mm256_storeu_ps(channels[1].as_mut_ptr(), g);
            _mm256_storeu_ps(channels[2].as_mut_ptr(), b);
        }
        for (k, px) in out.chunks_exact_mut(3).enumerate() {
            px.copy_from_slice(&[channels[0][k], channels[1][k], channels[2][k]]);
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
        Frame { index: 0, width, height, format: PixelFormat::Rgb24, data: rgb }
    }

    #[test]
    fn yuv_frames_crop_to_the_same_colours_as_rgb() {
        // A flat 4 × 4 frame of one colour in limited-range BT.601: Y 81, U 90, V 240 is pure red.
        let mut data = vec![81u8; 16];
        data.extend([90u8; 4]);
        data.extend([240u8; 4]);
        let frame = Frame { index: 0, width: 4, height: 4, format: PixelFormat::Yuv420p, data };
        let mut out = vec![0.0; 2 * 2 * 3];
        crop_into(&frame, &Roi::square([2.0, 2.0], 2.0), 2, &mut out);
        assert!(out[0] > 0.97 && out[1] < 0.03 && out[2] < 0.03, "{:?}", &out[..3]);
        let mut outside = vec![1.0; 3];
        crop_into(&frame, &Roi::square([-50.0, -50.0], 2.0), 1, &mut outside);
        assert!(outside.iter().all(|&v| v.abs() < 1e-6), "outside is black: {outside:?}");
    }

    #[test]
    fn the_fast_inside_path_matches_bounds_checked_sampling_everywhere() {
        // A textured 37 × 29 YUV frame, cropped turned and hanging over two edges.
        let (w, h) = (37usize, 29usize);
        let bytes = PixelFormat::Yuv420p.frame_bytes(w as u32, h as u32);
        let data: Vec<u8> = (0..bytes).map(|i| ((i * 2_654_435_761) >> 13) as u8).collect();
        let frame = Frame { index: 0, width: w as u32, height: h as u32, format: PixelFormat::Yuv420p, data };
        let roi = Roi { center: [30.0, 20.0], size: 24.0, rotation: 0.7 };
        let side = 16;
        let mut out = vec![0.0; side * side * 3];
        crop_into(&frame, &roi, side, &mut out);
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        let plane = |range: std::ops::Range<usize>, width, height, black| Plane {
            data: &frame.data[range],
            width,
            height,
            channels: 1,
            black,
        };
        let luma = plane(0..w * h, w, h, 16.0);
        let u = plane(w * h..w * h + cw * ch, cw, ch, 128.0);
        let v = plane(w * h + cw * ch..bytes, cw, ch, 128.0);
        let mut inside = 0;
        for row in 0..side {
            for col in 0..side {
                let [x, y] = roi.to_image(col as f64 + 0.5, row as f64 + 0.5, side as f64);
                let (x, y) = ((x - 0.5) as f32, (y - 0.5) as f32);
                let (cx, cy) = (0.5 * x - 0.25, 0.5 * y - 0.25);
                let (l, u, v) =
                    (1.164 * (luma.sample(x, y, 0) - 16.0), u.sample(cx, cy, 0) - 128.0, v.sample(cx, cy, 0) - 128.0);
                let expected =
                    [l + 1.596 * v, l - 0.392 * u - 0.813 * v, l + 2.017 * u].map(|c| (c / 255.0).clamp(0.0, 1.0));
                let got = &out[3 * (row * side + col)..3 * (row * side + col) + 3];
                for k in 0..3 {
                    assert!(
                        (got[k] - expected[k]).abs() < 1e-3,
                        "({col}, {row}) channel {k}: {} vs {}",
                        got[k],
                        expected[k]
                    );
                }
                inside += usize::from((1.0..w as f32 - 3.0).contains(&x) && (1.0..h as f32 - 3.0).contains(&y));
            }
        }
        assert!(inside > side * side / 4 && inside < side * side, "both paths ran: {inside} inside");
    }

    #[test]
    fn the_fast_floor_and_whole_part_are_the_librarys_to_the_bit() {
        let mut values = vec![0.0f32, -0.0, 1.0, -1.0, 0.5, -0.5, 1919.0, 2_147_483_648.0, -3.0e9, f32::MAX];
        for k in 0..20_000 {
            let v = (k as f32 - 10_000.0) * 0.137;
            values.extend([v, v.next_up(), v.next_down(), v.round(), v.round().next_down()]);
        }
        for &v in &values {
            assert_eq!(floor(v).to_bits(), v.floor().to_bits(), "floor({v})");
            if (0.0..4_194_304.0).contains(&v) {
                let (whole, fraction) = whole_and_fraction(v);
                assert_eq!((whole, fraction.to_bits()), (v as i32, (v - (v as i32) as f32).to_bits()), "{v}");
            }
        }
        assert!(floor(f32::NAN).is_nan());
    }

    /// The crop with the gathered inside blocks on or off.
    fn crop_gathering(frame: &Frame, roi: &Roi, side: usize, gather: bool) -> Vec<f32> {
        let mut sampler = Sampler::new(frame, roi, side);
        sampler.gather = gather;
        let mut out = vec![-1.0; side * side * 3];
        for (row, line) in out.chunks_exact_mut(side * 3).enumerate() {
            sampler.row(row, line);
        }
        out
    }

    #[test]
    fn the_gathered_blocks_are_the_portable_ones_to_the_bit() {
        if !gather_available() {
            eprintln!("no AVX2 here: only the portable path runs");
            return;
        }
        let mut blocks = 0;
        // Odd and even sizes (chroma rounded up), crops inside, turned and over every edge.
        for (w, h) in [(1080u32, 1920u32), (1768, 994), (301, 203)] {
            let bytes = PixelFormat::Yuv420p.frame_bytes(w, h);
            let data: Vec<u8> = (0..bytes).map(|i| ((i * 2_654_435_761) >> 13) as u8).collect();
            let frame = Frame { index: 0, width: w, height: h, format: PixelFormat::Yuv420p, data };
            for k in 0..24 {
                let t = k as f64 / 24.0;
                let roi = Roi {
                    center: [f64::from(w) * (0.1 + 0.8 * t), f64::from(h) * (0.9 - 0.7 * t)],
                    size: f64::from(w.min(h)) * (0.3 + 1.2 * (k % 5) as f64 / 4.0),
                    rotation: -3.1 + 6.2 * t,
                };
                let (fast, portable) =
                    (crop_gathering(&frame, &roi, 256, true), crop_gathering(&frame, &roi, 256, false));
                let first_different = fast.iter().zip(&portable).position(|(a, b)| a.to_bits() != b.to_bits());
                assert_eq!(first_different, None, "{w} × {h}, {roi:?}");
                let sampler = Sampler::new(&frame, &roi, 256);
                blocks += (0..256)
                    .map(|row| sampler.inside_columns(row))
                    .filter(|&(first, last)| last + 1 >= first + BLOCK)
                    .count();
            }
        }
        assert!(blocks > 10_000, "the gathered path ran on {blocks} rows");
    }

    #[test]
    fn a_crop_shared_over_threads_is_the_same_to_the_bit() {
        let (w, h) = (64u32, 48u32);
        let bytes = PixelFormat::Yuv420p.frame_bytes(w, h);
        let data: Vec<u8> = (0..bytes).map(|i| ((i * 2_654_435_761) >> 13) as u8).collect();
        let yuv = Frame { index: 0, width: w, height: h, format: PixelFormat::Yuv420p, data };
        let roi = Roi { center: [40.0, 20.0], size: 50.0, rotation: -0.4 };
        for frame in [&yuv, &gradient(40, 30)] {
            for side in [17, 32] {
                let mut alone = vec![0.0; side * side * 3];
                crop_into(frame, &roi, side, &mut alone);
                for parts in [2, 3, 5] {
                    let mut shared = vec![-1.0; side * side * 3];
                    crop_into_parallel(frame, &roi, side, &mut shared, parts);
                    let same = alone.iter().zip(&shared).all(|(a, b)| a.to_bits() == b.to_bits());
                    assert!(same, "{side} px in {parts} parts");
                }
            }
        }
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
