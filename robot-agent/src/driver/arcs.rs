//! Avoiding movers: Morphin's arcs (section III.B steps 4–6, eq. 8).
//!
//! When a tracked mover is predicted to come within d_c, [`Driver::avoid`] builds the fan of
//! arcs round the robot's heading ([`Driver::fan`]; a differential-drive base gets its (v, ω)
//! inside the dynamic window), keeps those whose velocity the robots' ORCA half-planes admit
//! and that keep the static promise, and drives the best by eq. (8) for one tick
//! ([`Driver::drive_arc`]). When every arc collides at cruise speed the fan is tried at half
//! speed, then the robot brakes ([`Driver::braking_fan`]) or escapes ([`super::escape`]).

use map::motion::{Kinematics, Twist};
use parry2d_f64::math::Vector;
use proto::msg::RobotMode;

use super::{Driver, wrap};
use crate::morphin::{Arc, Motion, Mover, Steer};
use crate::orca::HalfPlane;

impl Driver {
    /// The tracks with their radii grown by this robot's radius and the margin.
    pub(super) fn inflate(&self, tracks: &[Mover]) -> Vec<Mover> {
        tracks
            .iter()
            .map(|m| Mover {
                radius: m.radius + self.radius + self.settings.margin,
                ..*m
            })
            .collect()
    }

    /// Steps 5–6: the best arc of the fan (at cruise speed, else at half speed) among those
    /// the robots' half-planes admit, or the ORCA velocity itself; first keeping the
    /// clearance, then the radius only. Failing that an escape all round; else stop.
    pub(super) fn avoid(
        &mut self,
        t: f64,
        dt: f64,
        target: Vector,
        tracks: &[Mover],
        planes: &[HalfPlane],
        orca_velocity: Vector,
    ) {
        // When the half-planes leave nothing, ORCA's velocity is the least violation: an arc
        // may violate them no more than it does.
        let worst = |v: Vector| planes.iter().map(|p| p.violation(v)).fold(0.0f64, f64::max);
        let allowed = worst(orca_velocity) + 1e-6;
        let admit = |v: Vector| worst(v) <= allowed;
        // An arc is judged by its velocity over the coming tick.
        let admit_arc = |s: &Steer| admit(s.velocity_at(0.5 * dt));
        let fans = [
            self.fan(self.speed, dt),
            self.fan(self.speed * 0.5, dt),
            self.braking_fan(dt),
        ];
        let orca_speed = orca_velocity.length();
        let orca_steering = wrap(orca_velocity.y.atan2(orca_velocity.x) - self.heading);
        let motion = self.motion(self.speed);
        let level = self.level();
        let mut chosen = None;
        for margin in self.margins() {
            let d_c = self.morphin.settings().collision_distance;
            // A differential-drive base does not curve closer to a wall than it is: the
            // escape backs it out instead.
            let fans = if margin < level && self.limits.kinematics == Kinematics::Unicycle {
                &fans[..0]
            } else {
                &fans[..]
            };
            let mut best = fans.iter().enumerate().find_map(|(i, fan)| {
                self.morphin
                    .decide_among(
                        &motion,
                        fan.iter().copied(),
                        target,
                        tracks,
                        &self.map,
                        margin,
                        admit_arc,
                    )
                    // Stopping is for the escape to judge when a mover is within d_c.
                    .filter(|a| i < 2 || a.clearance >= d_c)
            });
            if best.is_none() && orca_speed > 1e-3 {
                let arc = self.morphin.evaluate(
                    &self.motion(orca_speed),
                    orca_steering,
                    target,
                    tracks,
                    &self.map,
                    margin,
                );
                best = arc.score.is_finite().then_some(arc);
            }
            if best.is_some() {
                chosen = best;
                break;
            }
        }
        match chosen {
            Some(arc) => {
                self.drive_arc(&arc, dt);
                self.mode = RobotMode::Avoiding;
                self.note_progress(t);
            }
            None => self.escape(t, dt, target, tracks, &worst, allowed),
        }
    }

    /// The fan Morphin scores at `speed`: for a differential-drive base its arcs as (v, ω)
    /// inside the dynamic window (turn rates it reaches within `dt`, the speed ramping from
    /// the current one at its limits); for a holonomic base the paper's straight segments
    /// (it follows any direction; [`crate::control::track`] keeps the command in the window).
    pub(super) fn fan(&self, speed: f64, dt: f64) -> Vec<Steer> {
        let motion = self.motion(speed);
        match self.limits.kinematics {
            Kinematics::Holonomic => self
                .morphin
                .steering_angles()
                .map(|b| Steer::straight(self.heading + b, speed))
                .collect(),
            Kinematics::Unicycle => {
                let l = &self.limits;
                let w0 = self.twist.angular;
                let turn = l.max_yaw_accel * dt;
                let lo = (w0 - turn).max(-l.max_yaw_rate);
                let hi = (w0 + turn).min(l.max_yaw_rate);
                let (first, accel) = self.ramp(speed, dt);
                self.morphin
                    .turning_fan(&motion, (lo.min(hi), hi.max(lo)), first, speed, accel)
            }
        }
    }

