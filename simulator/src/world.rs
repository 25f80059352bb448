//! The rapier2d world of a scenario.
//!
//! Static obstacles are fixed colliders (one convex part per collider, as the planner sees
//! them). Moving obstacles are kinematic position-based bodies driven along their paths by
//! [`proto::MovingObstacle::state_at`]. Robots are kinematic bodies too; each enters the
//! world with its first reported [`RobotState`] and then moves to every pose it reports. Rapier
//! finds the contacts: robot colliders enable collision events against kinematic and fixed
//! bodies (they are sensors: nothing is pushed, every overlap is reported), and each event that
//! starts becomes a [`Contact`].

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::sync::mpsc;

use crate::realism::RealBase;
use map::motion::{self, Limits, Pose, Twist};
use map::{Obstacle, ObstacleShape};
use proto::Scenario;
use proto::msg::{Contact, Odometry, RobotState, TruthObstacle, TruthRobot, VelocityCommand};
use proto::settings::Base;
use rapier2d_f64::prelude::*;

/// Smallest collider radius given to a point robot, so that rapier can see it.
const POINT_ROBOT_RADIUS: f64 = 1e-3;

/// What a collider belongs to.
#[derive(Clone, Debug, PartialEq, Eq)]
enum Owner {
    Static(usize),
    Moving(usize),
    Robot(String),
}

impl Owner {
    /// Its name in a [`Contact`]: a moving obstacle's id, `robot:<id>`, `obstacle:<index>`.
    fn name(&self, scenario: &Scenario) -> String {
        match self {
            Owner::Static(i) => format!("obstacle:{i}"),
            Owner::Moving(i) => scenario.moving[*i].id.clone(),
            Owner::Robot(id) => format!("robot:{id}"),
        }
    }
}

/// A robot's base in the world: where it is, how it moves, what it was last asked for.
struct RobotBody {
    body: RigidBodyHandle,
    pose: Pose,
    twist: Twist,
    limits: Limits,
    cmd_timeout: f64,
    /// The latest command acting and its stamp.
    cmd: Option<(f64, Twist)>,
    /// The stamp of the newest command taken (with latency it may not act yet).
    newest: f64,
    /// Its imperfections (`[realism]`), if any.
    real: Option<RealBase>,
    /// The pose it reports: its true pose, or the imperfect base's estimate.
    reported: Pose,
    /// Commands beyond its limits (top speed, turn rate, sideways, or its dynamic window).
    clamped: u64,
    /// The tick its pose is at: the world's tick or later (see [`SimWorld::step_robot`]).
    tick: u64,
    /// Its true poses from the world's tick to its own, oldest first, with their ticks: the
    /// contacts of the world's step are found where it was at that tick.
    trail: VecDeque<(u64, Pose)>,
}

impl RobotBody {
    /// Its true pose at world tick `tick`: the latest of its trail at or before it.
    fn pose_at(&self, tick: u64) -> Pose {
        self.trail
            .iter()
            .rev()
            .find(|(t, _)| *t <= tick)
            .or_else(|| self.trail.front())
            .map_or(self.pose, |(_, p)| *p)
    }

    /// Forgets the poses before world tick `tick` (the one at or before it stays).
    fn trim(&mut self, tick: u64) {
        while self.trail.get(1).is_some_and(|(t, _)| *t <= tick) {
            self.trail.pop_front();
        }
    }

    /// Puts it at `pose` at tick `tick`, its trail begun afresh.
    fn place(&mut self, tick: u64, pose: Pose) {
        self.pose = pose;
        self.tick = tick;
        self.trail.clear();
        self.trail.push_back((tick, pose));
    }
}

/// The simulated world: where everything is at the current tick.
pub struct SimWorld {
    physics: PhysicsWorld,
    scenario: Scenario,
    moving: Vec<RigidBodyHandle>,
    robots: BTreeMap<String, RobotBody>,
    owners: HashMap<ColliderHandle, Owner>,
    events: mpsc::Receiver<CollisionEvent>,
    collector: ChannelEventCollector,
    step: f64,
    tick: u64,
    contacts: Vec<Contact>,
}

