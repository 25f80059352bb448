//! From the velocity a robot wants to the command its base can follow.
//!
//! The [`crate::driver::Driver`] decides, each tick, a velocity in the map frame (towards its
//! key point, ORCA's, Morphin's arc, an escape). [`track`] turns it into a body-frame
//! [`Twist`] inside the base's dynamic window ([`Limits::reach`]): a unicycle turns towards
//! the wanted direction, as fast as it can while still able to stop turning on it
//! (`ω ≤ √(2 · max_yaw_accel · |α|)`), and drives at the wanted speed times `cos α` — it turns
//! on the spot when the direction is more than 90° off; it backs up instead, turning its back
//! towards the direction, when reversing is allowed (avoiding, yielding) and the direction is
//! behind it. A holonomic base drives the wanted velocity itself and turns towards it.

use map::Vector;
use map::motion::{Kinematics, Limits, Twist, wrap};

/// Below this speed a wanted velocity is "stand still".
const STILL: f64 = 1e-6;

/// The turn rate that brings heading error `alpha` to 0 as fast as the limits allow without
/// overshooting: no faster than it can stop turning in, nor than closes it in one tick.
fn turn_rate(alpha: f64, limits: &Limits, dt: f64) -> f64 {
    let a = alpha.abs();
    let w = limits
        .max_yaw_rate
        .min((2.0 * limits.max_yaw_accel * a).sqrt())
        .min(a / dt.max(1e-9));
    w.copysign(alpha)
}

/// The command for a base heading `heading` with body twist `current`, that wants map-frame
/// velocity `wanted`, `dt` seconds per tick; backing up is allowed when `reverse`. The result
/// is inside the dynamic window: `limits.reach(current, result, dt) == result`.
pub fn track(
    limits: &Limits,
    heading: f64,
    current: Twist,
    wanted: Vector,
    reverse: bool,
    dt: f64,
) -> Twist {
    let speed = wanted.length().min(limits.speed);
    let want = if speed < STILL {
        Twist::ZERO
    } else {
        let alpha = wrap(wanted.y.atan2(wanted.x) - heading);
        match limits.kinematics {
            Kinematics::Unicycle => {
                let cos = alpha.cos();
                if reverse && cos < 0.0 {
                    Twist {
                        forward: speed * cos,
                        left: 0.0,
                        angular: turn_rate(wrap(alpha - std::f64::consts::PI), limits, dt),
                    }
                } else {
                    Twist {
                        forward: speed * cos.max(0.0),
                        left: 0.0,
                        angular: turn_rate(alpha, limits, dt),
                    }
                }
            }
            Kinematics::Holonomic => {
                let mut t = Twist::from_world([wanted.x, wanted.y], heading, 0.0);
                t.angular = turn_rate(alpha, limits, dt);
                t
            }
        }
    };
    limits.reach(current, want, dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::{Pose, step};

    fn unicycle() -> Limits {
        Limits::typical(Kinematics::Unicycle, 2.0)
    }

    /// Drives towards `goal` with `limits` from rest at the origin heading along x; the pose
    /// after `ticks` ticks, checking every command is inside the window.
    fn drive(limits: &Limits, goal: Vector, ticks: usize) -> Pose {
        let (mut pose, mut twist) = (Pose::default(), Twist::ZERO);
        for _ in 0..ticks {
            let to = goal - Vector::new(pose.x, pose.y);
            let wanted = if to.length() > 0.05 {
                to / to.length() * limits.speed.min(to.length() / 0.1)
            } else {
                Vector::ZERO
            };
            let cmd = track(limits, pose.heading, twist, wanted, false, 0.1);
            assert!(limits.admits(twist, cmd, 0.1), "{cmd:?} from {twist:?}");
            (pose, twist) = step(pose, twist, Some(cmd), limits, 0.1);
        }
        pose
    }

    #[test]
    fn a_unicycle_turns_round_and_reaches_a_point_behind_it() {
        let p = drive(&unicycle(), Vector::new(-10.0, 3.0), 200);
        assert!((p.x + 10.0).abs() < 0.3 && (p.y - 3.0).abs() < 0.3, "{p:?}");
    }

    #[test]
    fn a_holonomic_base_goes_sideways_at_once() {
        let limits = Limits {
            kinematics: Kinematics::Holonomic,
            ..unicycle()
        };
        let cmd = track(&limits, 0.0, Twist::ZERO, Vector::new(0.0, 2.0), false, 0.1);
        assert!(cmd.left > 0.39 && cmd.forward.abs() < 1e-12, "{cmd:?}");
        let p = drive(&limits, Vector::new(0.0, 10.0), 100);
        assert!(p.x.abs() < 0.1 && (p.y - 10.0).abs() < 0.3, "{p:?}");
    }

    #[test]
    fn backing_up_when_allowed() {
        let cmd = track(
            &unicycle(),
            0.0,
            Twist::ZERO,
            Vector::new(-2.0, 0.0),
            true,
            0.1,
        );
        assert!(cmd.forward < 0.0 && cmd.angular.abs() < 1e-12, "{cmd:?}");
        let turn = track(
            &unicycle(),
            0.0,
            Twist::ZERO,
            Vector::new(-2.0, 0.0),
            false,
            0.1,
        );
        assert!(turn.forward == 0.0 && turn.angular.abs() > 0.0, "{turn:?}");
    }
}
