/// A quintic polynomial on `[0, T]` with given position, velocity and acceleration at both ends
/// (the minimum-jerk family): `p(t) = Σ cᵢ tⁱ`, `i = 0..5`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    c: [f64; 6],
    duration_secs: f64,
}

impl Quintic {
    /// Boundary conditions `(p, v, a)` at `t = 0` and `t = T`.
    pub fn new(start: (f64, f64, f64), end: (f64, f64, f64), duration_secs: f64) -> Self {
        let (p0, v0, a0) = start;
        let (p1, v1, a1) = end;
        let t = duration_secs;
        let (t2, t3, t4, t5) = (t * t, t * t * t, t * t * t * t, t * t * t * t * t);
        // Closed form of the 6×6 boundary system (e.g. Biagiotti & Melchiorri, Trajectory Planning
        // for Automatic Machines and Robots, §2.1.5).
        let h = p1 - p0;
        let c3 = (20.0 * h - (8.0 * v1 + 12.0 * v0) * t - (3.0 * a0 - a1) * t2) / (2.0 * t3);
        let c4 = (-30.0 * h + (14.0 * v1 + 16.0 * v0) * t + (3.0 * a0 - 2.0 * a1) * t2) / (2.0 * t4);
        let c5 = (12.0 * h - 6.0 * (v1 + v0) * t + (a1 - a0) * t2) / (2.0 * t5);
        Self { c: [p0, v0, 0.5 * a0, c3, c4, c5], duration_secs }
    }

    pub fn duration_secs(&self) -> f64 {
        self.duration_secs
    }

    pub fn position(&self, t: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, c| acc * t + c)
    }

    pub fn velocity(&self, t: f64) -> f64 {
        let c = &self.c;
        c[1] + t * (2.0 * c[2] + t * (3.0 * c[3] + t * (4.0 * c[4] + t * 5.0 * c[5])))
    }

    pub fn acceleration(&self, t: f64) -> f64 {
        let c = &self.c;
        2.0 * c[2] + t * (6.0 * c[3] + t * (12.0 * c[4] + t * 20.0 * c[5]))
    }

    /// Largest |velocity| and |acceleration| over the interval, sampled finely enough for a quintic.
    pub fn peaks(&self, samples: usize) -> (f64, f64) {
        (0..=samples).fold((0.0_f64, 0.0_f64), |(v, a), i| {
            let t = self.duration_secs * i as f64 / samples as f64;
            (v.max(self.velocity(t).abs()), a.max(self.acceleration(t).abs()))
        })
    }
}

/// Peak |g''| of the fade's shape `g(x) = x (1 − x)³ (1 + 3x)` on `[0, 1]` (at x ≈ 0.243).
const FADE_PEAK_SHAPE_ACC: f64 = 3.94;
/// The shortest a seam's velocity takes to fade, seconds.
const MIN_FADE_SECS: f64 = 0.1;
/// Share of the acceleration allowance a quick fade takes; the move between the ends has the rest.
const FADE_SHARE: f64 = 0.8;
/// Samples over a transition when choosing its fades.
const CHOICE_SAMPLES: usize = 64;

/// One joint's path through a transition: a rest-to-rest minimum-jerk move from one end's position
/// to the other's, plus each end's velocity carried across the seam and faded out, over the whole
/// transition or quickly.
///
/// Faded over the whole transition at both ends it is the quintic with those ends, which carries a
/// velocity a long way: a wrist that starts the next clip at 5.5 rad/s (the lie-and-stand clip
/// opens mid-motion) swings 2.4 rad past its end value in a 2.6 s transition, where decelerating
/// at 40 rad/s² needs 0.4. Faded quickly, the swing is `0.2 · v · τ` with `τ = 3.94 · v / (0.8 a)`
/// (0.74 rad for that wrist). Positions, velocities and zero accelerations at both ends are the
/// quintic's either way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeamCurve {
    from: f64,
    to: f64,
    /// The velocities at each end, rad/s (or m/s), and the times they fade within.
    start_velocity: f64,
    end_velocity: f64,
    start_fade_secs: f64,
    end_fade_secs: f64,
    duration_secs: f64,
}

