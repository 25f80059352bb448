//! Local avoidance of moving obstacles: the rolling window and the Morphin arc fan of the
//! paper's sections II.C and III.B.
//!
//! - Step 3, early warning: a moving obstacle (a track, or another robot) is inside the
//!   rolling window when its centre-to-boundary distance from the robot is at most
//!   `window_radius`.
//! - Step 4, obstacle avoidance: robot and obstacle are extrapolated at constant velocity over
//!   the horizon; a collision is predicted when their distance would fall below d_c.
//! - Step 5, Morphin: a fan of predicted arc paths over steering angles β, linearised as in
//!   Fig. 2(b) (straight segments at heading + β, travelled at the robot's speed for the
//!   horizon). Each is scored by eq. (8):
//!   `f'(arc) = ∞` on collision, else `γ1 · (1/G) + γ2 · Δd + γ3 · |β|`, with G the smallest
//!   distance from the arc to the moving obstacles (centre to boundary, as in Table 5) and Δd
//!   the distance from its end to the goal point. The robot drives the arc of least score.
//!   Static obstacles are hard constraints only: the global path already keeps away from them.
//!
//! Collision checks of an arc include the static map (the segment against the obstacles
//! inflated by the robot radius) and the predicted position of every moving obstacle over the
//! whole arc, not only where it is now: both move in straight lines, so the closest approach
//! has a closed form. An arc "collides" with a moving
//! obstacle when it brings the robot below d_c of it *and* closer than it is now, so that a
//! robot already inside d_c (an obstacle came from behind) may still move away.
//!
//! A differential-drive base cannot jump onto a straight segment at heading + β: for it the
//! fan is the paper's arcs themselves, Fig. 2(a), as (v, ω) pairs inside its dynamic window
//! ([`Steer`]): the arc of steering β turns at ω = 2β / H (its chord leaves at β, H the
//! horizon), clamped to the turn rates it can reach within a tick, while its speed ramps
//! from the current one to the arc's at the base's acceleration. Such an arc is checked in
//! [`ARC_PIECES`] chords, each against the movers in closed form, the chords' sagitta added
//! to the static margin; the straight segments of Fig. 2(b) stay exact in one piece.
//!
//! Two robots that meet head-on see mirrored situations and would pick mirrored arcs, and
//! could mirror each other for ever. A small bias (`right_bias`, added to the score of arcs
//! that steer left) makes both pass on the right, like ships and cars.

use map::CollisionWorld;
use map::motion::{Pose, Twist, integrate, wrap};
use parry2d_f64::math::Vector;
use proto::settings::MorphinSettings;

/// The chords a turning or accelerating arc is checked in.
pub const ARC_PIECES: usize = 6;

/// Closest approach of two points moving apart by `d0 + w·t` over `[0, until]`: the time
/// t* = clamp(-d0·w / |w|², 0, until) and the squared distance then. Exact, no sampling.
fn approach(d0: Vector, w: Vector, until: f64) -> (f64, f64) {
    let ww = w.length_squared();
    let t = if ww > 0.0 {
        (-d0.dot(w) / ww).clamp(0.0, until)
    } else {
        0.0
    };
    (t, (d0 + w * t).length_squared())
}

/// A moving obstacle as the robot knows it: a track, or another robot's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mover {
    /// Centre.
    pub position: Vector,
    /// Velocity.
    pub velocity: Vector,
    /// Radius.
    pub radius: f64,
}

impl Mover {
    /// Centre-to-boundary distance from `p` when the mover is at its position after `t` s.
    fn clearance_at(&self, p: Vector, t: f64) -> f64 {
        (p - (self.position + self.velocity * t)).length() - self.radius
    }
}

/// Where the robot is, where it points and how fast it goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Motion {
    /// Centre.
    pub position: Vector,
    /// Heading, radians from the x axis.
    pub heading: f64,
    /// Cruise speed, units per second.
    pub speed: f64,
}

