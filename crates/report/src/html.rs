//! The page: plain HTML with one small style sheet and the figures inline.

use std::fmt::Write;

use crate::figures::{self, FigureError};
use crate::{ClipReport, RunReport, TaskReport};

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222}
h1{margin-bottom:0.2em}h2{border-bottom:1px solid #ccc;padding-bottom:0.2em;margin-top:2em}
table{border-collapse:collapse;margin:0.8em 0;font-size:0.9em}th,td{border:1px solid #ddd;padding:0.25em 0.6em;text-align:left;vertical-align:top}
th{background:#f4f4f4}td.num{text-align:right;font-variant-numeric:tabular-nums}
.kept{color:#1f6f2f;font-weight:600}.rejected{color:#b3261e;font-weight:600}.meta{color:#555}
figure{margin:1em 0}figure svg{max-width:100%;height:auto;border:1px solid #eee}code{background:#f4f4f4;padding:0 0.2em}";

/// `words` (or `fallback` where a report predates them), escaped, and marked as a flaw when `flaw`.
fn flagged(words: &str, fallback: &str, flaw: bool) -> String {
    let text = escape(if words.is_empty() { fallback } else { words });
    if flaw { format!("<span class=\"rejected\">{text}</span>") } else { text }
}

fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            _ => out.push(c),
        }
    }
    out
}

fn figure(out: &mut String, name: &str, svg: &str) {
    let _ = writeln!(out, "<figure data-figure=\"{name}\">{svg}</figure>");
}

fn links(items: &[(String, String)]) -> String {
    items
        .iter()
        .map(|(label, path)| format!("<a href=\"{}\">{}</a>", escape(path), escape(label)))
        .collect::<Vec<_>>()
        .join(" · ")
}

/// The whole report as one HTML document.
pub fn render_html(report: &RunReport) -> Result<String, FigureError> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{}</title><style>{STYLE}</style></head><body>",
        escape(&report.title)
    );
    let _ = writeln!(out, "<h1>{}</h1>", escape(&report.title));
    let _ = writeln!(
        out,
        "<p class=\"meta\">robot <b>{}</b> · tasks <code>{}</code> · this run took {:.1} s<br><code>{}</code></p>",
        escape(&report.robot),
        escape(&report.tasks_file),
        report.wall_secs,
        escape(&report.command)
    );
    for note in &report.notes {
        let _ = writeln!(out, "<p class=\"meta\">{}</p>", escape(note));
    }
    if !report.tasks_toml.is_empty() {
        let _ =
            writeln!(out, "<details><summary>tasks file</summary><pre>{}</pre></details>", escape(&report.tasks_toml));
    }
    batch(&mut out, report)?;
    for task in &report.tasks {
        task_section(&mut out, task)?;
    }
    out.push_str("</body></html>\n");
    Ok(out)
}

/// The seed paper's batch evaluation: per prompt, how many clips gave plausible robot motion.
fn batch(out: &mut String, report: &RunReport) -> Result<(), FigureError> {
    out.push_str("<h2>Batch evaluation</h2>\n<table><tr><th>task</th><th>prompt</th><th>clips</th><th>kept</th><th>share</th><th>rejected because</th></tr>\n");
    for task in &report.tasks {
        let reasons: Vec<String> = task
            .clips
            .iter()
            .filter(|c| !c.kept)
            .map(|c| format!("{}: {}", escape(&c.name), escape(&c.reasons.join("; "))))
            .collect();
        let _ = writeln!(
            out,
            "<tr><td><a href=\"#task-{0}\">{0}</a></td><td>{1}</td><td class=\"num\">{2}</td><td class=\"num\">{3}</td><td class=\"num\">{4:.0} %</td><td>{5}</td></tr>",
            escape(&task.name),
            escape(&task.prompt),
            task.clips.len(),
            task.kept(),
            100.0 * task.kept() as f64 / task.clips.len().max(1) as f64,
            reasons.join("<br>")
        );
    }
    out.push_str("</table>\n");
    figure(out, "plausible-share", &figures::plausible_share(&report.tasks)?);
    if let Some(svg) = figures::policy_success(&report.tasks)? {
        figure(out, "policy-success", &svg);
    }
    if let Some(svg) = figures::policy_errors(&report.tasks)? {
        figure(out, "policy-errors", &svg);
    }
    Ok(())
}