/// The fade `t (1 − t/τ)³ (1 + 3t/τ)` (0 from `τ` on) and its first two time derivatives: value
/// 0, slope 1 and curvature 0 at `t = 0`; all three 0 at `τ`.
fn fade(t: f64, tau: f64) -> (f64, f64, f64) {
    if t <= 0.0 || t >= tau {
        return if t <= 0.0 { (0.0, 1.0, 0.0) } else { (0.0, 0.0, 0.0) };
    }
    let x = t / tau;
    let r = 1.0 - x;
    (t * r * r * r * (1.0 + 3.0 * x), r * r * (1.0 + 2.0 * x - 15.0 * x * x), 12.0 * x * r * (5.0 * x - 3.0) / tau)
}

/// The rest-to-rest minimum-jerk profile `10x³ − 15x⁴ + 6x⁵` and its first two derivatives in `x`.
fn min_jerk(x: f64) -> (f64, f64, f64) {
    let x = x.clamp(0.0, 1.0);
    let (x2, x3) = (x * x, x * x * x);
    (x3 * (10.0 - 15.0 * x + 6.0 * x2), 30.0 * x2 * (1.0 - x) * (1.0 - x), 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x))
}

impl SeamCurve {
    /// From `start` to `end` (position, velocity) in `duration_secs`. Each end's velocity fades
    /// over the whole transition (both so: the one quintic with these ends) or quickly, within the
    /// time that keeps the fade to [`FADE_SHARE`] of `max_acceleration` (at least 0.1 s); of the
    /// four, the curve within `max_acceleration` that swings least past the ends, the quintic on a
    /// tie (a velocity towards the other end brings no swing), or failing that the gentlest.
    pub fn new(start: (f64, f64), end: (f64, f64), duration_secs: f64, max_acceleration: f64) -> Self {
        let quick = |v: f64| {
            (FADE_PEAK_SHAPE_ACC * v.abs() / (FADE_SHARE * max_acceleration.max(1e-9)))
                .max(MIN_FADE_SECS)
                .min(duration_secs)
        };
        let with = |(start_fade_secs, end_fade_secs): (f64, f64)| Self {
            from: start.0,
            to: end.0,
            start_velocity: start.1,
            end_velocity: end.1,
            start_fade_secs,
            end_fade_secs,
            duration_secs,
        };
        let whole = duration_secs;
        [(whole, whole), (quick(start.1), whole), (whole, quick(end.1)), (quick(start.1), quick(end.1))]
            .into_iter()
            .map(|fades| {
                let curve = with(fades);
                let (swing, acceleration) = curve.swing_and_acceleration();
                (curve, (acceleration - max_acceleration).max(0.0), swing)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1).then((a.2 - b.2 > 1e-9).cmp(&(b.2 - a.2 > 1e-9))))
            .map_or_else(|| with((whole, whole)), |(curve, ..)| curve)
    }

    /// How far the curve goes past the higher or below the lower of its end values, and its
    /// largest |acceleration|, sampled.
    fn swing_and_acceleration(&self) -> (f64, f64) {
        let (low, high) = (self.from.min(self.to), self.from.max(self.to));
        (0..=CHOICE_SAMPLES).fold((0.0_f64, 0.0_f64), |(swing, acc), i| {
            let (p, _, a) = self.at(self.duration_secs * i as f64 / CHOICE_SAMPLES as f64);
            (swing.max(p - high).max(low - p), acc.max(a.abs()))
        })
    }

    /// Position, velocity and acceleration at `t`.
    pub fn at(&self, t: f64) -> (f64, f64, f64) {
        let big_t = self.duration_secs;
        let (s, ds, dds) = min_jerk(t / big_t);
        let (a, da, dda) = fade(t, self.start_fade_secs);
        let (b, db, ddb) = fade(big_t - t, self.end_fade_secs);
        let h = self.to - self.from;
        (
            self.from + h * s + self.start_velocity * a - self.end_velocity * b,
            h * ds / big_t + self.start_velocity * da + self.end_velocity * db,
            h * dds / (big_t * big_t) + self.start_velocity * dda - self.end_velocity * ddb,
        )
    }

