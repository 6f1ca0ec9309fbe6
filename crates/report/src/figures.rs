//! The report's figures, each an SVG string: the share of plausible clips per prompt (the seed
//! paper's batch evaluation), retargeting error per clip, training curves and a tracked joint.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{JointTrace, TaskReport};

/// Drawing failed (plotters reports only formatting errors for SVG strings).
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the {figure} figure: {message}")]
pub struct FigureError {
    pub figure: &'static str,
    pub message: String,
}

const SIZE: (u32, u32) = (720, 320);
const KEPT: RGBColor = RGBColor(0x1f, 0x77, 0xb4);
const REJECTED: RGBColor = RGBColor(0xd6, 0x27, 0x28);
const SECOND: RGBColor = RGBColor(0xff, 0x7f, 0x0e);
const FONT: &str = "sans-serif";

fn failed<E: std::fmt::Debug>(figure: &'static str) -> impl Fn(E) -> FigureError {
    move |e| FigureError { figure, message: format!("{e:?}") }
}

/// Bars over named categories: `(label, value, colour)`, with the value printed over each bar.
fn bars(
    figure: &'static str,
    caption: &str,
    y_desc: &str,
    y_max: f64,
    items: &[(String, f64, RGBColor, String)],
) -> Result<String, FigureError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(failed(figure))?;
        let n = items.len().max(1) as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(56)
            .build_cartesian_2d(0.0..n, 0.0..y_max)
            .map_err(failed(figure))?;
        chart.configure_mesh().disable_x_mesh().x_labels(0).y_desc(y_desc).draw().map_err(failed(figure))?;
        // Bar i spans [i + 0.15, i + 0.85]; its value above it and its name under the axis.
        chart
            .draw_series(items.iter().enumerate().map(|(i, (_, value, colour, _))| {
                let x = i as f64;
                Rectangle::new([(x + 0.15, 0.0), (x + 0.85, value.min(y_max))], colour.filled())
            }))
            .map_err(failed(figure))?;
        let centred = |v: VPos| (FONT, 13).into_font().color(&BLACK).pos(Pos::new(HPos::Center, v));
        chart
            .draw_series(items.iter().enumerate().map(|(i, (_, value, _, text))| {
                Text::new(
                    text.clone(),
                    (i as f64 + 0.5, (value + 0.03 * y_max).min(0.97 * y_max)),
                    centred(VPos::Bottom),
                )
            }))
            .map_err(failed(figure))?;
        for (i, (label, ..)) in items.iter().enumerate() {
            let (x, y) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
            root.draw(&Text::new(label.clone(), (x, y + 8), centred(VPos::Top))).map_err(failed(figure))?;
        }
        root.present().map_err(failed(figure))?;
    }
    Ok(svg)
}

/// Per prompt, the share of its videos (or motions) that gave plausible robot motion.
pub fn plausible_share(tasks: &[TaskReport]) -> Result<String, FigureError> {
    let items: Vec<_> = tasks
        .iter()
        .map(|t| {
            let total = t.clips.len().max(1);
            let share = 100.0 * t.kept() as f64 / total as f64;
            (t.name.clone(), share, KEPT, format!("{}/{}", t.kept(), t.clips.len()))
        })
        .collect();
    bars("plausible share", "plausible robot motion per prompt", "% of clips kept", 110.0, &items)
}

/// Per task, the evaluated policy's success rate (tasks without a policy show none).
pub fn policy_success(tasks: &[TaskReport]) -> Result<Option<String>, FigureError> {
    let items: Vec<_> = tasks
        .iter()
        .filter_map(|t| {
            let e = t.evaluation.as_ref()?;
            let share = 100.0 * e.success_rate;
            Some((t.name.clone(), share, KEPT, format!("{share:.0} % · {:.3} m", e.body_pos_m)))
        })
        .collect();
    if items.is_empty() {
        return Ok(None);
    }
    bars("policy success", "policies: success rate (and body position error)", "% of episodes", 110.0, &items).map(Some)
}

/// Mean keypoint error of each clip's retargeting; rejected clips in red.
pub fn retarget_errors(task: &TaskReport) -> Result<Option<String>, FigureError> {
    let items: Vec<_> = task
        .clips
        .iter()
        .filter_map(|c| {
            let r = c.retarget.as_ref()?;
            let colour = if c.kept { KEPT } else { REJECTED };
            Some((
                c.name.clone(),
                100.0 * r.keypoint_error_mean_m,
                colour,
                format!("{:.1}", 100.0 * r.keypoint_error_mean_m),
            ))
        })
        .collect();
    if items.is_empty() {
        return Ok(None);
    }
    let top = items.iter().map(|i| i.1).fold(1.0, f64::max) * 1.25;
    bars("retarget error", "retargeting: mean keypoint error (red: rejected)", "cm", top, &items).map(Some)
}