fn clip_row(out: &mut String, clip: &ClipReport) {
    let verdict = if clip.kept {
        "<span class=\"kept\">kept</span>".to_owned()
    } else {
        format!("<span class=\"rejected\">rejected</span><br>{}", escape(&clip.reasons.join("; ")))
    };
    // Rounded first, so a −1e-9 margin prints as 0.000 rather than −0.000.
    let num = |v: Option<f64>, digits: usize| {
        v.map_or("–".to_owned(), |v| {
            let scale = 10f64.powi(digits as i32);
            format!("{:.digits$}", (v * scale).round() / scale + 0.0)
        })
    };
    let r = clip.retarget.as_ref();
    let _ = writeln!(
        out,
        "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{:.2}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td><td>{}</td></tr>",
        escape(&clip.name),
        escape(&clip.source),
        clip.frames,
        clip.duration_secs,
        num(clip.person_fraction.map(|f| 100.0 * f), 0),
        num(r.map(|r| 100.0 * r.keypoint_error_mean_m), 1),
        num(r.map(|r| r.joint_limit_margin_rad), 3),
        num(r.map(|r| r.max_speed_to_limit), 2),
        num(r.map(|r| 1000.0 * r.penetration_m), 1),
        r.map_or("–".to_owned(), |r| r.self_collision_frames.to_string()),
        verdict,
        links(&clip.artefacts)
    );
}

