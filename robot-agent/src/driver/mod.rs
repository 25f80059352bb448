//! One robot's behaviour, tick by tick: section III.B steps 1–6 without any I/O.
//!
//! Each tick of the fleet clock the [`Driver`] gets the movers it knows (tracks and the other
//! robots, at the tick's time) and whether its input is fresh, and drives one step:
//!
//! 1. Rejoin: the target is the next key point of the global path *ahead* of the robot (the
//!    end of the nearest path segment not yet passed), never one behind it; key points
//!    within half a second's travel are looked past, but not across a wall's end: the target
//!    is one the robot sees without coming closer to a static obstacle than it is.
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
//! The driver never moves the robot itself: it reads where the robot is from its odometry
//! ([`Driver::observe`]), decides the velocity it wants by the steps above, and returns the
//! velocity command its base can follow in one tick ([`crate::control::track`], within the
//! dynamic window of its [`Limits`]). [`simulate_tick`] closes the loop in process with the
//! same motion model the simulator uses; with no movers it drives the initial path "without
//! avoiding", which is how the launcher measures Table 5's first row.
//!
//! # Static clearance
//! The robot keeps its `clearance` from static obstacles where it can: the path is planned
//! with it (or the smaller margin the plan says, `min_clearance`), the step along the path and
//! Morphin's arcs are checked against the obstacles inflated by radius + that margin first,
//! then by radius + half of it. Half the margin is a promise: escapes, braking and making way
//! may spend the other half, never more ([`Driver::floor`]: every command is driven only when
//! the robot can still brake to a stop keeping it), and a robot that starts closer (or is
//! put closer) never comes closer than it is. The braking distance at its speed counts as
//! part of the margin ahead. The promise grows with the error of its pose (twice the σ its
//! odometry reports or it is told), and when it is told its base's latency it decides from
//! where the base will be when the command acts ([`Driver::observe_pose_with`]).
//!
//! # Other robots
//! Robots are not unknown obstacles: each sees the others' states, and they avoid each other
//! reciprocally ([`crate::orca`]). Every tick the robot's preferred velocity (towards its
//! target key point at cruise speed) goes through the ORCA half-planes of the robots near it;
//! Morphin then works on the tracked movers alone, among the arcs whose velocity ORCA admits
//! (and the ORCA velocity itself). So Morphin keeps d_c from the movers, ORCA keeps the robots
//! apart without the mirrored hesitation of two robots predicting each other at constant
//! velocity.
//!
//! A robot that has arrived stays where it is: it is avoided like a pillar, with the static
//! clearance instead of the separation and over a short horizon, and a replan goes round it.
//! When it holds up a robot under way (that robot, slower than half what it wants, wants to
//! go through it within the horizon), it makes way: it moves to where it ends farthest from
//! that robot's way (off it, not ahead on it; never closing in on it, nor closer to any robot
//! than it can stop from) and waits, as a robot under way, until for
//! `yield_after` seconds nobody is held up by it or on its way back; then it goes back to its
//! goal.
//!
//! When every forward arc collides the robot considers escaping (arcs all round, reversing
//! included, down to a quarter of its speed; when the walls leave none that the robots'
//! half-planes admit, the free one that violates them least, if little) before it stops, and it does not stand still
//! inside a mover's predicted sweep when some motion keeps farther from it. A differential-
//! drive base that must brake by a wall still turns where it stands, towards where it wants
//! to go.
//!
//! # The deadlock breaker
//! When a robot has made no progress for `yield_after` seconds (slower than a quarter of its
//! speed, or rocking near one place between two escapes however fast it wants to go) and
//! robots of higher priority are near it and in sight (under way, stopped ones included: not
//! those that arrived, nor one in the next aisle) (priority: closer to its goal; on a tie,
//! the smaller id), it yields: its
//! preferred velocity becomes a half-speed step away from them and to its right, and ORCA lets
//! the others through. Every agent applies the same rule to the same shared states, so the
//! robots of a symmetric crowd agree on who goes first without a coordinator.
//!
//! # Layout
//! This file holds the [`Driver`], its settings and the tick that composes the pieces
//! ([`Driver::step`], `decide`); each piece is a file with its own tests:
//!
//! | file | decides |
//! |---|---|
//! | `pose.rs` | where the robot is: odometry, latency, the error of its pose |
//! | `follow.rs` | the path, the key point aimed at, progress and replanning |
//! | `clearance.rs` | the margins from walls, the promise, braking in time |
//! | `arcs.rs` | avoiding movers: Morphin's fan of arcs (eq. 8) |
//! | `robots.rs` | avoiding robots: ORCA's half-planes, keeping right, knots |
//! | `deadlock.rs` | when a robot is stuck, and who yields |
//! | `escape.rs` | what it does when every forward arc fails |
//! | `make_way.rs` | when a robot without a way to go steps out of another's, and comes back |

