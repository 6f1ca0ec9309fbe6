use std::path::Path;

use understudy_motion::{Fps, HumanMotion, Quat, Skeleton, SkeletonJoint, Vec3};

use super::euler::{Axis, RotationOrder};
use super::{AUTO_UNIT_CANDIDATES, BvhClip, BvhOptions, PLAUSIBLE_HEIGHT_M, Units, UpAxis, z_up_from_y_up};
use crate::{FormatError, Result};

/// Longer than any human bone, metres; such offsets are reported (some exports have 1.6 m end sites).
const IMPLAUSIBLE_BONE_M: f64 = 1.0;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Channel {
    Position(Axis),
    Rotation(Axis),
}

/// A joint as declared in the hierarchy, in file units and axes.
#[derive(Debug)]
struct DeclaredJoint {
    name: String,
    parent: Option<usize>,
    offset: Vec3,
    channels: Vec<Channel>,
    /// Index of this joint's first value in a motion row.
    first_value: usize,
    is_end_site: bool,
}

/// Hierarchy tokens with their 1-based line numbers.
struct Tokens<'a> {
    tokens: Vec<(usize, &'a str)>,
    next: usize,
    path: &'a Path,
}

const HINT_STRUCTURE: &str = "the file does not follow the BVH layout (HIERARCHY, ROOT/JOINT blocks, MOTION)";

impl<'a> Tokens<'a> {
    fn next(&mut self, expected: &str) -> Result<(usize, &'a str)> {
        let token = self.tokens.get(self.next).copied();
        self.next += 1;
        token.ok_or_else(|| {
            let line = self.tokens.last().map_or(1, |(l, _)| *l);
            FormatError::at_line(
                self.path,
                line,
                format!("file ends where {expected} was expected"),
                "the file is truncated",
            )
        })
    }

    fn expect(&mut self, word: &str) -> Result<usize> {
        let (line, token) = self.next(&format!("`{word}`"))?;
        if token.eq_ignore_ascii_case(word) {
            Ok(line)
        } else {
            Err(FormatError::at_line(self.path, line, format!("expected `{word}`, found `{token}`"), HINT_STRUCTURE))
        }
    }

    fn number(&mut self, what: &str) -> Result<f64> {
        let (line, token) = self.next(what)?;
        parse_number(token).ok_or_else(|| {
            FormatError::at_line(self.path, line, format!("expected {what}, found `{token}`"), HINT_STRUCTURE)
        })
    }

    /// The rest of the current line, joined by spaces (joint names may contain spaces).
    fn rest_of_line(&mut self, line: usize) -> String {
        let mut words = Vec::new();
        while let Some((l, word)) = self.tokens.get(self.next) {
            if *l != line {
                break;
            }
            words.push(*word);
            self.next += 1;
        }
        words.join(" ")
    }
}

fn parse_number(token: &str) -> Option<f64> {
    token.parse::<f64>().ok().filter(|x| x.is_finite())
}

fn parse_channel(token: &str) -> Option<Channel> {
    let lower = token.to_ascii_lowercase();
    let axis = match lower.as_bytes().first()? {
        b'x' => Axis::X,
        b'y' => Axis::Y,
        b'z' => Axis::Z,
        _ => return None,
    };
    match &lower[1..] {
        "position" => Some(Channel::Position(axis)),
        "rotation" => Some(Channel::Rotation(axis)),
        _ => None,
    }
}

/// Reads a BVH file (see the module docs for what it accepts).
pub fn read_bvh(path: &Path, options: BvhOptions) -> Result<BvhClip> {
    let text = std::fs::read_to_string(path).map_err(|e| FormatError::io(path, &e))?;
    parse_bvh(&text, path, options)
}

