//! Decoding through an ffmpeg subprocess: `ffprobe` for the stream's facts, `ffmpeg` streaming YUV or RGB
//! frames at the chosen rate and working size on its stdout. A reader thread keeps a few frames
//! ahead, so decoding overlaps inference; memory stays a few frames whatever the video's length.
//! (A subprocess, not linked libav*: Debian's builds are GPL, and a crash stays in its process.)
//!
//! Each ffmpeg-library process takes about 0.1 s to start (Debian's ffmpeg loads some 200 shared
//! libraries), so [`open_planned`] runs ffprobe and the decoder side by side: the decoder is
//! started on the plan written as ffmpeg expressions of the input (the rate capped at the source's
//! `source_fps`, the size fitted to the long side), its YUV frames come in a YUV4MPEG2 stream whose
//! header states their size and rate, and it is kept if that header matches the plan made from the
//! probe: for any constant-rate video, slower than the asked rate (a 24 fps generated clip) or not.

use std::io::{BufRead, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use serde::Serialize;

use crate::{Result, VisionError};

/// What ffprobe says about a video's first video stream, after display rotation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VideoInfo {
    pub codec: String,
    pub width: u32,
    pub height: u32,
    pub fps: f64,
    /// From the container; `None` when it does not say (webm). Progress bars only.
    pub frames: Option<usize>,
    pub duration_secs: Option<f64>,
}

/// How a frame's bytes are laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelFormat {
    /// Interleaved RGB, row-major (drawing, encoding).
    Rgb24,
    /// Planar Y, then U and V at half width and height, rounded up (what decoders produce: no
    /// conversion of the whole frame; tracking converts only the crop it samples).
    Yuv420p,
}

impl PixelFormat {
    fn ffmpeg_name(self) -> &'static str {
        match self {
            Self::Rgb24 => "rgb24",
            Self::Yuv420p => "yuv420p",
        }
    }

    /// Bytes of one `width × height` frame.
    pub fn frame_bytes(self, width: u32, height: u32) -> usize {
        let (w, h) = (width as usize, height as usize);
        match self {
            Self::Rgb24 => 3 * w * h,
            Self::Yuv420p => w * h + 2 * w.div_ceil(2) * h.div_ceil(2),
        }
    }
}

/// One decoded frame at the reader's working size.
#[derive(Debug, Clone)]
pub struct Frame {
    pub index: usize,
    pub width: u32,
    pub height: u32,
    pub format: PixelFormat,
    pub data: Vec<u8>,
}

fn parse_rate(rate: &str) -> Option<f64> {
    let (num, den) = rate.split_once('/').unwrap_or((rate, "1"));
    let (num, den) = (num.trim().parse::<f64>().ok()?, den.trim().parse::<f64>().ok()?);
    (num > 0.0 && den > 0.0).then_some(num / den)
}

/// Runs ffprobe on `path`.
pub fn probe(path: &Path) -> Result<VideoInfo> {
    VisionError::require_file(path)?;
    let output = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-show_streams", "-show_format", "-of", "json"])
        .arg(path)
        .output()
        .map_err(|e| VisionError::ToolMissing { tool: "ffprobe", detail: e.to_string() })?;
    let stderr = String::from_utf8_lossy(&output.stderr).trim().to_owned();
    if !output.status.success() {
        let detail = if stderr.is_empty() { format!("ffprobe exited with {}", output.status) } else { stderr };
        return Err(VisionError::NotAVideo { path: path.to_path_buf(), detail });
    }
    let json: serde_json::Value = serde_json::from_slice(&output.stdout)
        .map_err(|e| VisionError::NotAVideo { path: path.to_path_buf(), detail: format!("ffprobe's answer: {e}") })?;
    let Some(stream) = json["streams"].as_array().and_then(|s| s.first()) else {
        // A container with no streams at all is what an encoder leaves when it wrote no frame.
        return Err(if json["format"]["nb_streams"].as_u64() == Some(0) {
            VisionError::EmptyVideo { path: path.to_path_buf() }
        } else {
            VisionError::NoVideoStream { path: path.to_path_buf() }
        });
    };
    let dim = |key: &str| stream[key].as_u64().filter(|&v| v > 0).map(|v| v as u32);
    let (Some(mut width), Some(mut height)) = (dim("width"), dim("height")) else {
        return Err(VisionError::NoVideoStream { path: path.to_path_buf() });
    };
    // ffmpeg applies the display matrix when decoding; a quarter turn swaps the sides.
    let rotation = stream["side_data_list"]
        .as_array()
        .into_iter()
        .flatten()
        .find_map(|s| s["rotation"].as_f64())
        .or_else(|| stream["tags"]["rotate"].as_str().and_then(|r| r.parse().ok()))
        .unwrap_or(0.0);
    if (rotation.abs() - 90.0).abs() < 1.0 || (rotation.abs() - 270.0).abs() < 1.0 {
        std::mem::swap(&mut width, &mut height);
    }
    let fps = ["avg_frame_rate", "r_frame_rate"]
        .iter()
        .find_map(|key| stream[*key].as_str().and_then(parse_rate))
        .filter(|f| *f < 1000.0)
        .ok_or_else(|| VisionError::NotAVideo { path: path.to_path_buf(), detail: "no frame rate".into() })?;
    let number = |v: &serde_json::Value| v.as_str().and_then(|s| s.parse::<f64>().ok()).or_else(|| v.as_f64());
    let duration_secs = number(&stream["duration"]).or_else(|| number(&json["format"]["duration"]));
    let frames =
        number(&stream["nb_frames"]).map(|n| n as usize).or_else(|| duration_secs.map(|d| (d * fps).round() as usize));
    Ok(VideoInfo {
        codec: stream["codec_name"].as_str().unwrap_or("unknown").to_owned(),
        width,
        height,
        fps,
        frames,
        duration_secs,
    })
}

