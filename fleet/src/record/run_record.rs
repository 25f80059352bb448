//! The run's record: every robot state, the contacts of the simulator and the paths of the
//! planner, and from them `report.json` and `run.svg` ([`RunRecord`], an [`EventSink`]).
//!
//! Distances to moving obstacles are measured the way the paper's Table 5 does: from the
//! robot's centre to the obstacle's boundary, with the obstacle where the scenario's motion
//! model puts it at the state's stamp ([`proto::MovingObstacle::distance_at`]), so
//! they do not depend on the tracker's estimates.
//!
//! Robots are measured against each other at equal stamps, and only the pairs that come
//! within [`NEAR_ROBOTS`] of each other (boundary to boundary): each state is compared with
//! the states of its stamp in the neighbouring cells of a grid, not with every robot's, so a
//! thousand robots cost the record their neighbours, not their N² pairs, and the report names
//! the robots each one came near.

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use proto::msg::{Contact, Plan, RobotMode, RobotState};
use proto::{Point, Scenario};

use crate::FleetError;
use crate::record::driven;
use crate::record::in_order::{InOrder, key};
use crate::record::initial;
use crate::record::report::{Ending, Report, RobotReport};
use crate::record::sink::{Event, EventSink};

/// A robot's track record.
#[derive(Debug)]
struct Track {
    radius: f64,
    last: Option<RobotState>,
    length: f64,
    arrived_at: Option<f64>,
    /// The smallest distance to each moving obstacle, by index (the scenario's order);
    /// infinite until its first state.
    min_distance: Vec<f64>,
    /// The smallest distance to each robot that came within [`NEAR_ROBOTS`], by index
    /// ([`RunRecord::robots`]).
    min_robot: BTreeMap<usize, f64>,
    /// The first path and the latest ones (at most [`KEPT_PATHS`]).
    paths: Vec<Plan>,
    /// How many paths came.
    path_count: usize,
    /// The driven positions, thinned to every other one each time they reach
    /// [`KEPT_POSITIONS`]: a run of hours keeps its memory bounded.
    trajectory: Vec<Point>,
    /// Every how many states a position is kept.
    every: usize,
    /// States since the last position kept.
    since_kept: usize,
    /// Whether the robot has a goal in the scenario (one without waits for goals at run
    /// time, and needs no path to begin with).
    has_goal: bool,
    min_clearance: f64,
    /// The same on its true positions, when the simulator's ground truth has them
    /// (`[realism]`: the poses it reports are estimates); infinite without.
    min_clearance_true: f64,
    motion: crate::record::driven::DrivenTrack,
}

/// The record of a run, and what it writes when it is finished: `report.json` and `run.svg`.
pub struct RunRecord {
    scenario: Scenario,
    dir: PathBuf,
    /// The robots in the order of their ids; a robot's index is its place here.
    robots: Vec<(String, Track)>,
    index: HashMap<String, usize>,
    /// The positions of the robots (by index) that have reported a stamp, until all have.
    by_stamp: BTreeMap<i64, StampGrid>,
    /// The side of a cell of [`StampGrid`]: two robots farther apart than this, centre to
    /// centre, are farther than [`NEAR_ROBOTS`] apart.
    pair_cell: f64,
    arrived: usize,
    contacts: Vec<Contact>,
    fleet_time: f64,
    /// The fleet time the run began: 0 with the simulator, the first tick's UNIX time on a
    /// live run. Times in the report and the motion of the moving obstacles count from it.
    origin: Option<f64>,
    /// The first clock tick's stamp.
    first_tick: Option<f64>,
    /// The static obstacles, not inflated: the robots' clearance.
    statics: map::CollisionWorld,
    /// The moving obstacles' motions, worked out once (every state is measured against each).
    motions: Vec<proto::moving::Motion>,
    /// The run goes on until it is stopped: arriving ends nothing.
    serves: bool,
    /// The states and odometry that came, held until every robot has reported their stamp
    /// (robots run on their own times): they are measured in stamp order.
    in_order: InOrder<Event>,
    /// The stamp (its key) at which every robot had arrived: nothing later is measured.
    done_at: Option<i64>,
}

/// The most paths kept per robot: the first and the latest.
const KEPT_PATHS: usize = 16;

