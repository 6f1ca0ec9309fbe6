//! The evaluation's figures, as the seed paper draws them: upper- and lower-body joint positions
//! (reference against executed), wrist and ankle heights, joint torques with and without a
//! payload, the error bars of the tracking errors over the episodes, and the anchored error along
//! the clip (where in it the error sits). PNG files in one folder.

use std::path::{Path, PathBuf};

use understudy_formats::atomic::write_atomically;
use understudy_report::{ErrorBarItem, FigureError, Line, Panel, error_bars, png, small_multiples};

use crate::eval_cmd::{Errors, EvalReport, FirstEpisode, OverTime};
use crate::failure::{Failure, Outcome};

/// Joints drawn per joint figure.
const JOINTS_PER_FIGURE: usize = 6;

pub const JOINTS_UPPER: &str = "joints_upper.png";
pub const JOINTS_LOWER: &str = "joints_lower.png";
pub const HEIGHTS: &str = "hands_feet_height.png";
pub const TORQUES: &str = "torques.png";
pub const ERRORS: &str = "errors.png";
pub const OVER_TIME: &str = "errors_over_time.png";
/// Every figure [`write`] draws.
pub const FILES: [&str; 6] = [JOINTS_UPPER, JOINTS_LOWER, HEIGHTS, TORQUES, ERRORS, OVER_TIME];

/// Writes every figure of `report` into `dir`; `unloaded` is the same policy's first episode
/// without the payload, when `report` carried one. Returns the files written.
pub fn write(dir: &Path, report: &EvalReport, unloaded: Option<&FirstEpisode>) -> Result<Vec<PathBuf>, Failure> {
    std::fs::create_dir_all(dir)
        .map_err(|e| Failure::new(format!("cannot create {}: {e}", dir.display()), "choose another --plots folder"))?;
    if !understudy_report::system_fonts_found() {
        eprintln!("note: no system font found; the figures have no text (install e.g. fonts-dejavu-core)");
    }
    let first = &report.first;
    let figures = [
        (JOINTS_UPPER, joints(first, &first.upper_joints, "upper-body joint positions")),
        (JOINTS_LOWER, joints(first, &first.lower_joints, "lower-body joint positions")),
        (HEIGHTS, heights(first)),
        (TORQUES, torques(first, report.payload_kg, unloaded)),
        (ERRORS, errors(report)),
        (OVER_TIME, over_time(report)),
    ];
    let mut written = Vec::new();
    for (name, svg) in figures {
        let path = dir.join(name);
        write_png(&path, svg)?;
        written.push(path);
    }
    Ok(written)
}

/// A figure rasterized to `path` (through a temporary file and a rename); also the training
/// curves' `training.png`.
pub fn write_png(path: &Path, svg: Result<String, FigureError>) -> Outcome {
    let bug = |e: FigureError| Failure::new(e.to_string(), "this is a bug in understudy's figures");
    let bytes = png(&svg.map_err(bug)?).map_err(bug)?;
    write_atomically(path, |w| std::io::Write::write_all(w, &bytes))?;
    Ok(())
}

/// The `count` entries of `candidates` with the largest `score`, in their original order.
fn top(candidates: &[usize], count: usize, score: impl Fn(usize) -> f64) -> Vec<usize> {
    let mut ranked: Vec<(usize, f64)> = candidates.iter().map(|&j| (j, score(j))).collect();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut chosen: Vec<usize> = ranked.into_iter().take(count).map(|(j, _)| j).collect();
    chosen.sort_by_key(|j| candidates.iter().position(|c| c == j));
    chosen
}

/// The range a series covers (0 for none).
pub fn span(values: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if hi >= lo { hi - lo } else { 0.0 }
}

/// Reference against executed for the group's joints the reference moves most.
fn joints(first: &FirstEpisode, group: &[usize], caption: &str) -> Result<String, FigureError> {
    let width = first.joint_names.len();
    let chosen = top(group, JOINTS_PER_FIGURE, |j| span(FirstEpisode::column(&first.reference_joint_pos, width, j)));
    let panels: Vec<Panel> = chosen
        .iter()
        .map(|&j| Panel {
            title: first.joint_names[j].trim_end_matches("_joint").replace('_', " "),
            lines: vec![
                Line::sampled("reference", first.dt, FirstEpisode::column(&first.reference_joint_pos, width, j)),
                Line::sampled("executed", first.dt, FirstEpisode::column(&first.joint_pos, width, j)),
            ],
        })
        .collect();
    small_multiples(&format!("{caption}: reference and executed"), "time (s)", "rad", 3, &panels)
}

/// Height of each hand and foot, reference against executed.
fn heights(first: &FirstEpisode) -> Result<String, FigureError> {
    let width = first.end_effector_names.len();
    let panels: Vec<Panel> = first
        .end_effector_names
        .iter()
        .enumerate()
        .map(|(k, name)| Panel {
            title: name.clone(),
            lines: vec![
                Line::sampled("reference", first.dt, FirstEpisode::column(&first.reference_end_effector_z, width, k)),
                Line::sampled("executed", first.dt, FirstEpisode::column(&first.end_effector_z, width, k)),
            ],
        })
        .collect();
    small_multiples("wrist and ankle heights: reference and executed", "time (s)", "m", 2, &panels)
}

