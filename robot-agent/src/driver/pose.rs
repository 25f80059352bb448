//! Where the robot is: odometry, the base's latency and motor lag, and the error of its pose.
//!
//! [`Driver::observe_pose_with`] takes a pose, a twist and the σ the odometry reports; when
//! the base's latency is known the driver decides from where the base will be when the
//! command acts ([`Driver::predict`]), replaying the commands still pending.

use map::motion::{self, Kinematics, Pose, Twist};
use map::to_vector;
use parry2d_f64::math::Vector;
use proto::msg::Odometry;

use super::Driver;

impl Driver {
    /// Takes the robot's odometry: where it is and how it moves. The distance driven grows by
    /// the way from the last pose.
    pub fn observe(&mut self, odometry: &Odometry) {
        self.observe_pose_with(
            odometry.stamp,
            odometry.pose(),
            odometry.twist(),
            odometry.pose_sigma,
        );
    }

    /// [`Driver::observe`] of a pose and twist at fleet time `stamp`; the σ of the pose is
    /// what the odometry reports.
    pub fn observe_pose_with(&mut self, stamp: f64, pose: Pose, twist: Twist, sigma: f64) {
        self.reported_sigma = if sigma.is_finite() {
            sigma.max(0.0)
        } else {
            0.0
        };
        if self.odometry_stamp.is_some() {
            self.driven += (pose.x - self.measured.0.x).hypot(pose.y - self.measured.0.y);
        }
        self.measured = (pose, twist);
        let (pose, twist) = self.predict(stamp, pose, twist);
        self.position = Vector::new(pose.x, pose.y);
        self.heading = pose.heading;
        self.twist = twist;
        self.velocity = to_vector(twist.world(pose.heading));
        self.odometry_stamp = Some(stamp);
    }

    /// [`Driver::observe_pose_with`], no σ reported.
    pub fn observe_pose(&mut self, stamp: f64, pose: Pose, twist: Twist) {
        self.observe_pose_with(stamp, pose, twist, 0.0);
    }

    /// Where its base will be, and how it will move, when the next command acts: `latency`
    /// seconds after `stamp`, the pose and twist measured at `stamp` driven on by the
    /// commands sent in those last `latency` seconds (which do not act yet), each reached
    /// within its limits and through the motors' first-order lag. Without latency, as
    /// measured.
    pub(super) fn predict(&mut self, stamp: f64, pose: Pose, twist: Twist) -> (Pose, Twist) {
        let latency = self.base.latency;
        while self
            .pending
            .front()
            .is_some_and(|&(t, _, _)| t < stamp - latency - 1e-9)
        {
            if let Some((_, cmd, _)) = self.pending.pop_front() {
                self.acting = cmd;
            }
        }
        if latency <= 0.0 {
            return (pose, twist);
        }
        let (mut pose, mut twist, mut left) = (pose, twist, latency);
        let mut setpoint = self.acting;
        for &(_, cmd, held) in &self.pending {
            let span = held.min(left);
            if span <= 1e-12 {
                break;
            }
            setpoint = self
                .limits
                .reach(self.ramp_from(setpoint, twist), cmd, span);
            twist = motion::lag(twist, setpoint, span, self.base.motor_lag);
            pose = motion::integrate(pose, twist, span);
            left -= span;
        }
        (pose, twist)
    }

    /// What a base's controller ramps a command from: with motors that lag, its setpoint
    /// (`setpoint`, the commands it was sent), which the motors follow late; else the twist
    /// it has (`twist`).
    pub(super) fn ramp_from(&self, setpoint: Twist, twist: Twist) -> Twist {
        if self.base.motor_lag > 0.0 {
            setpoint
        } else {
            twist
        }
    }

    /// What its margins grow by for the error of its pose: twice the σ its odometry reports
    /// or it is told (the larger), at most half the path's clearance (the other half is the
    /// promise, [`Driver::floor`]).
    pub(super) fn uncertainty(&self) -> f64 {
        let whole = self.promised.unwrap_or(self.keep);
        (2.0 * self.pose_sigma())
            .min(whole - self.promise())
            .max(0.0)
    }

    /// The σ of its position: reported by its odometry or told, the larger.
    pub fn pose_sigma(&self) -> f64 {
        self.base.pose_sigma.max(self.reported_sigma)
    }