/// The most driven positions kept per robot before they are thinned.
const KEPT_POSITIONS: usize = 40_000;

/// Two robots closer than this, boundary to boundary, at an equal stamp are a pair the report
/// names (`min_robot_distance`); farther ones are not measured.
pub const NEAR_ROBOTS: f64 = 5.0;

/// The robots that reported one stamp, by grid cell.
#[derive(Debug, Default)]
struct StampGrid {
    cells: HashMap<(i64, i64), Vec<(usize, Point)>>,
    count: usize,
}

impl StampGrid {
    /// The cell of `p` in cells of side `side`.
    fn cell(p: Point, side: f64) -> (i64, i64) {
        ((p[0] / side).floor() as i64, (p[1] / side).floor() as i64)
    }

    /// The robots in the cell of `p` and the eight around it.
    fn around(&self, p: Point, side: f64) -> impl Iterator<Item = &(usize, Point)> {
        let (cx, cy) = StampGrid::cell(p, side);
        (-1..=1)
            .flat_map(move |dx| (-1..=1).map(move |dy| (cx + dx, cy + dy)))
            .filter_map(|c| self.cells.get(&c))
            .flatten()
    }

    fn insert(&mut self, i: usize, p: Point, side: f64) {
        self.cells
            .entry(StampGrid::cell(p, side))
            .or_default()
            .push((i, p));
        self.count += 1;
    }
}

impl RunRecord {
    /// The record of a run of `scenario` whose files go into `dir`.
    pub fn new(scenario: &Scenario, dir: &Path) -> RunRecord {
        let radii: BTreeMap<&str, (f64, map::motion::Limits, bool)> = scenario
            .robots
            .iter()
            .map(|r| {
                (
                    r.id.as_str(),
                    (r.radius, r.limits(), r.given_goal.is_some()),
                )
            })
            .collect();
        let robots: Vec<(String, Track)> = radii
            .iter()
            .map(|(id, (radius, limits, has_goal))| {
                let track = Track {
                    radius: *radius,
                    path_count: 0,
                    every: 1,
                    since_kept: 0,
                    has_goal: *has_goal,
                    motion: crate::record::driven::DrivenTrack::new(*limits),
                    last: None,
                    length: 0.0,
                    arrived_at: None,
                    min_distance: vec![f64::INFINITY; scenario.moving.len()],
                    min_robot: BTreeMap::new(),
                    paths: Vec::new(),
                    trajectory: Vec::new(),
                    min_clearance: f64::INFINITY,
                    min_clearance_true: f64::INFINITY,
                };
                ((*id).to_owned(), track)
            })
            .collect();
        RunRecord {
            scenario: scenario.clone(),
            dir: dir.to_owned(),
            index: robots
                .iter()
                .enumerate()
                .map(|(i, (id, _))| (id.clone(), i))
                .collect(),
            robots,
            arrived: 0,
            statics: scenario.collision_world(0.0),
            motions: scenario.moving.iter().map(|m| m.motion()).collect(),
            by_stamp: BTreeMap::new(),
            pair_cell: NEAR_ROBOTS
                + 2.0 * scenario.robots.iter().map(|r| r.radius).fold(0.0, f64::max),
            contacts: Vec::new(),
            fleet_time: 0.0,
            origin: None,
            first_tick: None,
            serves: scenario.run.serves(),
            in_order: InOrder::new(radii.len()),
            done_at: None,
        }
    }

    /// Whether the run takes `event`: not a state of an unknown robot, nor one that is not
    /// newer than that robot's last; once every robot has arrived, no state or tick more (the
    /// run is over, and what was still in flight when it stopped varies from run to run).
    pub fn accepts(&self, event: &Event) -> bool {
        match event {
            Event::State(_) | Event::Tick(_) | Event::Odometry(_)
                if !self.serves && !self.robots.is_empty() && self.all_arrived() =>
            {
                false
            }
            Event::State(s) => self
                .index
                .get(&s.robot)
                .is_some_and(|&i| s.stamp > self.in_order.newest(i)),
            _ => true,
        }
    }

    /// Measures the states and odometry every robot has reached the stamp of, in order, up to
    /// the stamp at which every robot had arrived.
    fn measure_ready(&mut self) {
        while let Some((k, event)) = self.in_order.pop() {
            if !self.measure(k, &event) {
                self.in_order.clear();
                return;
            }
        }
    }