impl std::fmt::Debug for SimWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimWorld")
            .field("tick", &self.tick)
            .field("robots", &self.robots.len())
            .field("moving", &self.moving.len())
            .finish_non_exhaustive()
    }
}

fn v(p: [f64; 2]) -> Vector {
    Vector::new(p[0], p[1])
}

/// A pose as rapier's.
fn iso(p: Pose) -> rapier2d_f64::math::Pose {
    rapier2d_f64::math::Pose::new(Vector::new(p.x, p.y), p.heading)
}

impl SimWorld {
    /// Builds the world of a (validated) scenario at time 0.
    pub fn new(scenario: &Scenario) -> SimWorld {
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::ZERO;
        physics.integration_parameters.dt = scenario.clock.step;
        let mut owners = HashMap::new();
        for (i, shape) in scenario.obstacle_shapes().iter().enumerate() {
            let parts = match shape {
                ObstacleShape::Circle { part, .. } => std::slice::from_ref(part),
                ObstacleShape::Polygon { parts, .. } => parts.as_slice(),
            };
            let body = physics.insert_body(RigidBodyBuilder::fixed());
            for part in parts {
                let collider = ColliderBuilder::new(part.shape.clone()).position(part.pose);
                let handle =
                    physics
                        .colliders
                        .insert_with_parent(collider, body, &mut physics.bodies);
                owners.insert(handle, Owner::Static(i));
            }
        }
        let mut moving = Vec::new();
        for (i, m) in scenario.moving.iter().enumerate() {
            let start = m.state_at(0.0).position;
            let body = RigidBodyBuilder::kinematic_position_based().translation(v(start));
            let collider = match &m.shape {
                Obstacle::Polygon { points } => {
                    let pts: Vec<Vector> = points.iter().copied().map(v).collect();
                    moving_polygon(&pts)
                }
                Obstacle::Circle { radius, .. } => ColliderBuilder::ball(*radius),
            };
            let (handle, collider) = physics.insert(body, collider);
            owners.insert(collider, Owner::Moving(i));
            moving.push(handle);
        }
        let (tx, events) = mpsc::channel();
        let (force_tx, _) = mpsc::channel();
        let (tear_tx, _) = mpsc::channel();
        let mut robots = BTreeMap::new();
        let realism = scenario.realism();
        let seed = scenario.realism.as_ref().map_or(0, |r| r.seed);
        // A ROS 2 robot is real (or in its own simulator): its odometry comes from its base.
        for r in scenario.robots.iter().filter(|r| r.base == Base::Fleet) {
            let pose = Pose {
                x: r.start[0],
                y: r.start[1],
                heading: r.start_heading(),
            };
            let body = RigidBodyBuilder::kinematic_position_based().pose(iso(pose));
            // A sensor: rapier reports its intersections with any body type and nothing is
            // pushed around (the base follows its commands).
            let collider = ColliderBuilder::ball(r.radius.max(POINT_ROBOT_RADIUS))
                .sensor(true)
                .active_events(ActiveEvents::COLLISION_EVENTS)
                .active_collision_types(ActiveCollisionTypes::all());
            let (handle, collider) = physics.insert(body, collider);
            owners.insert(collider, Owner::Robot(r.id.clone()));
            robots.insert(
                r.id.clone(),
                RobotBody {
                    body: handle,
                    pose,
                    twist: Twist::ZERO,
                    limits: r.limits(),
                    cmd_timeout: r.cmd_timeout,
                    cmd: None,
                    newest: f64::NEG_INFINITY,
                    real: realism
                        .any()
                        .then(|| RealBase::new(realism, pose, seed ^ (robots.len() as u64 + 1))),
                    reported: pose,
                    clamped: 0,
                    tick: 0,
                    trail: VecDeque::from([(0, pose)]),
                },
            );
        }
        SimWorld {
            physics,
            scenario: scenario.clone(),
            moving,
            robots,
            owners,
            events,
            collector: ChannelEventCollector::new(tx, force_tx, tear_tx),
            step: scenario.clock.step,
            tick: 0,
            contacts: Vec::new(),
        }
    }