/// How frames are delivered: the rate (never above the source's) and the working size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecodePlan {
    pub fps: f64,
    pub width: u32,
    pub height: u32,
    /// Source pixels per working pixel (≥ 1).
    pub scale: f64,
}

impl DecodePlan {
    /// Frames at `fps` (capped at the source's), scaled down so the long side is at most
    /// `max_side` pixels: the pose model sees a 256-pixel crop, so more resolution only costs
    /// (scaling costs too, so the default keeps HD as it is).
    pub fn new(info: &VideoInfo, fps: f64, max_side: u32) -> Self {
        let long = info.width.max(info.height);
        let scale = (f64::from(long) / f64::from(max_side.max(64))).max(1.0);
        let even = |v: u32| ((f64::from(v) / scale / 2.0).round() as u32 * 2).max(2);
        let (width, height) =
            if scale > 1.0 { (even(info.width), even(info.height)) } else { (info.width, info.height) };
        let scale = f64::from(info.width) / f64::from(width);
        Self { fps: fps.min(info.fps), width, height, scale }
    }

    /// Frames expected at this plan's rate (for progress).
    pub fn expected_frames(&self, info: &VideoInfo) -> Option<usize> {
        info.duration_secs.map(|d| (d * self.fps).floor() as usize + 1).or(info.frames)
    }
}

/// Probes `path` and starts decoding it at the same time (see the module's notes): the stream's
/// facts, the plan for `fps` and `max_side`, and YUV frames on that plan from `threads` decoder
/// threads. Only a decoder that disagrees with the probe (a variable-rate video whose guessed rate
/// is not its average) costs a second decoder start ([`FrameReader::started_after_probe`]); none
/// is ever read on a plan other than the returned one.
pub fn open_planned(
    path: &Path,
    fps: f64,
    max_side: u32,
    threads: usize,
) -> Result<(VideoInfo, DecodePlan, FrameReader)> {
    VisionError::require_file(path)?;
    // The plan as ffmpeg expressions of the input's rate and size (the same cap and rounding as
    // `DecodePlan::new`). A stream whose rate ffmpeg does not know (`source_fps` NaN or 0) gets the
    // asked rate, as before there was a cap; the probe's plan then decides.
    let side = max_side.max(64);
    let fitted =
        |dim: &str| format!("if(gt(max(iw\\,ih)\\,{side})\\,max(2\\,2*round({dim}*{side}/max(iw\\,ih)/2))\\,{dim})");
    let rate = format!("if(gt(source_fps\\,0)\\,min(source_fps\\,{fps})\\,{fps})");
    let filter = format!("fps=fps={rate},scale=w={}:h={}:flags=area", fitted("iw"), fitted("ih"));
    let speculative = FrameReader::spawn(path, &filter, Stream::Y4m, threads);
    let info = probe(path)?;
    let plan = DecodePlan::new(&info, fps, max_side);
    let mut reader = speculative?;
    // No header: ffmpeg wrote no frame; the reader reports why on its first read.
    if reader.header().is_none_or(|header| header.matches(&plan)) {
        return Ok((info, plan, reader));
    }
    // Stopped before the second decoder starts, so the two do not share the cores.
    drop(reader);
    let mut reader = FrameReader::open(path, &plan, PixelFormat::Yuv420p, threads)?;
    reader.after_probe = true;
    Ok((info, plan, reader))
}