/// Parses BVH text; `path` only names the source in errors.
pub fn parse_bvh(text: &str, path: &Path, options: BvhOptions) -> Result<BvhClip> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    // The hierarchy: everything up to the MOTION line.
    let mut hierarchy = Vec::new();
    let mut motion_line = None;
    for (number, line) in lines.by_ref() {
        let trimmed = line.trim();
        if trimmed.eq_ignore_ascii_case("MOTION") {
            motion_line = Some(number);
            break;
        }
        hierarchy.extend(trimmed.split_ascii_whitespace().map(|t| (number, t)));
    }
    let mut tokens = Tokens { tokens: hierarchy, next: 0, path };
    let joints = parse_hierarchy(&mut tokens)?;
    let motion_line = motion_line.ok_or_else(|| {
        let last = text.lines().count().max(1);
        FormatError::at_line(path, last, "no MOTION section", "the file is truncated after its hierarchy")
    })?;
    let channel_count: usize = joints.iter().map(|j| j.channels.len()).sum();

    let (declared_frames, frame_time, rows) = parse_motion(&mut lines, path, motion_line, channel_count)?;
    let mut warnings = Vec::new();
    let frames = rows.len() / channel_count.max(1);
    if frames != declared_frames {
        warnings
            .push(format!("header declares {declared_frames} frames, the file has {frames} data rows; using the rows"));
    }
    let fps = Fps::from_frame_time(frame_time).map_err(|e| {
        FormatError::at_line(
            path,
            motion_line + 2,
            format!("bad Frame Time: {e}"),
            "Frame Time is seconds per frame, e.g. 0.0333333",
        )
    })?;

    let mut orders: Vec<String> = Vec::new();
    for joint in &joints {
        let order: String = joint
            .channels
            .iter()
            .filter_map(|c| match c {
                Channel::Rotation(a) => Some(a.letter()),
                Channel::Position(_) => None,
            })
            .collect();
        if !order.is_empty() && !orders.contains(&order) {
            orders.push(order);
        }
    }

    // Forward kinematics in file units (positions scale linearly), then the unit is chosen.
    let (mut positions, orientations) = forward_kinematics(&joints, &rows, channel_count, options.up);
    let metres_per_unit = match options.units {
        Units::Metres => 1.0,
        Units::Centimetres => 0.01,
        Units::Scale(s) => s,
        Units::Auto => auto_units(&joints, &positions, options.up, &mut warnings),
    };
    for p in &mut positions {
        *p *= metres_per_unit;
    }
    for joint in &joints {
        let is_bone = joint.parent.is_some_and(|p| joints[p].parent.is_some());
        let length_m = joint.offset.norm() * metres_per_unit;
        if is_bone && length_m > IMPLAUSIBLE_BONE_M {
            let kind = if joint.is_end_site { "end site" } else { "joint" };
            warnings
                .push(format!("{kind} {} is {length_m:.2} m from its parent, longer than any human bone", joint.name));
        }
    }
    let skeleton = Skeleton::new(
        joints
            .iter()
            .map(|j| SkeletonJoint {
                name: j.name.clone(),
                parent: j.parent,
                rest_offset: j.offset * metres_per_unit,
                is_end_site: j.is_end_site,
            })
            .collect(),
    )
    .map_err(|e| FormatError::new(path, None, e.to_string(), "joint names in a BVH must be unique"))?;
    let motion = HumanMotion::new(skeleton, fps, positions, orientations, None)
        .map_err(|e| FormatError::new(path, None, e.to_string(), "the file's values are not usable"))?;
    Ok(BvhClip { motion, declared_frames, metres_per_unit, rotation_orders: orders, warnings })
}

fn parse_hierarchy(tokens: &mut Tokens<'_>) -> Result<Vec<DeclaredJoint>> {
    tokens.expect("HIERARCHY")?;
    let mut joints = Vec::new();
    let mut first_value = 0;
    while tokens.next < tokens.tokens.len() {
        let line = tokens.expect("ROOT")?;
        let name = tokens.rest_of_line(line);
        parse_joint_body(tokens, &mut joints, name, None, &mut first_value)?;
    }
    if joints.is_empty() {
        return Err(FormatError::at_line(tokens.path, 1, "the hierarchy declares no joints", HINT_STRUCTURE));
    }
    Ok(joints)
}