/// One candidate motion over the horizon: the robot leaves at `heading` turning at
/// `angular` rad/s, its speed going from `start_speed` to `speed` at `accel` units/s² and
/// then staying there. A straight segment of the paper's linearised fan has `angular` 0 and
/// `start_speed == speed`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Steer {
    /// Heading it leaves at, radians.
    pub heading: f64,
    /// Turn rate, rad/s (counter-clockwise).
    pub angular: f64,
    /// Speed it has now.
    pub start_speed: f64,
    /// Speed it drives the arc at.
    pub speed: f64,
    /// How fast the speed changes from `start_speed` to `speed`, units/s² (> 0).
    pub accel: f64,
}

impl Steer {
    /// The straight segment at `heading`, driven at `speed` from the start.
    pub fn straight(heading: f64, speed: f64) -> Steer {
        Steer {
            heading,
            angular: 0.0,
            start_speed: speed,
            speed,
            accel: f64::INFINITY,
        }
    }

    /// Its speed `t` s from now.
    pub fn speed_at(&self, t: f64) -> f64 {
        let change = self.speed - self.start_speed;
        if self.accel.is_infinite() || change.abs() <= self.accel * t {
            self.speed
        } else {
            self.start_speed + change.signum() * self.accel * t
        }
    }

    /// How far it has gone `t` s from now.
    fn travelled(&self, t: f64) -> f64 {
        let change = self.speed - self.start_speed;
        if self.accel.is_infinite() || change == 0.0 {
            return self.speed * t;
        }
        let ramp = change.abs() / self.accel;
        let a = change.signum() * self.accel;
        let r = t.min(ramp);
        self.start_speed * r + 0.5 * a * r * r + self.speed * (t - r).max(0.0)
    }

    /// Its velocity `t` s from now.
    pub fn velocity_at(&self, t: f64) -> Vector {
        let h = self.heading + self.angular * t;
        Vector::new(h.cos(), h.sin()) * self.speed_at(t)
    }

    /// Whether one chord covers it exactly.
    fn is_straight(&self) -> bool {
        self.angular == 0.0 && self.start_speed == self.speed
    }

    /// Where it is at the ends of its `pieces` chords over `horizon` (the first is `from`).
    fn points(&self, from: Vector, horizon: f64, pieces: usize) -> Vec<Vector> {
        let dt = horizon / pieces as f64;
        let mut pose = Pose {
            x: from.x,
            y: from.y,
            heading: self.heading,
        };
        let mut points = Vec::with_capacity(pieces + 1);
        points.push(from);
        for i in 0..pieces {
            // The mean speed over the piece, exact along the ramp.
            let v = (self.travelled((i + 1) as f64 * dt) - self.travelled(i as f64 * dt)) / dt;
            let twist = Twist {
                forward: v,
                left: 0.0,
                angular: self.angular,
            };
            pose = integrate(pose, twist, dt);
            points.push(Vector::new(pose.x, pose.y));
        }
        points
    }
}

/// The situation of step 3–4.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Threat {
    /// No moving obstacle in the rolling window.
    Clear,
    /// Some are in the window, none is predicted to come within d_c.
    EarlyWarning,
    /// Mover `index` is predicted to come within d_c, `time` seconds from now.
    Collision {
        /// Index into the movers.
        index: usize,
        /// When.
        time: f64,
    },
}

/// Steps 3 and 4: whether a robot at `position` moving at `velocity` has movers in its window
/// and whether it would come within d_c of one of them within the horizon.
pub fn assess(
    position: Vector,
    velocity: Vector,
    movers: &[Mover],
    settings: &MorphinSettings,
) -> Threat {
    let mut threat = Threat::Clear;
    for (i, m) in movers.iter().enumerate() {
        if m.clearance_at(position, 0.0) > settings.window_radius {
            continue;
        }
        // Closest approach at constant velocities: d(t) = |d0 + w t|.
        let (t, d2) = approach(
            position - m.position,
            velocity - m.velocity,
            settings.horizon,
        );
        let closest = d2.sqrt() - m.radius;
        if closest < settings.collision_distance {
            match threat {
                Threat::Collision { time, .. } if time <= t => {}
                _ => threat = Threat::Collision { index: i, time: t },
            }
        } else if threat == Threat::Clear {
            threat = Threat::EarlyWarning;
        }
    }
    threat
}

