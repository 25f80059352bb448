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
//! that robot's way (off it, not ahead on it) and waits, as a robot under way, until for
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

use map::CollisionWorld;
use map::motion::{self, Kinematics, Limits, Pose, Twist};
use map::to_vector;
use parry2d_f64::math::Vector;
use proto::msg::{Odometry, PROTOCOL_VERSION, RobotMode, RobotState};
use proto::{BaseModel, Point, Robot, Scenario};
use std::collections::VecDeque;

use crate::lanes::{LANE_HOLD, Lane};
use crate::morphin::{Arc, Morphin, Motion, Mover, Steer, Threat, assess};
use crate::movers::{Around, Peer};
use crate::orca::{self, HalfPlane, Neighbour};

/// The share of its first path's margin from static obstacles a robot promises to keep:
/// half, and a twentieth for the distance between the points its checks look at.
pub const PROMISE: f64 = 0.55;

/// How many σ of its pose's error a robot wants between where it believes it is and its
/// promise before it drives at full speed ([`Driver::regulated`]).
const REGULATE_SIGMAS: f64 = 3.0;

/// The least share of its speed a robot slows to for the error of its pose (above the
/// quarter under which the deadlock breaker counts it as making no progress).
const REGULATED_MIN: f64 = 0.35;

/// The tick a motion all round is judged over for the promise when no tick is at hand.
const TICK: f64 = 0.1;

/// The most commands kept for predicting where the base will be ([`Driver::predict`]).
const MAX_PENDING: usize = 64;

/// Below this share of its top speed a base counts as stopped (it may reverse).
const STOPPED: f64 = 0.02;

/// The step (s) of the roll-out a command is checked by ([`Driver::can_stop_after`]).
const ROLLOUT_STEP: f64 = 0.05;

/// The most steps of a roll-out (a stop from any speed a robot is given takes fewer).
const ROLLOUT_MAX: usize = 200;

/// Headings of the escape fan, all round.
const ESCAPE_ARCS: usize = 24;

/// τ of ORCA against a robot that has arrived, at most (seconds).
const STANDING_HORIZON: f64 = 1.0;

/// Beyond the gap robots under way keep, how far out of their way a robot making way goes.
const MAKE_WAY_SPARE: f64 = 0.15;

/// A robot that stays within this fraction of the way its speed covers in `yield_after`
/// seconds of one place, for that long, is stuck whatever speed it wants.
const ROCKING: f64 = 0.05;

/// How much closer to its target key point a robot must get to count as making progress.
pub const PROGRESS: f64 = 1.0;

/// Seconds without [`PROGRESS`] among robots under way before it plans round them
/// ([`Driver::wants_replan`]).
pub const KNOT_AFTER: f64 = 15.0;

