//! The robots' motion model: a differential-drive (unicycle) or holonomic base, its limits,
//! the velocity it reaches in one step from the one it has (the dynamic window), and one step
//! of motion.
//!
//! The simulator moves every robot with [`step`], an example base does the same in its own
//! process, and an agent asks only for what [`Limits::reach`] says the base can do in one
//! tick: the three share this one model. Velocities are a [`Twist`] in the body frame, as a
//! ROS `geometry_msgs/Twist`: `forward` along the heading, `left` to its left (0 for a
//! unicycle), `angular` counter-clockwise, in units per second and radians per second.

use serde::{Deserialize, Serialize};

/// Stamps and velocities this close count as equal.
const EPS: f64 = 1e-9;

/// How a base moves.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema,
)]
#[serde(rename_all = "lowercase")]
pub enum Kinematics {
    /// A differential-drive base: it drives along its heading (forwards or backwards) and
    /// turns; it cannot move sideways.
    #[default]
    Unicycle,
    /// A base that moves in any direction whatever its heading (omni wheels, mecanum).
    Holonomic,
}

/// What a base can do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// How it moves.
    pub kinematics: Kinematics,
    /// Top speed (units/s), forwards, backwards or (holonomic) in any direction.
    pub speed: f64,
    /// Largest rise of its speed per second (units/s²).
    pub max_accel: f64,
    /// Largest fall of its speed per second (units/s²): braking.
    pub max_decel: f64,
    /// Largest turn rate (rad/s).
    pub max_yaw_rate: f64,
    /// Largest change of the turn rate per second (rad/s²).
    pub max_yaw_accel: f64,
}

/// A velocity in the body frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Twist {
    /// Along the heading, units/s.
    pub forward: f64,
    /// To the left of the heading, units/s (0 for a unicycle).
    pub left: f64,
    /// Counter-clockwise turn rate, rad/s.
    pub angular: f64,
}

impl Twist {
    /// Standing still.
    pub const ZERO: Twist = Twist {
        forward: 0.0,
        left: 0.0,
        angular: 0.0,
    };

    /// Its linear speed.
    pub fn speed(&self) -> f64 {
        self.forward.hypot(self.left)
    }

    /// Its linear part in the map frame, for a base heading `heading`.
    pub fn world(&self, heading: f64) -> [f64; 2] {
        let (s, c) = heading.sin_cos();
        [
            self.forward * c - self.left * s,
            self.forward * s + self.left * c,
        ]
    }

    /// The body-frame twist of map-frame velocity `v` for a base heading `heading`, turning
    /// at `angular`.
    pub fn from_world(v: [f64; 2], heading: f64, angular: f64) -> Twist {
        let (s, c) = heading.sin_cos();
        Twist {
            forward: v[0] * c + v[1] * s,
            left: -v[0] * s + v[1] * c,
            angular,
        }
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.forward.is_finite() && self.left.is_finite() && self.angular.is_finite()
    }
}

/// Where a base is: `x`, `y` and its heading (radians from the x axis) in the map frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pose {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// Heading, radians from the x axis.
    pub heading: f64,
}

/// The turn rate of a base not told otherwise, rad/s.
pub const DEFAULT_YAW_RATE: f64 = 2.5;
/// The turn acceleration of a base not told otherwise, rad/s².
pub const DEFAULT_YAW_ACCEL: f64 = 10.0;

impl Limits {
    /// The limits of a base of top speed `speed` not told otherwise: full speed in 0.5 s,
    /// a stop in 0.25 s, [`DEFAULT_YAW_RATE`], [`DEFAULT_YAW_ACCEL`].
    pub fn typical(kinematics: Kinematics, speed: f64) -> Limits {
        Limits {
            kinematics,
            speed,
            max_accel: speed / 0.5,
            max_decel: speed / 0.25,
            max_yaw_rate: DEFAULT_YAW_RATE,
            max_yaw_accel: DEFAULT_YAW_ACCEL,
        }
    }

    /// `cmd` within the base's top limits: no sideways motion for a unicycle, the top speed,
    /// the top turn rate. A non-finite value becomes 0.
    pub fn bound(&self, cmd: Twist) -> Twist {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (mut forward, mut left) = (finite(cmd.forward), finite(cmd.left));
        if self.kinematics == Kinematics::Unicycle {
            left = 0.0;
        }
        let speed = forward.hypot(left);
        if speed > self.speed {
            let k = self.speed / speed;
            forward *= k;
            left *= k;
        }
        Twist {
            forward,
            left,
            angular: finite(cmd.angular).clamp(-self.max_yaw_rate, self.max_yaw_rate),
        }
    }