/// What ffmpeg writes on its stdout: bare frames of a known size, or a YUV4MPEG2 stream (4:2:0 only).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Stream {
    Raw { width: u32, height: u32, format: PixelFormat },
    Y4m,
}

/// A YUV4MPEG2 stream header's frame size and rate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Y4mHeader {
    width: u32,
    height: u32,
    fps: f64,
}

impl Y4mHeader {
    /// Parses `YUV4MPEG2 W… H… F…:… [tags]` (without the newline); only 4:2:0 chroma is accepted.
    fn parse(line: &str) -> std::result::Result<Self, String> {
        let mut tags = line.split_ascii_whitespace();
        if tags.next() != Some("YUV4MPEG2") {
            return Err(format!("not a YUV4MPEG2 stream: {line:?}"));
        }
        let (mut width, mut height, mut fps) = (None, None, None);
        for tag in tags {
            let (key, value) = tag.split_at(1);
            match key {
                "W" => width = value.parse::<u32>().ok(),
                "H" => height = value.parse::<u32>().ok(),
                "F" => fps = parse_rate(&value.replacen(':', "/", 1)),
                "C" if !value.starts_with("420") => return Err(format!("chroma {value}, expected 4:2:0")),
                _ => {}
            }
        }
        match (width, height, fps) {
            (Some(width), Some(height), Some(fps)) if width > 0 && height > 0 => Ok(Self { width, height, fps }),
            _ => Err(format!("a YUV4MPEG2 header without size or rate: {line:?}")),
        }
    }

    fn matches(&self, plan: &DecodePlan) -> bool {
        (self.width, self.height) == (plan.width, plan.height) && (self.fps - plan.fps).abs() <= 1e-6 * plan.fps
    }
}

/// Frames of one video, decoded by ffmpeg in its own process, read ahead on a thread.
pub struct FrameReader {
    path: PathBuf,
    child: Child,
    frames: Receiver<std::io::Result<Frame>>,
    recycle: std::sync::mpsc::Sender<Vec<u8>>,
    /// A YUV4MPEG2 stream's header, once, from the reader thread (`None`: it ended first).
    header: Option<Receiver<Y4mHeader>>,
    reader: Option<JoinHandle<()>>,
    stderr: Option<JoinHandle<String>>,
    delivered: usize,
    finished: bool,
    /// Started on the probe's plan because the one started beside the probe disagreed with it.
    after_probe: bool,
}

impl FrameReader {
    /// Starts ffmpeg on `path` for `plan`; `threads` decoder and filter threads (0: ffmpeg's choice).
    pub fn open(path: &Path, plan: &DecodePlan, format: PixelFormat, threads: usize) -> Result<Self> {
        let filter = format!("fps={},scale={}:{}:flags=area", plan.fps, plan.width, plan.height);
        Self::spawn(path, &filter, Stream::Raw { width: plan.width, height: plan.height, format }, threads)
    }

