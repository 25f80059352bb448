//! What the robots' bases really did, from their odometry: top speed, acceleration, braking
//! and turn rate, against each robot's limits (`report.json`'s `driven` per robot).
//!
//! Acceleration and braking are the change of speed over at least [`WINDOW`] seconds, not
//! between two consecutive samples: a real base that ramps at exactly its limit, sampled
//! with ordinary timing jitter (a sample 12 ms late, the next on time), shows 5–10 % more
//! between two samples 50 ms apart, and less over a fifth of a second. A figure counts as
//! kept within [`TOLERANCE`] of its limit, as an engineer reads a log; the launcher makes an
//! excess a failed run on a simulated clock and a warning on a real-time one.

use std::collections::VecDeque;

use map::motion::Limits;
use proto::msg::Odometry;
use serde::Serialize;

/// How far past a limit, relatively, a figure may be and still count as kept.
pub const TOLERANCE: f64 = 0.05;

/// The shortest span (seconds) over which a rate of speed is measured.
pub const WINDOW: f64 = 0.2;

/// What one robot's base did over a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Driven {
    /// Odometry samples taken.
    pub samples: u64,
    /// Its largest linear speed (units/s).
    pub top_speed: f64,
    /// Its largest rise of speed per second over at least [`WINDOW`] seconds (units/s²).
    pub max_accel: f64,
    /// Its largest fall of speed per second over at least [`WINDOW`] seconds (units/s²).
    pub max_decel: f64,
    /// Its largest turn rate (rad/s).
    pub max_yaw_rate: f64,
    /// Whether every figure stayed within the robot's limits ([`TOLERANCE`] over them).
    pub limits_kept: bool,
}

impl Driven {
    /// What went past its limit, with the figures, as a sentence.
    pub fn excess(&self, limits: &Limits) -> String {
        let mut over = Vec::new();
        for (what, v, limit) in [
            ("top speed", self.top_speed, limits.speed),
            ("acceleration", self.max_accel, limits.max_accel),
            ("braking", self.max_decel, limits.max_decel),
            ("turn rate", self.max_yaw_rate, limits.max_yaw_rate),
        ] {
            if !within(v, limit) {
                over.push(format!("{what} {v:.3} against {limit:.3}"));
            }
        }
        over.join(", ")
    }
}

fn within(v: f64, limit: f64) -> bool {
    v <= limit * (1.0 + TOLERANCE) + 1e-9
}

/// Follows one robot's odometry.
#[derive(Clone, Debug)]
pub struct DrivenTrack {
    limits: Limits,
    /// The samples (stamp, speed) of the last [`WINDOW`] seconds and the newest one older.
    recent: VecDeque<(f64, f64)>,
    driven: Driven,
}

impl DrivenTrack {
    /// A robot with these limits, before its first odometry.
    pub fn new(limits: Limits) -> DrivenTrack {
        DrivenTrack {
            limits,
            recent: VecDeque::new(),
            driven: Driven {
                samples: 0,
                top_speed: 0.0,
                max_accel: 0.0,
                max_decel: 0.0,
                max_yaw_rate: 0.0,
                limits_kept: true,
            },
        }
    }

    /// The robot's limits.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Takes one odometry sample; one not newer than the last is ignored.
    pub fn take(&mut self, odom: &Odometry) {
        let speed = odom.linear[0].hypot(odom.linear[1]);
        if !(odom.stamp.is_finite() && speed.is_finite() && odom.angular.is_finite()) {
            return;
        }
        if self
            .recent
            .back()
            .is_some_and(|(stamp, _)| odom.stamp - stamp <= 1e-9)
        {
            return;
        }
        self.recent.push_back((odom.stamp, speed));
        // Keep one sample at least WINDOW old: the newest of them.
        while self
            .recent
            .get(1)
            .is_some_and(|(stamp, _)| odom.stamp - stamp >= WINDOW - 1e-9)
        {
            self.recent.pop_front();
        }
        let d = &mut self.driven;
        if let Some(&(stamp, then)) = self.recent.front()
            && odom.stamp - stamp >= WINDOW - 1e-9
        {
            let rate = (speed - then) / (odom.stamp - stamp);
            d.max_accel = d.max_accel.max(rate);
            d.max_decel = d.max_decel.max(-rate);
        }
        d.samples += 1;
        d.top_speed = d.top_speed.max(speed);
        d.max_yaw_rate = d.max_yaw_rate.max(odom.angular.abs());
        let l = &self.limits;
        d.limits_kept = within(d.top_speed, l.speed)
            && within(d.max_accel, l.max_accel)
            && within(d.max_decel, l.max_decel)
            && within(d.max_yaw_rate, l.max_yaw_rate);
    }

