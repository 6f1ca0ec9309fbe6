//! The figures, each an SVG string: the share of plausible clips per prompt (the seed paper's
//! batch evaluation), retargeting error per clip, training curves, a tracked joint, and the
//! general shapes the evaluation's figures are made of (small multiples of lines, bars with error
//! bars). [`crate::png`] rasterizes any of them.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::{CurvePoint, JointTrace, TaskReport};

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
const GREEN: RGBColor = RGBColor(0x2c, 0xa0, 0x2c);
const PURPLE: RGBColor = RGBColor(0x94, 0x67, 0xbd);
/// Colours of a panel's lines, in order.
const LINE_COLOURS: [RGBColor; 5] = [KEPT, SECOND, REJECTED, GREEN, PURPLE];
const FONT: &str = "sans-serif";

fn failed<E: std::fmt::Debug>(figure: &'static str) -> impl Fn(E) -> FigureError {
    move |e| FigureError { figure, message: format!("{e:?}") }
}

/// One bar: its name under the axis, height, colour, the text over it and an error bar's half
/// height (0 draws none).
struct BarItem {
    label: String,
    value: f64,
    colour: RGBColor,
    text: String,
    spread: f64,
}

impl BarItem {
    fn new(label: String, value: f64, colour: RGBColor, text: String) -> Self {
        Self { label, value, colour, text, spread: 0.0 }
    }
}

/// Bars over named categories, with the value printed over each bar.
fn bars(
    figure: &'static str,
    caption: &str,
    y_desc: &str,
    y_max: f64,
    items: &[BarItem],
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
            .draw_series(items.iter().enumerate().map(|(i, item)| {
                let x = i as f64;
                Rectangle::new([(x + 0.15, 0.0), (x + 0.85, item.value.min(y_max))], item.colour.filled())
            }))
            .map_err(failed(figure))?;
        chart
            .draw_series(items.iter().enumerate().filter(|(_, item)| item.spread > 0.0).flat_map(|(i, item)| {
                // A vertical stroke from mean − spread to mean + spread, and a cap at each end.
                let (x, cap) = (i as f64 + 0.5, 0.08);
                let (lo, hi) = ((item.value - item.spread).max(0.0), (item.value + item.spread).min(y_max));
                [[(x, lo), (x, hi)], [(x - cap, lo), (x + cap, lo)], [(x - cap, hi), (x + cap, hi)]]
                    .map(|segment| PathElement::new(segment, BLACK.stroke_width(2)))
            }))
            .map_err(failed(figure))?;
        let centred = |v: VPos| (FONT, 13).into_font().color(&BLACK).pos(Pos::new(HPos::Center, v));
        chart
            .draw_series(items.iter().enumerate().map(|(i, item)| {
                let top = item.value + item.spread + 0.03 * y_max;
                Text::new(item.text.clone(), (i as f64 + 0.5, top.min(0.97 * y_max)), centred(VPos::Bottom))
            }))
            .map_err(failed(figure))?;
        for (i, item) in items.iter().enumerate() {
            let (x, y) = chart.backend_coord(&(i as f64 + 0.5, 0.0));
            root.draw(&Text::new(item.label.clone(), (x, y + 8), centred(VPos::Top))).map_err(failed(figure))?;
        }
        root.present().map_err(failed(figure))?;
    }
    Ok(svg)
}

/// A named line of `(x, y)` points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Line {
    pub name: String,
    pub points: Vec<(f64, f64)>,
}

impl Line {
    /// Values sampled every `dt` from x = 0.
    pub fn sampled(name: impl Into<String>, dt: f64, values: impl IntoIterator<Item = f64>) -> Self {
        Self { name: name.into(), points: values.into_iter().enumerate().map(|(i, v)| (i as f64 * dt, v)).collect() }
    }
}

/// One chart of a small-multiples figure: its title and lines (line k of every panel has the
/// same colour and meaning, named in the first panel's legend when there are several).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Panel {
    pub title: String,
    pub lines: Vec<Line>,
}