use map::CollisionWorld;
use map::motion::{self, Limits, Pose, Twist};
use map::to_vector;
use parry2d_f64::math::Vector;
use proto::msg::{PROTOCOL_VERSION, RobotMode, RobotState};
use proto::{BaseModel, Point, Robot, Scenario};
use std::collections::VecDeque;

use crate::morphin::{Morphin, Mover, Threat, assess};
use crate::movers::{Around, Peer};
use crate::orca;

mod arcs;
mod clearance;
mod deadlock;
mod escape;
mod follow;
mod make_way;
mod pose;
mod robots;

pub use clearance::PROMISE;
pub use follow::{KNOT_AFTER, PROGRESS};
#[cfg(test)]
mod testing;

/// The most commands kept for predicting where the base will be ([`Driver::predict`]).
const MAX_PENDING: usize = 64;

/// Under this fraction of its speed a robot is slow: stuck, when it wants no more
/// ([`Driver::stuck`]); part of a knot, when it is another ([`Driver::knot`]).
pub(super) const SLOW: f64 = 0.25;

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
    /// The gap robots keep between their boundaries (added to both radii in ORCA).
    pub separation: f64,
    /// τ of ORCA: robots avoid collisions with each other this many seconds ahead.
    pub robot_horizon: f64,
    /// Seconds without progress before the deadlock breaker makes the robot yield.
    pub yield_after: f64,
}

impl Default for DriverSettings {
    fn default() -> Self {
        DriverSettings {
            replan_after: 3.0,
            arrive_tolerance: 0.5,
            margin: 1.0,
            separation: 0.5,
            robot_horizon: 4.0,
            yield_after: 2.0,
        }
    }
}

/// How far a robot of `radius` and cruise `speed` looks around it, centre to a body's edge
/// ([`Driver::reach`]): Morphin's window (`window_radius`), or what ORCA's horizon can bring
/// near, whichever is farther.
pub fn reach_of(window_radius: f64, radius: f64, speed: f64, settings: &DriverSettings) -> f64 {
    (window_radius + radius)
        .max(2.0 * speed * settings.robot_horizon + radius + settings.separation)
}