    /// Puts the world at tick `tick` of a run that was under way (a restarted simulator
    /// resuming from a [`proto::snapshot::Snapshot`]): the moving obstacles where the fleet
    /// time puts them; each robot one step on from its latest `odometry` under its latest
    /// command in `commands` (where the dead simulator would have put it), else at the pose
    /// of its latest state in `states`. Contacts begin afresh from there.
    ///
    /// # Errors
    /// The first robot the scenario does not know.
    pub fn resume(
        &mut self,
        tick: u64,
        odometry: &[Odometry],
        commands: &[VelocityCommand],
        states: &[RobotState],
    ) -> Result<(), String> {
        self.tick = tick;
        for r in self.robots.values_mut() {
            r.tick = tick;
        }
        let now = self.time();
        for (m, &handle) in self.scenario.moving.iter().zip(&self.moving) {
            if let Some(body) = self.physics.bodies.get_mut(handle) {
                body.set_translation(v(m.state_at(now).position), true);
            }
        }
        let unknown = |id: &str| format!("robot `{id}` is not in the scenario");
        let step = self.step;
        for state in states {
            let r = self
                .robots
                .get_mut(&state.robot)
                .ok_or_else(|| unknown(&state.robot))?;
            r.pose = Pose {
                x: state.position[0],
                y: state.position[1],
                heading: state.heading,
            };
            r.twist = Twist::from_world(state.velocity, state.heading, 0.0);
            r.twist = r.limits.bound(r.twist);
        }
        for odom in odometry {
            let r = self
                .robots
                .get_mut(&odom.robot)
                .ok_or_else(|| unknown(&odom.robot))?;
            let cmd = commands
                .iter()
                .find(|c| c.robot == odom.robot && c.stamp >= odom.stamp - 1e-9)
                .map(VelocityCommand::twist);
            // A robot goes on from one step after its latest odometry: the world's tick, or
            // later for a robot that was ahead of the world (see `step_robot`).
            (r.pose, r.twist) = motion::step(odom.pose(), odom.twist(), cmd, &r.limits, step);
            r.cmd = None;
            r.tick = ((odom.stamp / step).round().max(0.0) as u64 + 1).max(tick);
        }
        // A restarted base's imperfections start afresh where it is.
        let realism = self.scenario.realism();
        for (i, r) in self.robots.values_mut().enumerate() {
            r.reported = r.pose;
            if r.real.is_some() {
                let seed = self.scenario.realism.as_ref().map_or(0, |x| x.seed) ^ (i as u64 + 1);
                r.real = Some(RealBase::new(realism, r.pose, seed.wrapping_add(tick)));
            }
        }
        for r in self.robots.values_mut() {
            r.place(r.tick, r.pose);
            if let Some(body) = self.physics.bodies.get_mut(r.body) {
                body.set_position(iso(r.pose), true);
            }
        }
        Ok(())
    }

    /// The current tick.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Whether robot `id` is moved by its own base elsewhere (`base = "ros2"`): not in this
    /// world, its commands are not for the simulator.
    pub fn is_external(&self, id: &str) -> bool {
        self.scenario
            .robot(id)
            .is_some_and(|r| r.base != Base::Fleet)
    }

    /// Seconds a tick lasts.
    pub fn step_length(&self) -> f64 {
        self.step
    }

    /// Seconds on the fleet clock now.
    pub fn time(&self) -> f64 {
        self.tick as f64 * self.step
    }

    /// Every robot's position, in id order.
    pub fn robots(&self) -> impl Iterator<Item = (&str, [f64; 2])> {
        self.robots.iter().map(|(id, r)| {
            let p = r.pose_at(self.tick);
            (id.as_str(), [p.x, p.y])
        })
    }