    pub fn position(&self, t: f64) -> f64 {
        self.at(t).0
    }

    /// Largest |velocity| and |acceleration| over the transition, sampled at `samples` intervals.
    pub fn peaks(&self, samples: usize) -> (f64, f64) {
        (0..=samples).fold((0.0_f64, 0.0_f64), |(v, a), i| {
            let (_, dv, da) = self.at(self.duration_secs * i as f64 / samples as f64);
            (v.max(dv.abs()), a.max(da.abs()))
        })
    }
}

/// A bump over `0 … duration` that is 1 at `peak` and leaves both ends with zero value, slope and
/// curvature (minimum-jerk rises on either side): a change added with it leaves a transition's
/// seams as they were.
pub(crate) fn bump(t: f64, peak: f64, duration: f64) -> f64 {
    let rise = |x: f64| {
        let x = x.clamp(0.0, 1.0);
        x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)
    };
    if t <= peak { rise(t / peak) } else { rise((duration - t) / (duration - peak)) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meets_its_boundary_conditions() {
        let q = Quintic::new((1.0, 0.5, 0.0), (3.0, -0.2, 0.0), 2.0);
        assert!((q.position(0.0) - 1.0).abs() < 1e-12 && (q.position(2.0) - 3.0).abs() < 1e-12);
        assert!((q.velocity(0.0) - 0.5).abs() < 1e-12 && (q.velocity(2.0) + 0.2).abs() < 1e-12);
        assert!(q.acceleration(0.0).abs() < 1e-12 && q.acceleration(2.0).abs() < 1e-12);
    }

    #[test]
    fn rest_to_rest_is_minimum_jerk() {
        // s(τ) = 10τ³ − 15τ⁴ + 6τ⁵; peak speed 1.875·h/T at the middle.
        let q = Quintic::new((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 1.0);
        assert!((q.position(1.0 / 3.0) - 0.209_876_543_209_876_5).abs() < 1e-12);
        assert!((q.velocity(0.5) - 1.875).abs() < 1e-12);
        let (v, _) = q.peaks(200);
        assert!((v - 1.875).abs() < 1e-9);
    }

    #[test]
    fn the_bump_peaks_where_asked_and_leaves_the_ends_flat() {
        let (peak, duration) = (0.3, 1.0);
        assert!((bump(peak, peak, duration) - 1.0).abs() < 1e-12);
        let h = 1e-4;
        for end in [0.0, duration] {
            assert!(bump(end, peak, duration).abs() < 1e-12);
        }
        // Slope at the ends: one-sided differences vanish to second order.
        assert!(bump(h, peak, duration) < 1e-9);
        assert!(bump(duration - h, peak, duration) < 1e-9);
        // Rises to the peak, falls after it.
        assert!(bump(0.1, peak, duration) < bump(0.2, peak, duration));
        assert!(bump(0.5, peak, duration) > bump(0.8, peak, duration));
    }

    #[test]
    fn a_seam_curve_meets_its_ends_and_fades_the_velocities() {
        let c = SeamCurve::new((1.0, 2.0), (0.5, -5.5), 2.6, 40.0);
        let (p, v, a) = c.at(0.0);
        assert!((p - 1.0).abs() < 1e-12 && (v - 2.0).abs() < 1e-12 && a.abs() < 1e-12, "{:?}", c.at(0.0));
        let (p, v, a) = c.at(2.6);
        assert!((p - 0.5).abs() < 1e-12 && (v + 5.5).abs() < 1e-12 && a.abs() < 1e-12, "{:?}", c.at(2.6));
        // Velocity and acceleration are the derivatives of the position (central differences).
        let h = 1e-5;
        for t in [0.05, 0.3, 1.0, 2.2, 2.5] {
            let (p0, v0, a0) = c.at(t);
            let dp = (c.position(t + h) - c.position(t - h)) / (2.0 * h);
            let ddp = (c.position(t + h) - 2.0 * p0 + c.position(t - h)) / (h * h);
            assert!((dp - v0).abs() < 1e-6, "t {t}: {dp} vs {v0}");
            assert!((ddp - a0).abs() < 1e-3, "t {t}: {ddp} vs {a0}");
        }
        // In the middle, with both fades over, the curve is the plain minimum-jerk move.
        assert!((c.position(1.3) - 0.75).abs() < 1e-12);
        // A wrist still at one end and at 5.5 rad/s at the other: that velocity fades within
        // 3.94 · 5.5 / (0.8 · 40) = 0.68 s, and the swing it brings is 0.1975 · v · τ = 0.74 rad.
        // One quintic with the same ends swings 2.4 rad or more.
        let highest = |f: &dyn Fn(f64) -> f64| (0..=2600).map(|i| f(i as f64 * 1e-3)).fold(f64::NEG_INFINITY, f64::max);
        let c = SeamCurve::new((0.0, 0.0), (0.0, -5.5), 2.6, 40.0);
        let swing = highest(&|t| c.position(t));
        assert!((swing - 0.1975 * 5.5 * 3.94 * 5.5 / 32.0).abs() < 0.005, "swing to {swing}");
        let q = Quintic::new((0.0, 0.0, 0.0), (0.0, -5.5, 0.0), 2.6);
        assert!(highest(&|t| q.position(t)) > 2.4);
        // A quick fade keeps to its share of the allowance; a still transition is the minimum-jerk
        // move; a velocity towards the other end keeps the quintic.
        let (_, a) = SeamCurve::new((0.0, 3.0), (0.0, 0.0), 3.0, 40.0).peaks(3000);
        assert!(a <= 32.0 + 0.1, "{a}");
        let still = SeamCurve::new((0.0, 0.0), (1.0, 0.0), 1.0, 40.0);
        let (v, _) = still.peaks(200);
        assert!((v - 1.875).abs() < 1e-9);
        let toward = SeamCurve::new((0.0, 1.0), (1.0, 0.0), 1.0, 40.0);
        let quintic = Quintic::new((0.0, 1.0, 0.0), (1.0, 0.0, 0.0), 1.0);
        for t in [0.1, 0.5, 0.9] {
            assert!((toward.position(t) - quintic.position(t)).abs() < 1e-12);
        }
    }

    proptest::proptest! {
        #[test]
        fn a_seam_curve_meets_its_ends_and_swings_no_further_than_an_allowed_quintic(
            p0 in -2.0..2.0_f64, v0 in -8.0..8.0_f64, p1 in -2.0..2.0_f64, v1 in -8.0..8.0_f64,
            duration in 0.05..3.0_f64, allowance in 10.0..200.0_f64,
        ) {
            let c = SeamCurve::new((p0, v0), (p1, v1), duration, allowance);
            for ((p, v, a), (q, w)) in [(c.at(0.0), (p0, v0)), (c.at(duration), (p1, v1))] {
                proptest::prop_assert!((p - q).abs() < 1e-9 && (v - w).abs() < 1e-9 && a.abs() < 1e-6, "{:?}", c);
            }
            let quintic = SeamCurve::new((p0, v0), (p1, v1), duration, allowance);
            let plain = SeamCurve { start_fade_secs: duration, end_fade_secs: duration, ..quintic };
            let (plain_swing, plain_acc) = plain.swing_and_acceleration();
            let (swing, acc) = c.swing_and_acceleration();
            if plain_acc <= allowance {
                proptest::prop_assert!(swing <= plain_swing + 1e-9 && acc <= allowance);
            }
            // The whole-transition fades are the quintic itself.
            let q = Quintic::new((p0, v0, 0.0), (p1, v1, 0.0), duration);
            let t = 0.37 * duration;
            proptest::prop_assert!((plain.position(t) - q.position(t)).abs() < 1e-9 * (1.0 + q.position(t).abs()));
        }
    }
}
