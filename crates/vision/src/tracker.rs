//! Following one person through a video with the landmark model alone (MediaPipe's detector did not
//! convert to ONNX). The prompts ask for one person, whole body, static camera, so:
//!
//! * **Acquisition**: square crops over the frame at three scales (the whole frame, the short side,
//!   half the short side, half-overlapping); the crop with the highest pose presence wins, then is
//!   refined twice from its own landmarks.
//! * **Tracking**: each next crop comes from the previous landmarks (body centre, top point:
//!   centre, scale, rotation), so a turning, bending or flipping person stays upright in the crop.
//! * **Recovery**: when presence drops, the predicted crop (moved and turned at the last rate)
//!   is tried turned either way, upside down and enlarged; every `search_every` frames the whole
//!   frame is searched too, but within a second of losing the person only a body near where
//!   they were may continue the track, so a passer-by does not take it over.
//! * **Continuity**: a crop's answer counts only if the body sits near the crop's centre at about
//!   its size, and looks like a body (limb proportions). A track confirmed over a few frames is
//!   held to looser proportions and a lower presence near where it is: the lite model's world
//!   landmarks shrink the limbs of a tucked, flipping body to half their length, as short as on a
//!   fractal texture, so proportions alone cannot tell them apart; the track's history can.

use nalgebra::Vector3;
use serde::Serialize;

use crate::model::{BODY_LANDMARKS, INPUT_SIDE, LANDMARKS, PoseModel};
use crate::roi::{Roi, crop_into_parallel};
use crate::video::Frame;
use crate::{Result, landmarks};

/// The model's answer in the frame's terms.
#[derive(Debug, Clone, Serialize)]
pub struct Detection {
    pub frame: usize,
    pub roi: Roi,
    pub presence: f32,
    /// Per landmark: x, y (working-frame pixels), z (relative depth, pixels), visibility (0..1).
    pub image: Vec<[f64; 4]>,
    /// Per body landmark: metres, hip-centred, camera axes (x right, y down, z away).
    #[serde(skip)]
    pub world: Vec<Vector3<f64>>,
}

/// Adult limb lengths (m): thighs, shins, upper arms, forearms, with their landmark ends.
const TYPICAL_LIMBS: [(usize, usize, f64); 8] = [
    (landmarks::LEFT_HIP, landmarks::LEFT_KNEE, 0.42),
    (landmarks::RIGHT_HIP, landmarks::RIGHT_KNEE, 0.42),
    (landmarks::LEFT_KNEE, landmarks::LEFT_ANKLE, 0.40),
    (landmarks::RIGHT_KNEE, landmarks::RIGHT_ANKLE, 0.40),
    (landmarks::LEFT_SHOULDER, landmarks::LEFT_ELBOW, 0.28),
    (landmarks::RIGHT_SHOULDER, landmarks::RIGHT_ELBOW, 0.28),
    (landmarks::LEFT_ELBOW, landmarks::LEFT_WRIST, 0.25),
    (landmarks::RIGHT_ELBOW, landmarks::RIGHT_WRIST, 0.25),
];

impl Detection {
    /// Whether the world landmarks look like a body: at least seven of the eight limbs within
    /// 0.6–1.6 × an adult's length. The model reports high presence on some textures (fractals,
    /// foliage) without a person; their limbs come out stunted.
    pub fn has_human_proportions(&self) -> bool {
        self.limbs_within(0.6, 1.6) >= 7
    }

    /// The looser test for a confirmed track (see the module's notes): six of the eight limbs
    /// within 0.4–1.6 × an adult's length.
    pub fn has_tracked_proportions(&self) -> bool {
        self.limbs_within(0.4, 1.6) >= 6
    }

    /// How many of the eight limbs measure within `low`–`high` × an adult's length.
    fn limbs_within(&self, low: f64, high: f64) -> usize {
        TYPICAL_LIMBS
            .iter()
            .filter(|&&(a, b, typical)| {
                let length = (self.world[a] - self.world[b]).norm();
                (low * typical..=high * typical).contains(&length)
            })
            .count()
    }

    /// The crop for the next frame (MediaPipe's rule on the two auxiliary points).
    pub fn next_roi(&self) -> Roi {
        let point = |i: usize| [self.image[i][0], self.image[i][1]];
        Roi::from_alignment_points(point(landmarks::BODY_CENTER), point(landmarks::BODY_TOP))
    }
}