/// Applied torques of the joints the payload changes most (or, without one, the most loaded).
fn torques(first: &FirstEpisode, payload_kg: f64, unloaded: Option<&FirstEpisode>) -> Result<String, FigureError> {
    let width = first.joint_names.len();
    let all: Vec<usize> = (0..width).collect();
    let column = |e: &FirstEpisode, j| FirstEpisode::column(&e.torques, width, j).collect::<Vec<f64>>();
    let mean_abs = |v: &[f64]| v.iter().map(|x| x.abs()).sum::<f64>() / v.len().max(1) as f64;
    let chosen = match unloaded {
        Some(u) => top(&all, JOINTS_PER_FIGURE, |j| {
            let (a, b) = (column(first, j), column(u, j));
            a.iter().zip(&b).map(|(x, y)| (x - y).abs()).sum::<f64>() / a.len().min(b.len()).max(1) as f64
        }),
        None => top(&all, JOINTS_PER_FIGURE, |j| mean_abs(&column(first, j))),
    };
    let loaded_name = if payload_kg > 0.0 { format!("{payload_kg} kg payload") } else { "no payload".to_owned() };
    let panels: Vec<Panel> = chosen
        .iter()
        .map(|&j| {
            let mut lines = Vec::new();
            if let Some(u) = unloaded {
                lines.push(Line::sampled("no payload", u.dt, column(u, j)));
            }
            lines.push(Line::sampled(loaded_name.clone(), first.dt, column(first, j)));
            Panel { title: first.joint_names[j].trim_end_matches("_joint").replace('_', " "), lines }
        })
        .collect();
    let caption = if unloaded.is_some() { "joint torques with and without the payload" } else { "joint torques" };
    small_multiples(caption, "time (s)", "N·m", 3, &panels)
}

/// Mean tracking errors over the episodes, ± one standard deviation.
fn errors(report: &EvalReport) -> Result<String, FigureError> {
    let stat = |label: &str, f: fn(&Errors) -> f64| {
        let (mean, spread) = report.mean_and_spread(f);
        ErrorBarItem { label: label.to_owned(), mean, spread }
    };
    let mut items = vec![
        stat("all bodies", |e| e.body_pos_m),
        stat("upper body", |e| e.upper_body_pos_m),
        stat("lower body", |e| e.lower_body_pos_m),
        stat("hands and feet", |e| e.end_effector_pos_m),
    ];
    // A sequence's segments, each from its own first frame: all bodies. Transitions are named
    // `from → to`, too long for a bar; they are numbered instead.
    let mut transitions = 0;
    items.extend(report.per_segment.iter().map(|g| {
        let label = if g.name.contains('→') {
            transitions += 1;
            format!("transition {transitions}")
        } else {
            g.name.clone()
        };
        ErrorBarItem { label, mean: g.errors.body_pos_m, spread: g.body_pos_std_m }
    }));
    let caption = format!(
        "body position error, {} episode{} (± 1 s.d.){}{}",
        report.per_episode.len(),
        if report.per_episode.len() == 1 { "" } else { "s" },
        if report.payload_kg > 0.0 { format!(", {} kg payload", report.payload_kg) } else { String::new() },
        if report.per_segment.is_empty() { "" } else { "; segments from their own starts" }
    );
    error_bars(&caption, "m", &items)
}

/// The anchored body error along the clip (all bodies, upper, lower), the mean over the trials
/// still running at each frame.
fn over_time(report: &EvalReport) -> Result<String, FigureError> {
    let o = &report.over_time;
    let line = |values: &[f64]| {
        let t0 = o.start_frame as f64 * o.dt;
        let mut points: Vec<(f64, f64)> = values.iter().enumerate().map(|(k, &e)| (t0 + k as f64 * o.dt, e)).collect();
        if points.is_empty() {
            // Every trial ended on its first step: nothing to draw but the start.
            points.push((t0, 0.0));
        }
        Line { name: "mean over the running trials".to_owned(), points }
    };
    let panel =
        |title: &str, values: fn(&OverTime) -> &[f64]| Panel { title: title.to_owned(), lines: vec![line(values(o))] };
    let panels = [
        panel("all bodies", |o| &o.anchored_body_pos_m),
        panel("upper body", |o| &o.anchored_upper_body_pos_m),
        panel("lower body", |o| &o.anchored_lower_body_pos_m),
    ];
    let reached = report.per_episode.iter().filter(|e| e.success).count();
    let caption = format!(
        "anchored body position error along the clip, mean over the trials still running ({} of {} reach the end)",
        reached,
        report.per_episode.len()
    );
    small_multiples(&caption, "time (s)", "m", 3, &panels)
}
