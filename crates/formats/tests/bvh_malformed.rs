//! Malformed BVH input gets a clear error naming the line and what was expected.

use std::path::Path;

use understudy_formats::bvh::{BvhOptions, Units, parse_bvh};
use understudy_formats::{FormatError, Location};

const GOOD: &str = "HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 10 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 0 0 0
1 90 0 0 0 0 10 0 0
";

fn parse(text: &str) -> Result<(), FormatError> {
    parse_bvh(text, Path::new("clip.bvh"), BvhOptions::default()).map(|_| ())
}

fn error_at(text: &str) -> (usize, String) {
    let err = parse(text).expect_err("malformed input must be refused");
    assert!(!err.hint.is_empty(), "every error carries a hint");
    assert!(err.to_string().starts_with("clip.bvh, line "), "{err}");
    match err.location {
        Some(Location::Line(line)) => (line, err.message),
        other => panic!("expected a line, got {other:?}"),
    }
}

#[test]
fn the_good_file_parses() {
    parse(GOOD).unwrap();
}

#[test]
fn truncated_file() {
    let cut: String = GOOD.lines().take(11).map(|l| format!("{l}\n")).collect();
    let (line, message) = error_at(&cut);
    assert!(message.contains("file ends"), "{message}");
    assert_eq!(line, 11);
    // Cut in the middle of the last data row.
    let (line, message) = error_at(&GOOD[..GOOD.len() - 6]);
    assert_eq!(line, 20);
    assert!(message.contains("row has 7 values, expected 9"), "{message}");
}

#[test]
fn wrong_channel_count() {
    let text = GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 4 Zrotation Xrotation Yrotation");
    let (line, message) = error_at(&text);
    assert_eq!(line, 9);
    assert!(message.contains("CHANNELS 4 lists only 3"), "{message}");
}

#[test]
fn non_numeric_value() {
    let text = GOOD.replace("1 90 0 0 0 0 10 0 0", "1 90 0 0 abc 0 10 0 0");
    let (line, message) = error_at(&text);
    assert_eq!(line, 20);
    assert!(message.contains("value 5 is `abc`"), "{message}");
}

#[test]
fn unknown_rotation_order() {
    let text = GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Wrotation Yrotation");
    let (line, message) = error_at(&text);
    assert_eq!(line, 9);
    assert!(message.contains("unknown channel `Wrotation`"), "{message}");
    let text = GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation", "CHANNELS 3 Zrotation Xrotation Xposition");
    let (line, message) = error_at(&text);
    assert_eq!(line, 9);
    assert!(message.contains("2 rotation channels"), "{message}");
}

#[test]
fn empty_motion() {
    let text = &GOOD[..GOOD.find("0 90 0").unwrap()];
    let (line, message) = error_at(text);
    assert_eq!(line, 18);
    assert!(message.contains("no data rows"), "{message}");
    let (_, message) = error_at(&GOOD[..GOOD.find("MOTION").unwrap()]);
    assert!(message.contains("no MOTION"), "{message}");
}

#[test]
fn bad_frame_time() {
    let (line, message) = error_at(&GOOD.replace("Frame Time: 0.033333", "Frame Time: 0"));
    assert_eq!(line, 18);
    assert!(message.contains("positive frame time"), "{message}");
}

#[test]
fn crlf_and_trailing_spaces_are_accepted() {
    let text = GOOD.replace("Yrotation\n", "Yrotation   \n").replace('\n', "\r\n");
    let options = BvhOptions { units: Units::Centimetres, ..BvhOptions::default() };
    let clip = parse_bvh(&text, Path::new("clip.bvh"), options).unwrap();
    assert_eq!(clip.motion.frames(), 2);
    assert!(clip.warnings.is_empty(), "{:?}", clip.warnings);
    // Y-up 90 cm becomes Z-up 0.9 m.
    assert!((clip.motion.position(0, 0).z - 0.9).abs() < 1e-12);
}

#[test]
fn a_skeleton_too_small_for_any_unit_is_reported() {
    // 0.2 units tall: not a person in cm, m, CMU units, mm or inches.
    let text = GOOD.replace("OFFSET 0 10 0", "OFFSET 0 0.1 0");
    let clip = parse_bvh(&text, Path::new("clip.bvh"), BvhOptions::default()).unwrap();
    assert!(clip.warnings.iter().any(|w| w.contains("assuming cm")), "{:?}", clip.warnings);
}