    /// How far its base may stray from the velocity it wants, for ORCA: a unicycle cannot
    /// follow a sideways velocity at once (Alonso-Mora et al. 2010 add the tracking error to
    /// the radius); a tick's travel at top speed bounds it.
    pub(crate) fn tracking_error(&self, dt: f64) -> f64 {
        match self.limits.kinematics {
            Kinematics::Unicycle => self.limits.speed * dt,
            Kinematics::Holonomic => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;

    use crate::driver::clearance::REGULATED_MIN;
    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::movers::Around;

    #[test]
    fn a_robot_told_its_latency_decides_from_where_its_base_will_be() {
        let text = OPEN.replace("speed = 2.0\n", "speed = 2.0\nlatency = 0.2\n");
        let s = Scenario::from_toml(&text, "open.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        let ahead = Twist {
            forward: 1.0,
            left: 0.0,
            angular: 0.0,
        };
        let at = |x: f64| Pose {
            x,
            y: 50.0,
            heading: 0.0,
        };
        d.observe_pose(0.0, at(10.0), ahead);
        assert_eq!(
            d.position(),
            Vector::new(10.0, 50.0),
            "nothing sent: where it is"
        );
        // Sent at 0.1, 0.2 and 0.3: at 0.4 the first acts already, the other two do not.
        for t in [0.1, 0.2, 0.3] {
            d.pending.push_back((t, ahead, 0.1));
        }
        d.observe_pose(0.4, at(10.3), ahead);
        assert!((d.position().x - 10.5).abs() < 1e-9, "{:?}", d.position());
        assert_eq!(d.pending.len(), 2, "the one that acts is dropped");
        assert!((d.driven() - 0.3).abs() < 1e-9, "driven as measured");
        // A stop sent at 0.4 and 0.5: it brakes within its limits (8 units/s²), from 1 to
        // 0.2 over the first 0.1 s (0.02 on), to 0 over the next.
        for t in [0.4, 0.5] {
            d.pending.push_back((t, Twist::ZERO, 0.1));
        }
        d.observe_pose(0.6, at(10.6), ahead);
        assert!((d.position().x - 10.62).abs() < 1e-9, "{:?}", d.position());
        assert_eq!(d.twist(), Twist::ZERO, "it will be standing");
    }

    #[test]
    fn its_margins_grow_with_the_error_its_pose_reports() {
        let (_, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        let still = |d: &mut Driver, sigma: f64| {
            d.observe_pose_with(0.0, d.pose(), Twist::ZERO, sigma);
            (d.floor(), d.margins())
        };
        // Clearance 1 (the fleet's default), 10 from the bounds: the promise is a little
        // over half.
        assert_eq!(still(&mut d, 0.0), (0.55, [1.0, 0.55, 0.55]));
        // σ 0.1: twice it on top of the promise.
        let (floor, margins) = still(&mut d, 0.1);
        assert!((floor - 0.75).abs() < 1e-12 && (margins[1] - 0.75).abs() < 1e-12);
        // However wrong the pose, no more than the whole clearance; NaN counts as no σ.
        assert!((still(&mut d, 3.0).0 - 1.0).abs() < 1e-12);
        assert_eq!(still(&mut d, f64::NAN).0, 0.55);
        // Told a σ: the larger of the two.
        let text = OPEN.replace("speed = 2.0\n", "speed = 2.0\npose_sigma = 0.2\n");
        let s = Scenario::from_toml(&text, "open.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        assert!((still(&mut d, 0.1).0 - 0.95).abs() < 1e-12);
    }

    #[test]
    fn an_uncertain_robot_slows_where_its_margin_is_tight() {
        let text = OPEN.replace("speed = 2.0\n", "speed = 2.0\npose_sigma = 0.1\n");
        let s = Scenario::from_toml(&text, "open.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        let along = Vector::new(1.0, 0.0);
        assert_eq!(d.regulated(along), 1.0, "in the open, full speed");
        let by_the_bounds = |d: &mut Driver, gap: f64, dir: Vector| {
            let y = d.radius + gap;
            let heading = dir.y.atan2(dir.x);
            d.observe_pose(
                0.0,
                Pose {
                    x: 50.0,
                    y,
                    heading,
                },
                Twist::ZERO,
            );
            d.regulated(dir)
        };
        // Along the bounds 0.7 beyond its radius: 0.15 over its promise of 0.55, for 3σ of
        // 0.3: half its speed.
        assert!((by_the_bounds(&mut d, 0.7, along) - 0.5).abs() < 1e-4);
        // On its way to them from 1.5 away at 2 units/s: slowest before it gets there.
        let towards = Vector::new(0.0, -1.0);
        assert_eq!(by_the_bounds(&mut d, 1.5, towards), REGULATED_MIN);
        // It cruises that slowly along them.
        d.set_path(&[[50.0, d.radius + 0.7], [90.0, d.radius + 0.7]], None);
        by_the_bounds(&mut d, 0.7, along);
        let mut fastest: f64 = 0.0;
        for k in 0..40 {
            let state = simulate_tick(&mut d, k as f64 * 0.1, 0.1, &Around::default(), true);
            fastest = fastest.max(state.velocity[0].hypot(state.velocity[1]));
        }
        assert!(fastest > 0.5 && fastest <= 1.0 + 1e-6, "{fastest}");
        // Told of no error, nothing is slowed.
        let (_, mut exact) = open();
        exact.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        assert_eq!(by_the_bounds(&mut exact, 1.5, towards), 1.0);
    }
}