    /// The twist the base has `dt` seconds after it had `current` and was asked for `wanted`
    /// (within [`Limits::bound`] first): the speed rises by at most `max_accel · dt` and falls
    /// by at most `max_decel · dt`, the turn rate changes by at most `max_yaw_accel · dt`.
    /// Asking for a twist this returns unchanged is asking for one inside the dynamic window.
    pub fn reach(&self, current: Twist, wanted: Twist, dt: f64) -> Twist {
        let wanted = self.bound(wanted);
        let dt = dt.max(0.0);
        let angular = approach_symmetric(current.angular, wanted.angular, self.max_yaw_accel * dt);
        match self.kinematics {
            Kinematics::Unicycle => Twist {
                forward: self.approach(current.forward, wanted.forward, dt),
                left: 0.0,
                angular,
            },
            Kinematics::Holonomic => {
                let (forward, left) = self.approach_plane(
                    (current.forward, current.left),
                    (wanted.forward, wanted.left),
                    dt,
                );
                Twist {
                    forward,
                    left,
                    angular,
                }
            }
        }
    }

    /// Whether `cmd` is one the base can follow in one step from `current`: within its top
    /// limits and its dynamic window.
    pub fn admits(&self, current: Twist, cmd: Twist, dt: f64) -> bool {
        let reached = self.reach(current, cmd, dt);
        let tol = 1e-6 * (1.0 + self.speed);
        (reached.forward - cmd.forward).abs() <= tol
            && (reached.left - cmd.left).abs() <= tol
            && (reached.angular - cmd.angular).abs() <= 1e-6 * (1.0 + self.max_yaw_rate)
    }

    /// A signed speed from `from` towards `to` in `dt`: faster by at most `max_accel · dt`,
    /// slower by at most `max_decel · dt`; through 0 it brakes to a stop first.
    fn approach(&self, from: f64, to: f64, dt: f64) -> f64 {
        if from * to >= 0.0 && to.abs() >= from.abs() {
            // Speeding up (or from a stop).
            return from + (to - from).clamp(-self.max_accel * dt, self.max_accel * dt);
        }
        if from * to >= 0.0 {
            // Slowing down, same direction.
            return from + (to - from).clamp(-self.max_decel * dt, self.max_decel * dt);
        }
        // Reversing: brake to 0, then speed up the other way with the time left.
        let stop = from.abs() / self.max_decel.max(EPS);
        if stop >= dt {
            return from - from.signum() * self.max_decel * dt;
        }
        to.signum() * to.abs().min(self.max_accel * (dt - stop))
    }

    /// A planar velocity from `from` towards `to` in `dt`: the change is at most
    /// `max_accel · dt` when speeding up and `max_decel · dt` when slowing down, and the speed
    /// itself rises and falls no faster than those.
    fn approach_plane(&self, from: (f64, f64), to: (f64, f64), dt: f64) -> (f64, f64) {
        let (s0, s1) = (from.0.hypot(from.1), to.0.hypot(to.1));
        let limit = if s1 >= s0 {
            self.max_accel
        } else {
            self.max_decel
        } * dt;
        let d = (to.0 - from.0, to.1 - from.1);
        let n = d.0.hypot(d.1);
        let k = if n > limit { limit / n } else { 1.0 };
        let mut v = (from.0 + d.0 * k, from.1 + d.1 * k);
        let s = v.0.hypot(v.1);
        let (hi, lo) = (
            s0 + self.max_accel * dt,
            (s0 - self.max_decel * dt).max(0.0),
        );
        let target = s.clamp(lo, hi);
        if s > EPS && (target - s).abs() > EPS {
            v = (v.0 * target / s, v.1 * target / s);
        }
        v
    }
}

/// `from` towards `to`, changed by at most `limit`.
fn approach_symmetric(from: f64, to: f64, limit: f64) -> f64 {
    from + (to - from).clamp(-limit, limit)
}

/// Where a base at `pose` is after driving `twist` (body frame, constant) for `dt` seconds:
/// exact, along the arc the twist makes.
pub fn integrate(pose: Pose, twist: Twist, dt: f64) -> Pose {
    let (f, l, w) = (twist.forward, twist.left, twist.angular);
    let h0 = pose.heading;
    let h1 = h0 + w * dt;
    let (dx, dy) = if (w * dt).abs() < 1e-9 {
        let v = twist.world(h0);
        (v[0] * dt, v[1] * dt)
    } else {
        let (s0, c0) = h0.sin_cos();
        let (s1, c1) = h1.sin_cos();
        (
            (f * (s1 - s0) - l * (c0 - c1)) / w,
            (f * (c0 - c1) + l * (s1 - s0)) / w,
        )
    };
    Pose {
        x: pose.x + dx,
        y: pose.y + dy,
        heading: wrap(h1),
    }
}

