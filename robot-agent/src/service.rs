//! The agent process: one or more robots on the bus.
//!
//! For each robot it hosts, the agent
//! 1. asks the planner service for a global path (`fleet/<ns>/planner/plan`), waiting for the
//!    planner's liveliness token and retrying with backoff while none answers, and publishes
//!    the path it got on `fleet/<ns>/robots/<id>/path`;
//! 2. publishes the robot's state at fleet time 0 and announces the robot with a liveliness
//!    token `fleet/<ns>/alive/agent/<id>` (the simulator's lockstep barrier counts these);
//! 3. answers every [`Clock`] tick `k` with the robot's state at `t_{k+1}`, driven by the
//!    [`Driver`] from the tracks (`fleet/<ns>/tracks`) and the other robots' states
//!    (`fleet/<ns>/robots/<id>/state`), both through the hot path (iceoryx2 on one host);
//! 4. asks for a new path from where the robot is when it has been blocked too long.
//!
//! On the lockstep clock a tick's inputs are waited for, so that a run is reproducible: the
//! tracks of the tick when a sensor reading was due at it (by the scenario's `[sensors]`
//! schedule, and only while a tracker is alive), and the state at the tick of every other
//! robot whose agent is alive. An input that does not come within half the scenario's
//! `agent_timeout` (wall time) is given up for that tick and not waited for again until it
//! comes back. On a real-time clock (`realtime`) nothing is waited for.
//!
//! Tracks older than `stale_after` seconds of fleet time are stale: the robots stop until
//! fresh tracks come.

use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use map::to_vector;
use proto::keys::Role;
use proto::msg::{Clock, ErrorCode, Plan, PlanRequest, RobotState, TrackBatch};
use proto::settings::{ClockMode, ReadingSchedule};
use proto::{Obstacle, Scenario};
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::HotPublisher;
use transport::{Bus, PlanCallError, TransportError};
use transport::{Incoming, Liveliness, MessagePublisher};

use crate::driver::{Driver, DriverSettings};
use crate::morphin::Mover;

/// Errors of the agent.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A robot named on the command line is not in the scenario.
    #[error("robot `{0}` is not in the scenario")]
    UnknownRobot(String),
    /// No planner answered in time.
    #[error(
        "no path for robot `{robot}` from the planner within {patience:?} (is `planner serve` running in this namespace?)"
    )]
    NoPath {
        /// The robot.
        robot: String,
        /// How long the agent tried.
        patience: Duration,
    },
    /// The planner refused a robot's mission for good.
    #[error("the planner refused robot `{robot}`: {code}: {message}")]
    Refused {
        /// The robot.
        robot: String,
        /// The planner's code.
        code: ErrorCode,
        /// Its explanation.
        message: String,
    },
}

/// What an agent runs.
#[derive(Clone, Debug)]
pub struct AgentConfig {
    /// The scenario (validated).
    pub scenario: Scenario,
    /// The robots this process drives (ids of the scenario).
    pub robots: Vec<String>,
    /// Driving settings.
    pub driver: DriverSettings,
    /// Never wait for a tick's inputs (the clock is real time, e.g. live trackers).
    pub realtime: bool,
    /// Tracks older than this many seconds of fleet time are stale.
    pub stale_after: f64,
    /// How long one plan request may take.
    pub plan_timeout: Duration,
    /// How long to keep trying to get the first path before giving up.
    pub plan_patience: Duration,
}

impl AgentConfig {
    /// Defaults for these robots of `scenario`; real time when the scenario's clock is.
    pub fn new(scenario: Scenario, robots: Vec<String>) -> AgentConfig {
        let realtime = scenario.clock.mode != ClockMode::Lockstep;
        AgentConfig {
            scenario,
            robots,
            driver: DriverSettings::default(),
            realtime,
            stale_after: 0.5,
            plan_timeout: Duration::from_secs(30),
            plan_patience: Duration::from_secs(120),
        }
    }
}

/// Counters of a run, readable while it goes.
#[derive(Debug, Default)]
pub struct AgentStats {
    /// Clock ticks answered.
    pub ticks: AtomicU64,
    /// Plans received (first paths and replans).
    pub plans: AtomicU64,
    /// Replans asked for.
    pub replans: AtomicU64,
    /// Samples refused: undecodable, wrong version, non-finite values.
    pub malformed: AtomicU64,
    /// Robot-ticks driven on stale tracks (the robot stopped).
    pub stale: AtomicU64,
    /// Tick inputs given up after the wait (tracks or another robot's state).
    pub late_inputs: AtomicU64,
}