    /// The robots' true positions, in id order, when any of them reports an estimate
    /// (`[realism]`); empty when every robot reports its true pose.
    pub fn true_robots(&self) -> Vec<TruthRobot> {
        if self.robots.values().all(|r| r.real.is_none()) {
            return Vec::new();
        }
        self.robots
            .iter()
            .map(|(id, r)| {
                let p = r.pose_at(self.tick);
                TruthRobot {
                    id: id.clone(),
                    position: [p.x, p.y],
                }
            })
            .collect()
    }

    /// Every robot's odometry at its own tick, in id order: the pose it reports (its true
    /// pose, unless `[realism]` makes it an estimate, with the σ its localisation would state)
    /// and its wheels' twist.
    pub fn odometry(&self) -> Vec<Odometry> {
        self.robots
            .iter()
            .map(|(id, r)| self.odometry_of_body(id, r))
            .collect()
    }

    /// Robot `id`'s odometry at its own tick.
    pub fn odometry_of(&self, id: &str) -> Option<Odometry> {
        self.robots.get(id).map(|r| self.odometry_of_body(id, r))
    }

    fn odometry_of_body(&self, id: &str, r: &RobotBody) -> Odometry {
        let sigma = r.real.as_ref().map_or(0.0, RealBase::position_sigma);
        Odometry::new(id, r.tick as f64 * self.step, r.reported, r.twist).with_sigma(sigma)
    }

    /// Robot `id`'s own tick: the world's, or later when it has been stepped ahead of it.
    pub fn robot_tick(&self, id: &str) -> Option<u64> {
        self.robots.get(id).map(|r| r.tick)
    }

    /// Whether robot `id` has its command for its own tick (one stamped at it or later).
    pub fn answered(&self, id: &str) -> bool {
        self.robots
            .get(id)
            .is_some_and(|r| r.newest >= r.tick as f64 * self.step - 1e-9)
    }

    /// Takes a robot's velocity command (its values checked when it was decoded): the base
    /// follows it from the next step on, within its limits. Returns whether the command was
    /// beyond them (clamped, and counted); a robot the scenario does not know is refused.
    ///
    /// # Errors
    /// Why the command was refused.
    pub fn command(&mut self, cmd: &VelocityCommand) -> Result<bool, String> {
        let Some(r) = self.robots.get_mut(&cmd.robot) else {
            return Err(format!("robot `{}` is not in the scenario", cmd.robot));
        };
        if cmd.stamp < r.newest {
            return Err(format!(
                "a command stamped {} after one stamped {} for robot `{}`",
                cmd.stamp, r.newest, cmd.robot
            ));
        }
        let twist = cmd.twist();
        let beyond = !r.limits.admits(r.twist, twist, self.step);
        if beyond {
            r.clamped += 1;
        }
        r.newest = cmd.stamp;
        match &mut r.real {
            Some(real) => real.command(cmd.stamp, twist),
            None => r.cmd = Some((cmd.stamp, twist)),
        }
        Ok(beyond)
    }

    /// Commands beyond a robot's limits so far, by robot id.
    pub fn clamped(&self) -> impl Iterator<Item = (&str, u64)> {
        self.robots.iter().map(|(id, r)| (id.as_str(), r.clamped))
    }