#[derive(Debug, Clone, Copy)]
pub struct TrackerOptions {
    /// Pose presence above which a tracked crop still holds the person.
    pub presence_threshold: f32,
    /// The same for a confirmed track (see the module's notes). Mid-flip the lite model's presence
    /// on the man sits near 0.5 for frames in a row (0.48, 0.43, 0.36), and at 0.5 a thousandth of
    /// a level in the crop decided whether the track held: over four renderings of the Sports2D
    /// input (this crop and a fixed-point one measured and left out, 1920- and 1280-pixel frames)
    /// × lite and full, he was seen on 217–228 of 230 frames at 0.5, 225–230 at 0.4, 228–230 at
    /// 0.3. The body-shape and stays-in-the-crop tests still apply, and only a confirmed track
    /// gets the lower threshold.
    pub confirmed_presence_threshold: f32,
    /// Presence a searched crop needs to (re)acquire the person: higher, since the search has no
    /// person detector and scans many crops.
    pub acquire_threshold: f32,
    /// While lost, the whole-frame search runs on every this many frames.
    pub search_every: usize,
    /// Threads that share each crop (the same crop to the bit, however many). The model waits for
    /// its crop, so its own cores are free while it is made; the decoder's is not.
    pub crop_threads: usize,
    /// Whether candidate crops go two at a time, the second to a spare session on another core
    /// (where the model has one thread and there is a core beside it); the answers and the track
    /// are the same either way.
    pub spare_session: bool,
}

/// Every core but the decoder's, up to four (beyond that a crop, about a millisecond, is too short
/// to share further): one on two cores. There a second thread lands on the core ffmpeg is decoding
/// on and the crop waits for it: in interleaved rounds of `understudy bench extract` (five with lite,
/// three with full), one thread gave the better ratio in 13 of 16 pairs (means: Sports2D lite 0.73
/// against 0.70, full 0.79 against 0.76; pose2sim lite 0.68 against 0.67, full 0.74 against 0.73).
pub fn default_crop_threads() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get().saturating_sub(1).clamp(1, 4))
}

impl Default for TrackerOptions {
    fn default() -> Self {
        Self {
            presence_threshold: 0.5,
            confirmed_presence_threshold: 0.3,
            acquire_threshold: 0.9,
            search_every: 5,
            crop_threads: default_crop_threads(),
            spare_session: true,
        }
    }
}

/// Frames a person must be gone before someone found anywhere may continue the track (1 s at 30 fps).
const TAKE_OVER_FRAMES: usize = 30;

/// How much larger than the last sure find's crop a doubtful find's crop may be.
const DOUBTFUL_GROWTH: f64 = 1.15;

/// Frames in a row with full human proportions after which a track is confirmed and held to the
/// looser ones (a fractal passes the full test on a frame now and then, never on three in a row).
const CONFIRM_FRAMES: usize = 3;

pub struct Tracker<'m> {
    model: &'m mut PoseModel,
    options: TrackerOptions,
    /// The crop for the next frame while tracking.
    next: Option<Roi>,
    /// Where the person was last seen.
    last_seen: Option<Roi>,
    lost_for: usize,
    /// Frames in a row with full proportions since the track was (re)acquired by the search,
    /// up to [`CONFIRM_FRAMES`].
    confirmed: usize,
    /// Per frame: the crop centre's motion (pixels) and turn (radians), smoothed.
    velocity: [f64; 2],
    turn_rate: f64,
    /// The crop size of the last find at or above the unconfirmed presence threshold.
    sure_size: Option<f64>,
    crop: Vec<f32>,
    /// A second session on the other core with its own crop buffer: while the model answers one
    /// candidate crop of a frame, it answers the next (see [`Tracker::first_found`]).
    spare: Option<(PoseModel, Vec<f32>)>,
    inferences: usize,
    crop_secs: f64,
    model_secs: f64,
    runs: [usize; 4],
    /// Candidate crops the spare session answered that the order did not reach.
    spare_unused: usize,
}

/// Why the model ran: the tracked crop, crops near the last sighting, the frame-wide search,
/// refining a found crop.
#[derive(Debug, Clone, Copy)]
enum RunKind {
    Tracked,
    Nearby,
    Search,
    Refine,
}