/// One predicted arc path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arc {
    /// β, radians (positive: to the left).
    pub steering: f64,
    /// The heading it leaves at, radians.
    pub heading: f64,
    /// Its turn rate, rad/s (0 for a straight segment).
    pub angular: f64,
    /// The speed it drives at.
    pub speed: f64,
    /// Its end point after the horizon.
    pub end: Vector,
    /// G: the smallest distance to any moving obstacle along it (∞ without one).
    pub clearance: f64,
    /// f'(arc) of eq. (8); ∞ on collision.
    pub score: f64,
}

/// The Morphin planner of one robot.
#[derive(Clone, Debug)]
pub struct Morphin {
    settings: MorphinSettings,
    /// Added, times β, to the score of arcs that steer left (the passing-side rule).
    pub right_bias: f64,
}

impl Morphin {
    /// A planner with these (validated) settings.
    pub fn new(settings: MorphinSettings) -> Morphin {
        Morphin {
            settings,
            right_bias: 1e-3,
        }
    }

    /// The settings.
    pub fn settings(&self) -> &MorphinSettings {
        &self.settings
    }

    /// The steering angles of the fan, radians, from right to left.
    pub fn steering_angles(&self) -> impl Iterator<Item = f64> + '_ {
        let n = self.settings.arcs.max(1);
        let max = self.settings.max_steering.to_radians();
        (0..n).map(move |i| {
            if n == 1 {
                0.0
            } else {
                -max + 2.0 * max * i as f64 / (n - 1) as f64
            }
        })
    }

    /// Scores by eq. (8) the straight arc at heading `robot.heading + steering`, driven at
    /// `robot.speed` for the horizon: any arc, of the fan or not (an escape, the velocity the
    /// robots' reciprocal avoidance allows). The arc collides with the static map when it
    /// comes within the map's radius plus `margin` of an obstacle.
    pub fn evaluate(
        &self,
        robot: &Motion,
        steering: f64,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
        margin: f64,
    ) -> Arc {
        let steer = Steer::straight(robot.heading + steering, robot.speed);
        self.evaluate_steer(robot, &steer, goal, movers, map, margin)
    }

    /// Scores by eq. (8) the arc `steer` of a robot at `robot.position` heading
    /// `robot.heading` (its `speed` is not used: the arc has its own). β of eq. (8) is the
    /// angle of the arc's chord from the robot's heading.
    pub fn evaluate_steer(
        &self,
        robot: &Motion,
        steer: &Steer,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
        margin: f64,
    ) -> Arc {
        let s = &self.settings;
        let pieces = if steer.is_straight() { 1 } else { ARC_PIECES };
        let points = steer.points(robot.position, s.horizon, pieces);
        let end = points[pieces];
        let chord = end - robot.position;
        let steering = if chord.length() > 1e-9 {
            wrap(chord.y.atan2(chord.x) - robot.heading)
        } else {
            wrap(steer.heading - robot.heading)
        };
        let mut arc = Arc {
            steering,
            heading: steer.heading,
            angular: steer.angular,
            speed: steer.speed,
            end,
            clearance: f64::INFINITY,
            score: f64::INFINITY,
        };
        let piece = s.horizon / pieces as f64;
        // A chord of a circle of turn θ lies within L·θ/8 of its arc.
        let sagitta =
            steer.speed.max(steer.start_speed) * piece * (steer.angular * piece).abs() / 8.0;
        if points
            .windows(2)
            .any(|w| !map.segment_clear(w[0], w[1], margin + sagitta))
        {
            return arc;
        }
        let Some(g) = self.closest(&points, piece, movers) else {
            return arc;
        };
        let [g1, g2, g3] = s.weights;
        arc.clearance = g;
        let inv_g = if g > 0.0 { 1.0 / g } else { f64::INFINITY };
        arc.score = g1 * inv_g
            + g2 * (goal - end).length()
            + g3 * steering.abs()
            + self.right_bias * steering.max(0.0);
        arc
    }

    /// G of eq. (8) for a robot that drives the chords through `points`, `piece` s each:
    /// the smallest centre-to-boundary distance to a mover (∞ without one), or `None` when
    /// it collides with one (below d_c and closer than now).
    fn closest(&self, points: &[Vector], piece: f64, movers: &[Mover]) -> Option<f64> {
        let d_c = self.settings.collision_distance;
        let mut g = f64::INFINITY;
        for m in movers {
            let now2 = (points[0] - m.position).length_squared();
            let limit2 = (d_c + m.radius).powi(2);
            let mut min2 = f64::INFINITY;
            for (i, w) in points.windows(2).enumerate() {
                // Robot and mover both move in straight lines over a chord, so their distance
                // is smallest at a closed-form time: d(τ) = |d0 + w τ|,
                // τ* = clamp(-d0·w / |w|², 0, piece). One square root per mover and arc.
                let t0 = i as f64 * piece;
                let d0 = w[0] - (m.position + m.velocity * t0);
                let (tau, d2) = approach(d0, (w[1] - w[0]) / piece - m.velocity, piece);
                // Below d_c, and closer than now (later than now): a predicted collision.
                if d2 < limit2 && t0 + tau > 0.0 && d2 < now2 {
                    return None;
                }
                min2 = min2.min(d2);
            }
            g = g.min(min2.sqrt() - m.radius);
        }
        Some(g)
    }

    /// Step 5: the best arc of the paper's linearised fan (straight segments at heading + β,
    /// driven at `robot.speed`) for `robot`, towards `goal`; `None` when every arc collides.
    pub fn decide(
        &self,
        robot: &Motion,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
    ) -> Option<Arc> {
        let fan = self
            .steering_angles()
            .map(|b| Steer::straight(robot.heading + b, robot.speed));
        self.decide_among(robot, fan, goal, movers, map, 0.0, |_| true)
    }

    /// The fan of a differential-drive base at `robot` (heading, speed now `start_speed`)
    /// that can turn at rates in `[lo, hi]` next tick, driving its arcs at `speed`, its speed
    /// changing at `accel`: the arc of each steering angle β turns at 2β / H clamped to the
    /// window; arcs the clamp makes equal are one.
    pub fn turning_fan(
        &self,
        robot: &Motion,
        (lo, hi): (f64, f64),
        start_speed: f64,
        speed: f64,
        accel: f64,
    ) -> Vec<Steer> {
        let horizon = self.settings.horizon.max(1e-9);
        let mut fan: Vec<Steer> = Vec::new();
        for b in self.steering_angles() {
            let angular = (2.0 * b / horizon).clamp(lo, hi);
            if fan
                .last()
                .is_some_and(|s| (s.angular - angular).abs() < 1e-9)
            {
                continue;
            }
            fan.push(Steer {
                heading: robot.heading,
                angular,
                start_speed,
                speed,
                accel,
            });
        }
        fan
    }

    /// The best by eq. (8) of the arcs `steers` from `robot` that `admit` accepts, keeping
    /// `margin` beyond the map's radius from static obstacles; `None` when each collides or
    /// is refused.
    #[allow(clippy::too_many_arguments)]
    pub fn decide_among(
        &self,
        robot: &Motion,
        steers: impl IntoIterator<Item = Steer>,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
        margin: f64,
        admit: impl Fn(&Steer) -> bool,
    ) -> Option<Arc> {
        steers
            .into_iter()
            .filter(|s| admit(s))
            .map(|s| self.evaluate_steer(robot, &s, goal, movers, map, margin))
            .filter(|a| a.score.is_finite())
            .min_by(|a, b| a.score.total_cmp(&b.score))
    }

    /// The smallest centre-to-boundary distance to any of `movers` over the horizon of a
    /// robot leaving `position` at `velocity` (∞ without movers): how safe a motion is, with
    /// standing still one of them.
    pub fn sweep_clearance(&self, position: Vector, velocity: Vector, movers: &[Mover]) -> f64 {
        movers
            .iter()
            .map(|m| {
                let (_, d2) = approach(
                    position - m.position,
                    velocity - m.velocity,
                    self.settings.horizon,
                );
                d2.sqrt() - m.radius
            })
            .fold(f64::INFINITY, f64::min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn open_map() -> CollisionWorld {
        CollisionWorld::new(
            Vector::new(0.0, 0.0),
            Vector::new(200.0, 200.0),
            Vec::new(),
            0.0,
        )
    }

    fn at(position: Vector, heading: f64) -> Motion {
        Motion {
            position,
            heading,
            speed: 2.0,
        }
    }

    fn still(x: f64, y: f64) -> Mover {
        Mover {
            position: Vector::new(x, y),
            velocity: Vector::ZERO,
            radius: 2.0,
        }
    }

    #[test]
    fn the_window_and_the_prediction() {
        let s = MorphinSettings::default();
        let p = Vector::new(50.0, 50.0);
        let v = Vector::new(2.0, 0.0);
        assert_eq!(assess(p, v, &[still(80.0, 50.0)], &s), Threat::Clear);
        // In the window (10 - 2 = 8 <= 12) but passing 9 units to the side: early warning.
        assert_eq!(assess(p, v, &[still(56.0, 59.0)], &s), Threat::EarlyWarning);
        // Ahead on the line: within d_c in 2 s at 2 units/s.
        match assess(p, v, &[still(60.0, 50.0)], &s) {
            // Closest approach clamped to the 3 s horizon: 10 - 2·3 - 2 = 2 < 5.
            Threat::Collision { index: 0, time } => assert!((time - 3.0).abs() < 1e-9),
            t => panic!("{t:?}"),
        }
    }

    #[test]
    fn an_obstacle_ahead_makes_the_robot_swerve_and_the_right_side_wins_a_tie() {
        let m = Morphin::new(MorphinSettings::default());
        let map = open_map();
        let p = Vector::new(50.0, 50.0);
        let goal = Vector::new(100.0, 50.0);
        // Nothing in the way: straight at the goal.
        let free = m.decide(&at(p, 0.0), goal, &[], &map).expect("an arc");
        assert!(free.steering.abs() < 1e-9);
        // A still obstacle right ahead: straight collides; the two sides tie but for the bias.
        let arc = m
            .decide(&at(p, 0.0), goal, &[still(58.0, 50.0)], &map)
            .expect("an arc");
        assert!(arc.steering < 0.0, "passes on the right: {arc:?}");
        assert!(arc.clearance >= 5.0);
    }

    #[test]
    fn a_moving_obstacle_is_checked_where_it_will_be() {
        let m = Morphin::new(MorphinSettings::default());
        let map = open_map();
        let p = Vector::new(50.0, 50.0);
        // Coming down across the robot's way from above-right: where it is now, straight ahead
        // is free; where it will be in 2 s, it is not.
        let crossing = Mover {
            position: Vector::new(58.0, 62.0),
            velocity: Vector::new(0.0, -6.0),
            radius: 2.0,
        };
        let straight = m.evaluate(
            &at(p, 0.0),
            0.0,
            Vector::new(100.0, 50.0),
            &[crossing],
            &map,
            0.0,
        );
        assert!(straight.score.is_infinite());
        let arc = m
            .decide(&at(p, 0.0), Vector::new(100.0, 50.0), &[crossing], &map)
            .expect("an arc");
        assert!(arc.steering.abs() > 0.0);
    }

    #[test]
    fn boxed_in_there_is_no_arc_and_statics_count() {
        let m = Morphin::new(MorphinSettings::default());
        let rect = |x0: f64, y0: f64, x1: f64, y1: f64| {
            map::ObstacleShape::polygon(&[
                Vector::new(x0, y0),
                Vector::new(x1, y0),
                Vector::new(x1, y1),
                Vector::new(x0, y1),
            ])
            .expect("rectangle")
        };
        // A pocket open to the west; the robot inside heads east: every arc of the ±90° fan
        // (6 units long) runs into a wall.
        let map = CollisionWorld::new(
            Vector::new(0.0, 0.0),
            Vector::new(200.0, 200.0),
            vec![
                rect(52.0, 40.0, 60.0, 60.0),
                rect(40.0, 52.0, 60.0, 60.0),
                rect(40.0, 40.0, 60.0, 48.0),
            ],
            0.0,
        );
        let p = Vector::new(50.0, 50.0);
        assert!(
            m.decide(&at(p, 0.0), Vector::new(100.0, 50.0), &[], &map)
                .is_none()
        );
        // Turned round, it can leave.
        assert!(
            m.decide(
                &at(p, std::f64::consts::PI),
                Vector::new(0.0, 50.0),
                &[],
                &map
            )
            .is_some()
        );
        // Moving away from an obstacle that is already within d_c is allowed (without that
        // rule every arc would score ∞ here).
        let behind = still(47.0, 50.0);
        let away = m.decide(&at(p, 0.0), Vector::new(40.0, 50.0), &[behind], &open_map());
        assert!(away.is_some());
    }

    #[test]
    fn a_differential_drive_fan_is_arcs_inside_the_turn_window() {
        let m = Morphin::new(MorphinSettings::default());
        let robot = at(Vector::new(50.0, 50.0), 0.0);
        // Turning at 0.2 rad/s now, ±1 rad/s reachable within the tick.
        let fan = m.turning_fan(&robot, (-0.8, 1.2), 1.0, 2.0, 4.0);
        assert!(fan.len() > 5);
        assert!(fan.iter().all(|s| (-0.8..=1.2).contains(&s.angular)));
        // The widest arc of the paper's fan, β = 90°, over 3 s: ω = π/3, clamped to 1.2 here.
        assert!((fan.last().expect("arcs").angular - std::f64::consts::FRAC_PI_3).abs() < 1e-9);
        assert!((fan[0].angular + 0.8).abs() < 1e-9);
        // Straight ahead is one of them, and its chord is straight ahead.
        let straight = fan.iter().find(|s| s.angular == 0.0).expect("straight");
        let arc = m.evaluate_steer(
            &robot,
            straight,
            Vector::new(100.0, 50.0),
            &[],
            &open_map(),
            0.0,
        );
        assert!(arc.steering.abs() < 1e-12);
        // Ramping from 1 to 2 units/s at 4 units/s²: 0.25 s to reach 2, 5.875 units in 3 s.
        assert!((arc.end.x - 55.875).abs() < 1e-9, "{arc:?}");
        // A turning arc: its chord leaves at about half the heading it turns through
        // (β = ωH/2 at a constant speed; the ramp bends it a little more).
        let left = fan.last().expect("arcs");
        let arc = m.evaluate_steer(
            &robot,
            left,
            Vector::new(100.0, 50.0),
            &[],
            &open_map(),
            0.0,
        );
        assert!(
            (arc.steering - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "{arc:?}"
        );
    }

    #[test]
    fn a_turning_arc_is_checked_along_its_curve() {
        let m = Morphin::new(MorphinSettings::default());
        let robot = at(Vector::new(50.0, 50.0), 0.0);
        let steer = Steer {
            heading: 0.0,
            angular: 0.5,
            start_speed: 2.0,
            speed: 2.0,
            accel: 4.0,
        };
        // A circle of radius 4 about (50, 54): after 3 s (1.5 rad) it is at (53.99, 53.72).
        let arc = m.evaluate_steer(
            &robot,
            &steer,
            Vector::new(100.0, 50.0),
            &[],
            &open_map(),
            0.0,
        );
        assert!(
            (arc.end - Vector::new(50.0 + 4.0 * 1.5f64.sin(), 54.0 - 4.0 * 1.5f64.cos())).length()
                < 1e-9
        );
        // A mover standing on the curve (not on the chord) is a collision; the straight
        // segment to the same end point passes 1.3 units from it, which G counts.
        let on_curve = Vector::new(50.0 + 4.0 * 0.75f64.sin(), 54.0 - 4.0 * 0.75f64.cos());
        let mover = Mover {
            position: on_curve,
            velocity: Vector::ZERO,
            radius: 0.5,
        };
        let arc = m.evaluate_steer(
            &robot,
            &steer,
            Vector::new(100.0, 50.0),
            &[mover],
            &open_map(),
            0.0,
        );
        assert!(arc.score.is_infinite(), "{arc:?}");
        // A post on the curve, 1.07 units beside the chord: the arc does not pass it.
        let wall = map::ObstacleShape::polygon(&[
            Vector::new(52.4, 50.8),
            Vector::new(53.0, 50.8),
            Vector::new(53.0, 51.3),
            Vector::new(52.4, 51.3),
        ])
        .expect("wall");
        let map = CollisionWorld::new(
            Vector::new(0.0, 0.0),
            Vector::new(200.0, 200.0),
            vec![wall],
            0.0,
        );
        let arc = m.evaluate_steer(&robot, &steer, Vector::new(100.0, 50.0), &[], &map, 0.0);
        assert!(arc.score.is_infinite(), "{arc:?}");
    }
}