    /// Steps robot `id` one tick on from its own, by its latest command within its limits
    /// (braking to a stop, the watchdog, when it has none newer than its `cmd_timeout`);
    /// `false` for a robot the world does not have.
    ///
    /// A robot's motion depends on its own pose, twist and commands only, so it may run ahead
    /// of the world's tick (the moving obstacles, the contacts, the clock): its poses since are
    /// kept for the world's step ([`SimWorld::advance`]).
    pub fn step_robot(&mut self, id: &str) -> bool {
        let step = self.step;
        let Some(r) = self.robots.get_mut(id) else {
            return false;
        };
        let (now, next) = (r.tick as f64 * step, (r.tick + 1) as f64 * step);
        if let Some(acting) = r.real.as_mut().and_then(|real| real.acting(now)) {
            r.cmd = Some(acting);
        }
        let cmd = r
            .cmd
            .filter(|(stamp, _)| *stamp >= now - r.cmd_timeout - 1e-9)
            .map(|(_, twist)| twist);
        (r.pose, r.twist, r.reported) = match &mut r.real {
            Some(real) => {
                let (pose, twist) = real.step(r.pose, r.twist, cmd, &r.limits, step);
                (pose, twist, real.reported(pose, next, step))
            }
            None => {
                let (pose, twist) = motion::step(r.pose, r.twist, cmd, &r.limits, step);
                (pose, twist, pose)
            }
        };
        r.tick += 1;
        r.trail.push_back((r.tick, r.pose));
        true
    }

    /// Advances the world one tick: every robot still at the world's tick steps first
    /// ([`SimWorld::step_robot`]; their ids are returned, in id order), the moving obstacles
    /// go where their paths put them, and the contacts that begin are recorded.
    ///
    /// Rapier detects contacts at the start of a step, on the poses of the current tick: a
    /// contact is stamped with that tick's time and the robot's pose then.
    pub fn advance(&mut self) -> Vec<String> {
        let (tick, now) = (self.tick, self.time());
        let next = (tick + 1) as f64 * self.step;
        let behind: Vec<String> = self
            .robots
            .iter()
            .filter(|(_, r)| r.tick <= tick)
            .map(|(id, _)| id.clone())
            .collect();
        for id in &behind {
            self.step_robot(id);
        }
        let mut poses = HashMap::with_capacity(self.robots.len());
        for (id, r) in &self.robots {
            let p = r.pose_at(tick);
            poses.insert(id.as_str(), [p.x, p.y]);
            if let Some(body) = self.physics.bodies.get_mut(r.body) {
                body.set_next_kinematic_position(iso(r.pose_at(tick + 1)));
            }
        }
        for (m, &handle) in self.scenario.moving.iter().zip(&self.moving) {
            if let Some(body) = self.physics.bodies.get_mut(handle) {
                body.set_next_kinematic_translation(v(m.state_at(next).position));
            }
        }
        self.physics.step_with_events(&(), &self.collector);
        while let Ok(event) = self.events.try_recv() {
            let CollisionEvent::Started(a, b, _) = event else {
                continue;
            };
            for (robot, other) in [(a, b), (b, a)] {
                let (Some(Owner::Robot(id)), Some(other)) =
                    (self.owners.get(&robot), self.owners.get(&other))
                else {
                    continue;
                };
                // A robot-robot contact is reported once, by the smaller id.
                if let Owner::Robot(o) = other
                    && o < id
                {
                    continue;
                }
                let other = other.name(&self.scenario);
                let position = poses.get(id.as_str()).copied().unwrap_or([0.0; 2]);
                self.contacts.push(Contact {
                    stamp: now,
                    robot: id.clone(),
                    other,
                    position,
                });
            }
        }
        self.tick += 1;
        for r in self.robots.values_mut() {
            r.trim(self.tick);
        }
        behind
    }

    /// Advances the world one tick, every robot with it (see [`SimWorld::advance`]).
    pub fn step(&mut self) {
        self.advance();
    }

    /// The moving obstacles where their paths put them at fleet time `t` (they are scripted:
    /// the world need not be there yet).
    pub fn truth_at(&self, t: f64) -> Vec<TruthObstacle> {
        self.scenario
            .moving
            .iter()
            .map(|m| {
                let state = m.state_at(t);
                TruthObstacle {
                    id: m.id.clone(),
                    position: state.position,
                    velocity: state.velocity,
                    radius: m.bounding_radius(),
                }
            })
            .collect()
    }

