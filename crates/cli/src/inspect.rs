use std::path::Path;

use serde::Serialize;
use understudy_formats::any::AnyMotion;

use crate::ReadArgs;
use crate::failure::{Failure, Outcome};
use crate::input;
use crate::policy_run::control_fps;

/// Lines printed of a list (self-colliding body pairs, the most frequent first; foot slides, the
/// longest first) before a "… N more" line; `--json` has them all.
const SHOWN_PER_LIST: usize = 5;

#[derive(Serialize)]
struct Report {
    file: String,
    format: &'static str,
    /// `human` or `robot`.
    kind: &'static str,
    frames: usize,
    fps: f64,
    duration_secs: f64,
    /// Human: skeleton joints; robot: actuated joints.
    joints: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    robot: Option<String>,
    /// Human: skeleton height at frame 0 (highest minus lowest joint), metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    height_m: Option<f64>,
    /// Robot: lowest and highest root height over the clip, metres.
    #[serde(skip_serializing_if = "Option::is_none")]
    root_height_range_m: Option<[f64; 2]>,
    /// Robot: joints that leave their range, with the number of frames and the worst excess (rad).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    limit_violations: Vec<LimitViolation>,
    /// Robot: the physical measures of the retargeter's report, taken on the motion alone
    /// (limits, speed, floor, feet while down, self-collision), so a motion from any tool is
    /// measured as understudy's own.
    #[serde(skip_serializing_if = "Option::is_none")]
    plausibility: Option<understudy_retarget::Plausibility>,
    /// Robot: whether its motors and the floor could perform the motion at all, frame by frame
    /// at the control rate (the reference's inverse dynamics against the effort limits and the
    /// floor's friction cones).
    #[serde(skip_serializing_if = "Option::is_none")]
    dynamics: Option<Dynamics>,
    warnings: Vec<String>,
}

#[derive(Serialize)]
struct Dynamics {
    /// The rate the frames below are counted at (the trainer's control rate).
    control_fps: f64,
    #[serde(flatten)]
    feasibility: understudy_track::Feasibility,
}

/// Joints over their effort limit printed (the most frames first); `--json` has them all.
const SHOWN_OVER_EFFORT: usize = 3;

#[derive(Serialize)]
struct LimitViolation {
    joint: String,
    frames: usize,
    worst_excess_rad: f64,
}

/// Joints of `motion` outside their range on `robot`, in joint order.
fn limit_violations(robot: &understudy_robot::Robot, motion: &understudy_motion::RobotMotion) -> Vec<LimitViolation> {
    robot
        .joints()
        .iter()
        .enumerate()
        .filter_map(|(j, joint)| {
            let excess: Vec<f64> = (0..motion.frames())
                .map(|t| joint.limit_excess(motion.joint_pos_at(t)[j]))
                .filter(|e| *e > understudy_robot::STORAGE_TOLERANCE_RAD)
                .collect();
            (!excess.is_empty()).then(|| LimitViolation {
                joint: joint.name.clone(),
                frames: excess.len(),
                worst_excess_rad: excess.iter().copied().fold(0.0, f64::max),
            })
        })
        .collect()
}

pub fn run(path: &Path, args: &ReadArgs, json: bool) -> Outcome {
    let input = input::read(path, args)?;
    let loaded = &input.loaded;
    let mut report = Report {
        file: path.display().to_string(),
        format: loaded.format.name(),
        kind: "human",
        frames: loaded.motion.frames(),
        fps: loaded.motion.fps().get(),
        duration_secs: loaded.motion.duration_secs(),
        joints: Vec::new(),
        robot: None,
        height_m: None,
        root_height_range_m: None,
        limit_violations: Vec::new(),
        plausibility: None,
        dynamics: None,
        warnings: loaded.warnings.clone(),
    };
    match &loaded.motion {
        AnyMotion::Human(motion) => {
            report.joints = motion.skeleton().names().map(str::to_owned).collect();
            let heights = (0..motion.skeleton().len()).map(|j| motion.position(0, j).z);
            let (lo, hi) = heights.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| (lo.min(z), hi.max(z)));
            report.height_m = Some(hi - lo);
        }
        AnyMotion::Robot(motion) => {
            report.kind = "robot";
            report.joints = motion.joint_names().to_vec();
            report.robot = loaded.robot.clone().or_else(|| input.robot.as_ref().map(|r| r.name().to_owned()));
            let (lo, hi) = motion
                .root_pos()
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
            report.root_height_range_m = Some([lo, hi]);
            if let Some(robot) = &input.robot {
                report.limit_violations = limit_violations(robot, motion);
                if let Ok(map) = understudy_retarget::RetargetMap::resolve(robot.name(), robot) {
                    report.plausibility = Some(understudy_retarget::assess(robot, &map, motion));
                }
                report.dynamics = dynamics(robot, motion);
            }
        }
    }
    if json {
        let text = serde_json::to_string_pretty(&report).map_err(|e| Failure::new(e.to_string(), ""))?;
        println!("{text}");
        return Ok(());
    }
    println!("{}", report.file);
    println!("  format    {} ({} motion)", report.format, report.kind);
    println!("  frames    {} at {} fps = {:.3} s", report.frames, loaded.motion.fps(), report.duration_secs);
    if let Some(robot) = &report.robot {
        println!("  robot     {robot}");
    }
    let label = if report.kind == "human" { "skeleton" } else { "joints" };
    let shown: Vec<&str> = report.joints.iter().take(8).map(String::as_str).collect();
    let more = report.joints.len().saturating_sub(shown.len());
    let tail = if more > 0 { format!(", … {more} more") } else { String::new() };
    println!("  {label:<9} {} ({}{tail})", report.joints.len(), shown.join(", "));
    if let Some(height) = report.height_m {
        println!("  height    {height:.2} m at frame 0");
    }
    if let Some([lo, hi]) = report.root_height_range_m {
        println!("  root z    {lo:.3} … {hi:.3} m");
    }
    for v in &report.limit_violations {
        println!(
            "  limit     {} outside its range in {} frames (by up to {:.3} rad)",
            v.joint, v.frames, v.worst_excess_rad
        );
    }
    if let Some(p) = &report.plausibility {
        print_plausibility(p, report.fps);
    }
    if let Some(d) = &report.dynamics {
        print_dynamics(d);
    }
    for warning in &report.warnings {
        println!("  warning: {warning}");
    }
    Ok(())
}

