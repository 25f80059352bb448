//! `fleet bench lifelong`: hours of fleet time in which robots never park for good.
//!
//! A fleet is started to serve (`fleet run --serve`) on a map made by a robot or on a random
//! world with movers, its robots without goals; a seeded stream of tasks (random places,
//! free for the robots and reachable) keeps every robot busy (`saturated`: always more tasks
//! open than robots) or arrives at a rate (Poisson, in fleet time). Once the hours are over
//! no task is submitted, the open ones are given a while to end, and the fleet is stopped.
//!
//! Measured: tasks submitted, completed, failed (with their reasons), **lost** (accepted and
//! neither finished nor listed by the dispatcher at the end, or failed without a reason);
//! throughput; each completed task's time (assigned to succeeded) over its shortest possible
//! time (the grid way from its robot through its places, over the robot's speed), mean and
//! 95th percentile; **stalls** (a robot with an open goal that gained less than 0.5 m of its
//! way in 60 s of fleet time, along the path it has: a replan rebases it); contacts; the smallest clearance; wall over fleet time.
//! `--kill` kills one child with SIGKILL once, halfway.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use proto::Point;
use proto::keys::{Keys, Role};
use proto::mission::{
    GoalStatus, TaskAccepted, TaskList, TaskListRequest, TaskRequest, TaskState, TaskStatus,
};
use rand::{RngExt, SeedableRng};
use serde::Serialize;
use tokio_util::sync::CancellationToken;
use tracing::warn;
use transport::{Bus, Incoming, TransportConfig, ZenohMode};

use crate::FleetError;
use crate::launch::run::{LaunchConfig, run, socket_of};

/// A robot that gains less than this of its way in [`STALL_WINDOW`] has stalled.
pub const STALL_GAIN: f64 = 0.5;

/// Seconds of fleet time of the stall window.
pub const STALL_WINDOW: f64 = 60.0;

/// How the tasks come.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Load {
    /// Always more tasks open than robots.
    Saturated,
    /// This many tasks per hour of fleet time, at random (Poisson).
    PerHour(f64),
}

/// Which child `--kill` kills.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Victim {
    /// The dispatcher.
    Dispatcher,
    /// The agent of the first robot.
    Agent,
    /// The planner.
    Planner,
}

/// What `fleet bench lifelong` runs.
#[derive(Clone, Debug)]
pub struct LifelongOptions {
    /// A map made by a robot; a random world with movers when `None`.
    pub map: Option<PathBuf>,
    /// Robots.
    pub robots: usize,
    /// Hours of fleet time.
    pub hours: f64,
    /// How the tasks come.
    pub load: Load,
    /// The seed of the world and of the tasks.
    pub seed: u64,
    /// Kill this child once, halfway.
    pub kill: Option<Victim>,
    /// Robots per agent process.
    pub per_agent: usize,
    /// Where the scenario and the run go.
    pub out: PathBuf,
}

/// What the benchmark measured.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Lifelong {
    /// The scenario's file.
    pub scenario: String,
    /// Robots.
    pub robots: usize,
    /// Fleet seconds the tasks came for.
    pub fleet_time: f64,
    /// Wall seconds of the whole run.
    pub wall_time: f64,
    /// Tasks accepted.
    pub submitted: usize,
    /// Tasks refused at submission (a benchmark's places are all valid: should be 0).
    pub refused: usize,
    /// Tasks that succeeded.
    pub completed: usize,
    /// Tasks that failed, by reason.
    pub failed: BTreeMap<String, usize>,
    /// Tasks still open at the end (listed, not lost).
    pub open_at_end: usize,
    /// Tasks accepted and then neither finished nor listed, or failed without a reason.
    pub lost: usize,
    /// Completed tasks per hour of fleet time.
    pub throughput: f64,
    /// Completed tasks' time over their shortest possible time: mean.
    pub time_ratio_mean: Option<f64>,
    /// ... and 95th percentile.
    pub time_ratio_p95: Option<f64>,
    /// Robots with an open goal that gained less than 0.5 m in 60 s of fleet time.
    pub stalls: usize,
    /// Contacts the simulator found.
    pub contacts: usize,
    /// The smallest distance from a robot's boundary to a static obstacle.
    pub min_clearance: Option<f64>,
    /// Wall seconds over fleet seconds.
    pub wall_per_fleet: f64,
    /// The child killed, and when (fleet time).
    pub killed: Option<(Victim, f64)>,
    /// The children restarted.
    pub restarts: usize,
    /// Completed tasks given to a robot more than once (their time runs from the first).
    pub reassigned: usize,
    /// Each completed task, with its timeline.
    pub tasks: Vec<TaskTime>,
}