    /// The moving obstacles as they are now.
    pub fn truth(&self) -> Vec<TruthObstacle> {
        let t = self.time();
        self.scenario
            .moving
            .iter()
            .zip(&self.moving)
            .map(|(m, &handle)| {
                let state = m.state_at(t);
                let position = self.physics.bodies.get(handle).map_or(state.position, |b| {
                    let p = b.translation();
                    [p.x, p.y]
                });
                TruthObstacle {
                    id: m.id.clone(),
                    position,
                    velocity: state.velocity,
                    radius: m.bounding_radius(),
                }
            })
            .collect()
    }

    /// The contacts recorded since the last [`SimWorld::take_contacts`], left in place.
    pub fn pending_contacts(&self) -> &[Contact] {
        &self.contacts
    }

    /// The contacts recorded since the last call.
    pub fn take_contacts(&mut self) -> Vec<Contact> {
        std::mem::take(&mut self.contacts)
    }
}

/// A collider for a polygonal moving obstacle: its convex hull when convex, its convex parts
/// otherwise (vertices relative to the body).
fn moving_polygon(points: &[Vector]) -> ColliderBuilder {
    match ObstacleShape::polygon(points) {
        Some(ObstacleShape::Polygon { parts, .. }) if parts.len() > 1 => {
            ColliderBuilder::compound(parts.into_iter().map(|p| (p.pose, p.shape)).collect())
        }
        _ => ColliderBuilder::convex_hull(points).unwrap_or_else(|| ColliderBuilder::ball(0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario() -> Scenario {
        Scenario::from_toml(
            r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[obstacles]]
shape = "polygon"
points = [[40.0, 0.0], [60.0, 0.0], [60.0, 10.0], [40.0, 10.0]]
[[robots]]
id = "r1"
start = [10.0, 50.0]
goal = [90.0, 50.0]
radius = 1.0
speed = 10.0
[[moving]]
id = "A"
radius = 2.0
path = [[50.0, 80.0], [50.0, 20.0]]
speed = 10.0
[clock]
step = 0.1
"#,
            "t.toml",
        )
        .expect("valid")
    }

    #[test]
    fn under_realism_the_truth_has_the_robots_and_the_odometry_its_sigma() {
        let mut exact = SimWorld::new(&scenario());
        assert!(
            exact.true_robots().is_empty(),
            "they report their true poses"
        );
        assert_eq!(exact.odometry()[0].pose_sigma, 0.0);
        let mut s = scenario();
        proto::settings::RealismPreset::Typical.apply(&mut s.realism);
        let mut w = SimWorld::new(&s);
        for _ in 0..5 {
            let cmd = forward(&w, 5.0);
            w.command(&cmd).expect("known robot");
            exact.command(&cmd).expect("known robot");
            w.step();
            exact.step();
        }
        let truth = w.true_robots();
        assert_eq!(truth.len(), 1);
        let odom = &w.odometry()[0];
        let (dx, dy) = (
            odom.pose[0] - truth[0].position[0],
            odom.pose[1] - truth[0].position[1],
        );
        assert!(dx != 0.0 || dy != 0.0, "the reported pose is an estimate");
        // Radius 1 robot: 1 / 0.3 units per metre, 3 cm of localisation σ, and the slip
        // over the travel since the last fix.
        let sigma = 0.03 / 0.3;
        assert!(odom.pose_sigma >= sigma - 1e-9, "{}", odom.pose_sigma);
        assert!(odom.pose_sigma < sigma + 0.05 * 10.0, "{}", odom.pose_sigma);
    }

    fn forward(w: &SimWorld, v: f64) -> VelocityCommand {
        VelocityCommand::new(
            "r1",
            w.time(),
            Twist {
                forward: v,
                left: 0.0,
                angular: 0.0,
            },
        )
    }

    /// Drives r1 east, speeding up within its limits, until it is at `x`; then brakes.
    fn drive_to_x(w: &mut SimWorld, x: f64) {
        while w.robots().next().is_some_and(|(_, p)| p[0] < x - 1.0) {
            let current = w.odometry()[0].twist();
            let limits = w.scenario.robots[0].limits();
            let want = Twist {
                forward: 10.0,
                ..Twist::ZERO
            };
            let cmd = limits.reach(current, want, 0.1);
            let mut c = forward(w, 0.0);
            c.linear = [cmd.forward, 0.0];
            assert_eq!(w.command(&c), Ok(false), "within its limits");
            w.step();
        }
    }

    #[test]
    fn moving_obstacles_follow_their_paths() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        for _ in 0..25 {
            w.step();
        }
        let truth = w.truth();
        assert!((truth[0].position[1] - 55.0).abs() < 1e-6, "{truth:?}");
        assert!((truth[0].velocity[1] + 10.0).abs() < 1e-9);
        assert!((w.time() - 2.5).abs() < 1e-12);
    }

    #[test]
    fn robots_start_at_their_starts_facing_their_goals_and_follow_their_commands() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        let odom = w.odometry();
        assert_eq!(odom[0].pose, [10.0, 50.0, 0.0]);
        drive_to_x(&mut w, 30.0);
        let p = w.robots().next().expect("r1").1;
        assert!(p[0] > 28.0 && (p[1] - 50.0).abs() < 1e-9, "{p:?}");
    }

    #[test]
    fn a_command_beyond_the_limits_is_clamped_and_counted() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        assert_eq!(w.command(&forward(&w, 100.0)), Ok(true));
        w.step();
        // 20 units/s² (speed / 0.5 s) for 0.1 s.
        assert!((w.odometry()[0].linear[0] - 2.0).abs() < 1e-9);
        assert_eq!(w.clamped().collect::<Vec<_>>(), vec![("r1", 1)]);
        let mut ghost = forward(&w, 1.0);
        ghost.robot = "ghost".into();
        assert!(w.command(&ghost).is_err());
        let mut old = forward(&w, 1.0);
        w.command(&forward(&w, 1.0)).expect("in order");
        assert!(
            w.command(&old).is_ok(),
            "the same stamp is not out of order"
        );
        old.stamp = -1.0;
        assert!(w.command(&old).is_err(), "out of order");
    }

    #[test]
    fn without_a_fresh_command_the_watchdog_brakes_the_robot_to_a_stop() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        drive_to_x(&mut w, 25.0);
        let moving = w.odometry()[0].linear[0];
        assert!(moving > 5.0, "{moving}");
        // Its last command holds for cmd_timeout (0.5 s), then it brakes at 40 units/s².
        let last = forward(&w, moving);
        w.command(&last).expect("valid");
        for _ in 0..6 {
            w.step();
        }
        assert!((w.odometry()[0].linear[0] - moving).abs() < 1e-9);
        for _ in 0..4 {
            w.step();
        }
        assert_eq!(w.odometry()[0].linear[0], 0.0);
    }

    #[test]
    fn rapier_reports_the_contacts_of_a_robot() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        // The robot waits in the moving obstacle's way, then stands inside the static wall.
        drive_to_x(&mut w, 50.0);
        for _ in 0..80 {
            w.command(&forward(&w, 0.0)).expect("valid");
            w.step();
        }
        let contacts = w.take_contacts();
        assert!(contacts.iter().any(|c| c.other == "A"), "{contacts:?}");
        let tick = w.tick();
        let inside = Odometry::new(
            "r1",
            w.time() - 0.1,
            Pose {
                x: 50.0,
                y: 5.0,
                heading: 0.0,
            },
            Twist::ZERO,
        );
        w.resume(tick, &[inside], &[], &[]).expect("known robot");
        w.step();
        w.step();
        let contacts = w.take_contacts();
        assert!(
            contacts.iter().any(|c| c.other == "obstacle:0"),
            "{contacts:?}"
        );
    }

    #[test]
    fn a_resumed_world_is_the_world_that_ran_to_the_same_tick() {
        let s = scenario();
        let mut ran = SimWorld::new(&s);
        let (mut odom, mut cmd) = (Vec::new(), Vec::new());
        for k in 0..25 {
            odom = ran.odometry();
            cmd = vec![forward(&ran, f64::from(k) * 0.2)];
            ran.command(&cmd[0]).expect("valid");
            ran.step();
        }
        let mut resumed = SimWorld::new(&s);
        resumed.resume(25, &odom, &cmd, &[]).expect("known robot");
        assert_eq!(resumed.tick(), 25);
        assert_eq!(resumed.truth(), ran.truth());
        assert_eq!(resumed.odometry(), ran.odometry());
        ran.step();
        resumed.step();
        assert_eq!(resumed.truth(), ran.truth());
        let mut ghost = RobotState::at("ghost", 1.0, [1.0, 1.0]);
        ghost.robot = "ghost".into();
        assert!(SimWorld::new(&s).resume(3, &[], &[], &[ghost]).is_err());
    }

    /// Two robots that drive into each other: one stepped ahead of the world on its own
    /// commands, the other with the world, meet in the world's step where both were at its
    /// tick, as when both step with the world.
    #[test]
    fn a_robot_run_ahead_of_the_world_meets_the_others_where_it_was_at_the_worlds_tick() {
        let mut s = scenario();
        let mut r2 = s.robots[0].clone();
        r2.id = "r2".into();
        r2.start = [16.0, 50.0];
        r2.given_goal = Some([10.0, 50.0]);
        s.robots.push(r2);
        let at = |w: &SimWorld, id: &str, stamp: f64, v: f64| {
            let mut c = forward(w, v);
            c.robot = id.into();
            c.stamp = stamp;
            c
        };
        let run = |ahead: bool| {
            let mut w = SimWorld::new(&s);
            for k in 0..40 {
                let t = f64::from(k) * 0.1;
                if ahead && k == 0 {
                    // r1 runs the whole way first, on its own time.
                    for j in 0..40 {
                        let c = at(&w, "r1", f64::from(j) * 0.1, 2.0);
                        w.command(&c).expect("valid");
                        assert!(w.answered("r1"));
                        w.step_robot("r1");
                    }
                    assert_eq!(w.robot_tick("r1"), Some(40));
                } else if !ahead {
                    w.command(&at(&w, "r1", t, 2.0)).expect("valid");
                }
                w.command(&at(&w, "r2", t, 0.0)).expect("valid");
                let stepped = w.advance();
                assert_eq!(stepped.contains(&"r1".to_owned()), !ahead, "at {k}");
            }
            assert_eq!(w.tick(), 40);
            (w.odometry(), w.take_contacts())
        };
        let (together, met) = run(false);
        let (ahead, met_ahead) = run(true);
        assert_eq!(together, ahead);
        assert!(met.iter().any(|c| c.other == "robot:r2"), "{met:?}");
        assert_eq!(met, met_ahead);
    }

    #[test]
    fn a_command_stamped_past_a_robots_tick_answers_the_ticks_up_to_its_stamp() {
        let mut w = SimWorld::new(&scenario());
        let step = w.step_length();
        assert!(!w.answered("r1"), "no command yet");
        // The robot is at tick 0; its agent commands it at tick 1 (it gave up on tick 0).
        let mut late = forward(&w, 0.5);
        late.stamp = step;
        assert_eq!(w.command(&late), Ok(false));
        assert!(w.answered("r1"));
        assert!(w.step_robot("r1"));
        assert!(w.answered("r1"), "tick 1 is answered too");
        assert!(w.step_robot("r1"));
        assert_eq!(w.robot_tick("r1"), Some(2));
        assert!(!w.answered("r1"), "tick 2 waits for its command");
    }

    #[test]
    fn a_robot_in_free_space_has_no_contact() {
        let s = scenario();
        let mut w = SimWorld::new(&s);
        for _ in 0..100 {
            w.step();
        }
        assert!(w.take_contacts().is_empty());
    }
}