/// The motion's demand on the robot at the trainer's control rate; `None` for a motion too short
/// to differentiate.
fn dynamics(robot: &understudy_robot::Robot, motion: &understudy_motion::RobotMotion) -> Option<Dynamics> {
    let fps = control_fps(robot, &understudy_track::EnvConfig::default()).ok()?;
    let reference = understudy_track::TrackingReference::new(robot, motion, &[], fps).ok()?;
    Some(Dynamics { control_fps: fps.get(), feasibility: understudy_track::feasibility(robot, &reference) })
}

fn print_dynamics(d: &Dynamics) {
    let f = &d.feasibility;
    let at = |frame: usize| format!("{:.2} s", frame as f64 / d.control_fps);
    if f.over_effort.is_empty() {
        println!(
            "  motors    within their limits (the most: {:.0} % of {}'s at {})",
            100.0 * f.peak_effort_ratio,
            f.peak_effort_joint,
            at(f.peak_effort_frame)
        );
    }
    for o in f.over_effort.iter().take(SHOWN_OVER_EFFORT) {
        println!(
            "  motors    {} needs up to {:.1}× its {:.0} N·m (at {}), over it in {} frames from {}",
            o.joint,
            o.worst_ratio,
            o.effort_limit_nm,
            at(o.worst_frame),
            o.frames,
            at(o.first_frame)
        );
    }
    if f.over_effort.len() > SHOWN_OVER_EFFORT {
        println!("  motors    … {} more joints (--json lists them all)", f.over_effort.len() - SHOWN_OVER_EFFORT);
    }
    match f.first_unsupported_frame {
        None => println!("  support   the floor carries every frame"),
        Some(first) => println!(
            "  support   the floor cannot carry {} of {} frames, from {} (up to {:.0} N at {}, {:.0} N·m at {} left over)",
            f.unsupported_frames,
            f.frames,
            at(first),
            f.worst_unsupported_force_n,
            at(f.worst_unsupported_force_frame),
            f.worst_unsupported_torque_nm,
            at(f.worst_unsupported_torque_frame)
        ),
    }
}

/// The retargeter's measures of a robot motion at `fps` (times given with the frames, so a clip
/// read at another rate compares by time).
fn print_plausibility(p: &understudy_retarget::Plausibility, fps: f64) {
    let j = &p.joints;
    println!(
        "  limits    margin {:.3} rad ({}), speed up to {:.2} of its limit (p99 {:.1} rad/s), p99 acceleration {:.0} rad/s²",
        j.joint_limit_margin_rad,
        j.tightest_joint,
        j.max_speed_to_limit,
        j.p99_joint_speed_rad_per_sec,
        j.p99_joint_acc_rad_per_sec2
    );
    println!(
        "  floor     penetration {:.3} m; feet down {:.0} % of frames, sliding {:.3} m/s (median; p95 {:.3}), floating {:.3} m",
        p.penetration_m,
        100.0 * p.feet.foot_contact_fraction,
        p.feet.foot_slide_median_m_per_sec,
        p.feet.foot_slide_p95_m_per_sec,
        p.feet.foot_float_median_m
    );
    for slide in p.feet.slides.iter().take(SHOWN_PER_LIST) {
        println!("  slide     {}", slide_line(slide, fps));
    }
    if p.feet.slides.len() > SHOWN_PER_LIST {
        println!("  slide     … {} more (--json lists them all)", p.feet.slides.len() - SHOWN_PER_LIST);
    }
    if p.self_collisions.is_empty() {
        println!("  self      no self-collision");
    }
    let mut pairs: Vec<_> = p.self_collisions.iter().collect();
    pairs.sort_by_key(|c| std::cmp::Reverse(c.frames));
    for c in pairs.iter().take(SHOWN_PER_LIST) {
        println!(
            "  self      {} touches {} in {} frames ({:.2} s) from frame {} ({:.2} s; up to {:.3} m deep)",
            c.bodies[0],
            c.bodies[1],
            c.frames,
            c.frames as f64 / fps,
            c.first_frame,
            c.first_frame as f64 / fps,
            c.max_depth_m
        );
    }
    if pairs.len() > SHOWN_PER_LIST {
        println!("  self      … {} more pairs (--json lists them all)", pairs.len() - SHOWN_PER_LIST);
    }
}

/// One [`understudy_retarget::FootSlide`] as a line: where, how far and when.
pub fn slide_line(slide: &understudy_retarget::FootSlide, fps: f64) -> String {
    format!(
        "the {} foot slides {:.3} m over the floor without lifting, frames {}–{} ({:.2}–{:.2} s): a foot that carries the robot cannot",
        slide.foot,
        slide.distance_m,
        slide.from_frame,
        slide.to_frame,
        slide.from_frame as f64 / fps,
        slide.to_frame as f64 / fps
    )
}