/// A completed task's timeline (fleet seconds).
#[derive(Clone, Debug, Default, Serialize)]
pub struct TaskTime {
    /// The task's id.
    pub id: String,
    /// The robot that did it.
    pub robot: String,
    /// Its shortest possible time: grid way over the speed.
    pub shortest: f64,
    /// When it was accepted.
    pub submitted: f64,
    /// When it was first given to a robot.
    pub assigned: f64,
    /// How many times it was given to a robot.
    pub attempts: u32,
    /// When it succeeded.
    pub finished: f64,
}

/// The scenario of the bench: `options`' world, its robots without goals, until stopped.
fn scenario(options: &LifelongOptions) -> Result<String, FleetError> {
    use crate::bench::generate;
    let toml = match &options.map {
        Some(map) => generate::on_map(
            map,
            options.seed,
            &generate::MapParams {
                robots: options.robots,
                ..generate::MapParams::default()
            },
        )?,
        None => generate::random(options.seed, &generate::RandomParams::scale(options.robots)),
    };
    let mut out = String::new();
    let mut has_run = false;
    for line in toml.lines() {
        if line.starts_with("goal = ") || line.starts_with("time_limit = ") {
            continue;
        }
        out.push_str(line);
        out.push('\n');
        if line.trim() == "[run]" {
            has_run = true;
            out.push_str("until = \"stopped\"\n");
        }
    }
    if !has_run {
        out.push_str("\n[run]\nuntil = \"stopped\"\n");
    }
    Ok(out)
}

/// A seeded stream of task places: free for a robot of the fleet's largest radius with its
/// clearance, and reachable.
pub(crate) struct Places {
    rng: rand_pcg::Pcg64Mcg,
    world: map::CollisionWorld,
    ways: dispatcher::ways::Ways,
    lo: map::Vector,
    hi: map::Vector,
    anchor: Point,
}

impl Places {
    pub(crate) fn new(s: &proto::Scenario, seed: u64) -> Places {
        let r = s
            .robots
            .iter()
            .map(|r| r.radius + r.clearance_in(s))
            .fold(0.0, f64::max);
        let world = s.collision_world(r + 0.1);
        let (lo, hi) = world.free_bounds();
        Places {
            rng: rand_pcg::Pcg64Mcg::seed_from_u64(seed ^ 0x7a5c),
            ways: dispatcher::ways::Ways::new(s, r),
            world,
            lo,
            hi,
            anchor: s.robots.first().map_or([0.0, 0.0], |r| r.start),
        }
    }

    pub(crate) fn next(&mut self) -> Point {
        for _ in 0..10_000 {
            let p = [
                self.rng.random_range(self.lo.x..self.hi.x),
                self.rng.random_range(self.lo.y..self.hi.y),
            ];
            if self.world.point_free(map::to_vector(p)) && self.ways.connected(self.anchor, p) {
                return p;
            }
        }
        self.anchor
    }
}

/// Each robot's way gained over the stall window, along the path it has: a new path (a
/// replan round a knot, say) makes its way left jump by more than it could have driven back
/// since its status before, and the window goes on from the new path's way, so that a robot
/// driving a detour gains what it drives and one replanning on the spot gains nothing.
#[derive(Default)]
struct Stalls {
    windows: HashMap<String, Window>,
    /// Each robot's speed (a robot not in it backs up at most [`STALL_GAIN`] a second).
    speeds: HashMap<String, f64>,
    count: usize,
}

/// One robot's stall window: its goal, when the window began and the way left then (rebased
/// on a new path), and its latest status's stamp and way left.
struct Window {
    goal: String,
    since: f64,
    left: f64,
    last: (f64, f64),
}

impl Stalls {
    fn new(s: &proto::Scenario) -> Stalls {
        Stalls {
            speeds: s.robots.iter().map(|r| (r.id.clone(), r.speed)).collect(),
            ..Stalls::default()
        }
    }