    /// Measures what is still held, in order (the run is over): up to the stamp at which
    /// every robot had arrived, if they all did.
    pub fn flush(&mut self) {
        let held: Vec<(i64, Event)> = self.in_order.drain().collect();
        for (k, event) in held {
            if !self.measure(k, &event) {
                return;
            }
        }
    }

    /// Measures one state or odometry sample stamped `k` (a key); `false` once past the stamp
    /// at which every robot had arrived (not measured).
    fn measure(&mut self, k: i64, event: &Event) -> bool {
        if self.done_at.is_some_and(|d| k > d) {
            return false;
        }
        match event {
            Event::State(s) => self.state(s),
            Event::Odometry(o) => {
                if let Some(&i) = self.index.get(&o.robot) {
                    self.robots[i].1.motion.take(o);
                }
            }
            _ => {}
        }
        if self.done_at.is_none() && !self.serves && self.all_arrived() {
            self.done_at = Some(k);
        }
        true
    }

    /// Records an accepted robot state.
    fn state(&mut self, s: &RobotState) {
        let Some(&i) = self.index.get(&s.robot) else {
            return;
        };
        let track = &mut self.robots[i].1;
        let origin = *self.origin.get_or_insert(s.stamp);
        if let Some(l) = &track.last {
            track.length += (s.position[0] - l.position[0]).hypot(s.position[1] - l.position[1]);
        }
        if s.mode == RobotMode::Arrived && track.arrived_at.is_none() {
            track.arrived_at = Some(s.stamp);
            self.arrived += 1;
        }
        let movers = self.scenario.moving.iter().zip(&self.motions);
        for ((m, motion), min) in movers.zip(&mut track.min_distance) {
            *min = min.min(m.distance_with(motion, s.position, s.stamp - origin));
        }
        track.min_clearance = track
            .min_clearance
            .min(self.statics.clearance(map::to_vector(s.position)) - track.radius);
        track.since_kept += 1;
        if track.since_kept >= track.every {
            track.since_kept = 0;
            track.trajectory.push(s.position);
            if track.trajectory.len() >= KEPT_POSITIONS {
                let thinned = track.trajectory.iter().step_by(2).copied().collect();
                track.trajectory = thinned;
                track.every *= 2;
            }
        }
        track.last = Some(s.clone());
        self.fleet_time = self.fleet_time.max(s.stamp);
        self.robot_distances(i, s);
    }

    /// Robot to robot, at equal stamps: robot `i`'s state `s` against those of the robots that
    /// reported the same stamp before it near it (within [`NEAR_ROBOTS`]).
    fn robot_distances(&mut self, i: usize, s: &RobotState) {
        let k = key(s.stamp);
        let side = self.pair_cell;
        let at = self.by_stamp.entry(k).or_default();
        let me = self.robots[i].1.radius;
        for &(j, p) in at.around(s.position, side) {
            let d =
                (p[0] - s.position[0]).hypot(p[1] - s.position[1]) - me - self.robots[j].1.radius;
            if d >= NEAR_ROBOTS {
                continue;
            }
            for (a, b) in [(i, j), (j, i)] {
                let min = self.robots[a].1.min_robot.entry(b).or_insert(d);
                *min = min.min(d);
            }
        }
        at.insert(i, s.position, side);
        if at.count == self.robots.len() {
            self.by_stamp.retain(|&stamp, _| stamp > k);
        }
        // Bound the memory when a robot has stopped reporting.
        while self.by_stamp.len() > 10_000 {
            self.by_stamp.pop_first();
        }
    }

    /// Records a path an agent published.
    fn path(&mut self, reply: &Plan) {
        if let Some(&i) = self.index.get(&reply.robot) {
            let track = &mut self.robots[i].1;
            if track.paths.len() >= KEPT_PATHS {
                track.paths.remove(1);
            }
            track.paths.push(reply.clone());
            track.path_count += 1;
        }
    }

    /// Records contacts from the ground truth.
    fn contacts(&mut self, contacts: &[Contact]) {
        self.contacts.extend_from_slice(contacts);
    }

