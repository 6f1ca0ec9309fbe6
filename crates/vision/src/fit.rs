//! From per-frame landmarks to a human motion with constant bone lengths.
//!
//! 1. **Gaps**: frames before the first and after the last detection are dropped; frames between
//!    are interpolated and get confidence 0.
//! 2. **Root translation** from the 2D track: BlazePose's world landmarks are metric but
//!    hip-centred, so per frame the translation `t` that projects them (pinhole camera, focal length
//!    from `fov_deg`) onto their image positions is solved by linear least squares, weighted by
//!    visibility (the rotation is known: the landmarks are already in camera axes).
//! 3. **Filtering**: zero-phase One-Euro on the landmarks and, more strongly, on the translation's
//!    depth (the noisiest term).
//! 4. **Skeleton**: bone lengths are medians over the clip (left and right averaged); each joint's
//!    frame is built from landmark triplets (pelvis from the hips and spine, torso from the
//!    shoulders and neck, head from the ears and nose, hands from wrist–index–pinky, feet from
//!    ankle–heel–toe, limbs from the bone and the parent's forward axis); positions are forward
//!    kinematics of those frames, so bone lengths are exactly constant and a BVH written from the
//!    motion reproduces it.
//! 5. **Ground**: static camera, flat floor: world Z is the camera's up; where a foot is down (low
//!    and slow), its lowest point is pinned to the floor height and the correction is interpolated
//!    between contacts, which removes depth noise from the height without flattening jumps; and
//!    the whole body is shifted horizontally so the foot stays at its mean position over that
//!    stance, which removes the same noise from the ground plane (a planted foot sliding).

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use understudy_motion::{Fps, HumanMotion, Quat, Skeleton, SkeletonJoint, Vec3, true_runs};

use crate::filter::OneEuro;
use crate::landmarks as lm;
use crate::tracker::Detection;

#[derive(Debug, Clone, Copy)]
pub struct FitOptions {
    /// Horizontal and vertical field of view of the long image side, degrees.
    pub fov_deg: f64,
    pub landmarks: OneEuro,
    /// Across the image (x, y of the translation) and along the view (depth).
    pub translation: OneEuro,
    pub depth: OneEuro,
    /// Landmarks below this visibility do not count towards bone lengths or the translation.
    pub min_visibility: f64,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            fov_deg: 60.0,
            landmarks: OneEuro { min_cutoff_hz: 1.5, beta: 1.0, derivative_cutoff_hz: 1.0 },
            translation: OneEuro { min_cutoff_hz: 1.5, beta: 1.0, derivative_cutoff_hz: 1.0 },
            depth: OneEuro { min_cutoff_hz: 0.4, beta: 0.3, derivative_cutoff_hz: 1.0 },
            min_visibility: 0.5,
        }
    }
}

/// The landmarks of a clip, one entry per decoded frame.
pub struct Observations<'a> {
    pub fps: f64,
    /// Working-frame size, pixels.
    pub width: u32,
    pub height: u32,
    pub detections: &'a [Option<Detection>],
}

/// Measured (not fitted) length statistics of one bone over the clip.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BoneSpread {
    pub bone: String,
    pub median_m: f64,
    /// Standard deviation over mean, frames where both ends are visible.
    pub coefficient_of_variation: f64,
}

pub struct Fitted {
    pub motion: HumanMotion,
    /// Decoded frame index of the motion's first frame.
    pub first_frame: usize,
    /// Per motion frame: whether the person was found there (else interpolated).
    pub found: Vec<bool>,
    pub bones: Vec<BoneSpread>,
    /// Per motion frame: whether a foot is down.
    pub contact: Vec<bool>,
    /// (Frame, body part) left/right swaps of the model undone.
    pub swapped_sides: usize,
}

/// The extracted skeleton's joints: name, parent, end site. Joint frames at rest are the world's
/// (x forward, y left, z up, a T-pose). The tips (heels, toes, nose, fingers) are joints, not end
/// sites: a BVH keeps joint names, not end-site names, and the retargeter finds toes by name.
const JOINTS: [(&str, Option<usize>, bool); 27] = [
    ("pelvis", None, false),
    ("left_hip", Some(0), false),
    ("left_knee", Some(1), false),
    ("left_ankle", Some(2), false),
    ("left_heel", Some(3), false),
    ("left_foot_index", Some(3), false),
    ("right_hip", Some(0), false),
    ("right_knee", Some(6), false),
    ("right_ankle", Some(7), false),
    ("right_heel", Some(8), false),
    ("right_foot_index", Some(8), false),
    ("spine", Some(0), false),
    ("thorax", Some(11), false),
    ("neck", Some(12), false),
    ("nose", Some(13), false),
    ("left_collar", Some(12), false),
    ("left_shoulder", Some(15), false),
    ("left_elbow", Some(16), false),
    ("left_wrist", Some(17), false),
    ("left_index", Some(18), false),
    ("left_pinky", Some(18), false),
    ("right_collar", Some(12), false),
    ("right_shoulder", Some(21), false),
    ("right_elbow", Some(22), false),
    ("right_wrist", Some(23), false),
    ("right_index", Some(24), false),
    ("right_pinky", Some(24), false),
];