    fn take(&mut self, s: &GoalStatus) {
        let Some(id) = s.id.clone().filter(|_| !s.state.is_final()) else {
            self.windows.remove(&s.robot);
            return;
        };
        let speed = self.speeds.get(&s.robot).copied().unwrap_or(STALL_GAIN);
        let now = (s.stamp, s.distance_remaining);
        match self.windows.get_mut(&s.robot) {
            Some(w) if w.goal == id => {
                let backed = speed * (s.stamp - w.last.0).max(0.0) + STALL_GAIN;
                if s.distance_remaining - w.last.1 > backed {
                    w.left += s.distance_remaining - w.last.1;
                }
                w.last = now;
                if s.stamp - w.since >= STALL_WINDOW {
                    if w.left - s.distance_remaining < STALL_GAIN {
                        self.count += 1;
                        warn!(robot = %s.robot, goal = %id, stamp = s.stamp, left = s.distance_remaining, "stalled");
                    }
                    (w.since, w.left) = now;
                }
            }
            _ => {
                let w = Window {
                    goal: id,
                    since: s.stamp,
                    left: s.distance_remaining,
                    last: now,
                };
                self.windows.insert(s.robot.clone(), w);
            }
        }
    }
}

/// A client of the fleet being measured.
pub(crate) async fn client(ns: &str) -> Result<Bus, FleetError> {
    let mut config = TransportConfig::new(ns);
    config.connect = vec![format!("unixsock-stream/{}", socket_of(ns).display())];
    config.mode = Some(ZenohMode::Client);
    config.shm = false;
    let until = Instant::now() + Duration::from_secs(120);
    loop {
        match Bus::open(config.clone(), Role::Client).await {
            Ok(bus) => return Ok(bus),
            Err(e) if Instant::now() > until => return Err(e.into()),
            Err(_) => tokio::time::sleep(Duration::from_millis(200)).await,
        }
    }
}

/// A serving fleet started by a bench, and its client.
pub(crate) struct Serving {
    /// The bench's session, through the launcher's socket.
    pub bus: Bus,
    stop: CancellationToken,
    fleet: tokio::task::JoinHandle<Result<crate::launch::run::Outcome, FleetError>>,
    dir: PathBuf,
}

impl Serving {
    /// Starts `launch` to serve in namespace `ns` and connects to it.
    pub(crate) async fn start(
        mut launch: LaunchConfig,
        ns: &str,
        shutdown: &CancellationToken,
    ) -> Result<Serving, FleetError> {
        launch.progress = false;
        launch.serve = true;
        let dir = launch.out.clone().unwrap_or_default();
        let stop = shutdown.child_token();
        let fleet = tokio::spawn(run(launch, stop.clone()));
        let bus = client(ns).await?;
        Ok(Serving {
            bus,
            stop,
            fleet,
            dir,
        })
    }

    /// Closes the session and stops the fleet as Ctrl-C does; its outcome.
    pub(crate) async fn stop(self) -> Result<crate::launch::run::Outcome, FleetError> {
        self.bus.close().await;
        self.stop.cancel();
        self.fleet
            .await
            .map_err(|e| FleetError::io(&self.dir, std::io::Error::other(e.to_string())))?
    }
}

/// Runs the lifelong benchmark.
///
/// # Errors
/// The scenario cannot be made, the fleet cannot start, or the bus fails.
pub async fn lifelong(
    options: &LifelongOptions,
    shutdown: &CancellationToken,
) -> Result<Lifelong, FleetError> {
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let toml = scenario(options)?;
    let file = out.join("lifelong.toml");
    std::fs::write(&file, &toml).map_err(|e| FleetError::io(&file, e))?;
    let s = proto::Scenario::from_toml(&toml, &file)?;
    let ns = format!("lifelong-{}", std::process::id());
    let dir = out.join("run");
    let _ = std::fs::remove_dir_all(&dir);
    let mut launch = LaunchConfig::new(&file);
    launch.out = Some(dir.clone());
    launch.namespace = Some(ns.clone());
    launch.robots_per_agent = options.per_agent.max(1);
    let started = Instant::now();
    let fleet = Serving::start(launch, &ns, shutdown).await?;
    let result = drive(options, &s, &fleet.bus, &dir, shutdown).await;
    let outcome = fleet.stop().await?;
    let mut m = result?;
    let r = &outcome.report;
    m.scenario = file.display().to_string();
    m.wall_time = started.elapsed().as_secs_f64();
    m.wall_per_fleet = m.wall_time / r.fleet_time.max(1e-9);
    m.contacts = r.contacts.len();
    m.restarts = r.restarts.len();
    m.min_clearance = r
        .robots
        .iter()
        .filter_map(|x| x.min_clearance_driven)
        .reduce(f64::min);
    let json = serde_json::to_string_pretty(&m).map_err(|e| FleetError::io(out, e.into()))?;
    let summary = out.join("lifelong.json");
    std::fs::write(&summary, json + "\n").map_err(|e| FleetError::io(&summary, e))?;
    Ok(m)
}