    /// What it did so far; `None` before any odometry came.
    pub fn driven(&self) -> Option<Driven> {
        (self.driven.samples > 0).then(|| self.driven.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::{Kinematics, Pose, Twist};

    fn odom(stamp: f64, forward: f64, angular: f64) -> Odometry {
        Odometry::new(
            "r1",
            stamp,
            Pose::default(),
            Twist {
                forward,
                left: 0.0,
                angular,
            },
        )
    }

    #[test]
    fn rates_are_measured_over_a_fifth_of_a_second_and_held_to_the_limits() {
        let limits = Limits::typical(Kinematics::Unicycle, 2.0);
        let mut track = DrivenTrack::new(limits);
        assert!(track.driven().is_none());
        track.take(&odom(0.0, 0.0, 0.0));
        track.take(&odom(0.1, 0.4, 1.0));
        track.take(&odom(0.2, 0.8, -2.0));
        track.take(&odom(0.3, 0.4, 0.0));
        track.take(&odom(0.4, 0.0, 0.0));
        let d = track.driven().expect("samples");
        assert_eq!(d.samples, 5);
        assert!((d.max_accel - 4.0).abs() < 1e-9, "{d:?}");
        assert!((d.max_decel - 4.0).abs() < 1e-9, "{d:?}");
        assert!((d.max_yaw_rate - 2.0).abs() < 1e-12 && d.limits_kept);
        // From 0 to 2.0 in a fifth of a second: 10 units/s², past the limit.
        track.take(&odom(0.5, 1.0, 0.0));
        track.take(&odom(0.6, 2.0, 0.0));
        let d = track.driven().expect("samples");
        assert!(!d.limits_kept);
        assert!(
            d.excess(track.limits())
                .starts_with("acceleration 10.000 against"),
            "{}",
            d.excess(track.limits())
        );
    }

    #[test]
    fn a_base_ramping_at_its_limit_with_timing_jitter_keeps_its_limits() {
        // 50 ms samples, each up to 12 ms late (seeded), of a base ramping at exactly its
        // acceleration limit to its top speed and braking at its limit: between two
        // consecutive samples the rate reads up to a third too high.
        let limits = Limits::typical(Kinematics::Unicycle, 2.0);
        let a = limits.max_accel;
        let speed_at = |t: f64| (a * t).min(2.0).min((a * (4.0 - t)).max(0.0));
        let mut track = DrivenTrack::new(limits);
        let mut jitter = 0x9e37_79b9_u64;
        let mut last_pair = 0.0f64;
        let mut previous: Option<(f64, f64)> = None;
        for k in 0..80 {
            jitter = jitter
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let late = (jitter >> 40) as f64 / (1u64 << 24) as f64 * 0.012;
            let measured_at = k as f64 * 0.05;
            // The speed is read when the sample is taken, its stamp a little off.
            let stamp = measured_at + late;
            let v = speed_at(measured_at);
            if let Some((s0, v0)) = previous {
                last_pair = last_pair.max(((v - v0) / (stamp - s0)).abs());
            }
            previous = Some((stamp, v));
            track.take(&odom(stamp, v, 0.0));
        }
        let d = track.driven().expect("samples");
        assert!(
            last_pair > a * 1.05,
            "the jitter shows between samples: {last_pair}"
        );
        assert!(d.limits_kept, "{d:?}");
    }
}