fn parse_joint_body(
    tokens: &mut Tokens<'_>,
    joints: &mut Vec<DeclaredJoint>,
    name: String,
    parent: Option<usize>,
    first_value: &mut usize,
) -> Result<()> {
    let path = tokens.path;
    tokens.expect("{")?;
    let index = joints.len();
    joints.push(DeclaredJoint {
        name,
        parent,
        offset: Vec3::zeros(),
        channels: Vec::new(),
        first_value: *first_value,
        is_end_site: false,
    });
    loop {
        let (line, keyword) = tokens.next("`}`")?;
        match keyword.to_ascii_uppercase().as_str() {
            "OFFSET" => {
                let offset =
                    [tokens.number("an OFFSET x")?, tokens.number("an OFFSET y")?, tokens.number("an OFFSET z")?];
                joints[index].offset = Vec3::from(offset);
            }
            "CHANNELS" => {
                let (count_line, count_token) = tokens.next("a channel count")?;
                let count: usize = count_token.parse().map_err(|_| {
                    FormatError::at_line(
                        path,
                        count_line,
                        format!("expected a channel count, found `{count_token}`"),
                        HINT_STRUCTURE,
                    )
                })?;
                let mut channels = Vec::with_capacity(count);
                for k in 0..count {
                    let (channel_line, token) = tokens.next("a channel name")?;
                    if channel_line != count_line {
                        return Err(FormatError::at_line(
                            path,
                            count_line,
                            format!("CHANNELS {count} lists only {k} channel names on its line"),
                            "the count must match the channel names that follow it",
                        ));
                    }
                    let channel = parse_channel(token).ok_or_else(|| {
                        FormatError::at_line(
                            path,
                            channel_line,
                            format!("unknown channel `{token}`"),
                            "channels are Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation",
                        )
                    })?;
                    channels.push(channel);
                }
                let rotations = channels.iter().filter(|c| matches!(c, Channel::Rotation(_))).count();
                if rotations != 0 && rotations != 3 {
                    return Err(FormatError::at_line(
                        path,
                        count_line,
                        format!("joint has {rotations} rotation channels, expected 0 or 3"),
                        "each joint needs X, Y and Z rotation channels in some order",
                    ));
                }
                *first_value += channels.len();
                joints[index].channels = channels;
            }
            "JOINT" => {
                let name = tokens.rest_of_line(line);
                parse_joint_body(tokens, joints, name, Some(index), first_value)?;
            }
            "END" => {
                tokens.rest_of_line(line); // `Site`
                tokens.expect("{")?;
                tokens.expect("OFFSET")?;
                let offset =
                    [tokens.number("an OFFSET x")?, tokens.number("an OFFSET y")?, tokens.number("an OFFSET z")?];
                tokens.expect("}")?;
                let siblings = joints.iter().filter(|j| j.is_end_site && j.parent == Some(index)).count();
                let suffix = if siblings == 0 { String::new() } else { format!("{}", siblings + 1) };
                joints.push(DeclaredJoint {
                    name: format!("{}_End{suffix}", joints[index].name),
                    parent: Some(index),
                    offset: Vec3::from(offset),
                    channels: Vec::new(),
                    first_value: *first_value,
                    is_end_site: true,
                });
            }
            "}" => return Ok(()),
            _ => {
                return Err(FormatError::at_line(
                    path,
                    line,
                    format!("unexpected `{keyword}` in a joint block"),
                    HINT_STRUCTURE,
                ));
            }
        }
    }
}

type MotionHeader = (usize, f64, Vec<f64>);

fn parse_motion<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    path: &Path,
    motion_line: usize,
    channel_count: usize,
) -> Result<MotionHeader> {
    let mut header_value = |label: &str| -> Result<(usize, String)> {
        for (number, line) in lines.by_ref() {
            let trimmed = line.trim();
            if trimmed.is_empty() {
                continue;
            }
            let Some((key, value)) = trimmed.split_once(':') else {
                return Err(FormatError::at_line(
                    path,
                    number,
                    format!("expected `{label}: …`, found `{trimmed}`"),
                    "MOTION is followed by `Frames: N` and `Frame Time: SECONDS`",
                ));
            };
            if !key.trim().eq_ignore_ascii_case(label) {
                return Err(FormatError::at_line(
                    path,
                    number,
                    format!("expected `{label}:`, found `{key}:`"),
                    "MOTION is followed by `Frames: N` and `Frame Time: SECONDS`",
                ));
            }
            return Ok((number, value.trim().to_owned()));
        }
        Err(FormatError::at_line(path, motion_line, format!("MOTION has no `{label}:` line"), "the file is truncated"))
    };
    let (frames_line, frames_text) = header_value("Frames")?;
    let declared: usize = frames_text.parse().map_err(|_| {
        FormatError::at_line(
            path,
            frames_line,
            format!("expected a frame count, found `{frames_text}`"),
            "write `Frames: N`",
        )
    })?;
    let (time_line, time_text) = header_value("Frame Time")?;
    let frame_time = parse_number(&time_text).filter(|t| *t > 0.0).ok_or_else(|| {
        FormatError::at_line(
            path,
            time_line,
            format!("expected a positive frame time in seconds, found `{time_text}`"),
            "write e.g. `Frame Time: 0.0333333` for 30 fps",
        )
    })?;

    let mut values = Vec::with_capacity(declared.saturating_mul(channel_count).min(1 << 28));
    let mut last_line = time_line;
    for (number, line) in lines {
        last_line = number;
        let before = values.len();
        for (k, token) in line.split_ascii_whitespace().enumerate() {
            match parse_number(token) {
                Some(x) => values.push(x),
                None => {
                    return Err(FormatError::at_line(
                        path,
                        number,
                        format!("value {} is `{token}`, expected a number", k + 1),
                        "the data rows must hold only numbers",
                    ));
                }
            }
        }
        let found = values.len() - before;
        if found != 0 && found != channel_count {
            return Err(FormatError::at_line(
                path,
                number,
                format!("row has {found} values, expected {channel_count} (one per channel)"),
                if found < channel_count {
                    "the file may be truncated"
                } else {
                    "the hierarchy and the data rows disagree"
                },
            ));
        }
    }
    if values.is_empty() {
        return Err(FormatError::at_line(path, last_line, "MOTION has no data rows", "a BVH needs at least one frame"));
    }
    Ok((declared, frame_time, values))
}

