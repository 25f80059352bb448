//! Following the global path: its goal and path, the key point it aims at, progress and
//! replanning, and the plain step along the way.
//!
//! [`Driver::rejoin`] is section III.B's step 1: the target is the next key point *ahead* of
//! the robot, looked past within half a second's travel but not across a wall's end. Progress
//! is a new target or getting [`super::PROGRESS`] closer to it; without it for
//! `replan_after` seconds, or [`super::KNOT_AFTER`] among robots under way, the robot asks
//! for a new path ([`Driver::wants_replan`]).

use map::to_vector;
use parry2d_f64::math::Vector;
use proto::Point;
use proto::msg::{RobotMode, RobotState};

use super::Driver;

/// How much closer to its target key point a robot must get to count as making progress.
pub const PROGRESS: f64 = 1.0;

/// Seconds without [`PROGRESS`] among robots under way before it plans round them
/// ([`Driver::wants_replan`]).
pub const KNOT_AFTER: f64 = 15.0;

impl Driver {
    /// Whether it has been blocked long enough at fleet time `t` to want a new global path.
    /// Blocked means no progress along the path (no new key point, not [`PROGRESS`] closer to
    /// the target one): stopped because every arc collides, or dodging back and forth in front
    /// of an obstacle that the arcs can avoid but not pass. Not among other robots under way:
    /// they are no static obstacles to plan around, and they make way (ORCA and the deadlock
    /// breaker). Robots that have arrived do not: a replan goes round them.
    ///
    /// Among robots, after [`KNOT_AFTER`] seconds without progress: a knot of robots that
    /// make way for each other without getting anywhere (at a rack's corner, in a gap crossed
    /// both ways) is planned round, as a blockage, with [`Driver::knot`].
    pub fn wants_replan(&self, t: f64) -> bool {
        let after = if self.crowded {
            KNOT_AFTER
        } else {
            self.settings.replan_after
        };
        self.stall
            .is_some_and(|(since, _, _)| t - since >= after - 1e-9)
    }

    /// A replan at fleet time `t` did not help: wait another `replan_after` before the next.
    pub fn retry_later(&mut self, t: f64) {
        if let Some((since, _, _)) = &mut self.stall {
            *since = t;
        }
    }

    /// Notes a step at time `t`: the stall clock restarts on progress only.
    pub(super) fn note_progress(&mut self, t: f64) {
        let Some(target) = self.path.get(self.target) else {
            return;
        };
        let d = (*target - self.position).length();
        match self.stall {
            Some((_, k, best)) if k == self.target && d > best - PROGRESS => {}
            _ => self.stall = Some((t, self.target, d)),
        }
    }

    /// Follows `waypoints` from now on (the first is where the path starts, normally the
    /// robot's position when it was planned), keeping `clearance` from static obstacles
    /// beyond its radius where it can (the plan's `min_clearance`; `None`: the robot's own).
    /// Restarts the blocked timer.
    pub fn set_path(&mut self, waypoints: &[Point], clearance: Option<f64>) {
        self.keep = clearance
            .unwrap_or(self.clearance)
            .clamp(0.0, self.clearance);
        self.promised.get_or_insert(self.keep);
        self.path = waypoints.iter().copied().map(to_vector).collect();
        if self.path.is_empty() {
            self.path.push(self.goal);
        }
        self.target = 0;
        self.stall = None;
        if self.mode == RobotMode::Idle || self.mode == RobotMode::Stopped {
            self.mode = RobotMode::Following;
        }
        self.rejoin();
    }

    /// Goes for `goal` from now on (a goal sent at run time): a robot that had arrived, or
    /// was making way, is under way again; the blocked and yielding clocks restart. The
    /// path comes after, with [`Driver::set_path`].
    pub fn set_goal(&mut self, goal: Point) {
        self.goal = to_vector(goal);
        self.promised = None;
        self.making_way_until = f64::NEG_INFINITY;
        self.yield_until = f64::NEG_INFINITY;
        self.slow_since = None;
        self.rocking_since = None;
        self.stall = None;
        if matches!(self.mode, RobotMode::Arrived | RobotMode::Idle) {
            self.mode = RobotMode::Following;
        }
    }

    /// Holds where it is (a goal cancelled): its goal becomes where it is, its path that one
    /// point; it brakes there and then stands as a robot that has arrived, still stepping out
    /// of the way of movers and robots.
    pub fn hold(&mut self) {
        let here = [self.position.x, self.position.y];
        self.set_goal(here);
        self.set_path(&[here], None);
    }

    /// The way left along its path: from where it is to the target key point, then along
    /// the key points to the end.
    pub fn distance_remaining(&self) -> f64 {
        let Some(target) = self.path.get(self.target) else {
            return (self.goal - self.position).length();
        };
        let along: f64 = self.path[self.target..]
            .windows(2)
            .map(|w| (w[1] - w[0]).length())
            .sum();
        (*target - self.position).length() + along
    }