/// Model runs of a clip by why they ran (the same with or without a spare session).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct RunCounts {
    pub tracked: usize,
    pub nearby: usize,
    pub search: usize,
    pub refine: usize,
    /// Beyond those: candidate crops the spare session answered beside the one that won.
    pub spare_unused: usize,
}

/// What a candidate crop must show to be taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Test {
    /// Near the last sighting: the track's presence, body shape and the stays-in-crop test.
    Near,
    /// From the frame-wide search: the acquisition presence, full proportions, and leave to take
    /// the track over.
    Acquire,
}

impl<'m> Tracker<'m> {
    /// A tracker on `model`; it borrows `model`'s spare session, if loaded, until dropped.
    pub fn new(model: &'m mut PoseModel, options: TrackerOptions) -> Self {
        let spare = model
            .take_spare()
            .filter(|_| options.spare_session)
            .map(|spare| (spare, vec![0.0; INPUT_SIDE * INPUT_SIDE * 3]));
        Self {
            spare,
            spare_unused: 0,
            model,
            options,
            next: None,
            last_seen: None,
            sure_size: None,
            lost_for: 0,
            confirmed: 0,
            velocity: [0.0; 2],
            turn_rate: 0.0,
            crop: vec![0.0; INPUT_SIDE * INPUT_SIDE * 3],
            inferences: 0,
            crop_secs: 0.0,
            model_secs: 0.0,
            runs: [0; 4],
        }
    }

    /// Model runs so far (one per tracked frame, more while searching).
    pub fn inferences(&self) -> usize {
        self.inferences
    }

    /// Model runs so far by why they ran.
    pub fn run_counts(&self) -> RunCounts {
        let [tracked, nearby, search, refine] = self.runs;
        RunCounts { tracked, nearby, search, refine, spare_unused: self.spare_unused }
    }

    /// Seconds spent cropping and in the model so far.
    pub fn crop_and_model_secs(&self) -> (f64, f64) {
        (self.crop_secs, self.model_secs)
    }

    /// The person on `frame`, or `None` where none was found.
    pub fn step(&mut self, frame: &Frame) -> Result<Option<Detection>> {
        let threshold = if self.confirmed >= CONFIRM_FRAMES {
            self.options.confirmed_presence_threshold
        } else {
            self.options.presence_threshold
        };
        let tracked = self.next.take();
        if let Some(roi) = tracked {
            let found = self.run(RunKind::Tracked, frame, roi)?;
            if found.presence >= threshold && self.body_shaped(&found) && stays_in(&found, &roi) {
                return Ok(Some(self.accept(found)));
            }
        }
        // Near the last sighting first: the predicted crop turned either way and enlarged (a
        // person flipping or diving turns faster than one frame's prediction), then the frame.
        let mut local = Vec::new();
        if let Some(seen) = self.predicted() {
            let turns =
                [(1.0, 0.0), (1.0, 0.5), (1.0, -0.5), (1.3, 0.0), (1.3, 1.0), (1.3, -1.0), (1.3, std::f64::consts::PI)];
            for (k, turn) in turns {
                local.push(Roi { center: seen.center, size: seen.size * k, rotation: seen.rotation + turn });
            }
        }
        // The frame-wide search waits a frame after a loss: a person lost for one frame (the top
        // of a flip, behind a post) is found again by the next tracked or nearby crop, and the
        // search would cost a dozen runs for nothing.
        let searching = self.last_seen.is_none()
            || (self.lost_for > 0 && (self.lost_for - 1).is_multiple_of(self.options.search_every.max(1)));
        let mut global = if searching { search_grid(frame.width, frame.height) } else { Vec::new() };
        // Crops that cannot hold a body allowed to take over (see `may_take_over`) cost no run.
        if let (Some(seen), true) = (self.predicted(), self.lost_for < TAKE_OVER_FRAMES) {
            global.retain(|roi| {
                (roi.center[0] - seen.center[0]).hypot(roi.center[1] - seen.center[1]) <= 0.5 * (roi.size + seen.size)
            });
        }
        // The first crop that holds a body wins, so a person who fills the frame costs one run.
        // Near the last sighting a tracked person's presence is enough; elsewhere the crop must
        // pass the acquisition test, and within a second of losing someone, be near where they
        // were (else a passer-by would take over the track).
        // The first nearby crop of a frame just lost is the tracked one (the prediction one frame
        // on); the model gives the same answer twice, so it is not asked again.
        let candidates: Vec<(Roi, Test)> = local
            .into_iter()
            .filter(|roi| Some(*roi) != tracked)
            .map(|roi| (roi, Test::Near))
            .chain(global.into_iter().map(|roi| (roi, Test::Acquire)))
            .collect();
        let best = self.first_found(frame, &candidates, threshold)?;
        if best.as_ref().is_some_and(|(_, test)| *test == Test::Acquire) {
            self.confirmed = 0;
        }
        match best.map(|(found, _)| found) {
            Some(mut found) => {
                for _ in 0..2 {
                    let roi = found.next_roi();
                    let refined = self.run(RunKind::Refine, frame, roi)?;
                    if refined.presence < threshold || !stays_in(&refined, &roi) {
                        break;
                    }
                    found = refined;
                }
                Ok(Some(self.accept(found)))
            }
            None => {
                self.lost_for += 1;
                Ok(None)
            }
        }
    }