/// Picks metres per file unit: the first of [`AUTO_UNIT_CANDIDATES`] that makes the person a
/// plausible height, judged first by the tallest the posed skeleton gets over the clip (robust to
/// rest poses with bones along x, as in LAFAN1), then by the rest skeleton's height (for clips
/// that never stand up).
fn auto_units(joints: &[DeclaredJoint], positions: &[Vec3], up: UpAxis, warnings: &mut Vec<String>) -> f64 {
    let n = joints.len();
    let frames = positions.len() / n.max(1);
    let mut tallest: f64 = 0.0;
    for t in 0..frames {
        let heights = (0..n).filter(|&j| !joints[j].is_end_site).map(|j| positions[t * n + j].z);
        let (lo, hi) = heights.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| (lo.min(z), hi.max(z)));
        tallest = tallest.max(hi - lo);
    }
    let rest = rest_height(joints, up);
    for height in [tallest, rest] {
        if let Some((_, scale)) =
            AUTO_UNIT_CANDIDATES.iter().find(|(_, scale)| PLAUSIBLE_HEIGHT_M.contains(&(height * scale)))
        {
            return *scale;
        }
    }
    warnings.push(format!(
        "the person is {tallest:.3} units tall at most; no known unit makes that a plausible height; assuming cm (pass the units to override)"
    ));
    0.01
}

/// Height of the rest skeleton along the up axis, in file units.
fn rest_height(joints: &[DeclaredJoint], up: UpAxis) -> f64 {
    let axis = match up {
        UpAxis::Y => 1,
        UpAxis::Z => 2,
    };
    let mut heights = vec![0.0; joints.len()];
    for (i, joint) in joints.iter().enumerate() {
        heights[i] = joint.parent.map_or(0.0, |p| heights[p]) + joint.offset[axis];
    }
    let (lo, hi) = heights.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| (lo.min(*h), hi.max(*h)));
    hi - lo
}

/// Global joint positions (file units, Z-up world axes) and orientations of every frame.
fn forward_kinematics(
    joints: &[DeclaredJoint],
    rows: &[f64],
    channel_count: usize,
    up: UpAxis,
) -> (Vec<Vec3>, Vec<Quat>) {
    let frames = rows.len() / channel_count.max(1);
    let world_from_file = match up {
        UpAxis::Y => z_up_from_y_up(),
        UpAxis::Z => Quat::identity(),
    };
    let orders: Vec<Option<RotationOrder>> = joints
        .iter()
        .map(|j| {
            let axes: Vec<Axis> =
                j.channels.iter().filter_map(|c| if let Channel::Rotation(a) = c { Some(*a) } else { None }).collect();
            (axes.len() == 3).then(|| RotationOrder([axes[0], axes[1], axes[2]]))
        })
        .collect();

    let n = joints.len();
    let mut positions = Vec::with_capacity(frames * n);
    let mut orientations = Vec::with_capacity(frames * n);
    // Global pose in file axes, reused per frame.
    let mut file_pos = vec![Vec3::zeros(); n];
    let mut file_rot = vec![Quat::identity(); n];
    for frame in 0..frames {
        let row = &rows[frame * channel_count..(frame + 1) * channel_count];
        for (i, joint) in joints.iter().enumerate() {
            let mut translation = joint.offset;
            let mut angles = [0.0; 3];
            let mut rotation_slot = 0;
            for (k, channel) in joint.channels.iter().enumerate() {
                let value = row[joint.first_value + k];
                match channel {
                    Channel::Position(axis) => translation[axis.index()] = value,
                    Channel::Rotation(_) => {
                        angles[rotation_slot] = value.to_radians();
                        rotation_slot += 1;
                    }
                }
            }
            let local = orders[i].map_or_else(Quat::identity, |o| o.compose(angles));
            match joint.parent {
                Some(p) => {
                    file_pos[i] = file_pos[p] + file_rot[p] * translation;
                    file_rot[i] = file_rot[p] * local;
                }
                None => {
                    file_pos[i] = translation;
                    file_rot[i] = local;
                }
            }
        }
        positions.extend(file_pos.iter().map(|p| world_from_file * p));
        orientations.extend(file_rot.iter().map(|q| world_from_file * q));
    }
    (positions, orientations)
}