    /// Puts the robot back where a run under way left it: at the pose of its last `state`, on
    /// its last path `waypoints`, aiming at the key point ahead of the pose (its progress).
    /// An agent restarted in the middle of a run calls it instead of asking for a path; the
    /// robot never goes back to its start.
    pub fn resume(&mut self, waypoints: &[Point], clearance: Option<f64>, state: &RobotState) {
        self.position = to_vector(state.position);
        self.heading = state.heading;
        self.velocity = to_vector(state.velocity);
        // Its goal is where its last path ends: a goal sent at run time, not the scenario's.
        if let Some(end) = waypoints.last() {
            self.goal = to_vector(*end);
        }
        self.promised = None;
        self.set_path(waypoints, clearance);
        self.measured.0 = self.pose();
        if state.mode == RobotMode::Arrived {
            self.mode = RobotMode::Arrived;
            self.velocity = Vector::ZERO;
        }
    }

    /// Step 1: the target becomes the end of the nearest segment of the path from the current
    /// target on (so never a key point behind), and moves on past key points already reached.
    pub(super) fn rejoin(&mut self) {
        let last = self.path.len().saturating_sub(1);
        if self.target == 0 && last > 0 {
            self.target = 1;
        }
        let mut best = (f64::INFINITY, self.target, 0.0);
        for j in self.target.max(1)..=last {
            let (a, b) = (self.path[j - 1], self.path[j]);
            let ab = b - a;
            let len2 = ab.length_squared();
            let u = if len2 > 0.0 {
                ((self.position - a).dot(ab) / len2).clamp(0.0, 1.0)
            } else {
                1.0
            };
            let d = (a + ab * u - self.position).length();
            if d < best.0 - 1e-9 {
                best = (d, j, u);
            }
        }
        self.target = best.1;
        let reach = (self.speed * 0.5).max(self.settings.arrive_tolerance);
        // The first key point not yet passed: the end of the nearest segment, or the next
        // one when the robot is at that end already.
        let ahead = if best.2 >= 1.0 {
            (best.1 + 1).min(last)
        } else {
            best.1
        };
        while self.target < last
            && (best.2 >= 1.0 || (self.path[self.target] - self.position).length() <= reach)
        {
            self.target += 1;
            best.2 = 0.0;
        }
        // Looking ahead cuts the path's corners; where a cut comes closer to a wall than the
        // robot is (a narrow passage), it aims at the farthest key point it sees without
        // coming closer, as the path itself keeps.
        let level = self.level();
        while self.target > ahead
            && !self
                .map
                .segment_clear(self.position, self.path[self.target], level)
        {
            self.target -= 1;
        }
    }

    /// Wants `velocity` this tick.
    pub(super) fn drive_velocity(&mut self, velocity: Vector, _dt: f64) {
        self.wanted = velocity;
    }

    /// Wants to go `length` along `heading` this tick.
    pub(super) fn advance(&mut self, heading: f64, length: f64, dt: f64) {
        let dir = Vector::new(heading.cos(), heading.sin());
        self.wanted = if dt > 0.0 {
            dir * (length / dt)
        } else {
            Vector::ZERO
        };
    }

    /// Wants to be at `p` at the end of the tick, no faster than its speed and than it can
    /// brake to a stop on `p`.
    pub(super) fn drive_to(&mut self, p: Vector, dt: f64) {
        let d = p - self.position;
        let len = d.length();
        if len <= 1e-12 || dt <= 0.0 {
            self.wanted = Vector::ZERO;
            return;
        }
        let speed = self
            .speed
            .min(len / dt)
            .min((2.0 * self.limits.max_decel * len).sqrt());
        self.wanted = d / len * speed;
    }