/// One step of a base: from `pose` with `current`, asked for `cmd` (`None`: no valid command,
/// the watchdog brakes it to a stop), `dt` seconds on. Returns the new pose and twist; the
/// base drives the twist it reached over the whole step.
pub fn step(
    pose: Pose,
    current: Twist,
    cmd: Option<Twist>,
    limits: &Limits,
    dt: f64,
) -> (Pose, Twist) {
    let twist = limits.reach(current, cmd.unwrap_or(Twist::ZERO), dt);
    (integrate(pose, twist, dt), twist)
}

/// Motors that lag: the twist after `dt` of a first-order lag of time constant `tau` from
/// `current` towards `target` (each component closes `1 − e^(−dt/τ)` of its gap); `target`
/// itself when `tau` is 0.
pub fn lag(current: Twist, target: Twist, dt: f64, tau: f64) -> Twist {
    if tau <= 0.0 {
        return target;
    }
    let k = 1.0 - (-dt / tau).exp();
    Twist {
        forward: current.forward + k * (target.forward - current.forward),
        left: current.left + k * (target.left - current.left),
        angular: current.angular + k * (target.angular - current.angular),
    }
}

/// `a` in (-π, π].
pub fn wrap(a: f64) -> f64 {
    let r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r - std::f64::consts::TAU
    } else {
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unicycle() -> Limits {
        Limits::typical(Kinematics::Unicycle, 2.0)
    }

    #[test]
    fn a_unicycle_speeds_up_brakes_and_reverses_within_its_limits() {
        let l = unicycle();
        let full = Twist {
            forward: 5.0,
            left: 1.0,
            angular: 9.0,
        };
        let t = l.reach(Twist::ZERO, full, 0.1);
        assert!((t.forward - 0.4).abs() < 1e-12 && t.left == 0.0);
        assert!((t.angular - 1.0).abs() < 1e-12);
        assert!(!l.admits(Twist::ZERO, full, 0.1));
        assert!(l.admits(Twist::ZERO, t, 0.1));
        // Braking from 2: 0.8 a tick.
        let b = l.reach(
            Twist {
                forward: 2.0,
                ..Twist::ZERO
            },
            Twist::ZERO,
            0.1,
        );
        assert!((b.forward - 1.2).abs() < 1e-12);
        // Reversing from 0.4: 0.05 s to stop, 0.05 s at 4 units/s² backwards.
        let r = l.reach(
            Twist {
                forward: 0.4,
                ..Twist::ZERO
            },
            Twist {
                forward: -2.0,
                ..Twist::ZERO
            },
            0.1,
        );
        assert!((r.forward + 0.2).abs() < 1e-12, "{r:?}");
    }

    #[test]
    fn a_holonomic_base_keeps_its_speed_changes_within_the_limits() {
        let l = Limits {
            kinematics: Kinematics::Holonomic,
            ..unicycle()
        };
        let mut v = Twist::ZERO;
        for i in 0..200 {
            let a = i as f64 * 0.7;
            let want = Twist {
                forward: 3.0 * a.cos(),
                left: 3.0 * a.sin(),
                angular: 0.0,
            };
            let next = l.reach(v, want, 0.1);
            let (s0, s1) = (v.speed(), next.speed());
            assert!(s1 <= 2.0 + 1e-9);
            assert!(
                s1 - s0 <= 0.4 + 1e-9 && s0 - s1 <= 0.8 + 1e-9,
                "{s0} -> {s1}"
            );
            v = next;
        }
    }

    #[test]
    fn integration_follows_the_arc() {
        // A quarter circle of radius 1: speed 1, turn rate 1, π/2 seconds.
        let p = integrate(
            Pose::default(),
            Twist {
                forward: 1.0,
                left: 0.0,
                angular: 1.0,
            },
            std::f64::consts::FRAC_PI_2,
        );
        assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 1.0).abs() < 1e-12);
        assert!((p.heading - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // Straight and sideways.
        let q = integrate(
            Pose {
                heading: std::f64::consts::FRAC_PI_2,
                ..Pose::default()
            },
            Twist {
                forward: 0.0,
                left: 1.0,
                angular: 0.0,
            },
            2.0,
        );
        assert!((q.x + 2.0).abs() < 1e-12 && q.y.abs() < 1e-12);
    }

    #[test]
    fn without_a_command_the_watchdog_brakes_to_a_stop() {
        let l = unicycle();
        let mut pose = Pose::default();
        let mut v = Twist {
            forward: 2.0,
            left: 0.0,
            angular: 1.0,
        };
        for _ in 0..5 {
            (pose, v) = step(pose, v, None, &l, 0.1);
        }
        assert_eq!(v, Twist::ZERO);
        assert!(pose.x > 0.0 && pose.x < 0.5);
    }
}