    fn spawn(path: &Path, filter: &str, stream: Stream, threads: usize) -> Result<Self> {
        let mut command = Command::new("ffmpeg");
        command.args(["-nostdin", "-v", "error"]);
        if threads > 0 {
            command.args(["-threads", &threads.to_string(), "-filter_threads", &threads.to_string()]);
        }
        let (muxer, pixels) = match stream {
            Stream::Raw { format, .. } => ("rawvideo", format.ffmpeg_name()),
            Stream::Y4m => ("yuv4mpegpipe", PixelFormat::Yuv420p.ffmpeg_name()),
        };
        let mut child = command
            .arg("-i")
            .arg(path)
            .args(["-an", "-sn", "-vf", filter, "-f", muxer, "-pix_fmt", pixels, "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| VisionError::ToolMissing { tool: "ffmpeg", detail: e.to_string() })?;
        let (Some(stdout), Some(mut stderr)) = (child.stdout.take(), child.stderr.take()) else {
            return Err(VisionError::ToolMissing { tool: "ffmpeg", detail: "no pipes".into() });
        };
        let (sender, frames) = sync_channel(4);
        let (recycle, spare) = std::sync::mpsc::channel::<Vec<u8>>();
        let (header_sender, header) = sync_channel(1);
        let reader = std::thread::spawn(move || {
            let mut stdout = std::io::BufReader::new(stdout);
            // A failure is the stream's last item; the consumer turns it into a decoding error.
            if let Err(e) = read_frames(&mut stdout, stream, header_sender, &sender, &spare) {
                let _ = sender.send(Err(e));
            }
        });
        let stderr = std::thread::spawn(move || {
            let mut text = String::new();
            let _ = stderr.read_to_string(&mut text);
            text
        });
        Ok(Self {
            path: path.to_path_buf(),
            child,
            frames,
            recycle,
            header: (stream == Stream::Y4m).then_some(header),
            reader: Some(reader),
            stderr: Some(stderr),
            delivered: 0,
            finished: false,
            after_probe: false,
        })
    }

    /// The next frame; `Ok(None)` at the end; an error if ffmpeg failed or cut a frame.
    pub fn next_frame(&mut self) -> Result<Option<Frame>> {
        if self.finished {
            return Ok(None);
        }
        match self.frames.recv() {
            Ok(Ok(frame)) => {
                self.delivered += 1;
                Ok(Some(frame))
            }
            Ok(Err(e)) => {
                self.finished = true;
                let detail = self.finish().err().unwrap_or_else(|| e.to_string());
                Err(VisionError::Decode { path: self.path.clone(), frames: self.delivered, detail })
            }
            Err(_) => {
                self.finished = true;
                match self.finish() {
                    Ok(()) if self.delivered == 0 => Err(VisionError::EmptyVideo { path: self.path.clone() }),
                    Ok(()) => Ok(None),
                    Err(detail) => Err(VisionError::Decode { path: self.path.clone(), frames: self.delivered, detail }),
                }
            }
        }
    }

    /// A YUV4MPEG2 stream's header, waiting for it (ffmpeg writes it with its first frame);
    /// `None` for bare frames, or when the stream ended or failed before one.
    fn header(&mut self) -> Option<Y4mHeader> {
        self.header.take()?.recv().ok()
    }

    /// Whether [`open_planned`] had to start this decoder after the probe, the one started beside
    /// it having disagreed with the probe's plan (a second ffmpeg start, about 0.1 s).
    pub fn started_after_probe(&self) -> bool {
        self.after_probe
    }

    /// Hands a frame's buffer back for a later frame to be read into.
    pub fn recycle(&self, frame: Frame) {
        let _ = self.recycle.send(frame.data);
    }

    /// Waits for ffmpeg; its message if it failed.
    fn finish(&mut self) -> std::result::Result<(), String> {
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
        let status = self.child.wait().map_err(|e| e.to_string())?;
        let stderr = self.stderr.take().and_then(|h| h.join().ok()).unwrap_or_default();
        if status.success() {
            Ok(())
        } else {
            let message = stderr.lines().last().unwrap_or("").trim().to_owned();
            Err(if message.is_empty() { format!("ffmpeg exited with {status}") } else { message })
        }
    }
}

impl Drop for FrameReader {
    fn drop(&mut self) {
        if !self.finished {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Reads `stream`'s frames from ffmpeg's stdout into `frames` until the stream ends or the
/// consumer leaves; a YUV4MPEG2 stream's header goes to `header` first. Buffers come from `spare`
/// where the consumer handed some back (no fresh pages per frame).
fn read_frames(
    stdout: &mut impl BufRead,
    stream: Stream,
    header: SyncSender<Y4mHeader>,
    frames: &SyncSender<std::io::Result<Frame>>,
    spare: &Receiver<Vec<u8>>,
) -> std::io::Result<()> {
    let invalid = |problem: String| std::io::Error::new(std::io::ErrorKind::InvalidData, problem);
    let mut line = Vec::new();
    let (width, height, format) = match stream {
        Stream::Raw { width, height, format } => (width, height, format),
        Stream::Y4m => {
            if !read_line(stdout, &mut line)? {
                return Ok(());
            }
            let parsed = Y4mHeader::parse(&String::from_utf8_lossy(&line)).map_err(invalid)?;
            let _ = header.send(parsed);
            (parsed.width, parsed.height, PixelFormat::Yuv420p)
        }
    };
    drop(header);
    let frame_bytes = format.frame_bytes(width, height);
    for index in 0.. {
        if stream == Stream::Y4m {
            if !read_line(stdout, &mut line)? {
                return Ok(());
            }
            if !line.starts_with(b"FRAME") {
                return Err(invalid(format!("expected a YUV4MPEG2 frame, got {:?}", String::from_utf8_lossy(&line))));
            }
        }
        let mut data = spare.try_recv().unwrap_or_else(|_| vec![0u8; frame_bytes]);
        match read_full(stdout, &mut data)? {
            0 if stream != Stream::Y4m => return Ok(()),
            n if n < frame_bytes => {
                return Err(std::io::Error::new(std::io::ErrorKind::UnexpectedEof, "a cut frame"));
            }
            _ => {
                if frames.send(Ok(Frame { index, width, height, format, data })).is_err() {
                    return Ok(());
                }
            }
        }
    }
    Ok(())
}

/// One newline-ended line into `line` (without it; the buffer is reused from frame to frame);
/// `false` at the end of the stream. Stream headers are short: a line over 4 KiB is an error.
fn read_line(source: &mut impl BufRead, line: &mut Vec<u8>) -> std::io::Result<bool> {
    line.clear();
    source.by_ref().take(4096).read_until(b'\n', line)?;
    if line.is_empty() {
        return Ok(false);
    }
    if line.pop() != Some(b'\n') {
        return Err(std::io::Error::new(std::io::ErrorKind::InvalidData, "a stream header without its end"));
    }
    Ok(true)
}

fn read_full(source: &mut impl Read, buffer: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buffer.len() {
        match source.read(&mut buffer[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(filled)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_rates_parse_as_fractions() {
        assert_eq!(parse_rate("30000/1001").map(|r| (r * 1000.0).round()), Some(29970.0));
        assert_eq!(parse_rate("25"), Some(25.0));
        assert_eq!(parse_rate("0/0"), None);
    }

    #[test]
    fn y4m_headers_give_size_and_rate_and_refuse_other_chroma() {
        let header = Y4mHeader::parse("YUV4MPEG2 W960 H540 F30000:1001 Ip A0:0 C420jpeg XYSCSS=420JPEG").unwrap();
        assert_eq!((header.width, header.height), (960, 540));
        assert!((header.fps - 29.97).abs() < 1e-3);
        let plan = DecodePlan { fps: 30000.0 / 1001.0, width: 960, height: 540, scale: 1.0 };
        assert!(header.matches(&plan));
        assert!(!header.matches(&DecodePlan { width: 962, ..plan }));
        assert!(!header.matches(&DecodePlan { fps: 30.0, ..plan }));
        assert!(Y4mHeader::parse("YUV4MPEG2 W960 H540 F30:1 C444").unwrap_err().contains("4:2:0"));
        assert!(Y4mHeader::parse("YUV4MPEG2 W960 F30:1").is_err());
        assert!(Y4mHeader::parse("RIFF W960 H540 F30:1").is_err());
    }

    #[test]
    fn lines_end_at_a_newline_and_a_long_one_is_refused() {
        let mut line = Vec::new();
        let mut source = std::io::Cursor::new(b"FRAME\nrest".to_vec());
        assert!(read_line(&mut source, &mut line).unwrap());
        assert_eq!(line, b"FRAME");
        assert!(!read_line(&mut std::io::Cursor::new(Vec::new()), &mut line).unwrap());
        assert!(read_line(&mut std::io::Cursor::new(vec![b'x'; 5000]), &mut line).is_err());
    }

    #[test]
    fn the_plan_scales_the_long_side_down_and_never_raises_the_rate() {
        let info =
            VideoInfo { codec: "h264".into(), width: 1080, height: 1920, fps: 60.0, frames: None, duration_secs: None };
        let plan = DecodePlan::new(&info, 30.0, 960);
        assert_eq!((plan.width, plan.height, plan.fps), (540, 960, 30.0));
        assert!((plan.scale - 2.0).abs() < 1e-12);
        let slow = DecodePlan::new(&VideoInfo { fps: 24.0, ..info.clone() }, 30.0, 4096);
        assert_eq!((slow.width, slow.height, slow.fps, slow.scale), (1080, 1920, 24.0, 1.0));
    }
}