/// Two series over one x axis, each scaled to its own range and drawn on its own y axis.
fn dual_lines(
    figure: &'static str,
    caption: &str,
    x_desc: &str,
    left: (&str, &[(f64, f64)]),
    right: Option<(&str, &[(f64, f64)])>,
) -> Result<String, FigureError> {
    let range = |points: &[(f64, f64)]| {
        let (lo, hi) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let pad = ((hi - lo) * 0.08).max(1e-6);
        if lo.is_finite() { (lo - pad)..(hi + pad) } else { 0.0..1.0 }
    };
    let all = left.1.iter().chain(right.iter().flat_map(|r| r.1.iter()));
    let (x0, x1) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.0), hi.max(p.0)));
    let x_range = if x0.is_finite() && x1 > x0 { x0..x1 } else { 0.0..1.0 };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(failed(figure))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(caption, (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .right_y_label_area_size(if right.is_some() { 60 } else { 0 })
            .build_cartesian_2d(x_range.clone(), range(left.1))
            .map_err(failed(figure))?
            .set_secondary_coord(x_range, right.map_or(0.0..1.0, |r| range(r.1)));
        chart.configure_mesh().x_desc(x_desc).y_desc(left.0).draw().map_err(failed(figure))?;
        chart
            .draw_series(LineSeries::new(left.1.iter().copied(), KEPT.stroke_width(2)))
            .map_err(failed(figure))?
            .label(left.0)
            .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], KEPT.stroke_width(2)));
        if let Some((name, points)) = right {
            chart.configure_secondary_axes().y_desc(name).draw().map_err(failed(figure))?;
            chart
                .draw_secondary_series(LineSeries::new(points.iter().copied(), SECOND.stroke_width(2)))
                .map_err(failed(figure))?
                .label(name)
                .legend(|(x, y)| PathElement::new([(x, y), (x + 18, y)], SECOND.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(failed(figure))?;
        root.present().map_err(failed(figure))?;
    }
    Ok(svg)
}

/// Mean step reward (left axis) and episode length (right axis) per iteration.
pub fn training_curves(task: &TaskReport) -> Result<Option<String>, FigureError> {
    let Some(training) = &task.training else { return Ok(None) };
    if training.curve.is_empty() {
        return Ok(None);
    }
    let reward: Vec<(f64, f64)> = training.curve.iter().map(|p| (p.iteration as f64, p.mean_step_reward)).collect();
    let length: Vec<(f64, f64)> =
        training.curve.iter().filter_map(|p| Some((p.iteration as f64, p.episode_length?))).collect();
    let right = (!length.is_empty()).then_some(("episode length (steps)", length.as_slice()));
    dual_lines("training", "training", "iteration", ("mean step reward", &reward), right).map(Some)
}

/// The traced joint of the first evaluation episode: reference and policy.
pub fn joint_trace(trace: &JointTrace) -> Result<String, FigureError> {
    let at = |values: &[f64]| -> Vec<(f64, f64)> {
        values.iter().enumerate().map(|(i, v)| (i as f64 * trace.dt_secs, *v)).collect()
    };
    let (reference, policy) = (at(&trace.reference_rad), at(&trace.policy_rad));
    let figure = "joint trace";
    let all: Vec<f64> = reference.iter().chain(&policy).map(|p| p.1).collect();
    let (lo, hi) = all.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(*v), hi.max(*v)));
    let pad = ((hi - lo) * 0.08).max(1e-3);
    let y = if lo.is_finite() { (lo - pad)..(hi + pad) } else { -1.0..1.0 };
    let x_end = reference.len().max(policy.len()).max(2) as f64 * trace.dt_secs;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(failed(figure))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("tracking: {}", trace.joint), (FONT, 18))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_end, y)
            .map_err(failed(figure))?;
        chart.configure_mesh().x_desc("time (s)").y_desc("joint position (rad)").draw().map_err(failed(figure))?;
        for (name, points, colour) in [("reference", &reference, KEPT), ("policy", &policy, SECOND)] {
            chart
                .draw_series(LineSeries::new(points.iter().copied(), colour.stroke_width(2)))
                .map_err(failed(figure))?
                .label(name)
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK.mix(0.3))
            .draw()
            .map_err(failed(figure))?;
        root.present().map_err(failed(figure))?;
    }
    Ok(svg)
}