fn task_section(out: &mut String, task: &TaskReport) -> Result<(), FigureError> {
    let _ = writeln!(out, "<h2 id=\"task-{0}\">{0}</h2>\n<p>“{1}”</p>", escape(&task.name), escape(&task.prompt));
    out.push_str("<table><tr><th>clip</th><th>source</th><th>frames</th><th>s</th><th>person %</th><th>keypoint err cm</th><th>limit margin rad</th><th>v/v<sub>max</sub></th><th>penetration mm</th><th>self-collision frames</th><th>verdict</th><th>files</th></tr>\n");
    for clip in &task.clips {
        clip_row(out, clip);
    }
    out.push_str("</table>\n");
    if let Some(svg) = figures::retarget_errors(task)? {
        figure(out, "retarget-errors", &svg);
    }
    if let Some(stopped) = &task.stopped {
        let _ = writeln!(out, "<p class=\"rejected\">stopped: {}</p>", escape(stopped));
    }
    if let Some(seq) = &task.sequence {
        let _ = writeln!(
            out,
            "<h3>Sequence</h3><p>{} frames at {} fps ({:.1} s), {} seam{}</p>",
            seq.frames,
            seq.fps,
            seq.duration_secs,
            seq.seams.len(),
            if seq.seams.len() == 1 { "" } else { "s" }
        );
        if !seq.seams.is_empty() {
            out.push_str(
                "<table><tr><th>seam</th><th>transition s</th><th>v/v<sub>max</sub></th><th>limits</th><th>self-collision</th></tr>\n",
            );
            for s in &seq.seams {
                let _ = writeln!(
                    out,
                    "<tr><td>{} → {}</td><td class=\"num\">{:.2}</td><td class=\"num\">{:.2}</td><td>{}</td><td>{}</td></tr>",
                    escape(&s.from),
                    escape(&s.to),
                    s.transition_secs,
                    s.max_speed_to_limit,
                    flagged(&s.limits, if s.limits_respected { "kept" } else { "violated" }, !s.limits_respected),
                    flagged(
                        &s.self_collision,
                        if s.self_collision_frames == 0 { "none" } else { "left" },
                        s.self_collision_frames > 0
                    ),
                );
            }
            out.push_str("</table>\n");
        }
    }
    if let Some(training) = &task.training {
        let _ = writeln!(
            out,
            "<h3>Training</h3><p>{} iterations, {} samples, {} environments</p>",
            training.iterations, training.samples, training.envs
        );
        if !training.curve.is_empty() {
            figure(out, "training", &figures::training_panels(&training.curve)?);
        }
    }
    if let Some(e) = &task.evaluation {
        let _ = writeln!(
            out,
            "<h3>Evaluation</h3><table><tr><th>episodes</th><th>success</th><th>body MAE m</th><th>upper m</th><th>lower m</th><th>joint rad</th><th>end effector m</th><th>body MAE anchored m</th></tr>\n<tr><td class=\"num\">{}</td><td class=\"num\">{:.0} %</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td></tr></table>",
            e.episodes,
            100.0 * e.success_rate,
            e.body_pos_m,
            e.upper_body_pos_m,
            e.lower_body_pos_m,
            e.joint_pos_rad,
            e.end_effector_pos_m,
            e.anchored_body_pos_m
        );
        if !e.segments.is_empty() {
            let _ = writeln!(
                out,
                "<p>Each segment from its own first frame:</p><table><tr><th>segment</th><th>steps</th><th>success</th><th>body MAE m</th></tr>"
            );
            for g in &e.segments {
                let _ = writeln!(
                    out,
                    "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{:.0} %</td><td class=\"num\">{:.3}</td></tr>",
                    escape(&g.name),
                    g.steps,
                    100.0 * g.success_rate,
                    g.body_pos_m
                );
            }
            out.push_str("</table>\n");
        }
        if let Some(trace) = &e.trace {
            figure(out, "joint-trace", &figures::joint_trace(trace)?);
        }
    }
    if !task.artefacts.is_empty() {
        let _ = writeln!(out, "<p>files: {}</p>", links(&task.artefacts));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CurvePoint, EvaluationReport, JointTrace, RetargetSummary, SegmentEvaluation, TrainingReport};

    fn sample() -> RunReport {
        let clip = |name: &str, kept: bool, err: f64| ClipReport {
            name: name.into(),
            source: "motion".into(),
            kept,
            reasons: if kept { vec![] } else { vec!["pelvis reaches 24.0 m/s (limit 10 m/s) at frame 60".into()] },
            frames: 133,
            duration_secs: 4.4,
            retarget: Some(RetargetSummary { keypoint_error_mean_m: err, ..Default::default() }),
            ..Default::default()
        };
        RunReport {
            title: "understudy run <demo>".into(),
            tasks_toml: "[[task]]\nprompt = \"<wave>\"\n".into(),
            robot: "g1".into(),
            tasks: vec![TaskReport {
                name: "wave".into(),
                prompt: "a person waves & smiles".into(),
                clips: vec![clip("a", true, 0.04), clip("b", true, 0.05), clip("c", false, 0.2)],
                training: Some(TrainingReport {
                    iterations: 3,
                    samples: 100,
                    envs: 4,
                    curve: (1..=3)
                        .map(|i| CurvePoint {
                            iteration: i,
                            mean_step_reward: i as f64,
                            episode_length: Some(10.0 * i as f64),
                            body_pos_error_m: None,
                            joint_pos_error_rad: None,
                        })
                        .collect(),
                }),
                evaluation: Some(EvaluationReport {
                    episodes: 2,
                    body_pos_m: 0.08,
                    body_pos_std_m: 0.02,
                    trace: Some(JointTrace {
                        joint: "right_elbow_joint".into(),
                        dt_secs: 0.02,
                        reference_rad: vec![0.0, 0.5, 1.0],
                        policy_rad: vec![0.0, 0.4, 0.9],
                    }),
                    segments: vec![SegmentEvaluation {
                        name: "wave → <squat>".into(),
                        steps: 32,
                        success_rate: 0.5,
                        body_pos_m: 0.061,
                    }],
                    ..Default::default()
                }),
                ..Default::default()
            }],
            ..Default::default()
        }
    }

    #[test]
    fn the_page_holds_every_figure_and_escapes_text() {
        let html = render_html(&sample()).unwrap();
        for name in ["plausible-share", "policy-success", "policy-errors", "retarget-errors", "training", "joint-trace"]
        {
            assert!(html.contains(&format!("data-figure=\"{name}\"><svg")), "{name} missing");
        }
        assert!(html.contains("understudy run &lt;demo&gt;"));
        assert!(html.contains("waves &amp; smiles"));
        assert!(html.contains("<pre>[[task]]\nprompt = &quot;&lt;wave&gt;&quot;\n</pre>"));
        // The batch row: 2 of 3 kept, and why the third was not.
        assert!(html.contains("<td class=\"num\">3</td><td class=\"num\">2</td><td class=\"num\">67 %</td>"));
        assert!(html.contains("c: pelvis reaches 24.0 m/s"));
        // The share figure labels the bar with kept/total.
        assert!(html.contains("2/3\n</text>"));
        // A sequence's segments, each a row.
        assert!(html.contains(
            "<tr><td>wave → &lt;squat&gt;</td><td class=\"num\">32</td><td class=\"num\">50 %</td><td class=\"num\">0.061</td></tr>"
        ));
    }

    #[test]
    fn one_task_draws_one_bar() {
        let mut report = sample();
        report.tasks[0].clips.truncate(1);
        let svg = crate::figures::plausible_share(&report.tasks).unwrap();
        std::fs::write(std::env::temp_dir().join("understudy-one-bar.svg"), &svg).unwrap();
        let bars = svg.matches("fill=\"#1F77B4\"").count();
        assert_eq!(bars, 1, "{svg}");
    }

    #[test]
    fn a_task_without_a_policy_still_renders() {
        let mut report = sample();
        report.tasks[0].training = None;
        report.tasks[0].evaluation = None;
        report.tasks[0].clips.iter_mut().for_each(|c| c.kept = false);
        report.tasks[0].stopped = Some("no plausible clip".into());
        let html = render_html(&report).unwrap();
        assert!(!html.contains("data-figure=\"training\""));
        assert!(html.contains("stopped: no plausible clip"));
        assert!(html.contains("0 %"));
    }
}