    /// The robots' true positions (ground truth under `[realism]`): their clearance from the
    /// static obstacles as it really is.
    fn true_positions(&mut self, robots: &[proto::msg::TruthRobot]) {
        for r in robots {
            if let Some(&i) = self.index.get(&r.id) {
                let track = &mut self.robots[i].1;
                let c = self.statics.clearance(map::to_vector(r.position)) - track.radius;
                track.min_clearance_true = track.min_clearance_true.min(c);
            }
        }
    }

    /// Notes the fleet time of a clock tick.
    fn tick(&mut self, stamp: f64) {
        self.first_tick.get_or_insert(stamp);
        self.origin.get_or_insert(stamp);
        self.fleet_time = self.fleet_time.max(stamp);
    }

    /// Seconds from the first clock tick to the one at `stamp`.
    pub fn since_first_tick(&self, stamp: f64) -> f64 {
        stamp - self.first_tick.unwrap_or(stamp)
    }

    /// The latest fleet time, from the start of the run.
    pub fn fleet_time(&self) -> f64 {
        self.fleet_time - self.origin.unwrap_or(0.0)
    }

    /// How many robots the run has.
    pub fn robots(&self) -> usize {
        self.robots.len()
    }

    /// How many robots have arrived.
    pub fn arrived(&self) -> usize {
        self.arrived
    }

    /// Whether every robot has arrived.
    pub fn all_arrived(&self) -> bool {
        self.arrived() == self.robots.len()
    }

    /// Whether every robot has its first path.
    pub fn all_planned(&self) -> bool {
        self.robots
            .iter()
            .all(|(_, t)| !t.paths.is_empty() || !t.has_goal)
    }

    /// The first path of each robot, and the path it drove.
    pub fn paths(&self) -> Vec<(String, Vec<Point>, Vec<Point>)> {
        self.robots
            .iter()
            .map(|(id, t)| {
                (
                    id.clone(),
                    t.paths
                        .first()
                        .map(|p| p.waypoints.clone())
                        .unwrap_or_default(),
                    t.trajectory.clone(),
                )
            })
            .collect()
    }

    /// What went wrong with robot `id` (`t`): no global path, no odometry, limits not kept.
    fn robot_problems(
        &self,
        id: &str,
        t: &Track,
        problems: &mut Vec<String>,
        warnings: &mut Vec<String>,
    ) {
        if t.paths.is_empty() && t.has_goal {
            problems.push(format!("robot {id} never got a global path"));
        }
        match t.motion.driven() {
            None => problems.push(format!(
                "robot {id}: no odometry came from its base (its position is not known)"
            )),
            // A simulated base past its limits is a fault of the fleet's own; a real one
            // (a real-time clock) may be the base's timing: said, with the figures.
            Some(d) if !d.limits_kept => {
                let text = format!(
                    "robot {id} drove beyond its limits (by more than {:.0} %, rates over {} s): {}",
                    driven::TOLERANCE * 100.0,
                    driven::WINDOW,
                    d.excess(t.motion.limits())
                );
                if self.scenario.clock.mode == proto::settings::ClockMode::Realtime {
                    warnings.push(text);
                } else {
                    problems.push(text);
                }
            }
            Some(_) => {}
        }
    }