/// One robot.
#[derive(Clone, Debug)]
pub struct Driver {
    id: String,
    speed: f64,
    radius: f64,
    goal: Vector,
    morphin: Morphin,
    /// The obstacles inflated by the radius: never entered.
    map: CollisionWorld,
    /// The margin beyond the radius kept from static obstacles where possible: the path's.
    keep: f64,
    /// The margin of the first path to its goal, of which it promises [`PROMISE`]: a replan
    /// from beside a wall (whose margin its start limits) promises no less.
    promised: Option<f64>,
    /// The clearance asked for.
    clearance: f64,
    settings: DriverSettings,
    path: Vec<Vector>,
    target: usize,
    position: Vector,
    heading: f64,
    velocity: Vector,
    mode: RobotMode,
    /// The end of the arc Morphin chose this tick, while avoiding.
    arc: Option<Vector>,
    /// The velocity it wanted this tick.
    intent: Option<Vector>,
    /// Whether another robot was within its rolling window this tick.
    crowded: bool,
    /// Slower than a quarter of its speed, and wanting no more, since this fleet time (not
    /// arrived).
    slow_since: Option<f64>,
    /// Since this fleet time it has stayed near `rocking_from` ([`Driver::rocking`]; not
    /// arrived).
    rocking_since: Option<f64>,
    /// Where it was at `rocking_since`.
    rocking_from: Vector,
    /// Yielding until this fleet time.
    yield_until: f64,
    /// Keeping to its right until this fleet time ([`crate::lanes`]).
    right_until: f64,
    /// Arrived, but out of its goal to make way for robots under way, until this fleet time.
    making_way_until: f64,
    /// No progress since this fleet time: `(since, target, best)`, the target key point and
    /// the smallest distance to it seen since. Progress is a new target or getting
    /// [`PROGRESS`] closer to it.
    stall: Option<(f64, usize, f64)>,
    driven: f64,
    /// What its base can do.
    limits: Limits,
    /// Its body-frame twist, from odometry.
    twist: Twist,
    /// The map-frame velocity it wants this tick.
    wanted: Vector,
    /// Whether a differential-drive base may back up to follow `wanted` (escaping, dodging,
    /// yielding), rather than turn towards it first (following, ORCA's adjustments included).
    may_reverse: bool,
    /// The command itself, when this tick's choice is one (a Morphin arc of a
    /// differential-drive base: its (v, ω) inside the dynamic window).
    command: Option<Twist>,
    /// The fleet time of its latest odometry, if any came.
    odometry_stamp: Option<f64>,
    /// What it is told of its base: latency, motor lag, the σ of its pose.
    base: BaseModel,
    /// The σ of its position its latest odometry reported.
    reported_sigma: f64,
    /// The commands it sent that may not act yet: (fleet time, command, how long it held).
    pending: VecDeque<(f64, Twist, f64)>,
    /// The last command sent: a base whose motors lag is braked from it, not from the twist
    /// it has reached ([`Driver::brake`]).
    last_command: Twist,
    /// The command acting when its latest odometry was measured (the base's setpoint then).
    acting: Twist,
    /// Where its latest odometry put it and how it moved (its `position` is where it will
    /// be when the next command acts).
    measured: (Pose, Twist),
}

impl Driver {
    /// The driver of `robot` of `scenario` (validated), at its start, without a path yet.
    pub fn new(robot: &Robot, scenario: &Scenario, settings: DriverSettings) -> Driver {
        let start = to_vector(robot.start);
        let goal = to_vector(robot.goal());
        let d = goal - start;
        let clearance = robot.clearance_in(scenario);
        Driver {
            id: robot.id.clone(),
            speed: robot.speed,
            radius: robot.radius,
            goal,
            morphin: Morphin::new(scenario.morphin.clone()),
            map: scenario.collision_world(robot.radius),
            keep: clearance,
            promised: None,
            clearance,
            settings,
            path: Vec::new(),
            target: 0,
            position: start,
            heading: if d.length() > 0.0 {
                d.y.atan2(d.x)
            } else {
                0.0
            },
            velocity: Vector::ZERO,
            mode: RobotMode::Idle,
            arc: None,
            intent: None,
            crowded: false,
            slow_since: None,
            rocking_since: None,
            rocking_from: Vector::ZERO,
            yield_until: f64::NEG_INFINITY,
            right_until: f64::NEG_INFINITY,
            making_way_until: f64::NEG_INFINITY,
            stall: None,
            driven: 0.0,
            limits: robot.limits(),
            twist: Twist::ZERO,
            wanted: Vector::ZERO,
            may_reverse: false,
            command: None,
            odometry_stamp: None,
            base: robot.base_model(scenario),
            reported_sigma: 0.0,
            pending: VecDeque::new(),
            last_command: Twist::ZERO,
            acting: Twist::ZERO,
            measured: (
                Pose {
                    x: start.x,
                    y: start.y,
                    heading: 0.0,
                },
                Twist::ZERO,
            ),
        }
    }

    /// The static map it drives on: the obstacles inflated by its radius.
    pub fn map(&self) -> &CollisionWorld {
        &self.map
    }

    /// What its base can do.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Its pose.
    pub fn pose(&self) -> Pose {
        Pose {
            x: self.position.x,
            y: self.position.y,
            heading: self.heading,
        }
    }

    /// Its body-frame twist, as its odometry says.
    pub fn twist(&self) -> Twist {
        self.twist
    }

