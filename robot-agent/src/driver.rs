//! One robot's behaviour, tick by tick: section III.B steps 1–6 without any I/O.
//!
//! Each tick of the fleet clock the [`Driver`] gets the movers it knows (tracks and the other
//! robots, at the tick's time) and whether its input is fresh, and drives one step:
//!
//! 1. Rejoin: the target is the next key point of the global path *ahead* of the robot (the
//!    end of the nearest path segment not yet passed), never one behind it.
//! 2. Stale input (no fresh tracks): the robot stops, and resumes when the input is fresh.
//! 3. Early warning ([`assess`]): movers in the rolling window; the robot keeps to its path.
//! 4. Obstacle avoidance: a collision is predicted within d_c, so
//! 5. Morphin ([`Morphin::decide`]) picks the best arc of the fan around the current heading,
//!    scored by eq. (8) towards the target key point, and the robot drives it for one tick.
//! 6. When every arc collides at cruise speed, the fan is tried at half speed; when that fails
//!    too the robot stops. After `replan_after` seconds without progress along its path
//!    (stopped, or dodging back and forth in front of an obstacle it cannot pass), it asks for
//!    a new global path.
//!
//! The same driver with no movers drives the initial path "without avoiding", which is how the
//! launcher measures Table 5's first row.

use map::CollisionWorld;
use map::to_vector;
use parry2d_f64::math::Vector;
use proto::msg::{PROTOCOL_VERSION, RobotMode, RobotState};
use proto::{Point, Robot, Scenario};

use crate::morphin::{Morphin, Motion, Mover, Threat, assess};

/// How much closer to its target key point a robot must get to count as making progress.
pub const PROGRESS: f64 = 1.0;

/// What a driver needs besides the scenario's `[morphin]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct DriverSettings {
    /// Fleet seconds blocked (every arc colliding) before a new global path is requested.
    pub replan_after: f64,
    /// The robot is at its goal within this distance (and within one step).
    pub arrive_tolerance: f64,
    /// Added to every mover's radius when predicting collisions: room for the error of a
    /// track (noise, a reversal the constant-velocity filter has not caught up with yet), so
    /// that the true distance stays at d_c or more.
    pub margin: f64,
}

impl Default for DriverSettings {
    fn default() -> Self {
        DriverSettings {
            replan_after: 3.0,
            arrive_tolerance: 0.5,
            margin: 1.0,
        }
    }
}

/// One robot.
#[derive(Clone, Debug)]
pub struct Driver {
    id: String,
    speed: f64,
    radius: f64,
    goal: Vector,
    morphin: Morphin,
    map: CollisionWorld,
    settings: DriverSettings,
    path: Vec<Vector>,
    target: usize,
    position: Vector,
    heading: f64,
    velocity: Vector,
    mode: RobotMode,
    /// The end of the arc Morphin chose this tick, while avoiding.
    arc: Option<Vector>,
    /// No progress since this fleet time: `(since, target, best)`, the target key point and
    /// the smallest distance to it seen since. Progress is a new target or getting
    /// [`PROGRESS`] closer to it.
    stall: Option<(f64, usize, f64)>,
    driven: f64,
}

impl Driver {
    /// The driver of `robot` of `scenario` (validated), at its start, without a path yet.
    pub fn new(robot: &Robot, scenario: &Scenario, settings: DriverSettings) -> Driver {
        let start = to_vector(robot.start);
        let goal = to_vector(robot.goal);
        let d = goal - start;
        Driver {
            id: robot.id.clone(),
            speed: robot.speed,
            radius: robot.radius,
            goal,
            morphin: Morphin::new(scenario.morphin.clone()),
            map: scenario.collision_world(robot.radius),
            settings,
            path: Vec::new(),
            target: 0,
            position: start,
            heading: d.y.atan2(d.x),
            velocity: Vector::ZERO,
            mode: RobotMode::Idle,
            arc: None,
            stall: None,
            driven: 0.0,
        }
    }

    /// The robot's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// Its radius.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Where it is.
    pub fn position(&self) -> Vector {
        self.position
    }

    /// What it is doing.
    pub fn mode(&self) -> RobotMode {
        self.mode
    }