/// Landmarks each joint's confidence comes from (the least visible of them).
const SOURCES: [&[usize]; 27] = [
    &[lm::LEFT_HIP, lm::RIGHT_HIP],
    &[lm::LEFT_HIP],
    &[lm::LEFT_KNEE],
    &[lm::LEFT_ANKLE],
    &[lm::LEFT_HEEL],
    &[lm::LEFT_FOOT_INDEX],
    &[lm::RIGHT_HIP],
    &[lm::RIGHT_KNEE],
    &[lm::RIGHT_ANKLE],
    &[lm::RIGHT_HEEL],
    &[lm::RIGHT_FOOT_INDEX],
    &[lm::LEFT_HIP, lm::RIGHT_HIP],
    &[lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER],
    &[lm::LEFT_EAR, lm::RIGHT_EAR],
    &[lm::NOSE],
    &[lm::LEFT_SHOULDER],
    &[lm::LEFT_SHOULDER],
    &[lm::LEFT_ELBOW],
    &[lm::LEFT_WRIST],
    &[lm::LEFT_INDEX],
    &[lm::LEFT_PINKY],
    &[lm::RIGHT_SHOULDER],
    &[lm::RIGHT_SHOULDER],
    &[lm::RIGHT_ELBOW],
    &[lm::RIGHT_WRIST],
    &[lm::RIGHT_INDEX],
    &[lm::RIGHT_PINKY],
];

/// Bones whose measured spread is reported: name, landmark ends.
const MEASURED_BONES: [(&str, usize, usize); 10] = [
    ("left_thigh", lm::LEFT_HIP, lm::LEFT_KNEE),
    ("right_thigh", lm::RIGHT_HIP, lm::RIGHT_KNEE),
    ("left_shin", lm::LEFT_KNEE, lm::LEFT_ANKLE),
    ("right_shin", lm::RIGHT_KNEE, lm::RIGHT_ANKLE),
    ("left_upper_arm", lm::LEFT_SHOULDER, lm::LEFT_ELBOW),
    ("right_upper_arm", lm::RIGHT_SHOULDER, lm::RIGHT_ELBOW),
    ("left_forearm", lm::LEFT_ELBOW, lm::LEFT_WRIST),
    ("right_forearm", lm::RIGHT_ELBOW, lm::RIGHT_WRIST),
    ("hips", lm::LEFT_HIP, lm::RIGHT_HIP),
    ("shoulders", lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER),
];

/// Rotation taking BVH-style Y-up joint axes to understudy's Z-up ones (x stays, y → z).
fn z_up_from_y_up() -> Quat {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
}

/// `v` without its component along unit `axis`, normalized; `None` when nearly parallel.
fn orth(v: Vec3, axis: Vec3) -> Option<Vec3> {
    let rest = v - axis * v.dot(&axis);
    (rest.norm() > 0.15 * v.norm().max(1e-9)).then(|| rest.normalize())
}

fn first_orth(hints: &[Vec3], axis: Vec3) -> Vec3 {
    hints.iter().find_map(|&h| orth(h, axis)).unwrap_or_else(|| {
        // Any perpendicular: the least aligned world axis.
        let pick = if axis.x.abs() < 0.9 { Vec3::x() } else { Vec3::y() };
        orth(pick, axis).unwrap_or_else(Vec3::z)
    })
}

fn unit_or(v: Vec3, fallback: Vec3) -> Vec3 {
    v.try_normalize(1e-9).unwrap_or(fallback)
}

fn from_columns(x: Vec3, y: Vec3, z: Vec3) -> Quat {
    UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z])))
}

/// Frame with `z` along `z_dir` and x from the first usable hint.
fn frame_zx(z_dir: Vec3, x_hints: &[Vec3]) -> Quat {
    let z = unit_or(z_dir, Vec3::z());
    let x = first_orth(x_hints, z);
    from_columns(x, z.cross(&x), z)
}

/// Frame with `z` along `z_dir` and y from the first usable hint.
fn frame_zy(z_dir: Vec3, y_hints: &[Vec3]) -> Quat {
    let z = unit_or(z_dir, Vec3::z());
    let y = first_orth(y_hints, z);
    from_columns(y.cross(&z), y, z)
}

/// Frame with `y` along `y_dir` and z from the first usable hint.
fn frame_yz(y_dir: Vec3, z_hints: &[Vec3]) -> Quat {
    let y = unit_or(y_dir, Vec3::y());
    let z = first_orth(z_hints, y);
    from_columns(y.cross(&z), y, z)
}