fn padded_range(values: impl Iterator<Item = f64>, min_pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) =
        values.filter(|v| v.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = ((hi - lo) * 0.08).max(min_pad);
    (lo - pad)..(hi + pad)
}

/// Panels in a grid of `columns` columns under one caption, sharing the axes' meaning (each
/// panel scaled to its own data). An empty list draws only the caption.
pub fn small_multiples(
    caption: &str,
    x_desc: &str,
    y_desc: &str,
    columns: usize,
    panels: &[Panel],
) -> Result<String, FigureError> {
    let figure = "small multiples";
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let size = (360 * columns as u32 + 40, 48 + 240 * rows as u32);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(failed(figure))?;
        let root = root.titled(caption, (FONT, 20)).map_err(failed(figure))?;
        for (k, (area, panel)) in root.split_evenly((rows, columns)).iter().zip(panels).enumerate() {
            let points = || panel.lines.iter().flat_map(|l| l.points.iter());
            let x = padded_range(points().map(|p| p.0), 1e-6);
            let x = x.start.max(points().map(|p| p.0).fold(f64::INFINITY, f64::min))..x.end;
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, (FONT, 14))
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(52)
                .build_cartesian_2d(x, padded_range(points().map(|p| p.1), 1e-3))
                .map_err(failed(figure))?;
            chart
                .configure_mesh()
                .x_desc(x_desc)
                .y_desc(y_desc)
                .x_labels(5)
                .y_labels(5)
                .label_style((FONT, 11))
                .draw()
                .map_err(failed(figure))?;
            for (j, line) in panel.lines.iter().enumerate() {
                let colour = LINE_COLOURS[j % LINE_COLOURS.len()];
                let series = chart
                    .draw_series(LineSeries::new(line.points.iter().copied(), colour.stroke_width(2)))
                    .map_err(failed(figure))?;
                if k == 0 && panel.lines.len() > 1 {
                    series
                        .label(line.name.clone())
                        .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], colour.stroke_width(2)));
                }
            }
            // A legend only where there is something to tell apart.
            if k == 0 && panel.lines.len() > 1 {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 11))
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK.mix(0.3))
                    .draw()
                    .map_err(failed(figure))?;
            }
        }
        root.present().map_err(failed(figure))?;
    }
    Ok(svg)
}

/// One bar with an error bar: a mean and its spread (e.g. one standard deviation).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ErrorBarItem {
    pub label: String,
    pub mean: f64,
    pub spread: f64,
}

/// Bars of means with error bars of ± spread, the mean printed over each.
pub fn error_bars(caption: &str, y_desc: &str, items: &[ErrorBarItem]) -> Result<String, FigureError> {
    let top = items.iter().map(|i| i.mean + i.spread).filter(|v| v.is_finite()).fold(0.0, f64::max);
    let top = if top > 0.0 { top * 1.3 } else { 1.0 };
    let items: Vec<BarItem> = items
        .iter()
        .map(|i| BarItem {
            spread: i.spread.max(0.0),
            ..BarItem::new(i.label.clone(), i.mean, KEPT, format!("{:.3}", i.mean))
        })
        .collect();
    bars("error bars", caption, y_desc, top, &items)
}

/// Per task, the policy's mean body-position error over its evaluation episodes, ± one standard
/// deviation across them (tasks without a policy show none).
pub fn policy_errors(tasks: &[TaskReport]) -> Result<Option<String>, FigureError> {
    let items: Vec<ErrorBarItem> = tasks
        .iter()
        .filter_map(|t| {
            let e = t.evaluation.as_ref()?;
            Some(ErrorBarItem { label: t.name.clone(), mean: e.body_pos_m, spread: e.body_pos_std_m })
        })
        .collect();
    if items.is_empty() {
        return Ok(None);
    }
    error_bars("policies: body position error (± one standard deviation over episodes)", "m", &items).map(Some)
}

/// One training curve: its name (as in `training.csv`), its title, and its value at a point
/// (`None` where the iteration did not measure it).
pub struct CurveSeries {
    pub name: &'static str,
    pub title: &'static str,
    pub value: fn(&CurvePoint) -> Option<f64>,
}