    pub(super) fn halt(&mut self, mode: RobotMode) {
        self.wanted = Vector::ZERO;
        self.mode = mode;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::morphin::Mover;
    use crate::movers::{Around, Peer};

    #[test]
    fn follows_its_path_and_arrives() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [50.0, 70.0], [90.0, 50.0]], None);
        let mut t = 0.0;
        while !d.arrived() && t < 100.0 {
            simulate_tick(&mut d, t, s.clock.step, &Around::default(), true);
            t += s.clock.step;
        }
        assert!(d.arrived());
        let expected = 2.0 * (40.0f64.hypot(20.0));
        assert_eq!(
            d.pose(),
            d.measured.0,
            "no latency: it is where it is measured"
        );
        // Key points are taken within a step of reach, so a corner is cut by a little.
        assert!((d.driven() - expected).abs() < 1.0, "{}", d.driven());
        // Speeding up, turning at the corner and braking onto the goal take a little time.
        assert!(
            t - d.driven() / 2.0 > 0.0 && t - d.driven() / 2.0 < 1.5,
            "{t}"
        );
    }

    #[test]
    fn stale_input_stops_it_and_fresh_input_resumes() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        simulate_tick(&mut d, 0.0, s.clock.step, &Around::default(), true);
        let at = d.position();
        let st = simulate_tick(&mut d, 0.1, s.clock.step, &Around::default(), false);
        assert_eq!(st.mode, RobotMode::Stopped);
        assert_eq!(st.velocity, [0.0, 0.0]);
        assert_eq!(d.position(), at);
        let st = simulate_tick(&mut d, 0.2, s.clock.step, &Around::default(), true);
        assert_eq!(st.mode, RobotMode::Following);
        assert!(d.position().x > at.x);
    }

    #[test]
    fn a_resumed_robot_goes_on_from_its_last_state() {
        let (s, mut d) = open();
        let path = [[10.0, 50.0], [40.0, 50.0], [60.0, 50.0], [90.0, 50.0]];
        let last = RobotState {
            velocity: [2.0, 0.0],
            heading: 0.1,
            ..RobotState::at("r1", 20.0, [50.0, 50.5])
        };
        d.resume(&path, None, &last);
        assert_eq!(
            d.target, 2,
            "progress: between the second and third key points"
        );
        let st = d.state(20.0);
        assert_eq!((st.position, st.heading), (last.position, last.heading));
        let next = simulate_tick(&mut d, 20.0, s.clock.step, &Around::default(), true);
        assert!(next.position[0] > 50.0, "on towards the goal: {next:?}");
        let mut arrived = last.clone();
        arrived.mode = RobotMode::Arrived;
        d.resume(&path, None, &arrived);
        assert_eq!(
            simulate_tick(&mut d, 20.1, s.clock.step, &Around::default(), true).mode,
            RobotMode::Arrived
        );
    }

    #[test]
    fn rejoins_the_key_point_ahead_after_a_detour() {
        let (_, mut d) = open();
        d.set_path(
            &[[10.0, 50.0], [40.0, 50.0], [60.0, 50.0], [90.0, 50.0]],
            None,
        );
        // Pushed off the path to beside the second key point's far side.
        d.position = Vector::new(45.0, 58.0);
        d.rejoin();
        assert_eq!(d.target, 2, "the key point ahead, not (40, 50) behind");
    }

    #[test]
    fn a_robot_cut_off_from_its_path_by_a_wall_plans_again_among_robots() {
        // A pocket under a rack, open to the west only (walls above, y 40..42, and to the
        // east, x 70..72): the robot stands in its far end, its path above the rack. Another
        // robot under way is within its window, which alone would hold a replan back
        // (robots are no obstacles to plan round); a wall between it and its path is not.
        let s = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 40.0], [72.0, 40.0], [72.0, 42.0], [30.0, 42.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[70.0, 20.0], [72.0, 20.0], [72.0, 40.0], [70.0, 40.0]]\n\
             [[robots]]\nid = \"r1\"\nstart = [68.0, 38.0]\ngoal = [90.0, 50.0]\nspeed = 2.0\n",
            "wall.toml",
        )
        .expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[20.0, 50.0], [50.0, 50.0], [90.0, 50.0]], None);
        let other = Peer {
            id: "r2".into(),
            mover: Mover {
                position: Vector::new(64.0, 34.0),
                velocity: Vector::ZERO,
                radius: 0.5,
            },
            mode: RobotMode::Following,
            to_goal: 30.0,
            intent: None,
        };
        let around = peers(vec![other]);
        let mut t = 0.0;
        while t < 4.0 && !d.wants_replan(t) {
            simulate_tick(&mut d, t, s.clock.step, &around, true);
            t += s.clock.step;
        }
        assert!(
            d.wants_replan(t),
            "still no replan at {t}: {:?}",
            d.state(t)
        );
        // The same robot on its side of the wall, the path in sight: the crowd holds it back.
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[68.0, 38.0], [50.0, 36.0], [20.0, 30.0]], None);
        simulate_tick(&mut d, 0.0, s.clock.step, &around, true);
        assert!(d.crowded);
    }

    #[test]
    fn by_a_wall_it_aims_at_the_key_point_it_sees_not_across_the_walls_end() {
        // A wall above (its lower edge at y = 10.33, its end at x = 10.3) and a robot of
        // radius 0.3 beneath it at (10.25, 10), 0.03 from it. The path runs on under the wall
        // and rises after its end: the key point at (10.72, 10.1) is within the look-ahead,
        // but the straight line to it passes under the wall's end closer than 0.03.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[8.0, 10.33], [10.3, 10.33], [10.3, 12.0], [8.0, 12.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [10.25, 10.0]\ngoal = [12.0, 10.6]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "wall.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        let path = [[10.25, 10.0], [10.5, 10.0], [10.72, 10.1], [12.0, 10.6]];
        d.set_path(&path, Some(0.03));
        assert!(d.map.segment_free(d.position, to_vector(path[2])));
        assert!(
            !d.map
                .segment_clear(d.position, to_vector(path[2]), d.level())
        );
        assert_eq!(d.target, 1, "aims at the key point it sees");
        // In the open the same path is looked along as before, past both (this robot's
        // look-ahead is 1.0).
        let (_, mut open) = open();
        open.set_path(
            &[[10.0, 50.0], [10.25, 50.0], [10.47, 50.1], [12.0, 50.6]],
            None,
        );
        assert_eq!(open.target, 3);
        let mut t = 0.0;
        while !d.arrived() && t < 30.0 {
            simulate_tick(&mut d, t, 0.1, &peers(Vec::new()), true);
            t += 0.1;
        }
        assert!(d.arrived(), "still at {:?} after {t:.1} s", d.position());
    }
}