    /// The report of the run so far, once what is still held is measured ([`RunRecord::flush`]).
    pub fn report(
        &mut self,
        scenario_file: &str,
        namespace: &str,
        ending: Ending,
        wall_time: f64,
        mut problems: Vec<String>,
    ) -> Report {
        self.flush();
        let limit = self.scenario.run.time_limit;
        let origin = self.origin.unwrap_or(0.0);
        let mut robots = Vec::new();
        let mut warnings = Vec::new();
        let finite = |d: f64| d.is_finite().then_some(d);
        for (id, t) in &self.robots {
            let collisions = self.contacts.iter().filter(|c| c.robot == *id).count();
            let radius = t.radius;
            let planned: Option<Vec<map::Vector>> = t
                .paths
                .first()
                .map(|p| p.waypoints.iter().copied().map(map::to_vector).collect());
            robots.push(RobotReport {
                id: id.clone(),
                arrived: t.arrived_at.is_some_and(|a| a - origin <= limit + 1e-9),
                time: t
                    .arrived_at
                    .or(t.last.as_ref().map(|l| l.stamp))
                    .map_or(0.0, |a| a - origin),
                length: t.length,
                min_distance: self
                    .scenario
                    .moving
                    .iter()
                    .zip(&t.min_distance)
                    .filter(|(_, d)| **d != f64::INFINITY)
                    .map(|(m, d)| (m.id.clone(), *d))
                    .collect(),
                min_robot_distance: t
                    .min_robot
                    .iter()
                    .map(|(&j, &d)| (self.robots[j].0.clone(), d))
                    .collect(),
                collisions,
                replans: t.path_count.saturating_sub(1),
                planned_length: t.paths.first().map_or(0.0, |p| p.length),
                min_clearance_planned: planned
                    .and_then(|p| finite(self.statics.path_clearance(&p) - radius)),
                // As it really was where the simulator says (`[realism]`), else as reported.
                min_clearance_driven: finite(t.min_clearance_true)
                    .or_else(|| finite(t.min_clearance)),
                driven: t.motion.driven(),
            });
            self.robot_problems(id, t, &mut problems, &mut warnings);
        }
        let firsts: BTreeMap<&str, &Plan> = self
            .robots
            .iter()
            .filter_map(|(id, t)| Some((id.as_str(), t.paths.first()?)))
            .collect();
        let initial = initial::initial_paths(&self.scenario, &firsts, limit);
        let min_robot_distance = robots
            .iter()
            .flat_map(|r| r.min_robot_distance.values().copied())
            .reduce(f64::min);
        // A run that serves goals ends when it is stopped; one of goals written before it,
        // when every robot has arrived.
        let success = if self.serves {
            ending == Ending::Interrupted
                && robots.iter().all(|r| r.collisions == 0)
                && problems.is_empty()
        } else {
            ending == Ending::Completed
                && robots.iter().all(|r| r.arrived && r.collisions == 0)
                && problems.is_empty()
        };
        Report {
            scenario: scenario_file.to_owned(),
            namespace: namespace.to_owned(),
            ending,
            success,
            fleet_time: self.fleet_time(),
            wall_time,
            min_robot_distance,
            robots,
            initial,
            contacts: self.contacts.clone(),
            problems,
            warnings,
            restarts: Vec::new(),
            recording: None,
            access: None,
        }
    }
}

impl EventSink for RunRecord {
    fn event(&mut self, event: &Event) -> Result<(), FleetError> {
        match event {
            Event::State(s) => {
                if let Some(&i) = self.index.get(&s.robot) {
                    self.in_order.push(i, s.stamp, 1, event.clone(), true);
                    self.measure_ready();
                }
            }
            Event::Path(p) => self.path(p),
            Event::Truth(t) => {
                self.contacts(&t.contacts);
                self.true_positions(&t.robots);
            }
            Event::Tick(c) => self.tick(c.stamp),
            Event::Odometry(o) => {
                if let Some(&i) = self.index.get(&o.robot) {
                    self.in_order.push(i, o.stamp, 0, event.clone(), false);
                    self.measure_ready();
                }
            }
        }
        Ok(())
    }

    /// Writes `report.json` and `run.svg`.
    fn finish(&mut self, report: &Report) -> Result<(), FleetError> {
        let path = self.dir.join("report.json");
        let json =
            serde_json::to_string_pretty(report).map_err(|e| FleetError::io(&path, e.into()))?;
        std::fs::write(&path, json + "\n").map_err(|e| FleetError::io(&path, e))?;
        let until = self.fleet_time().max(self.scenario.clock.step);
        let title = format!(
            "{}: initial paths dashed, driven paths solid, moving obstacles every 10 s",
            report.scenario
        );
        crate::record::figure::run_svg(
            &self.dir.join("run.svg"),
            &title,
            &self.scenario,
            &self.paths(),
            until,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::{Clock, PROTOCOL_VERSION};

    #[test]
    fn nothing_more_is_taken_once_every_robot_has_arrived() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n[[robots]]\nid = \"r1\"\nstart = [10.0, 10.0]\ngoal = [90.0, 90.0]\n",
            "t.toml",
        )
        .expect("valid");
        let mut record = RunRecord::new(&scenario, Path::new("/nonexistent"));
        let tick = |stamp: f64| {
            Event::Tick(Clock {
                version: PROTOCOL_VERSION,
                tick: (stamp * 10.0) as u64,
                stamp,
            })
        };
        let moving = Event::State(RobotState::at("r1", 0.1, [10.0, 10.0]));
        assert!(record.accepts(&moving) && record.accepts(&tick(0.1)));
        record.event(&moving).expect("taken");
        assert!(!record.accepts(&moving), "not newer");
        let arrived = Event::State(RobotState {
            mode: RobotMode::Arrived,
            ..RobotState::at("r1", 0.2, [90.0, 90.0])
        });
        record.event(&arrived).expect("taken");
        assert!(record.all_arrived());
        let after = Event::State(RobotState {
            mode: RobotMode::Arrived,
            ..RobotState::at("r1", 0.3, [90.0, 90.0])
        });
        assert!(!record.accepts(&after) && !record.accepts(&tick(0.3)));
    }