/// The curves a training run is judged by.
pub const TRAINING_SERIES: [CurveSeries; 4] = [
    CurveSeries { name: "mean_step_reward", title: "mean step reward", value: |p| Some(p.mean_step_reward) },
    CurveSeries { name: "episode_length", title: "episode length (steps)", value: |p| p.episode_length },
    CurveSeries { name: "body_pos_error_m", title: "body position error (m)", value: |p| p.body_pos_error_m },
    CurveSeries { name: "joint_pos_error_rad", title: "joint position error (rad)", value: |p| p.joint_pos_error_rad },
];

/// Training curves: [`TRAINING_SERIES`] per iteration, one panel each (curves never measured
/// are left out).
pub fn training_panels(curve: &[CurvePoint]) -> Result<String, FigureError> {
    let panels: Vec<Panel> = TRAINING_SERIES
        .iter()
        .map(|series| Panel {
            title: series.title.to_owned(),
            lines: vec![Line {
                name: "training".to_owned(),
                points: curve.iter().filter_map(|p| Some((p.iteration as f64, (series.value)(p)?))).collect(),
            }],
        })
        .filter(|p| p.lines.iter().any(|l| !l.points.is_empty()))
        .collect();
    small_multiples("training", "iteration", "", 2, &panels)
}

/// Per prompt, the share of its videos (or motions) that gave plausible robot motion.
pub fn plausible_share(tasks: &[TaskReport]) -> Result<String, FigureError> {
    let items: Vec<_> = tasks
        .iter()
        .map(|t| {
            let total = t.clips.len().max(1);
            let share = 100.0 * t.kept() as f64 / total as f64;
            BarItem::new(t.name.clone(), share, KEPT, format!("{}/{}", t.kept(), t.clips.len()))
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
            Some(BarItem::new(t.name.clone(), share, KEPT, format!("{share:.0} % · {:.3} m", e.body_pos_m)))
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
            Some(BarItem::new(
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
    let top = items.iter().map(|i| i.value).fold(1.0, f64::max) * 1.25;
    bars("retarget error", "retargeting: mean keypoint error (red: rejected)", "cm", top, &items).map(Some)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_bar_is_drawn_only_where_there_is_spread() {
        let item = |label: &str, spread| ErrorBarItem { label: label.into(), mean: 0.05, spread };
        let with = error_bars("e", "m", &[item("a", 0.01), item("b", 0.0)]).unwrap();
        let without = error_bars("e", "m", &[item("a", 0.0), item("b", 0.0)]).unwrap();
        // An error bar is three black strokes of width 2: the bar and its two caps.
        let strokes = |svg: &str| svg.matches("stroke=\"#000000\" stroke-width=\"2\"").count();
        assert_eq!(strokes(&with), strokes(&without) + 3, "{with}");
        assert!(with.contains("0.050"));
    }

    #[test]
    fn panels_are_laid_out_in_columns_and_named_once() {
        let panel = |title: &str| Panel {
            title: title.into(),
            lines: vec![Line::sampled("reference", 0.1, [0.0, 1.0]), Line::sampled("policy", 0.1, [0.0, 0.9])],
        };
        let svg =
            small_multiples("joints", "time (s)", "rad", 2, &[panel("knee"), panel("hip"), panel("ankle")]).unwrap();
        // Three panels in two columns: two rows.
        assert!(svg.contains("width=\"760\" height=\"528\""), "{}", &svg[..200]);
        for title in ["knee", "hip", "ankle"] {
            assert!(svg.contains(&format!("\n{title}\n</text>")), "{title}");
        }
        // The legend, in the first panel only.
        assert_eq!(svg.matches("\npolicy\n</text>").count(), 1);
    }

    #[test]
    fn training_panels_skip_curves_never_measured() {
        let curve: Vec<CurvePoint> = (1..=4)
            .map(|i| CurvePoint {
                iteration: i,
                mean_step_reward: 0.1 * i as f64,
                episode_length: Some(5.0),
                ..Default::default()
            })
            .collect();
        let svg = training_panels(&curve).unwrap();
        assert!(svg.contains("episode length"));
        assert!(!svg.contains("body position error"));
    }
}