    /// The first of `candidates`, in their order, whose answer passes its test. With a spare
    /// session the candidates go two at a time, the second on the other core; its answer counts
    /// only if the first's fails, so the find, the runs counted by kind and every later frame are
    /// the same as one at a time (the two sessions give the same answer to the bit), and only the
    /// wall time differs.
    fn first_found(
        &mut self,
        frame: &Frame,
        candidates: &[(Roi, Test)],
        threshold: f32,
    ) -> Result<Option<(Detection, Test)>> {
        let passes = |tracker: &Self, found: &Detection, &(roi, test): &(Roi, Test)| match test {
            Test::Near => found.presence >= threshold && tracker.body_shaped(found) && stays_in(found, &roi),
            Test::Acquire => {
                found.presence >= tracker.options.acquire_threshold
                    && found.has_human_proportions()
                    && tracker.may_take_over(found)
            }
        };
        let kind = |test: Test| if test == Test::Near { RunKind::Nearby } else { RunKind::Search };
        let mut at = 0;
        while let Some(first) = candidates.get(at) {
            let paired = match candidates.get(at + 1) {
                Some(second) => self.run_pair(frame, first.0, second.0)?.map(|(a, b)| (a, Some((b, second)))),
                None => None,
            };
            let (found, next) = match paired {
                Some(pair) => pair,
                None => (self.answer_here(frame, first.0)?, None),
            };
            self.count(kind(first.1));
            if passes(self, &found, first) {
                self.spare_unused += usize::from(next.is_some());
                return Ok(Some((found, first.1)));
            }
            at += 1;
            if let Some((found, second)) = next {
                self.count(kind(second.1));
                at += 1;
                if passes(self, &found, second) {
                    return Ok(Some((found, second.1)));
                }
            }
        }
        Ok(None)
    }

    /// Whether a crop near the track holds a body: full proportions until the track is confirmed,
    /// the looser ones after.
    fn body_shaped(&self, found: &Detection) -> bool {
        if self.confirmed >= CONFIRM_FRAMES { found.has_tracked_proportions() } else { found.has_human_proportions() }
    }

    /// Where the person would be now: the last crop moved and turned at its last rate.
    fn predicted(&self) -> Option<Roi> {
        let seen = self.last_seen?;
        let ahead = (self.lost_for + 1) as f64;
        Some(Roi {
            center: [seen.center[0] + self.velocity[0] * ahead, seen.center[1] + self.velocity[1] * ahead],
            size: seen.size,
            rotation: seen.rotation + self.turn_rate * ahead,
        })
    }

    /// Whether a body found by the frame-wide search may continue the track: within half a crop of
    /// where the person was predicted, and anywhere once they have been gone `TAKE_OVER_FRAMES`.
    /// (Letting the radius grow with the time gone, at running speed, let a passer-by take over
    /// the Sports2D track mid-flip; measured, not assumed.)
    fn may_take_over(&self, found: &Detection) -> bool {
        let Some(seen) = self.predicted() else { return true };
        if self.lost_for >= TAKE_OVER_FRAMES {
            return true;
        }
        let roi = found.next_roi();
        let distance = (roi.center[0] - seen.center[0]).hypot(roi.center[1] - seen.center[1]);
        distance <= 0.5 * seen.size
    }

