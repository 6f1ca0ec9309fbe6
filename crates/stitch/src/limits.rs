//! Keeping a transition within the joints' soft limits.
//!
//! A quintic that leaves a clip with speed runs on past where it started before it turns back: a
//! wrist flicked up at the end of a punch goes on up. The clips themselves lie within the soft
//! limits the tracking reward holds the robot to (the retargeter keeps them there), so a
//! transition past them asks for what the robot is held back from, and one past the hard range
//! used to be clamped there with a kink. [`pull_within_soft_limits`] takes each joint's furthest
//! excursion back to the limit with a bump that is flat at both seams (so they keep their
//! positions, speeds and accelerations), and repeats until the joint is within its range.

use understudy_robot::Robot;

use crate::quintic::bump;

/// Pulls per joint before the last excess is clamped away.
const MAX_ROUNDS: usize = 16;
/// Excess left, radians, below which a joint counts as within its range.
const TOLERANCE_RAD: f64 = 1e-9;

/// The furthest `joint_pos` (`n` joints a frame) goes past the robot's soft limits, radians.
pub(crate) fn beyond_soft_limits(robot: &Robot, joint_pos: &[f64]) -> f64 {
    let n = robot.joints().len();
    let ranges = robot.soft_ranges();
    joint_pos
        .chunks(n)
        .flat_map(|frame| frame.iter().zip(&ranges).map(|(&q, &range)| excess(q, range)))
        .fold(0.0, f64::max)
}

/// How far `q` lies outside `[low, high]` (0 inside).
fn excess(q: f64, [low, high]: [f64; 2]) -> f64 {
    (q - high).max(low - q).max(0.0)
}

/// Pulls the transition frames (`joint_pos`, `n` joints a frame) back within each joint's soft
/// range, widened where a clip's end (`ends`: the joints of the frames before and after) already
/// lies beyond it. Frame `i` plays at `(i + 1) · dt`; the transition lasts `(frames + 1) · dt`.
pub(crate) fn pull_within_soft_limits(robot: &Robot, joint_pos: &mut [f64], ends: [&[f64]; 2], dt: f64) {
    let n = robot.joints().len();
    let frames = joint_pos.len() / n;
    let duration = (frames + 1) as f64 * dt;
    for (j, [low, high]) in robot.soft_ranges().into_iter().enumerate() {
        let range = [low.min(ends[0][j]).min(ends[1][j]), high.max(ends[0][j]).max(ends[1][j])];
        for _ in 0..MAX_ROUNDS {
            let Some((peak, over)) = (0..frames)
                .map(|i| (i, excess(joint_pos[i * n + j], range)))
                .max_by(|a, b| a.1.total_cmp(&b.1))
                .filter(|&(_, over)| over > TOLERANCE_RAD)
            else {
                break;
            };
            // Towards the range: down from above the top, up from below the bottom.
            let toward = if joint_pos[peak * n + j] > range[1] { -over } else { over };
            let peak_t = (peak + 1) as f64 * dt;
            for i in 0..frames {
                joint_pos[i * n + j] += toward * bump((i + 1) as f64 * dt, peak_t, duration);
            }
        }
        for i in 0..frames {
            joint_pos[i * n + j] = joint_pos[i * n + j].clamp(range[0], range[1]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::quintic::SeamCurve;

    fn g1() -> &'static Robot {
        static ROBOT: std::sync::OnceLock<Robot> = std::sync::OnceLock::new();
        ROBOT.get_or_init(|| Robot::from_name("g1").unwrap())
    }

    proptest::proptest! {
        #[test]
        fn pulled_transitions_keep_to_the_soft_ranges_and_leave_joints_within_them_alone(
            seed in proptest::collection::vec((-1.0..1.0_f64, -1.0..1.0_f64, -8.0..8.0_f64, -8.0..8.0_f64), 29),
            frames in 5usize..120,
        ) {
            let robot = g1();
            let n = robot.joints().len();
            let ranges = robot.soft_ranges();
            let dt = 0.02;
            let duration = (frames + 1) as f64 * dt;
            // Ends anywhere within each soft range, left with any speed.
            let at = |j: usize, x: f64| ranges[j][0] + 0.5 * (x + 1.0) * (ranges[j][1] - ranges[j][0]);
            let curves: Vec<SeamCurve> = seed
                .iter()
                .enumerate()
                .map(|(j, &(a, b, va, vb))| SeamCurve::new((at(j, a), va), (at(j, b), vb), duration, 40.0))
                .collect();
            let ends: [Vec<f64>; 2] = [curves.iter().map(|c| c.position(0.0)).collect(), curves.iter().map(|c| c.position(duration)).collect()];
            let plain: Vec<f64> = (1..=frames).flat_map(|k| curves.iter().map(move |c| c.position(k as f64 * dt))).collect();
            let mut pulled = plain.clone();
            pull_within_soft_limits(robot, &mut pulled, [&ends[0], &ends[1]], dt);
            proptest::prop_assert!(beyond_soft_limits(robot, &pulled) <= 1e-12);
            for j in 0..n {
                let inside = plain.chunks(n).all(|frame| excess(frame[j], ranges[j]) == 0.0);
                if inside {
                    proptest::prop_assert!(pulled.chunks(n).zip(plain.chunks(n)).all(|(a, b)| a[j] == b[j]));
                }
            }
        }
    }
}