/// An input of a tick.
enum Input {
    Tracks(TrackBatch),
    Peer(RobotState),
}

/// What the agent knows of the world besides its own robots.
struct Inputs {
    tracks: Option<TrackBatch>,
    /// The latest few states of each other robot, oldest first. A quick peer may already have
    /// answered the tick being handled; its state at the tick is the one used, so that the
    /// outcome does not depend on who was faster.
    peers: BTreeMap<String, VecDeque<RobotState>>,
}

/// States kept per peer.
const PEER_HISTORY: usize = 4;

fn finite(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

impl Inputs {
    fn take(&mut self, input: Input, stats: &AgentStats) {
        match input {
            Input::Tracks(batch) => {
                let ok = batch.stamp.is_finite()
                    && batch.tracks.iter().all(|t| {
                        finite(t.position)
                            && finite(t.velocity)
                            && t.radius.is_finite()
                            && t.radius >= 0.0
                    });
                if !ok {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    warn!(
                        stamp = batch.stamp,
                        "refused a track batch with non-finite values"
                    );
                    return;
                }
                if self.tracks.as_ref().is_none_or(|t| batch.stamp >= t.stamp) {
                    self.tracks = Some(batch);
                }
            }
            Input::Peer(state) => {
                if !(state.stamp.is_finite() && finite(state.position) && finite(state.velocity)) {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    warn!(robot = %state.robot, "refused a robot state with non-finite values");
                    return;
                }
                let history = self.peers.entry(state.robot.clone()).or_default();
                if history.back().is_none_or(|s| state.stamp > s.stamp) {
                    history.push_back(state);
                    if history.len() > PEER_HISTORY {
                        history.pop_front();
                    }
                }
            }
        }
    }

    fn tracks_at(&self, t: f64) -> bool {
        self.tracks.as_ref().is_some_and(|b| b.stamp >= t - 1e-9)
    }

    fn peer_at(&self, id: &str, t: f64) -> bool {
        self.peers
            .get(id)
            .and_then(VecDeque::back)
            .is_some_and(|s| s.stamp >= t - 1e-9)
    }

    /// Each peer's state at `t`: the latest stamped at or before it (else its oldest).
    fn peers_at(&self, t: f64) -> impl Iterator<Item = &RobotState> {
        self.peers.values().filter_map(move |h| {
            h.iter()
                .rev()
                .find(|s| s.stamp <= t + 1e-9)
                .or_else(|| h.front())
        })
    }
}

/// One robot of this process.
struct Hosted {
    driver: Driver,
    state: HotPublisher<RobotState>,
    path: MessagePublisher<Plan>,
}

/// Asks for a path for `driver` from where it is, retrying while the planner is not up or
/// overloaded, for at most `patience`; `None` on shutdown.
async fn plan(
    bus: &Bus,
    driver: &Driver,
    obstacles: Option<Vec<Obstacle>>,
    config: &AgentConfig,
    patience: Duration,
    shutdown: &CancellationToken,
) -> Result<Option<Plan>, AgentError> {
    let p = driver.position();
    let g = driver.goal();
    let mut request = PlanRequest::new(driver.id(), [p.x, p.y], [g.x, g.y]);
    request.radius = Some(driver.radius());
    request.obstacles = obstacles;
    let until = Instant::now() + patience;
    let mut backoff = Duration::from_millis(100);
    loop {
        if shutdown.is_cancelled() {
            return Ok(None);
        }
        let left = until.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Err(AgentError::NoPath {
                robot: driver.id().to_owned(),
                patience,
            });
        }
        let attempt = async {
            bus.wait_for(Role::Planner, left).await?;
            bus.request_plan(&request, config.plan_timeout.min(left))
                .await
                .map_err(|e| match e {
                    PlanCallError::Transport(t) => AgentError::Transport(t),
                    PlanCallError::Rejected(r) => AgentError::Refused {
                        robot: driver.id().to_owned(),
                        code: r.error,
                        message: r.message,
                    },
                })
        };
        let result = tokio::select! {
            _ = shutdown.cancelled() => return Ok(None),
            r = attempt => r,
        };
        match result {
            Ok(reply) => return Ok(Some(reply)),
            Err(AgentError::Refused { code, .. })
                if matches!(code, ErrorCode::Overloaded | ErrorCode::Internal) =>
            {
                debug!(robot = driver.id(), %code, "planner busy; retrying");
            }
            Err(AgentError::Transport(e)) => {
                debug!(robot = driver.id(), error = %e, "planner not reachable; retrying");
            }
            Err(e) => return Err(e),
        }
        tokio::select! {
            _ = shutdown.cancelled() => return Ok(None),
            _ = tokio::time::sleep(backoff.min(left)) => {}
        }
        backoff = (backoff * 2).min(Duration::from_secs(2));
    }
}

