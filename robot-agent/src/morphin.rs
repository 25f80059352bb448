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
//! Two robots that meet head-on see mirrored situations and would pick mirrored arcs, and
//! could mirror each other for ever. A small bias (`right_bias`, added to the score of arcs
//! that steer left) makes both pass on the right, like ships and cars.

use map::CollisionWorld;
use parry2d_f64::math::Vector;
use proto::settings::MorphinSettings;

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
        let d0 = position - m.position;
        let w = velocity - m.velocity;
        let ww = w.length_squared();
        let t = if ww > 0.0 {
            (-d0.dot(w) / ww).clamp(0.0, settings.horizon)
        } else {
            0.0
        };
        let closest = (d0 + w * t).length() - m.radius;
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
    /// The heading it drives, radians.
    pub heading: f64,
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
        let (position, heading, speed) = (robot.position, robot.heading, robot.speed);
        let s = &self.settings;
        let h = heading + steering;
        let dir = Vector::new(h.cos(), h.sin());
        let end = position + dir * (speed * s.horizon);
        let mut arc = Arc {
            steering,
            heading: h,
            speed,
            end,
            clearance: f64::INFINITY,
            score: f64::INFINITY,
        };
        if !map.segment_clear(position, end, margin) {
            return arc;
        }
        // Robot and mover both move in straight lines over the arc, so their distance is
        // smallest at a closed-form time: d(t) = |d0 + w t|, t* = clamp(-d0·w / |w|², 0, H).
        // This is exact (no sampling) and costs one square root per mover and arc.
        let mut g = f64::INFINITY;
        let velocity = dir * speed;
        for m in movers {
            let d0 = position - m.position;
            let w = velocity - m.velocity;
            let ww = w.length_squared();
            let t = if ww > 0.0 {
                (-d0.dot(w) / ww).clamp(0.0, s.horizon)
            } else {
                0.0
            };
            let min2 = (d0 + w * t).length_squared();
            let limit2 = (s.collision_distance + m.radius).powi(2);
            // Below d_c, and closer than now (t* > 0): a predicted collision.
            if min2 < limit2 && t > 0.0 {
                return arc;
            }
            g = g.min(min2.sqrt() - m.radius);
        }
        let [g1, g2, g3] = s.weights;
        arc.clearance = g;
        let inv_g = if g > 0.0 { 1.0 / g } else { f64::INFINITY };
        arc.score = g1 * inv_g
            + g2 * (goal - end).length()
            + g3 * steering.abs()
            + self.right_bias * steering.max(0.0);
        arc
    }

    /// Step 5: the best arc of the fan for `robot`, towards `goal`; `None` when every arc
    /// collides.
    pub fn decide(
        &self,
        robot: &Motion,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
    ) -> Option<Arc> {
        self.decide_among(
            robot,
            self.steering_angles(),
            goal,
            movers,
            map,
            0.0,
            |_| true,
        )
    }

    /// The best by eq. (8) of the arcs at `steerings` from `robot`'s heading whose velocity
    /// `admit` accepts, keeping `margin` beyond the map's radius from static obstacles;
    /// `None` when each collides or is refused.
    #[allow(clippy::too_many_arguments)]
    pub fn decide_among(
        &self,
        robot: &Motion,
        steerings: impl IntoIterator<Item = f64>,
        goal: Vector,
        movers: &[Mover],
        map: &CollisionWorld,
        margin: f64,
        admit: impl Fn(Vector) -> bool,
    ) -> Option<Arc> {
        steerings
            .into_iter()
            .filter(|b| {
                let h = robot.heading + b;
                admit(Vector::new(h.cos(), h.sin()) * robot.speed)
            })
            .map(|b| self.evaluate(robot, b, goal, movers, map, margin))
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
                let d0 = position - m.position;
                let w = velocity - m.velocity;
                let ww = w.length_squared();
                let t = if ww > 0.0 {
                    (-d0.dot(w) / ww).clamp(0.0, self.settings.horizon)
                } else {
                    0.0
                };
                (d0 + w * t).length() - m.radius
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
}