    fn accept(&mut self, found: Detection) -> Detection {
        if self.confirmed < CONFIRM_FRAMES {
            self.confirmed = if found.has_human_proportions() { self.confirmed + 1 } else { 0 };
        }
        let mut next = found.next_roi();
        // A doubtful find (below the unconfirmed threshold) neither grows the crop past the last
        // sure one by more than DOUBTFUL_GROWTH nor steers the prediction: mid-flip, doubtful
        // finds in enlarged nearby crops otherwise grew the Sports2D crop from 533 to 1,512 px in
        // seven frames, until it held the woman walking past as well.
        let sure = found.presence >= self.options.presence_threshold;
        if sure {
            self.sure_size = Some(next.size);
        } else if let Some(sure_size) = self.sure_size {
            next.size = next.size.min(sure_size * DOUBTFUL_GROWTH);
        }
        if let (true, Some(seen), 0) = (sure, self.last_seen, self.lost_for) {
            // Smoothed centre velocity and turn rate, for the next prediction.
            let turn = (next.rotation - seen.rotation + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                - std::f64::consts::PI;
            for k in 0..2 {
                self.velocity[k] = 0.5 * self.velocity[k] + 0.5 * (next.center[k] - seen.center[k]);
            }
            self.turn_rate = 0.5 * self.turn_rate + 0.5 * turn;
        } else {
            (self.velocity, self.turn_rate) = ([0.0; 2], 0.0);
        }
        self.next = Some(Roi {
            center: [next.center[0] + self.velocity[0], next.center[1] + self.velocity[1]],
            size: next.size,
            rotation: next.rotation + self.turn_rate,
        });
        self.last_seen = Some(next);
        self.lost_for = 0;
        found
    }

    /// A counted model run on crop `roi` of `frame`.
    fn run(&mut self, kind: RunKind, frame: &Frame, roi: Roi) -> Result<Detection> {
        self.count(kind);
        self.answer_here(frame, roi)
    }

    /// Counts a model run whose answer the tracker used.
    fn count(&mut self, kind: RunKind) {
        self.runs[kind as usize] += 1;
        self.inferences += 1;
    }

    /// The main session's answer for crop `roi` of `frame` (uncounted), its time recorded.
    fn answer_here(&mut self, frame: &Frame, roi: Roi) -> Result<Detection> {
        let (found, crop_secs, model_secs) = answer(self.model, &mut self.crop, frame, roi, self.options.crop_threads)?;
        self.crop_secs += crop_secs;
        self.model_secs += model_secs;
        Ok(found)
    }

    /// The answers for crops `a` (this core) and `b` (the spare session, on the other core),
    /// made at the same time; `None` without a spare session. Uncounted: the caller counts the
    /// answers it reaches.
    fn run_pair(&mut self, frame: &Frame, a: Roi, b: Roi) -> Result<Option<(Detection, Detection)>> {
        let Some((spare, spare_crop)) = self.spare.as_mut() else { return Ok(None) };
        let (model, crop, threads) = (&mut *self.model, &mut self.crop, self.options.crop_threads);
        let (first, second) = std::thread::scope(|scope| {
            let second = scope.spawn(|| answer(spare, spare_crop, frame, b, 1));
            let first = answer(model, crop, frame, a, threads);
            (first, second.join())
        });
        let (first, crop_secs, model_secs) = first?;
        let second = match second {
            Ok(answered) => answered?.0,
            Err(panic) => std::panic::resume_unwind(panic),
        };
        self.crop_secs += crop_secs;
        self.model_secs += model_secs;
        Ok(Some((first, second)))
    }
}

impl Drop for Tracker<'_> {
    /// Hands the spare session back to the model for its next clip.
    fn drop(&mut self) {
        if let Some((spare, _)) = self.spare.take() {
            self.model.give_spare(spare);
        }
    }
}