    #[test]
    fn under_realism_the_clearance_is_measured_where_the_robot_really_was() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n[[obstacles]]\nshape = \"polygon\"\npoints = [[50.0, 0.0], [60.0, 0.0], [60.0, 40.0], [50.0, 40.0]]\n[[robots]]\nid = \"r1\"\nstart = [10.0, 50.0]\ngoal = [90.0, 50.0]\nradius = 1.0\n",
            "t.toml",
        )
        .expect("valid");
        let report = |truth: bool| {
            let mut record = RunRecord::new(&scenario, Path::new("/nonexistent"));
            // It says it is 10 above the obstacle; it really was 2 above it.
            let state = Event::State(RobotState::at("r1", 0.1, [55.0, 50.0]));
            record.event(&state).expect("taken");
            let robots = if truth {
                vec![proto::msg::TruthRobot {
                    id: "r1".into(),
                    position: [55.0, 42.0],
                }]
            } else {
                Vec::new()
            };
            let truth = Event::Truth(proto::msg::GroundTruth {
                version: PROTOCOL_VERSION,
                tick: 1,
                stamp: 0.1,
                obstacles: Vec::new(),
                contacts: Vec::new(),
                robots,
            });
            record.event(&truth).expect("taken");
            let r = record.report("t.toml", "ns", Ending::Completed, 0.0, Vec::new());
            r.robots[0].min_clearance_driven.expect("an obstacle")
        };
        assert!((report(false) - 9.0).abs() < 1e-9, "as reported");
        assert!((report(true) - 1.0).abs() < 1e-9, "as it really was");
    }

    #[test]
    fn robots_are_measured_against_the_robots_near_them_at_equal_stamps() {
        let robot = |id: &str, x: f64| {
            format!(
                "[[robots]]\nid = \"{id}\"\nstart = [{x}, 50.0]\ngoal = [{x}, 90.0]\nradius = 1.0\n"
            )
        };
        // r1 and r2 come within 1 of each other, across a cell's edge; r3 stays far.
        let toml = format!(
            "[world]\nbounds = [-100.0, 0.0, 100.0, 100.0]\n{}{}{}",
            robot("r1", -4.0),
            robot("r2", 4.0),
            robot("r3", 60.0)
        );
        let scenario = Scenario::from_toml(&toml, "t.toml").expect("valid");
        let mut record = RunRecord::new(&scenario, Path::new("/nonexistent"));
        for (stamp, gap) in [(0.1, 8.0), (0.2, 3.0), (0.3, 6.0)] {
            for (id, x) in [("r1", -gap / 2.0), ("r2", gap / 2.0), ("r3", 60.0)] {
                let state = Event::State(RobotState::at(id, stamp, [x, 50.0]));
                record.event(&state).expect("taken");
            }
        }
        // A state of another stamp is no pair.
        let late = Event::State(RobotState::at("r3", 0.4, [1.0, 50.0]));
        record.event(&late).expect("taken");
        let r = record.report("t.toml", "ns", Ending::Completed, 0.0, Vec::new());
        let near = |i: usize| r.robots[i].min_robot_distance.clone();
        assert_eq!(near(0).len(), 1, "{:?}", near(0));
        assert!((near(0)["r2"] - 1.0).abs() < 1e-9 && (near(1)["r1"] - 1.0).abs() < 1e-9);
        assert!(near(2).is_empty(), "r3 never came near: {:?}", near(2));
        assert!((r.min_robot_distance.expect("a pair") - 1.0).abs() < 1e-9);
    }
}