    /// The fleet time of the latest odometry it took, if any.
    pub fn odometry_stamp(&self) -> Option<f64> {
        self.odometry_stamp
    }

    /// The robot's id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The gap it keeps from a robot that has arrived (and stays where it is): its static
    /// clearance, no more than the separation it keeps from robots under way.
    pub fn standing_gap(&self) -> f64 {
        self.settings.separation.min(self.clearance)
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

    /// The clearance it asks the planner for.
    pub fn clearance(&self) -> f64 {
        self.clearance
    }

    /// How far around it the robot looks (centre to boundary): its rolling window, or the
    /// distance two robots at its speed close in ORCA's horizon, whichever is larger.
    pub fn reach(&self) -> f64 {
        let s = self.morphin.settings();
        reach_of(s.window_radius, self.radius, self.speed, &self.settings)
    }

    /// Its cruise speed.
    pub fn speed(&self) -> f64 {
        self.speed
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
            intent: self.intent.map(|v| [v.x, v.y]),
            goal: Some([self.goal.x, self.goal.y]),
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

    /// This robot as a peer of the others.
    pub fn as_peer(&self) -> Peer {
        Peer {
            id: self.id.clone(),
            mover: self.as_mover(),
            mode: self.mode,
            to_goal: (self.goal - self.position).length(),
            intent: self.intent,
        }
    }

    /// One tick at fleet time `t` (the time of its latest odometry), `dt` long, knowing what
    /// is `around` it (at time `t`; track radii not yet inflated by this robot's) and whether
    /// the input is `fresh`. Returns the velocity command for the tick, one its base can
    /// follow, and its state at `t` (the pose of its odometry, what it wants, its mode).
    pub fn step(&mut self, t: f64, dt: f64, around: &Around, fresh: bool) -> (Twist, RobotState) {
        self.decide(t, dt, around, fresh);
        let reverse =
            self.may_reverse && matches!(self.mode, RobotMode::Avoiding | RobotMode::Yielding);
        let from = self.ramp_from(self.last_command, self.twist);
        let mut cmd = match self.command {
            Some(arc) => self.limits.reach(from, arc, dt),
            None => {
                crate::control::track(&self.limits, self.heading, from, self.wanted, reverse, dt)
            }
        };
        cmd = self.no_reversal_under_way(cmd, from, dt);
        // Never into a static obstacle: the command is driven only when, after its tick, the
        // base can still brake to a stop without touching one; else it brakes now, still
        // turning as it was told (a disc turning where it stands sweeps nothing new), so that
        // a base whose way out lies off its heading turns towards it instead of waiting.
        if !self.can_stop_after(cmd, dt) {
            cmd = self.brake(cmd.angular, dt);
            if !self.can_stop_after(cmd, dt) {
                cmd = self.brake(0.0, dt);
            }
        }
        self.last_command = cmd;
        self.pending.push_back((t, cmd, dt));
        if self.pending.len() > MAX_PENDING {
            self.pending.pop_front();
        }
        (cmd, self.state(t))
    }

    /// Steps 1–6: the velocity it wants this tick (`self.wanted`) and its mode.
    fn decide(&mut self, t: f64, dt: f64, around: &Around, fresh: bool) {
        self.arc = None;
        self.intent = None;
        self.wanted = Vector::ZERO;
        self.may_reverse = true;
        self.command = None;
        if self.path.is_empty() {
            return;
        }
        if self.mode == RobotMode::Arrived {
            self.step_aside(t, dt, around, fresh);
            return;
        }
        if !fresh {
            // Stale input is unsafe input: stop where we are. Not "blocked": no replan.
            self.halt(RobotMode::Stopped);
            self.stall = None;
            return;
        }
        if t < self.making_way_until && self.make_way(t, dt, around) {
            return;
        }
        self.rejoin();
        // A robot at its goal makes no way: it counts as an obstacle to plan round. A robot
        // cut off from its path by a wall (pushed round a rack's end while making room, say)
        // is blocked by the map, not by robots: it plans again however crowded it is.
        let cut_off = !self.map.segment_free(self.position, self.path[self.target]);
        self.crowded = !cut_off
            && around
                .robots
                .iter()
                .any(|p| p.mode != RobotMode::Arrived && self.in_window(p));
        if self.last_step(t, dt, around) {
            return;
        }
        let tracks = self.inflate(&around.tracks);
        let target = self.path[self.target];
        let to_target = target - self.position;
        let mut step_len = (self.speed * dt).min(to_target.length());
        if self.target + 1 == self.path.len() {
            // Towards the goal: no faster than it can brake to a stop on it.
            step_len = step_len.min((2.0 * self.limits.max_decel * to_target.length()).sqrt() * dt);
        }
        let aim = self.keep_right(t, target, around) - self.position;
        let dir = if aim.length() > 0.0 {
            aim / aim.length()
        } else {
            Vector::new(self.heading.cos(), self.heading.sin())
        };
        let yielding = self.yield_velocity(t, dir, around);
        let preferred =
            yielding.unwrap_or_else(|| dir * (step_len / dt.max(1e-9) * self.regulated(dir)));
        self.intent = Some(preferred);
        let planes = self.robot_planes(dt, around);
        let velocity = orca::solve(&planes, preferred, self.speed);
        let threat = assess(self.position, velocity, &tracks, self.morphin.settings());
        let step = self.position + velocity * dt;
        // Within the clearance already (a start by a wall, pushed by a robot): on, as long as
        // the step comes no closer than the level it is at.
        let step_free = self.map.segment_clear(self.position, step, self.level())
            && self.promise_kept(velocity, dt);
        match threat {
            Threat::Clear | Threat::EarlyWarning if step_free => {
                self.drive_velocity(velocity, dt);
                self.note_progress(t);
                // Under way, a base turns towards the velocity ORCA leaves it; yielding, it
                // backs away.
                self.may_reverse = yielding.is_some();
                let deviated = (velocity - preferred).length() > 0.05 * self.speed;
                self.mode = if yielding.is_some() {
                    RobotMode::Yielding
                } else if deviated {
                    RobotMode::Avoiding
                } else if threat == Threat::Clear {
                    RobotMode::Following
                } else {
                    RobotMode::EarlyWarning
                };
            }
            _ => self.avoid(t, dt, target, &tracks, &planes, velocity),
        }
        self.note_slowness(t);
    }
}

/// `a` in (-π, π].
fn wrap(a: f64) -> f64 {
    let r = a.rem_euclid(std::f64::consts::TAU);
    if r > std::f64::consts::PI {
        r - std::f64::consts::TAU
    } else {
        r
    }
}

/// One tick of `driver` in closed loop with the motion model its base follows (what the
/// simulator does with its command): decides at `t`, moves to `t + dt`, observes. Returns the
/// state at `t + dt`.
pub fn simulate_tick(
    driver: &mut Driver,
    t: f64,
    dt: f64,
    around: &Around,
    fresh: bool,
) -> RobotState {
    if driver.odometry_stamp.is_none() {
        driver.odometry_stamp = Some(t);
    }
    let (cmd, _) = driver.step(t, dt, around, fresh);
    // A command acts at once here: a driver told of no latency.
    let (pose, twist) = motion::step(driver.pose(), driver.twist, Some(cmd), &driver.limits, dt);
    driver.observe_pose(t + dt, pose, twist);
    driver.state(t + dt)
}

/// Drives `waypoints` at the robot's speed within its limits with no movers, from fleet time
/// 0 until arrival or `until`: the positions at every tick, starting with the start. Table
/// 5's "initial path".
pub fn drive_without_avoiding(
    robot: &Robot,
    scenario: &Scenario,
    waypoints: &[Point],
    clearance: Option<f64>,
    until: f64,
) -> Vec<(f64, Point)> {
    let mut driver = Driver::new(robot, scenario, DriverSettings::default());
    driver.set_path(waypoints, clearance);
    let dt = scenario.clock.step;
    let mut out = vec![(0.0, robot.start)];
    let mut k = 0u64;
    while !driver.arrived() && (k as f64) * dt < until {
        let t = k as f64 * dt;
        let s = simulate_tick(&mut driver, t, dt, &Around::default(), true);
        out.push((s.stamp, s.position));
        k += 1;
    }
    out
}
