use serde::Serialize;
use understudy_motion::RobotMotion;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SegmentKind {
    Clip,
    Transition,
}

/// A named frame range of a sequence, `[start_frame, end_frame)`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Segment {
    pub name: String,
    pub kind: SegmentKind,
    pub start_frame: usize,
    pub end_frame: usize,
}

/// One continuous robot motion made of clips and the transitions between them.
#[derive(Debug, Clone)]
pub struct MotionSequence {
    pub motion: RobotMotion,
    pub segments: Vec<Segment>,
}

impl MotionSequence {
    /// The clip segments (not the transitions).
    pub fn clips(&self) -> impl Iterator<Item = &Segment> {
        self.segments.iter().filter(|s| s.kind == SegmentKind::Clip)
    }

    /// The segment holding `frame`.
    pub fn segment_at(&self, frame: usize) -> Option<&Segment> {
        self.segments.iter().find(|s| s.start_frame <= frame && frame < s.end_frame)
    }
}