    /// A differential-drive base's last resort before an escape while it is under way:
    /// braking to a stop while turning, its arcs at speed 0 (it stops where it is, turned).
    /// Nothing for a holonomic base, whose escape reverses at once.
    pub(super) fn braking_fan(&self, dt: f64) -> Vec<Steer> {
        // Once it can stop within a tick, turning on the spot is no avoidance: the escape
        // (which may back up) decides.
        let moving = self.twist.forward.abs() > self.limits.max_decel * dt;
        match self.limits.kinematics {
            Kinematics::Unicycle if moving => self.fan(0.0, dt),
            _ => Vec::new(),
        }
    }

    /// Towards `speed`: the forward speed a differential-drive base commands this tick (a
    /// command holds for the whole tick) and the rate its speed changes at after it.
    pub(super) fn ramp(&self, speed: f64, dt: f64) -> (f64, f64) {
        let v0 = self.twist.forward;
        let l = &self.limits;
        let accel = if speed >= v0 && v0 >= 0.0 {
            l.max_accel
        } else {
            l.max_decel
        };
        (v0 + (speed - v0).clamp(-accel * dt, accel * dt), accel)
    }

    /// Drives `arc` this tick: a turning arc is its own command (its turn rate, its speed a
    /// tick along its ramp); a straight one is the velocity wanted.
    pub(super) fn drive_arc(&mut self, arc: &Arc, dt: f64) {
        // The turning fan's arcs leave at the robot's heading; the others are velocities.
        if self.limits.kinematics == Kinematics::Unicycle && arc.heading == self.heading {
            let (forward, _) = self.ramp(arc.speed, dt);
            self.command = Some(Twist {
                forward,
                left: 0.0,
                angular: arc.angular,
            });
            let h = self.heading + arc.angular * dt * 0.5;
            self.wanted = Vector::new(h.cos(), h.sin()) * forward;
        } else {
            self.advance(arc.heading, arc.speed * dt, dt);
        }
        self.arc = Some(arc.end);
    }

    pub(super) fn motion(&self, speed: f64) -> Motion {
        Motion {
            position: self.position,
            heading: self.heading,
            speed,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::driver::simulate_tick;
    use crate::driver::testing::*;

    #[test]
    fn a_differential_drive_base_is_commanded_the_arc_morphin_chose() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        let dt = s.clock.step;
        // Under way at 1 unit/s when a mover comes at it.
        let twist = Twist {
            forward: 1.0,
            left: 0.0,
            angular: 0.0,
        };
        d.observe_pose(0.0, d.pose(), twist);
        let oncoming = Mover {
            position: Vector::new(22.0, 50.0),
            velocity: Vector::new(-1.0, 0.0),
            radius: 2.0,
        };
        let (cmd, st) = d.step(0.0, dt, &tracks(&[oncoming]), true);
        assert_eq!(st.mode, RobotMode::Avoiding);
        // The arc's own (v, ω): inside the window, so the base follows it as it is.
        let l = *d.limits();
        assert_eq!(l.reach(twist, cmd, dt), cmd);
        assert!(
            cmd.angular < 0.0,
            "turns right, to pass on the right: {cmd:?}"
        );
        assert!(cmd.angular.abs() <= l.max_yaw_accel * dt + 1e-9);
        assert!((cmd.forward - 1.0).abs() <= l.max_accel.max(l.max_decel) * dt + 1e-9);
        // The arc's end is where that motion leads over the horizon: right of the way.
        assert!(st.arc.expect("an arc")[1] < 50.0);
    }

    #[test]
    fn avoids_an_oncoming_obstacle_and_stops_when_boxed_in() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        let oncoming = Mover {
            position: Vector::new(22.0, 50.0),
            velocity: Vector::new(-1.0, 0.0),
            radius: 2.0,
        };
        let st = simulate_tick(&mut d, 0.0, s.clock.step, &tracks(&[oncoming]), true);
        assert_eq!(st.mode, RobotMode::Avoiding);
        assert!(st.position[1] < 50.0, "passes on the right: {st:?}");
        // Walls of movers all round: no arc, the robot stops and, blocked, wants a new path.
        let ring: Vec<Mover> = (0..16)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / 16.0;
                Mover {
                    position: d.position() + Vector::new(a.cos(), a.sin()) * 4.0,
                    velocity: Vector::ZERO,
                    radius: 1.0,
                }
            })
            .collect();
        let mut t = 0.1;
        let st = simulate_tick(&mut d, t, s.clock.step, &tracks(&ring), true);
        assert_eq!(st.mode, RobotMode::Stopped);
        assert!(!d.wants_replan(t));
        while t < 3.2 {
            t += s.clock.step;
            simulate_tick(&mut d, t, s.clock.step, &tracks(&ring), true);
        }
        assert!(d.wants_replan(t));
    }
}
