//! Is a downloaded file a whole video? Size, container structure (every MP4 box inside the file,
//! `moov` and media data present; the EBML signature for WebM/Matroska), then a full decode by
//! `ffprobe -count_frames`, which also gives codec, size, frame count and rate.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::process::Command;

use crate::job::VideoInfo;

/// What a video must pass.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckOptions {
    pub min_bytes: u64,
    /// Decode every frame with ffprobe (needs ffmpeg installed).
    pub decode: bool,
}

const EBML_MAGIC: [u8; 4] = [0x1A, 0x45, 0xDF, 0xA3];

/// Whether `ffprobe` can be run.
pub fn ffprobe_available() -> bool {
    Command::new("ffprobe").arg("-version").output().is_ok_and(|o| o.status.success())
}

/// Checks `path`; the error says what is wrong with the file.
pub fn check_video(path: &Path, options: CheckOptions) -> Result<VideoInfo, String> {
    let bytes = std::fs::metadata(path).map_err(|e| format!("cannot read the video: {e}"))?.len();
    if bytes < options.min_bytes {
        return Err(format!("{bytes} bytes is too small for a video (at least {} expected)", options.min_bytes));
    }
    let container = container_of(path, bytes)?;
    if !options.decode {
        return Ok(VideoInfo {
            bytes,
            container,
            codec: "not decoded".into(),
            width: 0,
            height: 0,
            frames: 0,
            fps: 0.0,
            duration_secs: 0.0,
        });
    }
    let mut info = probe(path)?;
    info.bytes = bytes;
    info.container = container;
    Ok(info)
}

fn container_of(path: &Path, len: u64) -> Result<String, String> {
    let mut file = File::open(path).map_err(|e| format!("cannot read the video: {e}"))?;
    let mut head = [0u8; 8];
    file.read_exact(&mut head).map_err(|e| format!("cannot read the video: {e}"))?;
    if head[..4] == EBML_MAGIC {
        return Ok("matroska/webm".into());
    }
    if &head[4..8] == b"ftyp" {
        walk_mp4_boxes(&mut file, len)?;
        return Ok("mp4".into());
    }
    Err("neither MP4 nor WebM/Matroska (the first bytes are not an `ftyp` box or an EBML header)".into())
}

/// Walks the top-level boxes: each must fit in the file (a cut download leaves the last one
/// claiming bytes that are not there), and the movie header and the media must both be present.
fn walk_mp4_boxes(file: &mut File, len: u64) -> Result<(), String> {
    let read_err = |e: std::io::Error| format!("cannot read the video: {e}");
    let mut offset = 0u64;
    let (mut moov, mut media) = (false, false);
    while offset + 8 <= len {
        file.seek(SeekFrom::Start(offset)).map_err(read_err)?;
        let mut header = [0u8; 8];
        file.read_exact(&mut header).map_err(read_err)?;
        let kind = String::from_utf8_lossy(&header[4..8]).into_owned();
        let size = match u32::from_be_bytes([header[0], header[1], header[2], header[3]]) {
            0 => len - offset,
            1 => {
                let mut large = [0u8; 8];
                file.read_exact(&mut large).map_err(read_err)?;
                u64::from_be_bytes(large)
            }
            n => u64::from(n),
        };
        if size < 8 {
            return Err(format!("MP4 box `{kind}` at byte {offset} has an impossible size {size}"));
        }
        if offset + size > len {
            return Err(format!(
                "MP4 box `{kind}` at byte {offset} needs {size} bytes but the file ends {} bytes later: it was cut short",
                len - offset
            ));
        }
        moov |= kind == "moov";
        media |= kind == "mdat" || kind == "moof";
        offset += size;
    }
    match (moov, media) {
        (true, true) => Ok(()),
        (false, _) => Err("the MP4 has no `moov` box (no movie header: cut short or still being written)".into()),
        (true, false) => Err("the MP4 has no media data (`mdat`/`moof`)".into()),
    }
}

fn probe(path: &Path) -> Result<VideoInfo, String> {
    let output = Command::new("ffprobe")
        .args(["-v", "error", "-select_streams", "v:0", "-count_frames", "-show_entries"])
        .arg("stream=codec_name,width,height,avg_frame_rate,nb_read_frames:format=duration")
        .args(["-of", "json"])
        .arg(path)
        .output()
        .map_err(|e| format!("cannot run ffprobe ({e}); install ffmpeg (`apt-get install ffmpeg`)"))?;
    let stderr = String::from_utf8_lossy(&output.stderr);
    if !output.status.success() {
        return Err(format!("ffprobe cannot decode it: {}", stderr.trim()));
    }
    let json: serde_json::Value =
        serde_json::from_slice(&output.stdout).map_err(|e| format!("ffprobe gave no JSON: {e}"))?;
    let Some(stream) = json["streams"].get(0) else { return Err("the file has no video stream".into()) };
    let number = |v: &serde_json::Value| v.as_str().and_then(|s| s.parse::<f64>().ok()).or_else(|| v.as_f64());
    let frames = number(&stream["nb_read_frames"]).unwrap_or(0.0) as u64;
    if frames == 0 {
        return Err(format!(
            "no frame decodes{}",
            if stderr.trim().is_empty() { String::new() } else { format!(": {}", stderr.trim()) }
        ));
    }
    let fps = stream["avg_frame_rate"]
        .as_str()
        .and_then(|r| r.split_once('/'))
        .and_then(|(n, d)| Some(n.parse::<f64>().ok()? / d.parse::<f64>().ok().filter(|&d| d > 0.0)?))
        .unwrap_or(0.0);
    Ok(VideoInfo {
        bytes: 0,
        container: String::new(),
        codec: stream["codec_name"].as_str().unwrap_or("unknown").to_string(),
        width: stream["width"].as_u64().unwrap_or(0) as u32,
        height: stream["height"].as_u64().unwrap_or(0) as u32,
        frames,
        fps,
        duration_secs: number(&json["format"]["duration"]).unwrap_or(0.0),
    })
}