    /// The distance driven so far.
    pub fn driven(&self) -> f64 {
        self.driven
    }

    /// Whether it is at its goal.
    pub fn arrived(&self) -> bool {
        self.mode == RobotMode::Arrived
    }

    /// Its goal.
    pub fn goal(&self) -> Vector {
        self.goal
    }

    /// Whether it has been blocked long enough at fleet time `t` to want a new global path.
    /// Blocked means no progress along the path (no new key point, not [`PROGRESS`] closer to
    /// the target one): stopped because every arc collides, or dodging back and forth in front
    /// of an obstacle that the arcs can avoid but not pass.
    pub fn wants_replan(&self, t: f64) -> bool {
        self.stall
            .is_some_and(|(since, _, _)| t - since >= self.settings.replan_after - 1e-9)
    }

    /// A replan at fleet time `t` did not help: wait another `replan_after` before the next.
    pub fn retry_later(&mut self, t: f64) {
        if let Some((since, _, _)) = &mut self.stall {
            *since = t;
        }
    }

    /// Notes a step at time `t`: the stall clock restarts on progress only.
    fn note_progress(&mut self, t: f64) {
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
    /// robot's position when it was planned). Restarts the blocked timer.
    pub fn set_path(&mut self, waypoints: &[Point]) {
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

    /// Puts the robot back where a run under way left it: at the pose of its last `state`, on
    /// its last path `waypoints`, aiming at the key point ahead of the pose (its progress).
    /// An agent restarted in the middle of a run calls it instead of asking for a path; the
    /// robot never goes back to its start.
    pub fn resume(&mut self, waypoints: &[Point], state: &RobotState) {
        self.position = to_vector(state.position);
        self.heading = state.heading;
        self.velocity = to_vector(state.velocity);
        self.set_path(waypoints);
        if state.mode == RobotMode::Arrived {
            self.mode = RobotMode::Arrived;
            self.velocity = Vector::ZERO;
        }
    }

    /// Its state at fleet time `stamp`.
    pub fn state(&self, stamp: f64) -> RobotState {
        RobotState {
            version: PROTOCOL_VERSION,
            robot: self.id.clone(),
            stamp,
            position: [self.position.x, self.position.y],
            velocity: [self.velocity.x, self.velocity.y],
            heading: self.heading,
            mode: self.mode,
            radius: self.radius,
            arc: self.arc.map(|v| [v.x, v.y]),
        }
    }

    /// This robot as the others see it: a mover of its radius.
    pub fn as_mover(&self) -> Mover {
        Mover {
            position: self.position,
            velocity: self.velocity,
            radius: self.radius,
        }
    }

    /// Step 1: the target becomes the end of the nearest segment of the path from the current
    /// target on (so never a key point behind), and moves on past key points already reached.
    fn rejoin(&mut self) {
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
        while self.target < last
            && (best.2 >= 1.0 || (self.path[self.target] - self.position).length() <= reach)
        {
            self.target += 1;
            best.2 = 0.0;
        }
    }

    /// One tick: from fleet time `t` to `t + dt`, knowing `movers` (at time `t`, radii not yet
    /// inflated by this robot's) and whether the input is `fresh`. Returns the state at
    /// `t + dt`.
    pub fn step(&mut self, t: f64, dt: f64, movers: &[Mover], fresh: bool) -> RobotState {
        let next = t + dt;
        self.arc = None;
        if self.mode == RobotMode::Arrived || self.path.is_empty() {
            self.velocity = Vector::ZERO;
            return self.state(next);
        }
        if !fresh {
            // Stale input is unsafe input: stop where we are. Not "blocked": no replan.
            self.halt(RobotMode::Stopped);
            self.stall = None;
            return self.state(next);
        }
        self.rejoin();
        let to_goal = self.goal - self.position;
        if to_goal.length() <= (self.speed * dt).max(self.settings.arrive_tolerance) {
            // The last step, straight onto the goal, unless something is in the way.
            let clear = movers.iter().all(|m| {
                (m.position - self.goal).length() - m.radius - self.radius
                    >= self.morphin.settings().collision_distance
            });
            if clear || to_goal.length() <= self.settings.arrive_tolerance {
                self.drive_to(self.goal, dt);
                self.mode = RobotMode::Arrived;
                self.velocity = Vector::ZERO;
                return self.state(next);
            }
        }
        let inflated: Vec<Mover> = movers
            .iter()
            .map(|m| Mover {
                radius: m.radius + self.radius + self.settings.margin,
                ..*m
            })
            .collect();
        let target = self.path[self.target];
        let to_target = target - self.position;
        let direct = to_target.y.atan2(to_target.x);
        let step_len = (self.speed * dt).min(to_target.length());
        let dir = Vector::new(direct.cos(), direct.sin());
        let nominal = dir * self.speed;
        let threat = assess(self.position, nominal, &inflated, self.morphin.settings());
        let straight_free = self
            .map
            .segment_free(self.position, self.position + dir * step_len);
        match threat {
            Threat::Clear | Threat::EarlyWarning if straight_free => {
                self.advance(direct, step_len, dt);
                self.note_progress(t);
                self.mode = if threat == Threat::Clear {
                    RobotMode::Following
                } else {
                    RobotMode::EarlyWarning
                };
            }
            _ => self.avoid(t, dt, target, &inflated),
        }
        self.state(next)
    }

    /// Steps 5–6: the best arc of the fan, at cruise speed, else at half speed, else stop.
    fn avoid(&mut self, t: f64, dt: f64, target: Vector, movers: &[Mover]) {
        for speed in [self.speed, self.speed * 0.5] {
            let motion = Motion {
                position: self.position,
                heading: self.heading,
                speed,
            };
            if let Some(arc) = self.morphin.decide(&motion, target, movers, &self.map) {
                self.advance(arc.heading, speed * dt, dt);
                self.arc = Some(arc.end);
                self.mode = RobotMode::Avoiding;
                self.note_progress(t);
                return;
            }
        }
        self.halt(RobotMode::Stopped);
        self.note_progress(t);
    }

    fn advance(&mut self, heading: f64, length: f64, dt: f64) {
        let dir = Vector::new(heading.cos(), heading.sin());
        self.position += dir * length;
        self.heading = heading;
        self.velocity = if dt > 0.0 {
            dir * (length / dt)
        } else {
            Vector::ZERO
        };
        self.driven += length;
    }

    fn drive_to(&mut self, p: Vector, dt: f64) {
        let d = p - self.position;
        let len = d.length();
        if len > 0.0 {
            self.advance(d.y.atan2(d.x), len, dt);
        }
        self.position = p;
    }

    fn halt(&mut self, mode: RobotMode) {
        self.velocity = Vector::ZERO;
        self.mode = mode;
    }
}

/// Drives `waypoints` at the robot's speed with no movers, from fleet time 0 until arrival or
/// `until`: the positions at every tick, starting with the start. Table 5's "initial path".
pub fn drive_without_avoiding(
    robot: &Robot,
    scenario: &Scenario,
    waypoints: &[Point],
    until: f64,
) -> Vec<(f64, Point)> {
    let mut driver = Driver::new(robot, scenario, DriverSettings::default());
    driver.set_path(waypoints);
    let dt = scenario.clock.step;
    let mut out = vec![(0.0, robot.start)];
    let mut k = 0u64;
    while !driver.arrived() && (k as f64) * dt < until {
        let t = k as f64 * dt;
        let s = driver.step(t, dt, &[], true);
        out.push((s.stamp, s.position));
        k += 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    const OPEN: &str = r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[robots]]
id = "r1"
start = [10.0, 50.0]
goal = [90.0, 50.0]
speed = 2.0
"#;

    fn open() -> (Scenario, Driver) {
        let s = Scenario::from_toml(OPEN, "open.toml").expect("valid");
        let d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        (s, d)
    }

    #[test]
    fn follows_its_path_and_arrives() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [50.0, 70.0], [90.0, 50.0]]);
        let mut t = 0.0;
        while !d.arrived() && t < 100.0 {
            d.step(t, s.clock.step, &[], true);
            t += s.clock.step;
        }
        assert!(d.arrived());
        let expected = 2.0 * (40.0f64.hypot(20.0));
        // Key points are taken within a step of reach, so a corner is cut by a little.
        assert!((d.driven() - expected).abs() < 1.0, "{}", d.driven());
        assert!((t - d.driven() / 2.0).abs() < 0.2, "{t}");
    }

    #[test]
    fn stale_input_stops_it_and_fresh_input_resumes() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]]);
        d.step(0.0, s.clock.step, &[], true);
        let at = d.position();
        let st = d.step(0.1, s.clock.step, &[], false);
        assert_eq!(st.mode, RobotMode::Stopped);
        assert_eq!(st.velocity, [0.0, 0.0]);
        assert_eq!(d.position(), at);
        let st = d.step(0.2, s.clock.step, &[], true);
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
        d.resume(&path, &last);
        assert_eq!(
            d.target, 2,
            "progress: between the second and third key points"
        );
        let st = d.state(20.0);
        assert_eq!((st.position, st.heading), (last.position, last.heading));
        let next = d.step(20.0, s.clock.step, &[], true);
        assert!(next.position[0] > 50.0, "on towards the goal: {next:?}");
        let mut arrived = last.clone();
        arrived.mode = RobotMode::Arrived;
        d.resume(&path, &arrived);
        assert_eq!(
            d.step(20.1, s.clock.step, &[], true).mode,
            RobotMode::Arrived
        );
    }

    #[test]
    fn rejoins_the_key_point_ahead_after_a_detour() {
        let (_, mut d) = open();
        d.set_path(&[[10.0, 50.0], [40.0, 50.0], [60.0, 50.0], [90.0, 50.0]]);
        // Pushed off the path to beside the second key point's far side.
        d.position = Vector::new(45.0, 58.0);
        d.rejoin();
        assert_eq!(d.target, 2, "the key point ahead, not (40, 50) behind");
    }

    #[test]
    fn avoids_an_oncoming_obstacle_and_stops_when_boxed_in() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]]);
        let oncoming = Mover {
            position: Vector::new(22.0, 50.0),
            velocity: Vector::new(-1.0, 0.0),
            radius: 2.0,
        };
        let st = d.step(0.0, s.clock.step, &[oncoming], true);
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
        let st = d.step(t, s.clock.step, &ring, true);
        assert_eq!(st.mode, RobotMode::Stopped);
        assert!(!d.wants_replan(t));
        while t < 3.2 {
            t += s.clock.step;
            d.step(t, s.clock.step, &ring, true);
        }
        assert!(d.wants_replan(t));
    }

    /// Two drivers that see each other as movers, stepped in lockstep until both arrive;
    /// returns the smallest boundary-to-boundary distance between them.
    fn encounter(a: ([f64; 2], [f64; 2]), b: ([f64; 2], [f64; 2])) -> f64 {
        let text = format!(
            "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[robots]]\nid = \"a\"\nstart = {:?}\ngoal = {:?}\nspeed = 2.0\nradius = 0.5\n\
             [[robots]]\nid = \"b\"\nstart = {:?}\ngoal = {:?}\nspeed = 2.0\nradius = 0.5\n",
            a.0, a.1, b.0, b.1
        );
        let s = Scenario::from_toml(&text, "encounter.toml").expect("valid");
        let mut da = Driver::new(&s.robots[0], &s, DriverSettings::default());
        let mut db = Driver::new(&s.robots[1], &s, DriverSettings::default());
        da.set_path(&[a.0, a.1]);
        db.set_path(&[b.0, b.1]);
        let mut min = f64::INFINITY;
        let mut t = 0.0;
        while !(da.arrived() && db.arrived()) {
            assert!(t < 200.0, "still not arrived: {da:?} {db:?}");
            let (ma, mb) = (da.as_mover(), db.as_mover());
            da.step(t, 0.1, &[mb], true);
            db.step(t, 0.1, &[ma], true);
            min = min.min((da.position() - db.position()).length() - 1.0);
            t += 0.1;
        }
        min
    }

    #[test]
    fn two_robots_head_on_pass_each_other_on_the_right() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([180.0, 100.0], [20.0, 100.0]),
        );
        assert!(min >= 4.0, "came within {min}");
    }

    #[test]
    fn two_robots_crossing_keep_their_distance() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([100.0, 20.0], [100.0, 180.0]),
        );
        assert!(min >= 4.0, "came within {min}");
    }
}