/// Under this fraction of its speed a robot is slow: stuck, when it wants no more
/// ([`Driver::stuck`]); part of a knot, when it is another ([`Driver::knot`]).
const SLOW: f64 = 0.25;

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
    fn predict(&mut self, stamp: f64, pose: Pose, twist: Twist) -> (Pose, Twist) {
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
    fn ramp_from(&self, setpoint: Twist, twist: Twist) -> Twist {
        if self.base.motor_lag > 0.0 {
            setpoint
        } else {
            twist
        }
    }

    /// What its margins grow by for the error of its pose: twice the σ its odometry reports
    /// or it is told (the larger), at most half the path's clearance (the other half is the
    /// promise, [`Driver::floor`]).
    fn uncertainty(&self) -> f64 {
        let whole = self.promised.unwrap_or(self.keep);
        (2.0 * self.pose_sigma())
            .min(whole - self.promise())
            .max(0.0)
    }

    /// The margin from static obstacles it promises to keep: [`PROMISE`] of its first path's
    /// (half, and a little for the steps between its checks).
    fn promise(&self) -> f64 {
        PROMISE * self.promised.unwrap_or(self.keep)
    }

    /// The σ of its position: reported by its odometry or told, the larger.
    pub fn pose_sigma(&self) -> f64 {
        self.base.pose_sigma.max(self.reported_sigma)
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
        (s.window_radius + self.radius).max(
            2.0 * self.speed * self.settings.robot_horizon + self.radius + self.settings.separation,
        )
    }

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

    /// The robots of a knot it is caught in, to plan round: when it is crowded, those under
    /// way within its rolling window and in sight that move at less than [`SLOW`] of its
    /// speed; none otherwise.
    pub fn knot(&self, around: &Around) -> Vec<Mover> {
        if !self.crowded {
            return Vec::new();
        }
        around
            .robots
            .iter()
            .filter(|p| {
                p.under_way()
                    && p.mover.velocity.length() < SLOW * self.speed
                    && self.in_window(p)
                    && self.map.in_sight(self.position, p.mover.position)
            })
            .map(|p| p.mover)
            .collect()
    }

    /// Whether robot `p`'s body reaches into its rolling window.
    fn in_window(&self, p: &Peer) -> bool {
        let window = self.morphin.settings().window_radius;
        (p.mover.position - self.position).length() - p.mover.radius <= window + self.radius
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

    /// Its cruise speed.
    pub fn speed(&self) -> f64 {
        self.speed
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

    /// The share of its speed the robot cruises at along `dir` (a unit vector: the way to its
    /// key point) for the error of its pose: all of it while
    /// [`REGULATE_SIGMAS`] σ fit between the margin where it believes it is and its promise,
    /// less as they do not (down to [`REGULATED_MIN`]), as Nav2's regulated pure pursuit
    /// slows by obstacles. Odometry's error grows with the way driven between localisation
    /// fixes (slip, drift) and a prediction's with speed: a robot that is slower where the
    /// margin is tight is where it believes, and a fix moves it less. Only the cruise is
    /// slowed: an escape, an arc or a yield was chosen at its speed for what it avoids (a
    /// slowed escape left a robot rocking by a wall for good).
    fn regulated(&self, dir: Vector) -> f64 {
        let sigma = self.pose_sigma();
        if sigma <= 0.0 {
            return 1.0;
        }
        // Where it is and where it will be within the second ahead, at full speed along its
        // way `dir`: it slows before the tight spot, not in it.
        let ahead = dir * self.speed;
        let tightest = [0.5, 1.0]
            .into_iter()
            .map(|s| self.margin_at(self.position + ahead * s))
            .fold(self.margin_here(), f64::min);
        let room = tightest - self.promise();
        (room / (REGULATE_SIGMAS * sigma)).clamp(REGULATED_MIN, 1.0)
    }

    /// With motors that lag, `cmd` (ramped from `from`) asks for no way against the one the
    /// base still moves: it first brakes to a stop. A lagging base told to reverse crosses
    /// zero at the pace it was braking at, its speed rising the other way up to twice as
    /// fast as its acceleration allows.
    fn no_reversal_under_way(&self, cmd: Twist, from: Twist, dt: f64) -> Twist {
        let moving = self.twist.forward.hypot(self.twist.left);
        let against = cmd.forward * self.twist.forward + cmd.left * self.twist.left < 0.0;
        if self.base.motor_lag <= 0.0 || !against || moving <= STOPPED * self.limits.speed {
            return cmd;
        }
        let stop = Twist {
            angular: cmd.angular,
            ..Twist::ZERO
        };
        self.limits.reach(from, stop, dt)
    }

    /// A command that brakes at `max_decel` and asks for the turn rate `angular`: from the
    /// twist the base has reached or from the last command, whichever is slower. Motors that
    /// lag are behind their commands: braked from the twist they reached, every command
    /// would ask for little less than they do, and they would slow at a fraction of their
    /// limit; from a command that a blocked base never reached, it would speed up.
    fn brake(&self, angular: f64, dt: f64) -> Twist {
        let wanted = Twist {
            angular,
            ..Twist::ZERO
        };
        let reached = self.limits.reach(self.twist, wanted, dt);
        let commanded = self.limits.reach(self.last_command, wanted, dt);
        let speed = |t: Twist| t.forward.hypot(t.left);
        if speed(commanded) < speed(reached) {
            commanded
        } else {
            reached
        }
    }

    /// Whether, driving `cmd` for `dt` and then braking to a stop, the robot keeps its
    /// [`Driver::floor`] from every static obstacle: the braking distance at its speed is
    /// part of the margin ahead. The base is rolled out as it will move, not along a straight
    /// line: from its (predicted) pose and twist, through its motors' first-order lag towards
    /// `cmd`, then asked for a stop within its limits (speed falling at `max_decel`, turn
    /// rate at `max_yaw_accel`), so that a base turning round an obstacle, which curves on
    /// while it brakes, is judged on the arc it will sweep.
    fn can_stop_after(&self, cmd: Twist, dt: f64) -> bool {
        let floor = self.floor();
        let tau = self.base.motor_lag;
        let (mut pose, mut twist, mut asked) = (self.pose(), self.twist, cmd);
        let mut from = self.position;
        let h = ROLLOUT_STEP;
        let brake_time = self
            .twist
            .forward
            .abs()
            .max(self.twist.left.abs())
            .max(cmd.forward.abs())
            / self.limits.max_decel.max(1e-9);
        let steps = ((dt + brake_time + 4.0 * tau) / h)
            .ceil()
            .min(ROLLOUT_MAX as f64) as usize;
        for k in 0..steps.max(1) {
            if k as f64 * h >= dt - 1e-9 {
                asked = self.limits.reach(asked, Twist::ZERO, h);
            }
            twist = motion::lag(twist, asked, h, tau);
            pose = motion::integrate(pose, twist, h);
            let to = Vector::new(pose.x, pose.y);
            if !self.map.segment_clear(from, to, floor) {
                return false;
            }
            from = to;
        }
        true
    }

    /// Whether going straight to `at` and braking there from velocity `v` keeps the
    /// [`Driver::floor`] from every static obstacle.
    fn stops_clear(&self, at: Vector, v: Vector) -> bool {
        let speed = v.length();
        // Motors that lag (time constant τ) brake later: about v·τ farther.
        let braking =
            speed * speed / (2.0 * self.limits.max_decel.max(1e-9)) + speed * self.base.motor_lag;
        let stop = if speed > 1e-9 {
            at + v / speed * braking
        } else {
            at
        };
        let floor = self.floor();
        self.map.segment_clear(self.position, at, floor) && self.map.segment_clear(at, stop, floor)
    }

    /// Whether driving `v` for a tick and braking after keeps the [`Driver::floor`]: what a
    /// motion chosen over a longer horizon (an escape, a step out of the way, judged against
    /// the radius alone) must keep at once.
    fn promise_kept(&self, v: Vector, dt: f64) -> bool {
        self.stops_clear(self.position + v * dt, v)
    }

    /// At its goal, a robot still steps out of a mover's way, and out of the way of robots
    /// under way that it holds up; it comes back after.
    fn step_aside(&mut self, t: f64, dt: f64, around: &Around, fresh: bool) {
        if !fresh {
            return;
        }
        let planes = self.robot_planes(dt, around);
        let admit = |v: Vector| planes.iter().all(|p| p.violation(v) <= 1e-6);
        if !around.tracks.is_empty() {
            let tracks = self.inflate(&around.tracks);
            if let Some(v) = self.out_of_sweep(&tracks, &admit) {
                self.drive_velocity(v, dt);
                self.mode = RobotMode::Avoiding;
                self.target = self.path.len() - 1;
                self.stall = None;
                return;
            }
        }
        let (ids, ways) = self.ways(around, true);
        let others = self.robot_planes(dt, &around.without(&ids));
        let clear = |v: Vector| others.iter().all(|p| p.violation(v) <= 1e-6);
        if let Some(v) = self.out_of_ways(&ways, &self.bodies(around), &clear) {
            self.drive_velocity(v, dt);
            self.mode = RobotMode::Avoiding;
            self.target = self.path.len() - 1;
            self.stall = None;
            self.making_way_until = t + self.settings.yield_after;
        }
    }

    /// Making way (it had arrived): keeps out of the way of the robots it holds up, and
    /// stands where it is, until for `yield_after` seconds none is held up by it or in its
    /// way back; then it goes back to its goal. Whether it is still making way.
    fn make_way(&mut self, t: f64, dt: f64, around: &Around) -> bool {
        // Once under way, it keeps ahead of them (they are no longer held up).
        let (ids, ways) = self.ways(around, false);
        if !ways.is_empty() || self.way_back_taken(around) {
            self.making_way_until = t + self.settings.yield_after;
        }
        if t >= self.making_way_until {
            return false;
        }
        // Their ways are kept out of by the two bodies and the standing gap; ORCA, which
        // would hold it in front of them, goes for the other robots only.
        let planes = self.robot_planes(dt, &around.without(&ids));
        let admit = |v: Vector| planes.iter().all(|p| p.violation(v) <= 1e-6);
        match self.out_of_ways(&ways, &self.bodies(around), &admit) {
            Some(v) => self.drive_velocity(v, dt),
            // Still in their way with no motion out of it: the robots' own rules (ORCA, the
            // deadlock breaker) take it from here, as for any robot under way.
            None if !ways.is_empty() => return false,
            None => self.wanted = Vector::ZERO,
        }
        self.mode = RobotMode::Avoiding;
        self.stall = None;
        true
    }

    /// The robots around as they move now, each as wide as the two bodies and
    /// [`MAKE_WAY_SPARE`]: what a robot making way never comes closer to.
    fn bodies(&self, around: &Around) -> Vec<Mover> {
        around
            .robots
            .iter()
            .map(|p| Mover {
                radius: p.mover.radius + self.radius + MAKE_WAY_SPARE,
                ..p.mover
            })
            .collect()
    }

    /// Whether a robot under way is on its way back to its goal (closer to the segment than
    /// the two robots and the gap robots keep).
    fn way_back_taken(&self, around: &Around) -> bool {
        around.robots.iter().filter(|p| p.under_way()).any(|p| {
            let d = map::shape::point_segment_distance(p.mover.position, self.position, self.goal);
            d < p.mover.radius + self.radius + self.settings.separation
        })
    }

    /// The ways of the robots under way near it (their way reaches it within the horizon),
    /// only those held up (slower than half what they want) when `held`: each as a mover
    /// going where it wants to, as wide as the two robots and the gap robots under way keep
    /// (a robot making way is under way), and [`MAKE_WAY_SPARE`].
    fn ways(&self, around: &Around, held: bool) -> (Vec<String>, Vec<Mover>) {
        around
            .robots
            .iter()
            .filter(|p| p.under_way())
            .filter_map(|p| {
                let want = p.intent?;
                // Near enough that its way reaches this robot within the horizon.
                let near = p.mover.radius
                    + self.radius
                    + self.standing_gap()
                    + want.length() * self.morphin.settings().horizon;
                let slow = p.mover.velocity.length() < 0.5 * want.length();
                (want.length() > 0.05
                    && (slow || !held)
                    && (p.mover.position - self.position).length() <= near)
                    .then(|| {
                        let way = Mover {
                            position: p.mover.position,
                            velocity: want,
                            radius: p.mover.radius
                                + self.radius
                                + self.settings.separation
                                + MAKE_WAY_SPARE,
                        };
                        (p.id.clone(), way)
                    })
            })
            .unzip()
    }

    /// When it stands in `ways` (within the horizon): the velocity, all round at cruise or
    /// half speed, free of static obstacles over the horizon, admitted by `admit` and coming
    /// no closer to `bodies` (the robots as they move now) than they are, that keeps farther
    /// from the ways than standing still and ends farthest from them.
    fn out_of_ways(
        &self,
        ways: &[Mover],
        bodies: &[Mover],
        admit: &impl Fn(Vector) -> bool,
    ) -> Option<Vector> {
        let still = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, ways);
        if ways.is_empty() || still >= 0.0 {
            return None;
        }
        // Never towards a robot as it moves now, whatever it wants.
        let near = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, bodies)
            .min(0.0);
        let horizon = self.morphin.settings().horizon;
        let mut best: Option<(f64, Vector)> = None;
        for v in self.free_motions(admit) {
            if self.morphin.sweep_clearance(self.position, v, bodies) < near - 1e-9 {
                continue;
            }
            // Among the motions that keep farther from their ways than standing still
            // does, the one that ends farthest from them: off their way, not ahead of
            // them on it.
            let g = self.morphin.sweep_clearance(self.position, v, ways);
            if g <= still + 0.05 {
                continue;
            }
            let end = ways
                .iter()
                .map(|m| {
                    let gap = self.position + v * horizon - (m.position + m.velocity * horizon);
                    gap.length() - m.radius
                })
                .fold(f64::INFINITY, f64::min);
            if best.is_none_or(|(e, _)| end > e) {
                best = Some((end, v));
            }
        }
        best.map(|(_, v)| v)
    }

    /// The last step, straight onto the goal, unless something is in the way: whether it
    /// took it (arrived, or braking onto the goal).
    fn last_step(&mut self, t: f64, dt: f64, around: &Around) -> bool {
        let d_c = self.morphin.settings().collision_distance;
        let to_goal = self.goal - self.position;
        if to_goal.length() > (self.speed * dt).max(self.settings.arrive_tolerance) {
            return false;
        }
        let robots_clear = around.robots.iter().all(|p| {
            (p.mover.position - self.goal).length() - p.mover.radius - self.radius
                >= self.settings.separation
        });
        let within = to_goal.length() <= self.settings.arrive_tolerance;
        if !robots_clear {
            // A robot stands at its goal (in lifelong traffic a task's place may be where
            // another waits): within the tolerance it has arrived where it is, once it can
            // stop; it never steps onto the goal through that robot.
            if within && self.velocity.length() <= self.limits.max_decel * dt + 1e-9 {
                self.halt(RobotMode::Arrived);
                return true;
            }
            return false;
        }
        let clear = around
            .tracks
            .iter()
            .all(|m| (m.position - self.goal).length() - m.radius - self.radius >= d_c);
        // Within the tolerance it takes its goal beside a mover that stays where it is,
        // not in front of one that comes at it.
        let nothing_coming = || {
            let tracks = self.inflate(&around.tracks);
            let still = self
                .morphin
                .sweep_clearance(self.goal, Vector::ZERO, &tracks);
            let now = tracks
                .iter()
                .map(|m| (m.position - self.goal).length() - m.radius)
                .fold(f64::INFINITY, f64::min);
            still >= d_c || still >= now - 1e-6
        };
        if clear || (within && nothing_coming()) {
            // Arrived once it is there and can stop within the tick; until then it
            // brakes onto the goal.
            if within && self.velocity.length() <= self.limits.max_decel * dt + 1e-9 {
                self.halt(RobotMode::Arrived);
            } else {
                self.drive_to(self.goal, dt);
                self.mode = RobotMode::Following;
                self.note_progress(t);
            }
            return true;
        }
        false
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

    /// The lane rule ([`crate::lanes`]): the point to head for instead of `target`, beside it
    /// on the right while robots come towards it and for [`LANE_HOLD`] seconds after; not
    /// within two seconds of travel of its goal, where it must arrive.
    fn keep_right(&mut self, t: f64, target: Vector, around: &Around) -> Vector {
        let to_target = target - self.position;
        if to_target.length() <= 1e-9
            || (self.goal - self.position).length() <= LANE_HOLD * self.speed
        {
            return target;
        }
        let lane = Lane {
            position: self.position,
            dir: to_target / to_target.length(),
            radius: self.radius,
            look: self.settings.robot_horizon * self.speed,
            separation: self.settings.separation,
            speed: self.speed,
        };
        if lane.oncoming(&around.robots, |q| self.map.in_sight(self.position, q)) {
            self.right_until = t + LANE_HOLD;
        }
        if t >= self.right_until {
            return target;
        }
        let keep = self.keep.min(self.level());
        lane.aim(target, |from, to| {
            self.margin_at(from) >= keep
                && self.margin_at(to) >= keep
                && self.map.segment_clear(self.position, to, keep)
        })
    }

    /// Whether it gets anywhere: slow (under a quarter of its speed, wanting no more), or
    /// rocking (staying near one place, however fast it wants to go: face to face with
    /// another in an aisle, a robot swings between two escapes every tick).
    fn note_slowness(&mut self, t: f64) {
        if self.velocity.length().max(self.wanted.length()) < SLOW * self.speed {
            self.slow_since.get_or_insert(t);
        } else {
            self.slow_since = None;
        }
        if self.rocking_since.is_none()
            || (self.position - self.rocking_from).length() > self.rocking()
        {
            self.rocking_since = Some(t);
            self.rocking_from = self.position;
        }
    }

    /// Whether it has been slow or rocking for `yield_after` seconds.
    fn stuck(&self, t: f64) -> bool {
        let long =
            |since: Option<f64>| since.is_some_and(|s| t - s >= self.settings.yield_after - 1e-9);
        long(self.slow_since)
            || (long(self.rocking_since)
                && (self.position - self.rocking_from).length() <= self.rocking())
    }

    /// How near one place a robot that is rocking stays ([`ROCKING`]).
    fn rocking(&self) -> f64 {
        ROCKING * self.speed * self.settings.yield_after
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

    /// The margins tried from static obstacles, largest first: the path's clearance, the
    /// [`Driver::promise`] (and the [`Driver::uncertainty`] of its pose), and the
    /// [`Driver::floor`] when that is less.
    fn margins(&self) -> [f64; 3] {
        let promise = (self.promise() + self.uncertainty()).min(self.keep);
        [self.keep, promise, self.floor().min(promise)]
    }

    /// The least margin from static obstacles it ever keeps, the promise of its clearance:
    /// half the path's (escapes, braking and making way may spend the other half, not more),
    /// grown by the [`Driver::uncertainty`] of its pose, so that it holds where the robot
    /// really is; or, when it is closer already (it started there, or was put there), the
    /// margin it has where it is: never closer than that.
    fn floor(&self) -> f64 {
        (self.promise() + self.uncertainty()).min(self.margin_here())
    }

    /// The margin beyond its radius the robot has where it is, up to the path's clearance:
    /// to the nearest static obstacle and to the bounds, a hair less (so that a step that
    /// keeps it is free).
    fn level(&self) -> f64 {
        self.margin_here().min(self.keep)
    }

    /// The margin beyond its radius the robot has where it is, to the nearest static
    /// obstacle and to the bounds, a hair less.
    fn margin_here(&self) -> f64 {
        self.margin_at(self.position)
    }

    /// The margin beyond its radius the robot would have at `p`, as [`Driver::margin_here`].
    fn margin_at(&self, p: Vector) -> f64 {
        let (lo, hi) = self.map.free_bounds();
        let bounds = (p.x - lo.x).min(hi.x - p.x).min(p.y - lo.y).min(hi.y - p.y);
        let obstacles = self.map.clearance(p) - self.radius;
        (obstacles.min(bounds) - 1e-6).max(0.0)
    }

    /// The tracks with their radii grown by this robot's radius and the margin.
    fn inflate(&self, tracks: &[Mover]) -> Vec<Mover> {
        tracks
            .iter()
            .map(|m| Mover {
                radius: m.radius + self.radius + self.settings.margin,
                ..*m
            })
            .collect()
    }

    /// ORCA's half-planes for the robots around. A robot that has arrived stays where it is:
    /// it is avoided like a static obstacle, with the static clearance
    /// ([`Driver::standing_gap`]) and over a horizon of [`STANDING_HORIZON`] at most (avoided
    /// over the full horizon it would slow this robot to a crawl metres away from it in a
    /// narrow aisle; in RVO2 too obstacles have their own shorter horizon).
    fn robot_planes(&self, dt: f64, around: &Around) -> Vec<HalfPlane> {
        let neighbour = |p: &Peer| Neighbour {
            position: p.mover.position,
            velocity: p.mover.velocity,
            radius: p.mover.radius
                + if p.mode == RobotMode::Arrived {
                    self.standing_gap()
                } else {
                    self.settings.separation
                },
            share: if p.cooperates() { 0.5 } else { 1.0 },
        };
        let (standing, moving): (Vec<&Peer>, Vec<&Peer>) = around
            .robots
            .iter()
            .partition(|p| p.mode == RobotMode::Arrived);
        // Its pose's error counts as body: each robot adds its own.
        let radius =
            self.radius + self.tracking_error(dt) + (2.0 * self.pose_sigma()).min(self.radius);
        let planes = |peers: Vec<&Peer>, horizon: f64| {
            let neighbours: Vec<Neighbour> = peers.into_iter().map(neighbour).collect();
            orca::half_planes(
                self.position,
                self.velocity,
                radius,
                &neighbours,
                horizon,
                dt,
            )
        };
        let mut all = planes(moving, self.settings.robot_horizon);
        all.extend(planes(
            standing,
            self.settings.robot_horizon.min(STANDING_HORIZON),
        ));
        // And never closer to any of them than it can stop from, should it stop at once.
        let braking = orca::Braking {
            decel: self.limits.max_decel,
            reaction: 2.0 * dt + self.base.motor_lag,
        };
        let body = self.radius + (2.0 * self.pose_sigma()).min(self.radius);
        all.extend(around.robots.iter().filter_map(|p| {
            let b = Neighbour {
                radius: p.mover.radius,
                ..neighbour(p)
            };
            orca::braking_plane(self.position, body, &b, braking, self.speed)
        }));
        all
    }

    /// The deadlock breaker: after `yield_after` seconds slow or rocking ([`Driver::stuck`]),
    /// with robots of higher priority (closer to their goals; on a tie the smaller id) under
    /// way within its rolling window (stopped ones too, not those that arrived), the velocity with which this robot gives way: half speed, away
    /// from them and to the right of its way `dir`, for `yield_after` seconds or until none
    /// is near. `None`: it goes on.
    fn yield_velocity(&mut self, t: f64, dir: Vector, around: &Around) -> Option<Vector> {
        let stuck = self.stuck(t);
        if t >= self.yield_until && !stuck {
            return None;
        }
        let mine = ((self.goal - self.position).length(), self.id.as_str());
        let mut away = Vector::ZERO;
        let mut any = false;
        for p in &around.robots {
            let gap = p.mover.position - self.position;
            // A robot that stopped because every motion failed is still under way: two of
            // them face to face would otherwise wait for each other for good.
            // Nor is a robot behind a wall in its way (a robot in the next aisle, closer to
            // its goal, would make it back off from its own for nothing).
            if !self.in_window(p)
                || !p.under_way()
                || !self.map.in_sight(self.position, p.mover.position)
            {
                continue;
            }
            let theirs = (p.to_goal, p.id.as_str());
            let higher =
                theirs.0 < mine.0 - 1e-9 || (theirs.0 <= mine.0 + 1e-9 && theirs.1 < mine.1);
            if higher {
                any = true;
                if gap.length() > 1e-9 {
                    away -= gap / gap.length();
                }
            }
        }
        if !any {
            self.yield_until = t;
            return None;
        }
        if t >= self.yield_until {
            self.yield_until = t + self.settings.yield_after;
        }
        let right = Vector::new(dir.y, -dir.x);
        let way = away + right * 0.5;
        let way = if way.length() > 1e-9 {
            way / way.length()
        } else {
            right
        };
        Some(way * (self.speed * 0.5))
    }

    /// Steps 5–6: the best arc of the fan (at cruise speed, else at half speed) among those
    /// the robots' half-planes admit, or the ORCA velocity itself; first keeping the
    /// clearance, then the radius only. Failing that an escape all round; else stop.
    fn avoid(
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
    fn fan(&self, speed: f64, dt: f64) -> Vec<Steer> {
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
    fn braking_fan(&self, dt: f64) -> Vec<Steer> {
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
    fn ramp(&self, speed: f64, dt: f64) -> (f64, f64) {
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
    fn drive_arc(&mut self, arc: &Arc, dt: f64) {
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

    /// Every forward arc collides: an arc all round (turning away, reversing) that is free
    /// by the same rule (the robots' half-planes violated no more than `allowed`); else, when
    /// the walls leave no such motion, the free one that violates them least, if that is
    /// little; else the motion that keeps farthest from the movers' predicted sweeps, when it
    /// keeps farther than standing still; else stop.
    fn escape(
        &mut self,
        t: f64,
        dt: f64,
        target: Vector,
        tracks: &[Mover],
        violation: &impl Fn(Vector) -> f64,
        allowed: f64,
    ) {
        let all_round: Vec<f64> = (0..ESCAPE_ARCS)
            .map(|i| wrap(std::f64::consts::TAU * i as f64 / ESCAPE_ARCS as f64))
            .collect();
        let admit = |v: Vector| violation(v) <= allowed;
        if self.escape_arc(t, dt, target, tracks, &all_round, &admit) {
            return;
        }
        // ORCA knows no walls: two robots face to face in an aisle, inside the gap they keep,
        // may each be asked to make room towards its own wall. The free motion that asks
        // least of the half-planes then goes, while that is well under half its speed.
        let floor = self
            .least_violation(target, tracks, &all_round, violation)
            .filter(|f| *f > allowed && *f < 0.5 * self.speed);
        if let Some(floor) = floor {
            let relaxed = |v: Vector| violation(v) <= floor + 1e-6;
            if self.escape_arc(t, dt, target, tracks, &all_round, &relaxed) {
                return;
            }
        }
        match self.out_of_sweep(tracks, &admit) {
            Some(v) => {
                self.drive_velocity(v, dt);
                self.mode = RobotMode::Avoiding;
            }
            None => self.halt(RobotMode::Stopped),
        }
        self.note_progress(t);
    }

    /// The escape's arcs (headings `all_round` from its own), at cruise, half and quarter
    /// speed: in a cluttered map nothing may be free for a whole horizon at cruise speed, and
    /// a quarter of it is a short step out of a corner. Whether it took one.
    fn escape_arc(
        &mut self,
        t: f64,
        dt: f64,
        target: Vector,
        tracks: &[Mover],
        all_round: &[f64],
        admit: &impl Fn(Vector) -> bool,
    ) -> bool {
        for speed in [self.speed, self.speed * 0.5, self.speed * 0.25] {
            let motion = self.motion(speed);
            if let Some(arc) = self.morphin.decide_among(
                &motion,
                all_round
                    .iter()
                    .map(|b| Steer::straight(self.heading + b, speed)),
                target,
                tracks,
                &self.map,
                0.0,
                |s: &Steer| admit(s.velocity_at(0.0)) && self.promise_kept(s.velocity_at(0.0), dt),
            ) {
                self.advance(arc.heading, arc.speed * dt, dt);
                self.arc = Some(arc.end);
                self.mode = RobotMode::Avoiding;
                self.note_progress(t);
                return true;
            }
        }
        false
    }

    /// The least `violation` of the robots' half-planes among the escape's straight motions
    /// that are free of static obstacles and movers over the horizon.
    fn least_violation(
        &self,
        target: Vector,
        tracks: &[Mover],
        all_round: &[f64],
        violation: &impl Fn(Vector) -> f64,
    ) -> Option<f64> {
        let mut least: Option<f64> = None;
        for speed in [self.speed, self.speed * 0.5, self.speed * 0.25] {
            let motion = self.motion(speed);
            for b in all_round {
                let steer = Steer::straight(self.heading + b, speed);
                let arc = self
                    .morphin
                    .evaluate_steer(&motion, &steer, target, tracks, &self.map, 0.0);
                if arc.score.is_finite() && self.promise_kept(steer.velocity_at(0.0), TICK) {
                    let v = violation(steer.velocity_at(0.0));
                    least = Some(least.map_or(v, |l: f64| l.min(v)));
                }
            }
        }
        least
    }

    /// When standing still would leave the robot inside a mover's predicted sweep (closer
    /// than d_c): the velocity, all round at cruise or half speed, free of static obstacles
    /// over the horizon and admitted by `admit`, that keeps farthest from the movers, if it
    /// keeps farther than standing still. `None`: standing still is safe, or the best there is.
    fn out_of_sweep(&self, tracks: &[Mover], admit: &impl Fn(Vector) -> bool) -> Option<Vector> {
        let d_c = self.morphin.settings().collision_distance;
        let still = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, tracks);
        if still >= d_c {
            return None;
        }
        let mut best: Option<(f64, Vector)> = None;
        for v in self.free_motions(admit) {
            let g = self.morphin.sweep_clearance(self.position, v, tracks);
            if best.is_none_or(|(bg, _)| g > bg) {
                best = Some((g, v));
            }
        }
        best.filter(|(g, _)| *g > still + 0.1).map(|(_, v)| v)
    }

    /// The velocities all round (from its heading, [`ESCAPE_ARCS`] of them) at cruise and
    /// half speed that `admit` admits and that are free of static obstacles over the horizon.
    fn free_motions<'a>(
        &'a self,
        admit: &'a impl Fn(Vector) -> bool,
    ) -> impl Iterator<Item = Vector> + 'a {
        let horizon = self.morphin.settings().horizon;
        [self.speed, self.speed * 0.5]
            .into_iter()
            .flat_map(move |speed| {
                (0..ESCAPE_ARCS).filter_map(move |i| {
                    let h = self.heading + std::f64::consts::TAU * i as f64 / ESCAPE_ARCS as f64;
                    let v = Vector::new(h.cos(), h.sin()) * speed;
                    let free = admit(v)
                        && self
                            .map
                            .segment_free(self.position, self.position + v * horizon)
                        && self.promise_kept(v, TICK);
                    free.then_some(v)
                })
            })
    }

    fn motion(&self, speed: f64) -> Motion {
        Motion {
            position: self.position,
            heading: self.heading,
            speed,
        }
    }

    /// Wants `velocity` this tick.
    fn drive_velocity(&mut self, velocity: Vector, _dt: f64) {
        self.wanted = velocity;
    }

    /// Wants to go `length` along `heading` this tick.
    fn advance(&mut self, heading: f64, length: f64, dt: f64) {
        let dir = Vector::new(heading.cos(), heading.sin());
        self.wanted = if dt > 0.0 {
            dir * (length / dt)
        } else {
            Vector::ZERO
        };
    }

    /// Wants to be at `p` at the end of the tick, no faster than its speed and than it can
    /// brake to a stop on `p`.
    fn drive_to(&mut self, p: Vector, dt: f64) {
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

    fn halt(&mut self, mode: RobotMode) {
        self.wanted = Vector::ZERO;
        self.mode = mode;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn tracks(movers: &[Mover]) -> Around {
        Around {
            tracks: movers.to_vec(),
            robots: Vec::new(),
        }
    }

    fn peers(robots: Vec<Peer>) -> Around {
        Around {
            tracks: Vec::new(),
            robots,
        }
    }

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
        da.set_path(&[a.0, a.1], None);
        db.set_path(&[b.0, b.1], None);
        let mut min = f64::INFINITY;
        let mut t = 0.0;
        while !(da.arrived() && db.arrived()) {
            assert!(t < 200.0, "still not arrived: {da:?} {db:?}");
            let (pa, pb) = (da.as_peer(), db.as_peer());
            simulate_tick(&mut da, t, 0.1, &peers(vec![pb]), true);
            simulate_tick(&mut db, t, 0.1, &peers(vec![pa]), true);
            min = min.min((da.position() - db.position()).length() - 1.0);
            t += 0.1;
        }
        min
    }

    #[test]
    fn two_robots_head_on_pass_each_other() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([180.0, 100.0], [20.0, 100.0]),
        );
        assert!(min >= 0.25, "came within {min}");
    }

    #[test]
    fn two_robots_crossing_keep_their_distance() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([100.0, 20.0], [100.0, 180.0]),
        );
        assert!(min >= 0.25, "came within {min}");
    }

    /// `n` robots evenly on a circle, each driving to the opposite point, every one seeing
    /// all the others: (arrived, smallest gap between two robots, mean arrival time over the
    /// straight-line time).
    fn antipodal(n: usize, radius: f64) -> (usize, f64, f64) {
        antipodal_with(n, radius, DriverSettings::default())
    }

    fn antipodal_with(n: usize, radius: f64, settings: DriverSettings) -> (usize, f64, f64) {
        let c = 100.0 + radius;
        let mut text = format!("[world]\nbounds = [0.0, 0.0, {0}, {0}]\n", 2.0 * c);
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let (x, y) = (c + radius * a.cos(), c + radius * a.sin());
            text.push_str(&format!(
                "[[robots]]\nid = \"r{i:03}\"\nstart = [{x}, {y}]\ngoal = [{}, {}]\nspeed = 2.0\nradius = 0.5\n",
                2.0 * c - x,
                2.0 * c - y
            ));
        }
        let s = Scenario::from_toml(&text, "circle.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, settings.clone());
                d.set_path(&[r.start, r.goal()], None);
                d
            })
            .collect();
        let mut arrival = vec![None; n];
        let mut min = f64::INFINITY;
        let mut t = 0.0;
        while t < 4.0 * radius && arrival.iter().any(Option::is_none) {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for (i, d) in drivers.iter_mut().enumerate() {
                let others = all
                    .iter()
                    .enumerate()
                    .filter(|(j, p)| {
                        *j != i && (p.mover.position - d.position()).length() <= d.reach()
                    })
                    .map(|(_, p)| p.clone())
                    .collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            t += 0.1;
            for (i, d) in drivers.iter().enumerate() {
                if d.arrived() && arrival[i].is_none() {
                    arrival[i] = Some(t);
                }
                for e in &drivers[i + 1..] {
                    min = min.min((d.position() - e.position()).length() - 1.0);
                }
            }
        }
        let arrived: Vec<f64> = arrival.iter().flatten().copied().collect();
        let straight = 2.0 * radius / 2.0;
        let mean = arrived.iter().sum::<f64>() / arrived.len().max(1) as f64 / straight;
        (arrived.len(), min, mean)
    }

    #[test]
    fn a_symmetric_circle_of_robots_dissolves() {
        for n in [8, 16] {
            let (arrived, min, mean) = antipodal(n, 80.0);
            assert_eq!(arrived, n, "{n} robots: {arrived} arrived");
            assert!(min > 0.0, "{n} robots touched: {min}");
            assert!(
                mean <= 1.5,
                "{n} robots: mean time {mean} x the straight line"
            );
        }
    }

    #[test]
    #[ignore = "a tuning sweep: cargo test -p robot-agent tune -- --ignored --nocapture"]
    fn tune() {
        let env = |k: &str, d: f64| {
            std::env::var(k)
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(d)
        };
        let settings = DriverSettings {
            robot_horizon: env("TAU", 4.0),
            yield_after: env("YIELD", 2.0),
            separation: env("SEP", 0.5),
            ..DriverSettings::default()
        };
        for n in [16, 32, 64, 100] {
            let r = (1.8 * n as f64).max(80.0);
            let (arrived, min, mean) = antipodal_with(n, r, settings.clone());
            println!("n {n}: arrived {arrived}, min gap {min:.3}, time ratio {mean:.3}");
        }
    }

    #[test]
    fn the_deadlock_breaker_makes_the_lower_priority_robots_yield() {
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"a\"\nstart = [50.0, 50.0]\ngoal = [60.0, 50.0]\nspeed = 2.0\n\
             [[robots]]\nid = \"b\"\nstart = [52.0, 50.0]\ngoal = [30.0, 50.0]\nspeed = 2.0\n\
             [[robots]]\nid = \"c\"\nstart = [48.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 2.0\n";
        let s = Scenario::from_toml(text, "crowd.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, DriverSettings::default());
                d.set_path(&[r.start, r.goal()], None);
                d
            })
            .collect();
        let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
        let around = |i: usize| {
            peers(
                all.iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, p)| p.clone())
                    .collect(),
            )
        };
        let dir = Vector::new(1.0, 0.0);
        for (i, d) in drivers.iter_mut().enumerate() {
            // Not stalled yet: nobody yields.
            assert!(d.yield_velocity(0.0, dir, &around(i)).is_none());
            d.slow_since = Some(0.0);
        }
        // a is 10 from its goal, c 22, b 22: a goes on; b and c tie, and b (the smaller id)
        // goes before c.
        assert!(drivers[0].yield_velocity(2.5, dir, &around(0)).is_none());
        let b = drivers[1]
            .yield_velocity(2.5, dir, &around(1))
            .expect("b yields to a");
        let c = drivers[2]
            .yield_velocity(2.5, dir, &around(2))
            .expect("c yields");
        assert!((b.length() - 1.0).abs() < 1e-9 && (c.length() - 1.0).abs() < 1e-9);
        // c is left of a and b: it backs off to the left (away), and to its right a little.
        assert!(c.x < 0.0, "{c:?}");
        // Arrived robots are no one to yield to.
        drivers[0].mode = RobotMode::Arrived;
        let mut all_b = around(1);
        all_b.robots.retain(|p| p.id != "c");
        all_b.robots[0].mode = RobotMode::Arrived;
        assert!(drivers[1].yield_velocity(2.5, dir, &all_b).is_none());
    }

    #[test]
    fn a_robot_that_every_arc_fails_leaves_a_movers_sweep_rather_than_wait_in_it() {
        // A wall just ahead (every forward arc of 6 runs into it) and a mover coming fast from
        // behind: every arc, all round, comes within d_c of it, and standing still it would
        // drive into the robot. The robot moves out of its way (sideways) instead of stopping.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[53.0, 0.0], [60.0, 0.0], [60.0, 100.0], [53.0, 100.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [90.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "sweep.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(
            &[[50.0, 50.0], [50.0, 95.0], [90.0, 95.0], [90.0, 50.0]],
            None,
        );
        d.target = 3;
        let mover = Mover {
            position: Vector::new(40.0, 50.0),
            velocity: Vector::new(4.0, 0.0),
            radius: 1.0,
        };
        let st = simulate_tick(&mut d, 0.0, 0.1, &tracks(&[mover]), true);
        assert_eq!(st.mode, RobotMode::Avoiding, "{st:?}");
        // A unicycle heading east turns first, then drives out of the mover's way.
        let mut closest = f64::INFINITY;
        for k in 1..40 {
            let t = f64::from(k) * 0.1;
            let m = Mover {
                position: mover.position + mover.velocity * t,
                ..mover
            };
            simulate_tick(&mut d, t, 0.1, &tracks(&[m]), true);
            closest = closest.min((d.position() - m.position).length() - 1.5);
        }
        assert!(closest > 0.0, "the mover hit it: {closest}");
        assert!(
            (d.position().y - 50.0).abs() > 1.0,
            "moved aside: {:?}",
            d.position()
        );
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
    fn a_robot_caught_in_a_knot_plans_round_the_slow_robots_of_it() {
        let (_, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(10.0, 50.0);
        let peer = |x: f64, y: f64, v: f64, mode: RobotMode| Peer {
            id: format!("p{x}"),
            mover: Mover {
                position: Vector::new(x, y),
                velocity: Vector::new(v, 0.0),
                radius: 0.5,
            },
            mode,
            to_goal: 30.0,
            intent: None,
        };
        let around = peers(vec![
            peer(11.5, 50.0, 0.05, RobotMode::Avoiding),
            peer(10.0, 51.5, 0.0, RobotMode::Yielding),
            peer(8.5, 50.0, 1.5, RobotMode::Following),
            peer(10.0, 48.5, 0.0, RobotMode::Arrived),
        ]);
        d.crowded = true;
        d.stall = Some((0.0, 1, 80.0));
        assert!(!d.wants_replan(KNOT_AFTER - 1.0));
        assert!(d.wants_replan(KNOT_AFTER));
        let knot = d.knot(&around);
        let at: Vec<[f64; 2]> = knot.iter().map(|m| [m.position.x, m.position.y]).collect();
        assert_eq!(at, vec![[11.5, 50.0], [10.0, 51.5]]);
        d.crowded = false;
        assert!(d.knot(&around).is_empty());
    }

    #[test]
    fn a_robot_standing_at_its_goal_is_not_driven_into() {
        // Another robot (radius 0.5, as this one) has arrived 0.9 beyond the goal: stepping
        // onto the goal would touch it. The robot arrives short of it, within the
        // tolerance, never touching it.
        let (s, mut d) = open();
        d.set_path(&[[80.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(80.0, 50.0);
        let other = Peer {
            id: "r2".into(),
            mover: Mover {
                position: Vector::new(90.9, 50.0),
                velocity: Vector::ZERO,
                radius: 0.5,
            },
            mode: RobotMode::Arrived,
            to_goal: 0.0,
            intent: None,
        };
        let around = peers(vec![other.clone()]);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        while !d.arrived() && t < 60.0 {
            simulate_tick(&mut d, t, s.clock.step, &around, true);
            closest = closest.min((d.position() - other.mover.position).length() - 1.0);
            t += s.clock.step;
        }
        assert!(d.arrived(), "it arrives: {:?}", d.state(t));
        assert!(closest > 0.0, "it touched the robot at its goal: {closest}");
        assert!((d.position() - d.goal()).length() <= DriverSettings::default().arrive_tolerance);
    }

    #[test]
    fn an_arrived_robot_steps_out_of_a_movers_way_and_comes_back() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(90.0, 50.0);
        let st = simulate_tick(&mut d, 0.0, s.clock.step, &Around::default(), true);
        assert_eq!(st.mode, RobotMode::Arrived);
        // A mover drives along y = 50 over the goal, from the west at 1.5.
        let mut mover = Vector::new(75.0, 50.0);
        let mut t = 0.1;
        let mut left = false;
        let mut closest = f64::INFINITY;
        while t < 60.0 {
            let m = Mover {
                position: mover,
                velocity: Vector::new(1.5, 0.0),
                radius: 1.0,
            };
            let st = simulate_tick(&mut d, t, s.clock.step, &tracks(&[m]), true);
            left |= st.mode != RobotMode::Arrived;
            closest = closest.min((d.position() - mover).length() - 1.0);
            mover.x += 1.5 * s.clock.step;
            t += s.clock.step;
        }
        assert!(left, "it never moved off its goal");
        assert!(closest > 0.5, "the mover came within {closest}");
        assert!(d.arrived(), "back on its goal: {:?}", d.state(t));
        assert!((d.position() - d.goal()).length() <= DriverSettings::default().arrive_tolerance);
    }

    #[test]
    fn a_robot_too_fast_for_the_wall_ahead_brakes_in_time() {
        // A wall across the way at x = 52; the robot comes at it at full speed from wherever
        // it still can stop: it never touches it, whatever its avoidance wants.
        let text = "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[52.0, 20.0], [60.0, 20.0], [60.0, 80.0], [52.0, 80.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [40.0, 50.0]\ngoal = [100.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "wall.toml").expect("valid");
        for x in [51.0, 51.1, 51.2] {
            let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
            d.set_path(&[[x, 50.0], [100.0, 50.0]], None);
            let twist = Twist {
                forward: 2.0,
                left: 0.0,
                angular: 0.0,
            };
            d.observe_pose(
                0.0,
                Pose {
                    x,
                    y: 50.0,
                    heading: 0.0,
                },
                twist,
            );
            let mut t = 0.0;
            for _ in 0..20 {
                let st = simulate_tick(&mut d, t, 0.1, &Around::default(), true);
                assert!(st.position[0] <= 51.5 + 1e-9, "from {x}: {st:?}");
                t += 0.1;
            }
        }
    }

    #[test]
    fn a_robot_facing_a_dead_end_turns_round_instead_of_stopping() {
        // A pocket open to the west; the robot inside heads east, where its target is: every
        // arc of the ±90° fan runs into a wall, an arc all round does not.
        let text = "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[52.0, 40.0], [60.0, 40.0], [60.0, 60.0], [52.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 52.0], [52.0, 52.0], [52.0, 60.0], [40.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 40.0], [52.0, 40.0], [52.0, 48.0], [40.0, 48.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [100.0, 50.0]\nspeed = 2.0\n";
        let s = Scenario::from_toml(text, "pocket.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[50.0, 50.0], [100.0, 50.0]], None);
        // It drives up to its clearance from the east wall, then turns round.
        let mut t = 0.0;
        let mut turned = false;
        for _ in 0..30 {
            let st = simulate_tick(&mut d, t, 0.1, &Around::default(), true);
            assert_ne!(st.mode, RobotMode::Stopped, "{st:?}");
            assert!(st.position[0] <= 51.0 + 1e-6, "kept its clearance: {st:?}");
            turned |= st.mode == RobotMode::Avoiding && st.velocity[0] < 0.0;
            t += 0.1;
        }
        assert!(turned, "it never turned round");
    }

    #[test]
    fn the_clearance_is_kept_from_a_wall_beside_the_path_when_dodging() {
        // A wall just below the path at y = 47..48; a mover comes head-on. The robot (radius
        // 0.5, clearance 1) passes on the left rather than squeezing past the wall.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[10.0, 47.0], [90.0, 47.0], [90.0, 48.0], [10.0, 48.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [5.0, 50.0]\ngoal = [95.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "wall.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        assert_eq!(d.clearance(), 1.0, "the fleet default");
        d.set_path(&[[5.0, 50.0], [95.0, 50.0]], None);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        let mut mover = Vector::new(60.0, 50.0);
        while !d.arrived() && t < 100.0 {
            let m = Mover {
                position: mover,
                velocity: Vector::new(-1.0, 0.0),
                radius: 1.0,
            };
            simulate_tick(&mut d, t, 0.1, &tracks(&[m]), true);
            mover.x -= 0.1;
            closest = closest.min(s.collision_world(0.0).clearance(d.position()) - 0.5);
            t += 0.1;
        }
        assert!(d.arrived());
        assert!(closest >= 1.0 - 1e-6, "came within {closest} of the wall");
    }

    #[test]
    fn a_differential_drive_base_by_a_pillar_turns_on_the_spot_towards_its_way_out() {
        // A pillar of 6 cm just off its front right, 2 cm from its boundary; its way out lies
        // 1.1 rad to its left. Going on along its heading would touch the pillar, so its base
        // brakes; it still turns where it stands (a disc turning sweeps nothing new) until the
        // way out is ahead, then drives to its goal.
        let (dir, gap) = (-1.0f64, 0.3 + 0.02 + 0.03);
        let (px, py) = (50.0 + gap * dir.cos(), 50.0 + gap * dir.sin());
        let text = format!(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[{}, {}], [{}, {}], [{}, {}], [{}, {}]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [52.5, 51.7]\nspeed = 1.0\nradius = 0.3\n",
            px - 0.03,
            py - 0.03,
            px + 0.03,
            py - 0.03,
            px + 0.03,
            py + 0.03,
            px - 0.03,
            py + 0.03
        );
        let s = Scenario::from_toml(&text, "pillar.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[50.0, 50.0], [52.5, 51.7]], Some(0.0));
        let pose = Pose {
            x: 50.0,
            y: 50.0,
            heading: -0.5,
        };
        d.observe_pose(0.0, pose, Twist::ZERO);
        let world = s.collision_world(0.3);
        let mut t = 0.0;
        while !d.arrived() && t < 20.0 {
            simulate_tick(&mut d, t, 0.1, &Around::default(), true);
            assert!(
                world.segment_free(d.position(), d.position()),
                "touched at {t}"
            );
            t += 0.1;
        }
        assert!(d.arrived(), "still at {:?} after {t:.1} s", d.position());
    }

    #[test]
    fn a_robot_passes_one_that_arrived_in_an_aisle_keeping_the_static_clearance() {
        // An aisle between walls at y = 49 and y = 51.2; a robot that has arrived stands in it
        // at (50, 50.6). The way past it below is 0.4 wide for the centre of a robot that keeps
        // its clearance (0.2) from it, none for one that keeps the separation robots under way
        // keep (0.5): it passes, as it would pass a pillar.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 48.0], [70.0, 48.0], [70.0, 49.0], [30.0, 49.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 51.2], [70.0, 51.2], [70.0, 52.0], [30.0, 52.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [40.0, 49.5]\ngoal = [60.0, 49.5]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        assert!((d.standing_gap() - 0.2).abs() < 1e-12);
        d.set_path(&[[40.0, 49.5], [60.0, 49.5]], None);
        let standing = Peer {
            id: "q".into(),
            mover: Mover {
                position: Vector::new(50.0, 50.6),
                velocity: Vector::ZERO,
                radius: 0.3,
            },
            mode: RobotMode::Arrived,
            to_goal: 0.0,
            intent: None,
        };
        let around = peers(vec![standing]);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        while !d.arrived() && t < 60.0 {
            simulate_tick(&mut d, t, 0.1, &around, true);
            closest = closest.min((d.position() - Vector::new(50.0, 50.6)).length() - 0.6);
            t += 0.1;
        }
        assert!(d.arrived(), "still at {:?} after {t:.1} s", d.position());
        assert!(closest > 0.0, "touched the standing robot: {closest}");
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

    #[test]
    fn two_robots_face_to_face_in_an_aisle_do_not_wait_for_each_other_for_good() {
        // An aisle 1.7 wide (walls at y = 48.3 and y = 50); two robots of radius 0.3 inside
        // the gap robots keep (1.1 between centres, plus the tracking error), the other one
        // stopped because every motion failed it. ORCA, which knows no walls, asks this one
        // to make room towards its wall: it must still find a way, not stop for good.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 50.0], [56.0, 50.0], [56.0, 52.0], [40.0, 52.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 46.0], [49.2, 46.0], [49.2, 48.3], [40.0, 48.3]]\n\
             [[robots]]\nid = \"r7\"\nstart = [49.052, 49.458]\ngoal = [38.0, 49.2]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.heading = 2.221;
        d.set_path(&[[49.052, 49.458], [38.0, 49.2]], Some(0.158));
        let other = Vector::new(48.128, 48.848);
        let stopped = Peer {
            id: "r8".into(),
            mover: Mover {
                position: other,
                velocity: Vector::ZERO,
                radius: 0.3,
            },
            mode: RobotMode::Stopped,
            to_goal: 4.15,
            intent: None,
        };
        let around = peers(vec![stopped]);
        let start = d.position();
        let (mut t, mut moved, mut closest) = (0.0, 0.0f64, f64::INFINITY);
        while t < 8.0 {
            simulate_tick(&mut d, t, 0.1, &around, true);
            moved = moved.max((d.position() - start).length());
            closest = closest.min((d.position() - other).length() - 0.6);
            assert!(
                d.map.point_free(d.position()),
                "in a wall at {:?}",
                d.position()
            );
            t += 0.1;
        }
        assert!(
            moved > 0.2,
            "stood still: moved {moved:.3}, {:?}",
            d.state(t)
        );
        assert!(closest > 0.0, "touched the other robot: {closest}");
    }

    /// Drives `drivers` together on straight paths to their goals, each seeing the others,
    /// until all arrive or `until` seconds pass: the time and the smallest gap between two
    /// robots' boundaries.
    fn drive_together(drivers: &mut [Driver], until: f64) -> (f64, f64) {
        let (mut t, mut closest) = (0.0, f64::INFINITY);
        while t < until && !drivers.iter().all(Driver::arrived) {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for d in drivers.iter_mut() {
                let others = all.iter().filter(|p| p.id != d.id).cloned().collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            for (i, a) in drivers.iter().enumerate() {
                for b in &drivers[i + 1..] {
                    let gap = (a.position() - b.position()).length() - a.radius - b.radius;
                    closest = closest.min(gap);
                }
            }
            t += 0.1;
        }
        (t, closest)
    }

    /// A driver for each of `s`'s robots, on the straight path to its goal (which keeps 0.2).
    fn straight_drivers(s: &Scenario) -> Vec<Driver> {
        s.robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, s, DriverSettings::default());
                d.set_path(&[r.start, r.goal()], Some(0.2));
                d
            })
            .collect()
    }

    /// Asserts that every driver arrived and no two touched.
    fn all_through(drivers: &[Driver], t: f64, closest: f64) {
        assert!(
            drivers.iter().all(Driver::arrived),
            "not all arrived after {t:.1} s: {:?}",
            drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
        );
        assert!(closest > 0.0, "they touched: {closest}");
    }

    #[test]
    fn two_robots_meeting_in_a_one_metre_aisle_get_through_it() {
        // An aisle 1 m wide and 20 m long (y 49.5 to 50.5), open at both ends: two robots of
        // radius 0.3 and clearance 0.2 meet in its middle. One of them must back out of it.
        let text = "[world]\nbounds = [20.0, 40.0, 80.0, 60.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 40.0], [60.0, 40.0], [60.0, 49.5], [40.0, 49.5]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 50.5], [60.0, 50.5], [60.0, 60.0], [40.0, 60.0]]\n\
             [[robots]]\nid = \"a\"\nstart = [44.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n\
             [[robots]]\nid = \"b\"\nstart = [56.0, 50.0]\ngoal = [30.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut drivers = straight_drivers(&s);
        let (t, closest) = drive_together(&mut drivers, 300.0);
        all_through(&drivers, t, closest);
    }

    #[test]
    fn four_robots_at_a_crossing_of_one_metre_aisles_get_through_it() {
        // Two aisles 1 m wide cross at (50, 50), each 20 m long and open at both ends; a
        // robot comes down each arm towards the opposite one.
        let block = |x0: f64, y0: f64, x1: f64, y1: f64| {
            format!(
                "[[obstacles]]\nshape = \"polygon\"\npoints = [[{x0}, {y0}], [{x1}, {y0}], [{x1}, {y1}], [{x0}, {y1}]]\n"
            )
        };
        let mut text = String::from("[world]\nbounds = [30.0, 30.0, 70.0, 70.0]\n");
        for (x0, x1) in [(40.0, 49.5), (50.5, 60.0)] {
            for (y0, y1) in [(40.0, 49.5), (50.5, 60.0)] {
                text += &block(x0, y0, x1, y1);
            }
        }
        for (id, start, goal) in [
            ("a", [44.0, 50.0], [66.0, 50.0]),
            ("b", [56.0, 50.0], [34.0, 50.0]),
            ("c", [50.0, 45.0], [50.0, 66.0]),
            ("d", [50.0, 55.5], [50.0, 34.0]),
        ] {
            text += &format!(
                "[[robots]]\nid = \"{id}\"\nstart = {start:?}\ngoal = {goal:?}\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n"
            );
        }
        let s = Scenario::from_toml(&text, "crossing.toml").expect("valid");
        let mut drivers = straight_drivers(&s);
        let (t, closest) = drive_together(&mut drivers, 600.0);
        all_through(&drivers, t, closest);
    }

    #[test]
    fn a_robot_that_arrived_in_a_corridor_makes_way_and_comes_back() {
        // A corridor 1.2 wide (y 49.4 to 50.6) with a bay above it at x 55.5 to 57.5. Robot a
        // arrives in the corridor before the bay; robot b comes along the corridor and cannot
        // pass it (two bodies and the gap need 1.4): a goes on ahead of b into the bay, b
        // passes, a goes back to its goal.
        let text = "[world]\nbounds = [30.0, 40.0, 80.0, 60.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 40.0], [80.0, 40.0], [80.0, 49.4], [30.0, 49.4]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 50.6], [55.5, 50.6], [55.5, 60.0], [30.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[57.5, 50.6], [80.0, 50.6], [80.0, 60.0], [57.5, 60.0]]\n\
             [[robots]]\nid = \"a\"\nstart = [60.0, 50.0]\ngoal = [52.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n\
             [[robots]]\nid = \"b\"\nstart = [33.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "corridor.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, DriverSettings::default());
                d.set_path(&[r.start, r.goal()], Some(0.0));
                d
            })
            .collect();
        let (mut t, mut closest, mut made_way) = (0.0, f64::INFINITY, false);
        while t < 200.0 && !drivers.iter().all(Driver::arrived) {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for d in drivers.iter_mut() {
                let others = all.iter().filter(|p| p.id != d.id).cloned().collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            closest = closest.min((drivers[0].position() - drivers[1].position()).length() - 0.6);
            made_way |= drivers[0].position().y > 50.3;
            t += 0.1;
        }
        assert!(
            made_way,
            "a never stepped into the bay: {t:.1} s, {:?}",
            drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
        );
        assert!(
            drivers.iter().all(Driver::arrived),
            "not all arrived after {t:.1} s: {:?}",
            drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
        );
        assert!((drivers[0].position() - Vector::new(52.0, 50.0)).length() < 0.5);
        assert!(closest > 0.0, "they touched: {closest}");
    }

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
