//! The landmarks and skeleton drawn on the video's frames, encoded as H.264 by ffmpeg (to a
//! temporary file renamed when complete).

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};

use crate::landmarks::{CONNECTIONS, NAMES};
use crate::tracker::Detection;
use crate::video::{DecodePlan, Frame, FrameReader, PixelFormat};
use crate::{Result, VisionError};

const LEFT: [u8; 3] = [255, 138, 0];
const RIGHT: [u8; 3] = [0, 200, 255];
const CENTRE: [u8; 3] = [240, 240, 240];
const LOST: [u8; 3] = [230, 30, 30];

fn colour(landmark: usize) -> [u8; 3] {
    let name = NAMES[landmark];
    if name.starts_with("left") {
        LEFT
    } else if name.starts_with("right") {
        RIGHT
    } else {
        CENTRE
    }
}

fn put(frame: &mut Frame, x: i64, y: i64, rgb: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < frame.width && (y as u32) < frame.height {
        let i = 3 * (y as usize * frame.width as usize + x as usize);
        frame.data[i..i + 3].copy_from_slice(&rgb);
    }
}

fn disc(frame: &mut Frame, cx: f64, cy: f64, radius: f64, rgb: [u8; 3]) {
    let r = radius.ceil() as i64;
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= radius * radius {
                put(frame, cx.round() as i64 + dx, cy.round() as i64 + dy, rgb);
            }
        }
    }
}

fn line(frame: &mut Frame, a: [f64; 2], b: [f64; 2], width: f64, rgb: [u8; 3]) {
    let steps = ((b[0] - a[0]).hypot(b[1] - a[1]) / (0.5 * width).max(0.5)).ceil().max(1.0) as usize;
    for s in 0..=steps {
        let k = s as f64 / steps as f64;
        disc(frame, a[0] + (b[0] - a[0]) * k, a[1] + (b[1] - a[1]) * k, 0.5 * width, rgb);
    }
}

/// Draws one frame's detection (or a red border where the person was not found).
pub fn draw(frame: &mut Frame, detection: Option<&Detection>) {
    let unit = f64::from(frame.width.max(frame.height)) / 400.0;
    let Some(d) = detection else {
        let border = (2.0 * unit).ceil() as u32;
        for y in 0..frame.height {
            for x in 0..frame.width {
                if x < border || y < border || x + border >= frame.width || y + border >= frame.height {
                    put(frame, i64::from(x), i64::from(y), LOST);
                }
            }
        }
        return;
    };
    let at = |i: usize| [d.image[i][0], d.image[i][1]];
    for &(a, b) in &CONNECTIONS {
        if d.image[a][3] >= 0.5 && d.image[b][3] >= 0.5 {
            line(frame, at(a), at(b), unit.max(1.5), colour(b));
        }
    }
    for (i, p) in d.image.iter().take(NAMES.len()).enumerate() {
        if p[3] >= 0.5 {
            disc(frame, p[0], p[1], 1.5 * unit.max(1.0), colour(i));
        }
    }
}

/// Writes `out` (an .mp4): the video at the extraction's rate and size with `detections` drawn.
pub fn write_overlay(video: &Path, plan: &DecodePlan, detections: &[Option<Detection>], out: &Path) -> Result<()> {
    let partial = out.with_extension("partial.mp4");
    let size = format!("{}x{}", plan.width, plan.height);
    let mut encoder = Command::new("ffmpeg")
        .args(["-nostdin", "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", &size, "-r"])
        .arg(plan.fps.to_string())
        .args(["-i", "-", "-c:v", "libx264", "-preset", "veryfast", "-crf", "23", "-pix_fmt", "yuv420p"])
        .arg(&partial)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| VisionError::ToolMissing { tool: "ffmpeg", detail: e.to_string() })?;
    let mut reader = FrameReader::open(video, plan, PixelFormat::Rgb24, 0)?;
    let written = (|| -> Result<()> {
        let Some(stdin) = encoder.stdin.as_mut() else {
            return Err(VisionError::io(out, "ffmpeg took no input"));
        };
        while let Some(mut frame) = reader.next_frame()? {
            let index = frame.index;
            draw(&mut frame, detections.get(index).and_then(Option::as_ref));
            stdin.write_all(&frame.data).map_err(|e| VisionError::io(out, format!("the encoder stopped: {e}")))?;
            reader.recycle(frame);
        }
        Ok(())
    })();
    drop(encoder.stdin.take());
    let status = encoder.wait_with_output().map_err(|e| VisionError::io(out, e))?;
    let outcome = written.and_then(|()| {
        if status.status.success() {
            Ok(())
        } else {
            Err(VisionError::io(out, format!("ffmpeg: {}", String::from_utf8_lossy(&status.stderr).trim())))
        }
    });
    match outcome {
        Ok(()) => std::fs::rename(&partial, out).map_err(|e| VisionError::io(out, e)),
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            Err(e)
        }
    }
}