/// Frame with `y` along `y_dir` and x from the first usable hint.
fn frame_yx(y_dir: Vec3, x_hints: &[Vec3]) -> Quat {
    let y = unit_or(y_dir, Vec3::y());
    let x = first_orth(x_hints, y);
    from_columns(x, y, x.cross(&y))
}

/// Frame with `x` along `x_dir` and z from the first usable hint.
fn frame_xz(x_dir: Vec3, z_hints: &[Vec3]) -> Quat {
    let x = unit_or(x_dir, Vec3::x());
    let z = first_orth(z_hints, x);
    from_columns(x, z.cross(&x), z)
}

fn median(values: &mut [f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    values.sort_by(f64::total_cmp);
    values[values.len() / 2]
}

pub(crate) fn percentile(values: &[f64], q: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    sorted.get(((sorted.len().saturating_sub(1)) as f64 * q).round() as usize).copied().unwrap_or(0.0)
}

/// One frame's landmarks in the fit's terms.
#[derive(Clone)]
struct Sample {
    world: Vec<Vec3>,
    /// Working-frame pixels.
    image: Vec<[f64; 2]>,
    visibility: Vec<f64>,
}

impl Sample {
    fn of(d: &Detection) -> Self {
        Self {
            world: d.world.clone(),
            image: d.image[..33].iter().map(|p| [p[0], p[1]]).collect(),
            visibility: d.image[..33].iter().map(|p| p[3]).collect(),
        }
    }

    fn lerp(a: &Self, b: &Self, s: f64) -> Self {
        Self {
            world: a.world.iter().zip(&b.world).map(|(p, q)| p.lerp(q, s)).collect(),
            image: a
                .image
                .iter()
                .zip(&b.image)
                .map(|(p, q)| [p[0] + (q[0] - p[0]) * s, p[1] + (q[1] - p[1]) * s])
                .collect(),
            visibility: vec![0.0; 33],
        }
    }
}

/// Left/right landmark pairs by body part: BlazePose sometimes trades the sides of a part between
/// frames (profile views, crossed legs).
const SIDE_GROUPS: [&[(usize, usize)]; 3] = [
    &[(23, 24), (25, 26), (27, 28), (29, 30), (31, 32)],
    &[(11, 12), (13, 14), (15, 16), (17, 18), (19, 20), (21, 22)],
    &[(1, 4), (2, 5), (3, 6), (7, 8), (9, 10)],
];

/// Undoes side swaps: where a part's landmarks are much nearer the previous frame's with left and
/// right exchanged, they are exchanged. Returns the number of (frame, part) swaps undone.
fn unswap_sides(samples: &mut [Sample]) -> usize {
    let mut swaps = 0;
    for t in 1..samples.len() {
        let (before, after) = samples.split_at_mut(t);
        let (previous, current) = (&before[t - 1], &mut after[0]);
        for group in SIDE_GROUPS {
            let distance = |a: usize, b: usize| (current.world[a] - previous.world[b]).norm();
            let keep: f64 = group.iter().map(|&(l, r)| distance(l, l) + distance(r, r)).sum();
            let swap: f64 = group.iter().map(|&(l, r)| distance(r, l) + distance(l, r)).sum();
            if swap < 0.5 * keep {
                for &(l, r) in group {
                    current.world.swap(l, r);
                    current.image.swap(l, r);
                    current.visibility.swap(l, r);
                }
                swaps += 1;
            }
        }
    }
    swaps
}

/// The translation that projects `sample`'s world landmarks onto its image points.
fn solve_translation(sample: &Sample, focal: f64, centre: [f64; 2], min_visibility: f64) -> Option<Vec3> {
    let mut a = Matrix3::zeros();
    let mut b = Vec3::zeros();
    for i in 0..33 {
        let w = sample.visibility[i];
        if w < min_visibility {
            continue;
        }
        let p = sample.world[i];
        for (axis, pixel) in [(0, sample.image[i][0] - centre[0]), (1, sample.image[i][1] - centre[1])] {
            // focal · (p_axis + t_axis) = pixel · (p_z + t_z), linear in t.
            let mut row = Vec3::zeros();
            row[axis] = focal;
            row[2] = -pixel;
            let rhs = pixel * p.z - focal * p[axis];
            a += w * row * row.transpose();
            b += w * rhs * row;
        }
    }
    let t = a.try_inverse()? * b;
    (t.z > 0.2 && t.iter().all(|v| v.is_finite())).then_some(t)
}

/// Fits the clip; `None` when no frame holds the person.
pub fn fit(obs: &Observations<'_>, options: &FitOptions) -> Option<Result<Fitted, understudy_motion::MotionError>> {
    let found_at: Vec<usize> = (0..obs.detections.len()).filter(|&i| obs.detections[i].is_some()).collect();
    let (&first, &last) = (found_at.first()?, found_at.last()?);
    let frames = last - first + 1;
    // Each found frame, then the gap up to the next found one interpolated between the two.
    let mut samples: Vec<Sample> = Vec::with_capacity(frames);
    let mut found = Vec::with_capacity(frames);
    let sample_at = |t: usize| obs.detections[t].as_ref().map(Sample::of);
    samples.push(sample_at(first)?);
    found.push(true);
    for pair in found_at.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        let next = sample_at(b)?;
        let from = samples.len() - 1;
        for t in a + 1..b {
            let between = Sample::lerp(&samples[from], &next, (t - a) as f64 / (b - a) as f64);
            samples.push(between);
            found.push(false);
        }
        samples.push(next);
        found.push(true);
    }
    let swapped_sides = unswap_sides(&mut samples);
    let dt = 1.0 / obs.fps;
    let (w, h) = (f64::from(obs.width), f64::from(obs.height));
    let focal = 0.5 * w.max(h) / (0.5 * options.fov_deg.to_radians()).tan();
    let centre = [0.5 * w, 0.5 * h];

    // Root translation per frame, gaps held from the last solvable frame.
    let mut translation: Vec<Option<Vec3>> =
        samples.iter().map(|s| solve_translation(s, focal, centre, options.min_visibility)).collect();
    let fallback = translation.iter().flatten().next().copied().unwrap_or(Vec3::new(0.0, 0.0, 3.0));
    let mut held = fallback;
    for t in translation.iter_mut() {
        held = t.unwrap_or(held);
        *t = Some(held);
    }
    let translation: Vec<Vec3> = translation.into_iter().map(|t| t.unwrap_or(fallback)).collect();
    let filtered_t: Vec<Vec3> = {
        let axis = |k: usize, f: &OneEuro| f.zero_phase(&translation.iter().map(|t| t[k]).collect::<Vec<_>>(), dt);
        let (x, y, z) = (axis(0, &options.translation), axis(1, &options.translation), axis(2, &options.depth));
        (0..frames).map(|t| Vec3::new(x[t], y[t], z[t])).collect()
    };

    // Camera → world: x stays, the view direction becomes +y, image up becomes +z.
    let to_world = |p: Vec3| Vec3::new(p.x, p.z, -p.y);
    let mut measured: Vec<Vec<Vec3>> = vec![vec![Vec3::zeros(); 33]; frames];
    for (i, k) in (0..33).flat_map(|i| (0..3).map(move |k| (i, k))) {
        let series: Vec<f64> = samples.iter().map(|s| s.world[i][k]).collect();
        for (frame, v) in measured.iter_mut().zip(options.landmarks.zero_phase(&series, dt)) {
            frame[i][k] = v;
        }
    }
    for (t, frame) in measured.iter_mut().enumerate() {
        for p in frame.iter_mut() {
            *p = to_world(*p + filtered_t[t]);
        }
    }

    let visible = |t: usize, i: usize| samples[t].visibility[i] >= options.min_visibility;
    let length = |a: usize, b: usize| -> f64 {
        let mut both: Vec<f64> = (0..frames)
            .filter(|&t| visible(t, a) && visible(t, b))
            .map(|t| (measured[t][a] - measured[t][b]).norm())
            .collect();
        if both.len() < 3 {
            both = (0..frames).map(|t| (measured[t][a] - measured[t][b]).norm()).collect();
        }
        median(&mut both)
    };
    let bones: Vec<BoneSpread> = MEASURED_BONES
        .iter()
        .map(|&(bone, a, b)| {
            let lengths: Vec<f64> = (0..frames)
                .filter(|&t| found[t] && visible(t, a) && visible(t, b))
                .map(|t| (measured[t][a] - measured[t][b]).norm())
                .collect();
            let n = lengths.len().max(1) as f64;
            let mean = lengths.iter().sum::<f64>() / n;
            let var = lengths.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / n;
            BoneSpread {
                bone: bone.to_owned(),
                median_m: length(a, b),
                coefficient_of_variation: if mean > 0.0 { var.sqrt() / mean } else { 0.0 },
            }
        })
        .collect();

    let mid = |t: usize, a: usize, b: usize| 0.5 * (measured[t][a] + measured[t][b]);
    let pair = |l: (usize, usize), r: (usize, usize)| 0.5 * (length(l.0, l.1) + length(r.0, r.1));
    let mid_length = |a: (usize, usize), b: (usize, usize)| {
        let mut d: Vec<f64> = (0..frames).map(|t| (mid(t, a.0, a.1) - mid(t, b.0, b.1)).norm()).collect();
        median(&mut d)
    };
    let hip_half = 0.5 * length(lm::LEFT_HIP, lm::RIGHT_HIP);
    let shoulder_half = 0.5 * length(lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER);
    let thigh = pair((lm::LEFT_HIP, lm::LEFT_KNEE), (lm::RIGHT_HIP, lm::RIGHT_KNEE));
    let shin = pair((lm::LEFT_KNEE, lm::LEFT_ANKLE), (lm::RIGHT_KNEE, lm::RIGHT_ANKLE));
    let upper_arm = pair((lm::LEFT_SHOULDER, lm::LEFT_ELBOW), (lm::RIGHT_SHOULDER, lm::RIGHT_ELBOW));
    let forearm = pair((lm::LEFT_ELBOW, lm::LEFT_WRIST), (lm::RIGHT_ELBOW, lm::RIGHT_WRIST));
    let spine = mid_length((lm::LEFT_HIP, lm::RIGHT_HIP), (lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER));
    let neck = mid_length((lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER), (lm::LEFT_EAR, lm::RIGHT_EAR));

    // Measured frames of every joint, per frame.
    let up = Vec3::z();
    let frames_of = |t: usize| -> [Quat; 27] {
        let m = &measured[t];
        let pelvis = mid(t, lm::LEFT_HIP, lm::RIGHT_HIP);
        let thorax = mid(t, lm::LEFT_SHOULDER, lm::RIGHT_SHOULDER);
        let neck_p = mid(t, lm::LEFT_EAR, lm::RIGHT_EAR);
        let r_pelvis = frame_yz(m[lm::LEFT_HIP] - m[lm::RIGHT_HIP], &[thorax - pelvis, up]);
        let px = r_pelvis * Vec3::x();
        let r_spine = frame_zx(thorax - pelvis, &[px]);
        let r_thorax = frame_zy(neck_p - thorax, &[m[lm::LEFT_SHOULDER] - m[lm::RIGHT_SHOULDER], r_spine * Vec3::y()]);
        let (tx, tz) = (r_thorax * Vec3::x(), r_thorax * Vec3::z());
        let r_head = frame_yx(m[lm::LEFT_EAR] - m[lm::RIGHT_EAR], &[m[lm::NOSE] - neck_p, tx]);
        let leg = |hip: usize, knee: usize, ankle: usize, heel: usize, toe: usize| {
            let thigh = frame_zx(m[hip] - m[knee], &[px, up]);
            let shin = frame_zx(m[knee] - m[ankle], &[thigh * Vec3::x(), px]);
            let foot = frame_xz(m[toe] - m[heel], &[m[ankle] - m[heel], up]);
            (thigh, shin, foot)
        };
        let (lt, ls, lf) = leg(lm::LEFT_HIP, lm::LEFT_KNEE, lm::LEFT_ANKLE, lm::LEFT_HEEL, lm::LEFT_FOOT_INDEX);
        let (rt, rs, rf) = leg(lm::RIGHT_HIP, lm::RIGHT_KNEE, lm::RIGHT_ANKLE, lm::RIGHT_HEEL, lm::RIGHT_FOOT_INDEX);
        // Arms: y along the bone outwards on the left, inwards on the right (so rest frames agree).
        let arm = |sign: f64, shoulder: usize, elbow: usize, wrist: usize, index: usize, pinky: usize| {
            let collar = frame_yz(sign * (m[shoulder] - thorax), &[tz]);
            let upper = frame_yz(sign * (m[elbow] - m[shoulder]), &[collar * Vec3::z(), tx]);
            let fore = frame_yz(sign * (m[wrist] - m[elbow]), &[upper * Vec3::z(), upper * Vec3::x()]);
            let along = 0.5 * (m[index] + m[pinky]) - m[wrist];
            let hand = frame_yx(sign * along, &[m[index] - m[pinky], fore * Vec3::x()]);
            (collar, upper, fore, hand)
        };
        let (lc, lu, lfo, lh) =
            arm(1.0, lm::LEFT_SHOULDER, lm::LEFT_ELBOW, lm::LEFT_WRIST, lm::LEFT_INDEX, lm::LEFT_PINKY);
        let (rc, ru, rfo, rh) =
            arm(-1.0, lm::RIGHT_SHOULDER, lm::RIGHT_ELBOW, lm::RIGHT_WRIST, lm::RIGHT_INDEX, lm::RIGHT_PINKY);
        [
            r_pelvis, lt, ls, lf, lf, lf, rt, rs, rf, rf, rf, r_spine, r_thorax, r_head, r_head, lc, lu, lfo, lh, lh,
            lh, rc, ru, rfo, rh, rh, rh,
        ]
    };
    let orientations: Vec<[Quat; 27]> = (0..frames).map(frames_of).collect();

    // Rigid tips: median of their offset in the parent's measured frame, left and right mirrored.
    let tip = |joint: usize, from: usize, to: usize| -> Vec3 {
        let offsets: Vec<Vec3> =
            (0..frames).map(|t| orientations[t][joint].inverse() * (measured[t][to] - measured[t][from])).collect();
        let component = |k: usize| median(&mut offsets.iter().map(|o| o[k]).collect::<Vec<_>>());
        Vec3::new(component(0), component(1), component(2))
    };
    let mirrored = |l: Vec3, r: Vec3| {
        let avg = 0.5 * (l + Vec3::new(r.x, -r.y, r.z));
        (avg, Vec3::new(avg.x, -avg.y, avg.z))
    };
    let (l_heel, r_heel) = mirrored(tip(3, lm::LEFT_ANKLE, lm::LEFT_HEEL), tip(8, lm::RIGHT_ANKLE, lm::RIGHT_HEEL));
    let (l_toe, r_toe) =
        mirrored(tip(3, lm::LEFT_ANKLE, lm::LEFT_FOOT_INDEX), tip(8, lm::RIGHT_ANKLE, lm::RIGHT_FOOT_INDEX));
    let (l_index, r_index) =
        mirrored(tip(18, lm::LEFT_WRIST, lm::LEFT_INDEX), tip(24, lm::RIGHT_WRIST, lm::RIGHT_INDEX));
    let (l_pinky, r_pinky) =
        mirrored(tip(18, lm::LEFT_WRIST, lm::LEFT_PINKY), tip(24, lm::RIGHT_WRIST, lm::RIGHT_PINKY));
    let nose_offsets: Vec<Vec3> = (0..frames)
        .map(|t| orientations[t][13].inverse() * (measured[t][lm::NOSE] - mid(t, lm::LEFT_EAR, lm::RIGHT_EAR)))
        .collect();
    let nose = Vec3::new(
        median(&mut nose_offsets.iter().map(|o| o.x).collect::<Vec<_>>()),
        0.0,
        median(&mut nose_offsets.iter().map(|o| o.z).collect::<Vec<_>>()),
    );
    let offsets: [Vec3; 27] = [
        Vec3::zeros(),
        Vec3::new(0.0, hip_half, 0.0),
        Vec3::new(0.0, 0.0, -thigh),
        Vec3::new(0.0, 0.0, -shin),
        l_heel,
        l_toe,
        Vec3::new(0.0, -hip_half, 0.0),
        Vec3::new(0.0, 0.0, -thigh),
        Vec3::new(0.0, 0.0, -shin),
        r_heel,
        r_toe,
        Vec3::zeros(),
        Vec3::new(0.0, 0.0, spine),
        Vec3::new(0.0, 0.0, neck),
        nose,
        Vec3::zeros(),
        Vec3::new(0.0, shoulder_half, 0.0),
        Vec3::new(0.0, upper_arm, 0.0),
        Vec3::new(0.0, forearm, 0.0),
        l_index,
        l_pinky,
        Vec3::zeros(),
        Vec3::new(0.0, -shoulder_half, 0.0),
        Vec3::new(0.0, -upper_arm, 0.0),
        Vec3::new(0.0, -forearm, 0.0),
        r_index,
        r_pinky,
    ];

    // Forward kinematics of the measured frames.
    let mut positions: Vec<Vec3> = Vec::with_capacity(frames * 27);
    for (t, frame) in orientations.iter().enumerate() {
        let base = positions.len();
        for (j, &(_, parent, _)) in JOINTS.iter().enumerate() {
            let p = match parent {
                None => mid(t, lm::LEFT_HIP, lm::RIGHT_HIP),
                Some(p) => positions[base + p] + frame[p] * offsets[j],
            };
            positions.push(p);
        }
    }

    let feet_down = pin_to_floor(&mut positions, frames, dt);
    hold_feet_in_place(&mut positions, frames, &feet_down);
    let contact: Vec<bool> = (0..frames).map(|t| feet_down[0][t] || feet_down[1][t]).collect();

    let c = z_up_from_y_up();
    let skeleton = Skeleton::new(
        JOINTS
            .iter()
            .zip(&offsets)
            .map(|(&(name, parent, is_end_site), offset)| SkeletonJoint {
                name: name.to_owned(),
                parent,
                rest_offset: c.inverse() * offset,
                is_end_site,
            })
            .collect(),
    );
    let skeleton = match skeleton {
        Ok(s) => s,
        Err(e) => return Some(Err(e)),
    };
    let orientations: Vec<Quat> = orientations.iter().flat_map(|frame| frame.iter().map(|q| q * c)).collect();
    let confidence: Vec<f32> = (0..frames)
        .flat_map(|t| {
            let s = &samples[t];
            SOURCES.iter().map(move |src| src.iter().map(|&i| s.visibility[i]).fold(1.0, f64::min) as f32)
        })
        .collect();
    let fps = match Fps::new(obs.fps) {
        Ok(f) => f,
        Err(e) => return Some(Err(e)),
    };
    Some(HumanMotion::new(skeleton, fps, positions, orientations, Some(confidence)).map(|motion| Fitted {
        motion,
        first_frame: first,
        found,
        bones,
        contact,
        swapped_sides,
    }))
}