/// `model`'s answer for crop `roi` of `frame` in the frame's terms, with the seconds spent
/// cropping (into `crop`, over `crop_threads`) and in the model.
fn answer(
    model: &mut PoseModel,
    crop: &mut [f32],
    frame: &Frame,
    roi: Roi,
    crop_threads: usize,
) -> Result<(Detection, f64, f64)> {
    let started = std::time::Instant::now();
    crop_into_parallel(frame, &roi, INPUT_SIDE, crop, crop_threads);
    let cropped = std::time::Instant::now();
    let raw = model.infer(crop, frame.index)?;
    let (crop_secs, model_secs) = ((cropped - started).as_secs_f64(), cropped.elapsed().as_secs_f64());
    let side = INPUT_SIDE as f64;
    let image = raw
        .landmarks
        .iter()
        .map(|l| {
            let [x, y] = roi.to_image(f64::from(l[0]), f64::from(l[1]), side);
            [x, y, f64::from(l[2]) / side * roi.size, f64::from(l[3])]
        })
        .collect();
    let world = raw.world[..BODY_LANDMARKS]
        .iter()
        .map(|w| {
            let [x, y] = roi.rotate(f64::from(w[0]), f64::from(w[1]));
            Vector3::new(x, y, f64::from(w[2]))
        })
        .collect();
    debug_assert_eq!(raw.landmarks.len(), LANDMARKS);
    Ok((Detection { frame: frame.index, roi, presence: raw.presence, image, world }, crop_secs, model_secs))
}

/// Whether the body found in crop `roi` is the one it was placed on: its centre within a quarter
/// of the crop's side from the crop's centre, and its size within a factor 1.6 of the crop's (a body
/// off-centre or of another size is someone else coming into view).
fn stays_in(found: &Detection, roi: &Roi) -> bool {
    let next = found.next_roi();
    let near = (next.center[0] - roi.center[0]).hypot(next.center[1] - roi.center[1]) <= 0.25 * roi.size;
    near && (roi.size / 1.6..=roi.size * 1.6).contains(&next.size)
}

/// Square crops covering a `width × height` frame at three scales, each half-overlapping.
pub fn search_grid(width: u32, height: u32) -> Vec<Roi> {
    let (w, h) = (f64::from(width), f64::from(height));
    let short = w.min(h);
    let mut rois = vec![Roi::square([w / 2.0, h / 2.0], w.max(h))];
    for size in [short, short / 2.0] {
        let centres = |extent: f64| {
            let mut at = vec![];
            let mut c = size / 2.0;
            while c < extent - size / 2.0 + 1e-9 {
                at.push(c);
                c += size / 2.0;
            }
            if at.last().is_none_or(|&last| extent - size / 2.0 - last > 1.0) {
                at.push(extent - size / 2.0);
            }
            at
        };
        for y in centres(h) {
            for x in centres(w) {
                rois.push(Roi::square([x, y], size));
            }
        }
    }
    rois
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A detection whose eight limbs measure `scale` × an adult's.
    fn body(scale: f64) -> Detection {
        // Hips and shoulders apart; then, limb by limb (thighs before shins, upper arms before
        // forearms), each far end below its near one.
        let mut world: Vec<Vector3<f64>> = (0..BODY_LANDMARKS).map(|i| Vector3::new(i as f64, 0.0, 0.0)).collect();
        for &(a, b, typical) in &TYPICAL_LIMBS {
            world[b] = world[a] + Vector3::new(0.0, scale * typical, 0.0);
        }
        Detection { frame: 0, roi: Roi::square([0.0, 0.0], 1.0), presence: 1.0, image: Vec::new(), world }
    }

    #[test]
    fn a_confirmed_track_accepts_shrunken_limbs_but_not_stunted_ones() {
        assert!(body(1.0).has_human_proportions() && body(1.0).has_tracked_proportions());
        // Mid-flip, the lite model gives half-length limbs: only a confirmed track keeps them.
        assert!(!body(0.5).has_human_proportions() && body(0.5).has_tracked_proportions());
        assert!(!body(0.3).has_tracked_proportions());
        assert!(!body(1.8).has_tracked_proportions());
    }

    #[test]
    fn the_search_grid_covers_the_frame_at_three_scales() {
        let rois = search_grid(1280, 720);
        // 1 whole frame, 3 short-side squares along x, 7 × 3 half-size squares.
        assert_eq!(rois.len(), 1 + 3 + 21, "{rois:?}");
        for roi in &rois {
            assert!(roi.center[0] - roi.size / 2.0 >= -1e-9 || roi.size >= 1280.0);
            assert!(roi.center[0] + roi.size / 2.0 <= 1280.0 + 1e-9 || roi.size >= 1280.0);
        }
        let portrait = search_grid(540, 960);
        assert!(portrait.iter().any(|r| (r.center[1] - 690.0).abs() < 1e-9 && (r.size - 540.0).abs() < 1e-9));
    }
}
