//! What the robots' bases really did, from their odometry: top speed, acceleration, braking
//! and turn rate, against each robot's limits (`report.json`'s `driven` per robot).

use map::motion::Limits;
use proto::msg::Odometry;
use serde::Serialize;

/// How far past a limit, relatively, a figure may be and still count as kept: rounding, and
/// stamps of UNIX seconds (about 0.2 µs apart at their magnitude) over steps of milliseconds.
const TOLERANCE: f64 = 1e-3;

/// What one robot's base did over a run.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Driven {
    /// Odometry samples taken.
    pub samples: u64,
    /// Its largest linear speed (units/s).
    pub top_speed: f64,
    /// Its largest rise of speed per second between two samples (units/s²).
    pub max_accel: f64,
    /// Its largest fall of speed per second between two samples (units/s²).
    pub max_decel: f64,
    /// Its largest turn rate (rad/s).
    pub max_yaw_rate: f64,
    /// Whether every figure stayed within the robot's limits.
    pub limits_kept: bool,
}

/// Follows one robot's odometry.
#[derive(Clone, Debug)]
pub struct DrivenTrack {
    limits: Limits,
    last: Option<(f64, f64)>,
    driven: Driven,
}

impl DrivenTrack {
    /// A robot with these limits, before its first odometry.
    pub fn new(limits: Limits) -> DrivenTrack {
        DrivenTrack {
            limits,
            last: None,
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

    /// Takes one odometry sample; one not newer than the last is ignored.
    pub fn take(&mut self, odom: &Odometry) {
        let speed = odom.linear[0].hypot(odom.linear[1]);
        let d = &mut self.driven;
        if let Some((stamp, last_speed)) = self.last {
            let dt = odom.stamp - stamp;
            if dt <= 1e-9 {
                return;
            }
            let rate = (speed - last_speed) / dt;
            d.max_accel = d.max_accel.max(rate);
            d.max_decel = d.max_decel.max(-rate);
        }
        self.last = Some((odom.stamp, speed));
        d.samples += 1;
        d.top_speed = d.top_speed.max(speed);
        d.max_yaw_rate = d.max_yaw_rate.max(odom.angular.abs());
        let l = &self.limits;
        let within = |v: f64, limit: f64| v <= limit * (1.0 + TOLERANCE) + 1e-9;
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

    #[test]
    fn figures_come_from_consecutive_samples_and_are_held_to_the_limits() {
        let limits = Limits::typical(Kinematics::Unicycle, 2.0);
        let mut track = DrivenTrack::new(limits);
        assert!(track.driven().is_none());
        let odom = |stamp: f64, forward: f64, angular: f64| {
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
        };
        track.take(&odom(0.0, 0.0, 0.0));
        track.take(&odom(0.1, 0.4, 1.0));
        track.take(&odom(0.2, 0.0, -2.0));
        let d = track.driven().expect("samples");
        assert_eq!(d.samples, 3);
        assert!((d.max_accel - 4.0).abs() < 1e-9 && (d.max_decel - 4.0).abs() < 1e-9);
        assert!((d.max_yaw_rate - 2.0).abs() < 1e-12 && d.limits_kept);
        // From 0.4 to 2.0 in a tenth of a second: 16 units/s², past the limit.
        track.take(&odom(0.3, 2.0, 0.0));
        assert!(!track.driven().expect("samples").limits_kept);
    }
}