/// Joints the floor is measured on: heels and toes.
const FOOT_POINTS: [[usize; 2]; 2] = [[4, 5], [9, 10]];
/// A foot is down when its lowest point is within this of the floor and slower than `CONTACT_SPEED`.
const CONTACT_HEIGHT_M: f64 = 0.06;
const CONTACT_SPEED_M_PER_S: f64 = 0.5;

/// Moves every frame vertically so a foot that is down stands on z = 0; returns, per foot, the
/// frames where it is down.
fn pin_to_floor(positions: &mut [Vec3], frames: usize, dt: f64) -> [Vec<bool>; 2] {
    let n = JOINTS.len();
    let low = |positions: &[Vec3], t: usize, foot: usize| {
        FOOT_POINTS[foot].iter().map(|&j| positions[t * n + j].z).fold(f64::INFINITY, f64::min)
    };
    let lows: Vec<f64> = (0..frames).map(|t| low(positions, t, 0).min(low(positions, t, 1))).collect();
    let floor = percentile(&lows, 0.1);
    let speed = |t: usize, foot: usize| {
        let (a, b) = (t.saturating_sub(1), (t + 1).min(frames - 1));
        let centre =
            |t: usize| 0.5 * (positions[t * n + FOOT_POINTS[foot][0]] + positions[t * n + FOOT_POINTS[foot][1]]);
        (centre(b) - centre(a)).norm() / (dt * (b - a).max(1) as f64)
    };
    // Per frame: the correction that puts the lowest foot that is down on the floor.
    let mut correction: Vec<Option<f64>> = vec![None; frames];
    let mut contact = [vec![false; frames], vec![false; frames]];
    for t in 0..frames {
        for (foot, down) in contact.iter_mut().enumerate() {
            let z = low(positions, t, foot);
            if z - floor < CONTACT_HEIGHT_M && speed(t, foot) < CONTACT_SPEED_M_PER_S {
                down[t] = true;
                let c = floor - z;
                correction[t] = Some(correction[t].map_or(c, |prev: f64| prev.max(c)));
            }
        }
    }
    // Smoothed (zero-phase, 2 Hz) so the height correction never jerks.
    let offsets = OneEuro { min_cutoff_hz: 2.0, beta: 0.0, derivative_cutoff_hz: 1.0 }
        .zero_phase(&between_contacts(&correction), dt);
    for t in 0..frames {
        for p in &mut positions[t * n..(t + 1) * n] {
            p.z += offsets[t] - floor;
        }
    }
    contact
}