/// What the bench follows while the fleet runs.
struct Follow {
    statuses: transport::Inbox<GoalStatus>,
    clock: transport::Inbox<proto::msg::Clock>,
    now: f64,
    stalls: Stalls,
    /// Each robot's latest goal and whether it had ended.
    ended: HashMap<String, (Option<String>, bool)>,
    tasks: transport::Inbox<TaskStatus>,
    /// Each task's first assignment: when, the way its robot had, and the robot.
    first: HashMap<String, (f64, Option<f64>, Option<String>)>,
    /// Each task's latest status as published (what the tally has when no list comes).
    latest: HashMap<String, TaskStatus>,
}

impl Follow {
    /// Takes what came; waits at most `wait` for it, or until a robot's goal ends (a robot
    /// may be free for the next task).
    async fn take(&mut self, wait: Duration) {
        let deadline = tokio::time::Instant::now() + wait;
        loop {
            tokio::select! {
                s = self.statuses.recv() => {
                    if let Some(Incoming::Message { message, .. }) = s {
                        self.stalls.take(&message);
                        let now = (message.id.clone(), message.state.is_final());
                        let before = self.ended.insert(message.robot.clone(), now.clone());
                        if now.1 && before.is_none_or(|b| b != now) {
                            return;
                        }
                    }
                }
                c = self.clock.recv() => {
                    // The newest tick is the time: a bench held up in its calls catches up at
                    // once instead of reading ticks one by one from its backlog.
                    let mut c = c;
                    while let Some(tick) = c {
                        if let Incoming::Message { message, .. } = tick {
                            self.now = self.now.max(message.stamp);
                        }
                        c = self.clock.try_recv();
                    }
                }
                t = self.tasks.recv() => {
                    if let Some(Incoming::Message { message: t, .. }) = t {
                        if let Some(at) = t.assigned {
                            let first = (at, t.planned_way, t.robot.clone());
                            self.first.entry(t.id.clone()).or_insert(first);
                        }
                        self.latest.insert(t.id.clone(), t);
                    }
                }
                _ = tokio::time::sleep_until(deadline) => return,
            }
        }
    }
}

/// Submits the tasks for the hours, kills the victim halfway, waits for the open tasks,
/// then tallies the tasks.
async fn drive(
    options: &LifelongOptions,
    s: &proto::Scenario,
    bus: &Bus,
    dir: &std::path::Path,
    shutdown: &CancellationToken,
) -> Result<Lifelong, FleetError> {
    let keys = bus.keys().clone();
    bus.wait_for(Role::Dispatcher, Duration::from_secs(300))
        .await?;
    let robots = s.robots.iter().map(|r| r.id.as_str());
    let status_keys = keys
        .for_robots(robots, proto::keys::Keys::robot_goal_status)
        .map_err(transport::TransportError::from)?;
    let mut follow = Follow {
        statuses: bus
            .subscribe_among(&keys.all_goal_statuses(), &status_keys, 65_536)
            .await?,
        clock: bus.subscribe(&keys.clock(), 65_536).await?,
        now: 0.0,
        stalls: Stalls::new(s),
        ended: HashMap::new(),
        tasks: bus.subscribe(&keys.all_task_statuses(), 65_536).await?,
        first: HashMap::new(),
        latest: HashMap::new(),
    };
    let mut places = Places::new(s, options.seed);
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(options.seed ^ 0x11fe);
    let mut m = Lifelong {
        robots: s.robots.len(),
        ..Lifelong::default()
    };
    let mut accepted: Vec<String> = Vec::new();
    let end = options.hours * 3600.0;
    let mut next_arrival = 0.0;
    let half = end / 2.0;
    while follow.now < end && !shutdown.is_cancelled() {
        follow.take(Duration::from_millis(200)).await;
        if let Some(victim) = options.kill
            && m.killed.is_none()
            && follow.now >= half
        {
            kill(dir, victim);
            m.killed = Some((victim, follow.now));
        }
        let want = match options.load {
            Load::Saturated => {
                let open = open_tasks(bus, &keys).await;
                (s.robots.len() + 2).saturating_sub(open.unwrap_or(usize::MAX))
            }
            Load::PerHour(rate) => {
                let mut n = 0;
                while next_arrival <= follow.now {
                    n += 1;
                    let u: f64 = rng.random_range(1e-9..1.0);
                    next_arrival += -u.ln() * 3600.0 / rate.max(1e-9);
                }
                n
            }
        };
        for _ in 0..want {
            let task = TaskRequest::to(vec![places.next()]);
            match bus
                .call::<_, TaskAccepted>(&keys.tasks(), &task, Duration::from_secs(30))
                .await
            {
                Ok(a) => accepted.push(a.id),
                Err(e) => {
                    m.refused += 1;
                    warn!(error = %e, "a task was not accepted");
                }
            }
        }
    }
    m.fleet_time = follow.now;
    // The open tasks get a while to end.
    let drain = follow.now + 600.0;
    while follow.now < drain && !shutdown.is_cancelled() {
        follow.take(Duration::from_millis(500)).await;
        if open_tasks(bus, &keys).await == Some(0) {
            break;
        }
    }
    m.stalls = follow.stalls.count;
    tally(&mut m, bus, &keys, s, &accepted, &places.ways, &follow).await;
    Ok(m)
}