/// The static map plus a disc around each mover near the robot, so that a new path goes round
/// what blocks it. Discs that would swallow the robot's position or goal are left out.
fn replan_obstacles(scenario: &Scenario, driver: &Driver, movers: &[Mover]) -> Vec<Obstacle> {
    let mut obstacles = scenario.obstacles.clone();
    let d_c = scenario.morphin.collision_distance;
    for m in movers {
        let radius = m.radius + d_c * 0.5;
        let keep_clear = radius + driver.radius() + 0.5;
        if (m.position - driver.position()).length() <= keep_clear
            || (m.position - driver.goal()).length() <= keep_clear
            || (m.position - driver.position()).length() > scenario.morphin.window_radius * 2.0
        {
            continue;
        }
        obstacles.push(Obstacle::Circle {
            center: [m.position.x, m.position.y],
            radius,
        });
    }
    obstacles
}

/// Applies a liveliness change to the set of processes alive.
fn follow(alive: &mut HashSet<String>, change: Liveliness) {
    match change {
        Liveliness::Up(id) => alive.insert(id),
        Liveliness::Down(id) => alive.remove(&id),
    };
}

/// Runs the agent until shutdown or the bus closes.
///
/// # Errors
/// [`AgentError`] when a robot is unknown, the planner refuses a mission, or the bus fails.
pub async fn run(
    config: AgentConfig,
    bus: Arc<Bus>,
    shutdown: CancellationToken,
    stats: Arc<AgentStats>,
) -> Result<(), AgentError> {
    let scenario = &config.scenario;
    let keys = bus.keys().clone();
    let hosted_ids: HashSet<&str> = config.robots.iter().map(String::as_str).collect();
    for id in &config.robots {
        if scenario.robot(id).is_none() {
            return Err(AgentError::UnknownRobot(id.clone()));
        }
    }
    // Inputs first, so that nothing published after our announcement is missed.
    let (input_tx, mut inputs_rx) = mpsc::channel::<Input>(4096);
    let mut readers = Vec::new();
    let mut tracks = bus.hot_subscriber::<TrackBatch>(&keys.tracks()).await?;
    {
        let tx = input_tx.clone();
        readers.push(tokio::spawn(async move {
            while let Some(r) = tracks.recv().await {
                if tx.send(Input::Tracks(r.message)).await.is_err() {
                    break;
                }
            }
        }));
    }
    let peer_ids: Vec<String> = scenario
        .robots
        .iter()
        .map(|r| r.id.clone())
        .filter(|id| !hosted_ids.contains(id.as_str()))
        .collect();
    for id in &peer_ids {
        let mut sub = bus
            .hot_subscriber::<RobotState>(&keys.robot_state(id).map_err(TransportError::from)?)
            .await?;
        let tx = input_tx.clone();
        readers.push(tokio::spawn(async move {
            while let Some(r) = sub.recv().await {
                if tx.send(Input::Peer(r.message)).await.is_err() {
                    break;
                }
            }
        }));
    }
    drop(input_tx);
    let mut clock = bus.subscribe::<Clock>(&keys.clock(), 4096).await?;
    let mut agents_alive = bus.watch_alive(Role::Agent).await?;
    let mut trackers_alive = bus.watch_alive(Role::Tracker).await?;

    // 1. The global paths.
    let mut hosted = Vec::new();
    for id in &config.robots {
        let robot = scenario
            .robot(id)
            .ok_or_else(|| AgentError::UnknownRobot(id.clone()))?;
        let mut driver = Driver::new(robot, scenario, config.driver.clone());
        let Some(reply) = plan(
            &bus,
            &driver,
            None,
            &config,
            config.plan_patience,
            &shutdown,
        )
        .await?
        else {
            return Ok(());
        };
        info!(
            robot = %id, length = reply.length, method = ?reply.method,
            feasible = reply.feasible, "global path"
        );
        if !reply.feasible {
            warn!(robot = %id, "the planner found no collision-free path; driving its best attempt");
        }
        driver.set_path(&reply.waypoints);
        stats.plans.fetch_add(1, Ordering::Relaxed);
        let state = bus
            .hot_publisher::<RobotState>(&keys.robot_state(id).map_err(TransportError::from)?)
            .await?;
        let path = bus
            .publisher::<Plan>(&keys.robot_path(id).map_err(TransportError::from)?)
            .await?;
        path.put(&reply).await?;
        hosted.push(Hosted {
            driver,
            state,
            path,
        });
    }
    // 2. Where the robots are, then who they are.
    let start_stamp = if config.realtime { f64::NAN } else { 0.0 };
    if !config.realtime {
        for h in &hosted {
            h.state.publish(&h.driver.state(start_stamp)).await?;
        }
    }
    let mut tokens = Vec::new();
    for h in &hosted {
        tokens.push(bus.announce(Role::Agent, h.driver.id()).await?);
    }
    info!(robots = ?config.robots, realtime = config.realtime, "agent running");

    let mut inputs = Inputs {
        tracks: None,
        peers: BTreeMap::new(),
    };
    let mut peers_up: HashSet<String> = HashSet::new();
    let mut trackers_up: HashSet<String> = HashSet::new();
    // Inputs given up once: not waited for again until they come back.
    let mut late_peers: HashSet<String> = HashSet::new();
    let mut tracks_late = false;
    let mut schedule = ReadingSchedule::new(&scenario.sensors);
    let wait = Duration::from_secs_f64(scenario.clock.agent_timeout * 0.5);
    let step = scenario.clock.step;
    let fleet_radius: HashMap<&str, f64> = scenario
        .robots
        .iter()
        .map(|r| (r.id.as_str(), r.radius))
        .collect();
    let mut last_tick: Option<f64> = None;

    'ticks: loop {
        let tick = tokio::select! {
            _ = shutdown.cancelled() => break,
            c = clock.recv() => match c {
                Some(Incoming::Message { message, .. }) => message,
                Some(Incoming::Malformed { key, error }) => {
                    stats.malformed.fetch_add(1, Ordering::Relaxed);
                    warn!(%key, %error, "refused a clock sample");
                    continue;
                }
                None => break,
            },
            input = inputs_rx.recv() => {
                match input {
                    Some(input) => inputs.take(input, &stats),
                    None => break,
                }
                continue;
            }
            change = agents_alive.recv() => {
                match change {
                    Some(change) => follow(&mut peers_up, change),
                    None => break,
                }
                continue;
            }
            change = trackers_alive.recv() => {
                match change {
                    Some(change) => follow(&mut trackers_up, change),
                    None => break,
                }
                continue;
            }
        };
        let t = tick.stamp;
        if !t.is_finite() || last_tick.is_some_and(|l| t <= l + 1e-9) {
            debug!(stamp = t, "ignored a clock tick that does not move forward");
            continue;
        }
        let dt = match (config.realtime, last_tick) {
            (true, Some(l)) => (t - l).clamp(0.0, 5.0 * step),
            _ => step,
        };
        last_tick = Some(t);
        // The tick's inputs.
        if !config.realtime {
            let want_tracks = schedule.due(t) && !trackers_up.is_empty() && !tracks_late;
            let deadline = Instant::now() + wait;
            loop {
                while let Some(change) = agents_alive.try_recv() {
                    follow(&mut peers_up, change);
                }
                let missing_peers: Vec<&String> = peer_ids
                    .iter()
                    .filter(|id| {
                        peers_up.contains(*id)
                            && !late_peers.contains(*id)
                            && !inputs.peer_at(id, t)
                    })
                    .collect();
                let missing_tracks = want_tracks && !inputs.tracks_at(t);
                if missing_peers.is_empty() && !missing_tracks {
                    break;
                }
                tokio::select! {
                    _ = shutdown.cancelled() => break 'ticks,
                    input = inputs_rx.recv() => match input {
                        Some(input) => inputs.take(input, &stats),
                        None => break 'ticks,
                    },
                    _ = tokio::time::sleep_until(deadline) => {
                        if missing_tracks {
                            tracks_late = true;
                            stats.late_inputs.fetch_add(1, Ordering::Relaxed);
                            warn!(stamp = t, "no tracks for this tick in time; not waiting for them until they come");
                        }
                        for id in missing_peers {
                            stats.late_inputs.fetch_add(1, Ordering::Relaxed);
                            warn!(robot = %id, stamp = t, "no state of this robot for the tick in time; not waiting for it until it reports");
                            late_peers.insert(id.clone());
                        }
                        break;
                    }
                }
            }
        }
        if inputs.tracks_at(t) {
            tracks_late = false;
        }
        late_peers.retain(|id| !inputs.peer_at(id, t));
        // Every robot's mover at time t: remote peers from their states, hosted ones from the
        // drivers before any of them steps.
        let mut robots: Vec<(String, Mover)> = inputs
            .peers_at(t)
            .map(|s| {
                let age = (t - s.stamp).max(0.0);
                let v = to_vector(s.velocity);
                (
                    s.robot.clone(),
                    Mover {
                        position: to_vector(s.position) + v * age,
                        velocity: v,
                        radius: fleet_radius.get(s.robot.as_str()).copied().unwrap_or(0.0),
                    },
                )
            })
            .collect();
        robots.extend(
            hosted
                .iter()
                .map(|h| (h.driver.id().to_owned(), h.driver.as_mover())),
        );
        // The same order however the robots are spread over processes.
        robots.sort_by(|a, b| a.0.cmp(&b.0));
        let fresh = inputs
            .tracks
            .as_ref()
            .is_some_and(|b| b.stamp >= t - config.stale_after - 1e-9);
        let tracks: Vec<Mover> = match &inputs.tracks {
            Some(batch) if fresh => batch
                .tracks
                .iter()
                .map(|tr| {
                    let v = to_vector(tr.velocity);
                    Mover {
                        position: to_vector(tr.position) + v * (t - batch.stamp).max(0.0),
                        velocity: v,
                        radius: tr.radius,
                    }
                })
                // A track on top of a robot of the fleet is that robot (a live sensor sees
                // robots too); the robot's own state describes it better.
                .filter(|m| {
                    !robots
                        .iter()
                        .any(|(_, r)| (r.position - m.position).length() <= r.radius + 1.0)
                })
                .collect(),
            _ => Vec::new(),
        };
        for h in hosted.iter_mut() {
            let id = h.driver.id().to_owned();
            let mut movers = tracks.clone();
            movers.extend(robots.iter().filter(|(r, _)| *r != id).map(|(_, m)| *m));
            if fresh && h.driver.wants_replan(t) {
                stats.replans.fetch_add(1, Ordering::Relaxed);
                info!(robot = %id, stamp = t, "blocked; asking for a new path");
                let obstacles = replan_obstacles(scenario, &h.driver, &movers);
                match plan(&bus, &h.driver, Some(obstacles), &config, wait, &shutdown).await {
                    Ok(Some(reply)) if reply.feasible => {
                        stats.plans.fetch_add(1, Ordering::Relaxed);
                        h.driver.set_path(&reply.waypoints);
                        h.path.put(&reply).await?;
                    }
                    Ok(_) => h.driver.retry_later(t),
                    Err(e) => {
                        warn!(robot = %id, error = %e, "replanning failed; staying on the old path");
                        h.driver.retry_later(t);
                    }
                }
            }
            if !fresh {
                stats.stale.fetch_add(1, Ordering::Relaxed);
            }
            let state = h.driver.step(t, dt, &movers, fresh);
            h.state.publish(&state).await?;
        }
        stats.ticks.fetch_add(1, Ordering::Relaxed);
    }
    drop(tokens);
    for r in readers {
        r.abort();
    }
    info!(ticks = stats.ticks.load(Ordering::Relaxed), "agent stopped");
    Ok(())
}