/// A correction known on some frames, for every frame: linear between the known ones, held
/// before the first and after the last.
fn between_contacts(correction: &[Option<f64>]) -> Vec<f64> {
    let known: Vec<(usize, f64)> = correction.iter().enumerate().filter_map(|(t, c)| c.map(|c| (t, c))).collect();
    let (Some(&(_, first_value)), Some(&(last, last_value))) = (known.first(), known.last()) else {
        return vec![0.0; correction.len()];
    };
    let mut out = vec![first_value; correction.len()];
    for pair in known.windows(2) {
        let ((a, va), (b, vb)) = (pair[0], pair[1]);
        for (t, o) in out.iter_mut().enumerate().take(b).skip(a) {
            let s = (t - a) as f64 / (b - a) as f64;
            *o = va * (1.0 - s) + vb * s;
        }
    }
    out[last..].iter_mut().for_each(|o| *o = last_value);
    out
}

/// Holds each foot still on the floor while it is down: per stance (a run of frames where the foot
/// is down), the horizontal shift that keeps the foot at its mean position over the stance,
/// averaged over the feet that are down, between stances interpolated ([`between_contacts`]). Not
/// smoothed: within a stance it must follow the frame-to-frame noise it cancels.
/// The shift is a local one around each stance's own mean, so walking keeps its path and the
/// correction never accumulates; what it removes is the depth noise of the root translation,
/// which otherwise slides a planted foot back and forth.
fn hold_feet_in_place(positions: &mut [Vec3], frames: usize, feet_down: &[Vec<bool>; 2]) {
    let n = JOINTS.len();
    let centre = |t: usize, foot: usize| {
        let [heel, toe] = FOOT_POINTS[foot];
        (0.5 * (positions[t * n + heel] + positions[t * n + toe])).xy()
    };
    let mut sums: Vec<Option<(nalgebra::Vector2<f64>, f64)>> = vec![None; frames];
    for (foot, down) in feet_down.iter().enumerate() {
        for stance in true_runs(down) {
            let anchor = stance.clone().map(|k| centre(k, foot)).sum::<nalgebra::Vector2<f64>>() / stance.len() as f64;
            for k in stance {
                let shift = anchor - centre(k, foot);
                let (sum, count) = sums[k].unwrap_or((nalgebra::Vector2::zeros(), 0.0));
                sums[k] = Some((sum + shift, count + 1.0));
            }
        }
    }
    let axis = |i: usize| -> Vec<f64> {
        between_contacts(&sums.iter().map(|s| s.map(|(sum, count)| sum[i] / count)).collect::<Vec<_>>())
    };
    let (dx, dy) = (axis(0), axis(1));
    for t in 0..frames {
        for p in &mut positions[t * n..(t + 1) * n] {
            p.x += dx[t];
            p.y += dy[t];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_right_handed_and_follow_their_axes() {
        let q = frame_zx(Vec3::new(0.0, 0.0, -2.0), &[Vec3::new(1.0, 0.0, 0.3)]);
        let m = q.to_rotation_matrix();
        assert!((m.matrix().determinant() - 1.0).abs() < 1e-9);
        assert!((q * Vec3::z() - Vec3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        assert!((q * Vec3::x() - Vec3::x()).norm() < 1e-12);
        // A hint along the main axis falls through to the next one.
        let q = frame_yz(Vec3::y(), &[Vec3::new(0.0, 3.0, 0.0), Vec3::z()]);
        assert!((q * Vec3::z() - Vec3::z()).norm() < 1e-12);
    }

    #[test]
    fn a_planted_foot_stays_put_while_the_body_jitters_and_a_step_keeps_its_length() {
        // 12 frames of a body jittering in the ground plane (depth noise); the left foot is down
        // on frames 0–4, the right on frames 7–11, and the body moves 0.5 m forward in between.
        let (n, frames) = (JOINTS.len(), 12);
        let jitter = |t: usize| Vec3::new(0.02 * ((t * 7 % 5) as f64 - 2.0), 0.03 * ((t * 3 % 4) as f64 - 1.5), 0.0);
        let walk = |t: usize| {
            Vec3::new(
                0.0,
                if t < 5 {
                    0.0
                } else if t < 7 {
                    0.25 * (t - 4) as f64
                } else {
                    0.5
                },
                0.0,
            )
        };
        let mut positions: Vec<Vec3> = (0..frames)
            .flat_map(|t| (0..n).map(move |j| Vec3::new(0.01 * j as f64, 0.0, 0.05 * j as f64) + walk(t) + jitter(t)))
            .collect();
        let down = [(0..frames).map(|t| t < 5).collect(), (0..frames).map(|t| t >= 7).collect()];
        let left_heel = |p: &[Vec3], t: usize| p[t * n + FOOT_POINTS[0][0]];
        let right_heel = |p: &[Vec3], t: usize| p[t * n + FOOT_POINTS[1][0]];
        let before_spread = (left_heel(&positions, 0) - left_heel(&positions, 1)).xy().norm();
        assert!(before_spread > 0.01, "the test needs jitter: {before_spread}");
        hold_feet_in_place(&mut positions, frames, &down);
        for t in 1..5 {
            assert!((left_heel(&positions, t) - left_heel(&positions, 0)).norm() < 1e-12, "left foot moved at {t}");
        }
        for t in 8..frames {
            assert!((right_heel(&positions, t) - right_heel(&positions, 7)).norm() < 1e-12, "right foot moved at {t}");
        }
        // Each stance sits at its own mean: the step is the 0.5 m walked, the jitter averaged out.
        let stride = right_heel(&positions, 7).y - left_heel(&positions, 0).y;
        let mean_jitter = |r: std::ops::Range<usize>| r.clone().map(|t| jitter(t).y).sum::<f64>() / r.len() as f64;
        assert!((stride - (0.5 + mean_jitter(7..12) - mean_jitter(0..5))).abs() < 1e-12, "stride {stride}");
        // Heights are the floor pin's business, not this one's.
        assert!((0..frames).all(|t| (positions[t * n + 3].z - 0.15).abs() < 1e-12));
    }

    #[test]
    fn the_translation_solve_recovers_a_known_offset() {
        let world: Vec<Vec3> = (0..33)
            .map(|i| Vec3::new((i % 5) as f64 * 0.1 - 0.2, (i / 5) as f64 * 0.2 - 0.7, (i % 3) as f64 * 0.05))
            .collect();
        let t = Vec3::new(0.4, -0.1, 3.5);
        let (focal, centre) = (800.0, [360.0, 640.0]);
        let image = world
            .iter()
            .map(|p| {
                let q = p + t;
                [centre[0] + focal * q.x / q.z, centre[1] + focal * q.y / q.z]
            })
            .collect();
        let sample = Sample { world, image, visibility: vec![1.0; 33] };
        let solved = solve_translation(&sample, focal, centre, 0.5).unwrap();
        assert!((solved - t).norm() < 1e-9, "{solved:?}");
    }
}