async fn open_tasks(bus: &Bus, keys: &Keys) -> Option<usize> {
    let request = TaskListRequest {
        open: true,
        ..TaskListRequest::default()
    };
    bus.call::<_, TaskList>(&keys.task_list(), &request, Duration::from_secs(10))
        .await
        .ok()
        .map(|l| l.tasks.len())
}

/// Kills `victim` with SIGKILL.
fn kill(dir: &std::path::Path, victim: Victim) {
    let pids = std::fs::read_to_string(dir.join("logs/pids.txt")).unwrap_or_default();
    let wanted = |name: &str| match victim {
        Victim::Dispatcher => name == "dispatcher",
        Victim::Planner => name == "planner",
        Victim::Agent => name.starts_with("agent-"),
    };
    let pid = pids.lines().rev().find_map(|l| {
        let (name, pid) = l.split_once(' ')?;
        wanted(name)
            .then(|| pid.trim().parse::<i32>().ok())
            .flatten()
    });
    if let Some(pid) = pid {
        use nix::sys::signal::{Signal, kill};
        let _ = kill(nix::unistd::Pid::from_raw(pid), Signal::SIGKILL);
    } else {
        warn!(?victim, "no such child to kill");
    }
}

/// Counts the tasks as the dispatcher lists them at the end.
async fn tally(
    m: &mut Lifelong,
    bus: &Bus,
    keys: &Keys,
    s: &proto::Scenario,
    accepted: &[String],
    ways: &dispatcher::ways::Ways,
    follow: &Follow,
) {
    let first = &follow.first;
    m.submitted = accepted.len();
    let list = bus
        .call::<_, TaskList>(
            &keys.task_list(),
            &TaskListRequest::default(),
            Duration::from_secs(30),
        )
        .await;
    // The dispatcher's list is the record; the statuses followed fill in what it lacks (no
    // list at all when the dispatcher is gone at the end).
    let list = list.unwrap_or_else(|e| {
        warn!(error = %e, "the dispatcher did not list the tasks; counting the statuses followed");
        TaskList::default()
    });
    let mut by_id: HashMap<&str, &TaskStatus> = follow
        .latest
        .iter()
        .map(|(id, t)| (id.as_str(), t))
        .collect();
    by_id.extend(list.tasks.iter().map(|t| (t.id.as_str(), t)));
    // Each task against its own (first) robot's speed: robots of a random world differ.
    let speed_of =
        |robot: Option<&str>| robot.and_then(|r| s.robot(r)).map_or(f64::NAN, |r| r.speed);
    let mut ratios = Vec::new();
    for id in accepted {
        let Some(t) = by_id.get(id.as_str()) else {
            m.lost += 1;
            continue;
        };
        match t.state {
            TaskState::Succeeded => {
                m.completed += 1;
                let between: f64 = t
                    .places
                    .windows(2)
                    .filter_map(|w| ways.between(w[0], w[1]))
                    .sum();
                // A task given again (its goal aborted) is timed from its first robot's
                // start, against the way that robot had.
                let (assigned, way, robot) = match first.get(&t.id) {
                    Some((at, way, robot)) => (
                        Some(*at),
                        way.or(t.planned_way),
                        robot.as_deref().or(t.robot.as_deref()),
                    ),
                    None => (t.assigned, t.planned_way, t.robot.as_deref()),
                };
                m.reassigned += usize::from(t.attempts > 1);
                let shortest = (way.unwrap_or(0.0) + between) / speed_of(robot);
                if let (Some(a), Some(f)) = (assigned, t.finished)
                    && shortest > 1.0
                {
                    ratios.push((f - a) / shortest);
                    m.tasks.push(TaskTime {
                        id: t.id.clone(),
                        robot: t.robot.clone().unwrap_or_default(),
                        shortest,
                        submitted: t.submitted,
                        assigned: a,
                        attempts: t.attempts,
                        finished: f,
                    });
                }
            }
            TaskState::Failed | TaskState::Canceled => match &t.reason {
                Some(r) => *m.failed.entry(r.clone()).or_default() += 1,
                None => m.lost += 1,
            },
            _ => m.open_at_end += 1,
        }
    }
    m.throughput = m.completed as f64 / (m.fleet_time / 3600.0).max(1e-9);
    ratios.sort_by(f64::total_cmp);
    if !ratios.is_empty() {
        m.time_ratio_mean = Some(ratios.iter().sum::<f64>() / ratios.len() as f64);
        let k = ((ratios.len() as f64 * 0.95).ceil() as usize).clamp(1, ratios.len()) - 1;
        m.time_ratio_p95 = Some(ratios[k]);
    }
}

/// The measured figures as a table.
pub fn lifelong_table(m: &Lifelong) -> String {
    let f = |x: Option<f64>| x.map_or_else(|| "-".into(), |v| format!("{v:.2}"));
    let failed: usize = m.failed.values().sum();
    let mut out = format!(
        "robots {}, {:.0} s of fleet time, {:.0} s wall (wall/fleet {:.3})\n",
        m.robots, m.fleet_time, m.wall_time, m.wall_per_fleet
    );
    out += &format!(
        "tasks: {} submitted, {} completed, {} failed, {} open at the end, {} lost, {} refused\n",
        m.submitted, m.completed, failed, m.open_at_end, m.lost, m.refused
    );
    out += &format!(
        "throughput {:.1} tasks/h; time over shortest: mean {}, p95 {}; {} given twice or more\n",
        m.throughput,
        f(m.time_ratio_mean),
        f(m.time_ratio_p95),
        m.reassigned
    );
    out += &format!(
        "stalls {}, contacts {}, smallest clearance {}, restarts {}\n",
        m.stalls,
        m.contacts,
        f(m.min_clearance),
        m.restarts
    );
    for (reason, n) in &m.failed {
        out += &format!("  failed ({n}): {reason}\n");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::mission::GoalState;
    use proto::msg::RobotMode;

    fn status(stamp: f64, left: f64) -> GoalStatus {
        GoalStatus {
            version: proto::msg::PROTOCOL_VERSION,
            robot: "r1".into(),
            stamp,
            id: Some("g".into()),
            state: GoalState::Executing,
            reason: None,
            goal: Some([0.0, 0.0]),
            waypoints: Vec::new(),
            distance_remaining: left,
            time_remaining: left,
            eta: stamp + left,
            position: [0.0, 0.0],
            mode: RobotMode::Avoiding,
        }
    }

    /// The stalls counted over 61 s of statuses, one a second, the way left `left(t)`.
    fn stalls(left: impl Fn(f64) -> f64) -> usize {
        let mut s = Stalls::default();
        s.speeds.insert("r1".into(), 1.0);
        for t in 0..=61 {
            s.take(&status(f64::from(t), left(f64::from(t))));
        }
        s.count
    }

    #[test]
    fn a_stall_is_no_gain_along_the_path_it_has() {
        // Standing, or rocking on the spot: stalled.
        assert_eq!(stalls(|_| 10.0), 1);
        assert_eq!(stalls(|t| 10.0 + 0.2 * (t % 2.0)), 1);
        // Driving on: not.
        assert_eq!(stalls(|t| 70.0 - t), 0);
        // A replan at 20 s onto a detour 20 longer, driven at half speed: not stalled.
        assert_eq!(stalls(|t| if t < 20.0 { 10.0 } else { 50.0 - 0.5 * t }), 0);
        // A replan that leaves it where it was: stalled all the same.
        assert_eq!(stalls(|t| if t < 20.0 { 10.0 } else { 30.0 }), 1);
    }
}
