//! The agent process: one or more robots on the bus.
//!
//! For each robot it hosts, the agent
//! 1. asks the planner service for a global path ([`crate::plan_client`]) and publishes the
//!    path it got on `fleet/<ns>/robots/<id>/path`;
//! 2. announces the robot with a liveliness token `fleet/<ns>/alive/agent/<id>` (the
//!    simulator's lockstep barrier counts these);
//! 3. answers every tick `k` with the robot's [`VelocityCommand`] for `t_k`
//!    (`fleet/<ns>/robots/<id>/cmd`) and its [`RobotState`] at `t_k`
//!    (`fleet/<ns>/robots/<id>/state`, through the hot path: iceoryx2 on one host), decided
//!    by the [`Driver`] from the robot's odometry at `t_k` (`fleet/<ns>/robots/<id>/odom`,
//!    from the simulator or the robot's base), the tracks (`fleet/<ns>/tracks`) and the other
//!    robots' states of the tick before;
//! 4. asks for a new path from where the robot is when it has been blocked too long.
//!
//! It never moves a robot itself: a robot whose odometry has not come is not driven (and
//! is logged once); one whose odometry is older than `stale_after` gets a zero command, and
//! every robot gets one when the agent stops.
//!
//! On the lockstep clock the agent ticks when its robots' odometry of a new tick comes (each
//! robot runs on its own time in the simulator; the [`Clock`] is the slowest robot's), and a
//! tick's inputs are waited for, so that a run is reproducible
//! ([`crate::inputs::Barrier`]); an input that does not come within half the scenario's
//! `agent_timeout` (wall time) is given up for that tick. On a real-time clock (`realtime`)
//! the agent ticks on the [`Clock`] and nothing is waited for. The movers of a tick are
//! [`crate::movers::TickMovers`].
//!
//! Tracks older than `stale_after` seconds of fleet time are stale: the robots stop until
//! fresh tracks come.
//!
//! An agent restarted in the middle of a run (`resume`, a [`Snapshot`] from the launcher)
//! skips steps 1 and 2's state: each robot goes on from its last state on its last path
//! ([`Driver::resume`]), the other robots' states and the tracks of the snapshot are its
//! first inputs, and the ticks its robots already answered are behind it.

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use map::motion::Twist;
use proto::Scenario;
use proto::keys::Role;
use proto::mission::GoalState;
use proto::msg::{Clock, Odometry, RobotState, TrackBatch, VelocityCommand};
use proto::settings::ClockMode;
use proto::snapshot::Snapshot;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::{AliveWatch, Bus, FanIn, Inbox, Incoming, StateInterest, TransportError};

use crate::AgentError;
use crate::driver::{Driver, DriverSettings};
use crate::goals::{self, GoalServices};
use crate::hosted::{AgentStats, Hosted};
use crate::idle;
use crate::inputs::{Barrier, Input, Inputs, Look};
use crate::mission::Mission;
use crate::movers::{FleetInfo, TickMovers};
use crate::navigate_server;
use crate::near::{BOARD_EVERY, board_margin, bounds_of, look_of, widest_look};
use crate::plan_client::{Around, PlanClient, replan_obstacles};
use crate::ros2_base;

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
    /// Where the run is, for an agent restarted in the middle of it: each robot resumes from
    /// its last state on its last path, and the others' states and the tracks are the first
    /// inputs.
    pub resume: Option<Snapshot>,
    /// The other robots publish on this host's state board: read them there alone (but
    /// [`AgentConfig::zenoh_peers`]), and through zenoh a robot whose state did not come.
    pub peers_on_board: bool,
    /// Robots whose states come through zenoh even with [`AgentConfig::peers_on_board`].
    pub zenoh_peers: Vec<String>,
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
            resume: None,
            peers_on_board: false,
            zenoh_peers: Vec::new(),
        }
    }

    /// How long a lockstep tick waits for an input (and a replan for the planner): half the
    /// scenario's `agent_timeout`.
    fn input_wait(&self) -> Duration {
        Duration::from_secs_f64(self.scenario.clock.agent_timeout * 0.5)
    }
}

/// How often a tick that waits looks at the state board again.
const BOARD_POLL: Duration = Duration::from_millis(1);

/// What the agent listens to.
struct Subscriptions {
    /// Tracks and the other robots' states.
    inputs: FanIn<Input>,
    clock: Inbox<Clock>,
    agents_alive: AliveWatch,
    trackers_alive: AliveWatch,
    /// With `--peers-on-board`: the bus, and the peers read through zenoh (those driven
    /// elsewhere, and any whose state did not come in time from the board).
    board_only: Option<(Arc<Bus>, HashSet<String>)>,
    /// With `--peers-on-board` on the lockstep clock: which states of the board are taken in.
    interest: Option<Arc<StateInterest>>,
}

impl Subscriptions {
    /// Subscribes to the tracks, the states of the robots `peer_ids` hosted elsewhere, the
    /// odometry of the robots `hosted` here, the clock and the liveliness of agents and
    /// trackers.
    async fn open(
        bus: &Arc<Bus>,
        peer_ids: &[String],
        config: &AgentConfig,
    ) -> Result<Self, AgentError> {
        let hosted = &config.robots;
        let keys = bus.keys();
        let mut inputs = FanIn::new(4096);
        for id in hosted {
            let key = keys.robot_odom(id).map_err(TransportError::from)?;
            inputs
                .add_subscription::<Odometry>(bus, &key, Input::Odometry)
                .await?;
        }
        inputs
            .add_hot_stream::<TrackBatch>(bus, &keys.tracks(), Input::Tracks)
            .await?;
        let interest = (config.peers_on_board && !config.realtime)
            .then(|| Arc::new(StateInterest::new(BOARD_EVERY)));
        let board_only = if config.peers_on_board {
            // Only other robots: one of this agent's own is never its own peer.
            let through_zenoh: HashSet<String> = config
                .zenoh_peers
                .iter()
                .filter(|id| peer_ids.contains(id))
                .cloned()
                .collect();
            let on_board = peer_ids.iter().filter(|id| !through_zenoh.contains(*id));
            inputs
                .add_board_robot_states(
                    bus,
                    on_board.map(String::as_str),
                    Input::Peer,
                    interest.clone(),
                )
                .await?;
            for id in &through_zenoh {
                let key = keys.robot_state(id).map_err(TransportError::from)?;
                inputs
                    .observe_hot_stream::<RobotState>(bus, &key, Input::Peer)
                    .await?;
            }
            Some((bus.clone(), through_zenoh))
        } else {
            inputs
                .add_robot_states(bus, peer_ids.iter().map(String::as_str), Input::Peer)
                .await?;
            None
        };
        debug!(peers = peer_ids.len(), "agent subscribed");
        Ok(Subscriptions {
            inputs,
            clock: bus.subscribe::<Clock>(&keys.clock(), 4096).await?,
            agents_alive: bus.watch_alive(Role::Agent).await?,
            trackers_alive: bus.watch_alive(Role::Tracker).await?,
            board_only,
            interest,
        })
    }

    /// The next clock tick or goal query, taking in every input and liveliness change that
    /// comes first; `None` on shutdown or when the bus closes.
    async fn next_tick(
        &mut self,
        state: &mut Ticks,
        goals: &GoalServices,
        shutdown: &CancellationToken,
        stats: &AgentStats,
    ) -> Option<Wake> {
        loop {
            if let Some(tick) = state.odometry_tick() {
                self.take_queued(&mut state.inputs);
                return Some(Wake::Tick(tick));
            }
            tokio::select! {
                _ = shutdown.cancelled() => return None,
                request = goals.next() => return request.map(|r| Wake::Request(Box::new(r))),
                c = self.clock.recv() => match c? {
                    // On the lockstep clock the robots' own odometry makes the ticks.
                    Incoming::Message { .. } if state.on_odometry.is_some() => {}
                    Incoming::Message { message, .. } => {
                        // The others' states of the tick before are on the state board,
                        // which wakes nobody: read it now (a real-time tick waits for no one).
                        self.take_queued(&mut state.inputs);
                        return Some(Wake::Tick(message));
                    }
                    Incoming::Malformed { key, error } => {
                        stats.malformed.fetch_add(1, Ordering::Relaxed);
                        warn!(%key, %error, "refused a clock sample");
                    }
                },
                input = self.inputs.recv() => state.inputs.take(input?),
                change = self.agents_alive.recv() => state.barrier.follow_agents(change?),
                change = self.trackers_alive.recv() => state.barrier.follow_trackers(change?),
            }
        }
    }

    /// Reads the state board (which wakes nobody) and takes every input already queued.
    fn take_queued(&mut self, inputs: &mut Inputs) {
        self.inputs.pull();
        while let Some(input) = self.inputs.try_recv() {
            inputs.take(input);
        }
    }

    /// With `--peers-on-board`, reads robot `id`'s states through zenoh from now on (its
    /// state did not come from the board: its agent may be elsewhere, or without a seat on
    /// the board).
    async fn read_through_zenoh(&mut self, id: &str) {
        let Some((bus, through_zenoh)) = &mut self.board_only else {
            return;
        };
        if !through_zenoh.insert(id.to_owned()) {
            return;
        }
        let subscribed = match bus.keys().robot_state(id) {
            Ok(key) => {
                self.inputs
                    .observe_hot_stream::<RobotState>(bus, &key, Input::Peer)
                    .await
            }
            Err(e) => Err(TransportError::from(e)),
        };
        match subscribed {
            Ok(()) => info!(robot = %id, "reading this robot's states through zenoh as well"),
            Err(e) => {
                warn!(robot = %id, cause = %e, "cannot read this robot's states through zenoh")
            }
        }
    }

    /// Waits, for at most `wait`, for what tick `t` needs; gives up the rest. `false` on
    /// shutdown or when the bus closes.
    async fn wait_inputs(
        &mut self,
        state: &mut Ticks,
        t: f64,
        wait: Duration,
        shutdown: &CancellationToken,
        stats: &AgentStats,
    ) -> bool {
        let deadline = Instant::now() + wait;
        loop {
            // A peer or tracker that went away is not waited for.
            while let Some(change) = self.agents_alive.try_recv() {
                state.barrier.follow_agents(change);
            }
            while let Some(change) = self.trackers_alive.try_recv() {
                state.barrier.follow_trackers(change);
            }
            // Everything already queued first: the states of an agent's robots come together,
            // and the state board is read now (it wakes nobody).
            self.take_queued(&mut state.inputs);
            if !state.barrier.waiting(t, &state.inputs) {
                return true;
            }
            tokio::select! {
                _ = shutdown.cancelled() => return false,
                input = self.inputs.recv() => match input {
                    Some(input) => state.inputs.take(input),
                    None => return false,
                },
                change = self.agents_alive.recv() => match change {
                    Some(change) => state.barrier.follow_agents(change),
                    None => return false,
                },
                change = self.trackers_alive.recv() => match change {
                    Some(change) => state.barrier.follow_trackers(change),
                    None => return false,
                },
                // The state board wakes nobody: a peer on its own time may answer after this
                // tick began, so the board is looked at again every moment.
                _ = tokio::time::sleep(BOARD_POLL), if self.board_only.is_some() => {}
                _ = tokio::time::sleep_until(deadline) => {
                    let missing = state.barrier.missing(t, &state.inputs);
                    if missing.tracks {
                        stats.late_inputs.fetch_add(1, Ordering::Relaxed);
                        warn!(stamp = t, "no tracks for this tick in time; not waiting for them until they come");
                    }
                    for id in &missing.peers {
                        stats.late_inputs.fetch_add(1, Ordering::Relaxed);
                        warn!(robot = %id, stamp = t, "no state of this robot for the tick in time; not waiting for it until it reports");
                        self.read_through_zenoh(id).await;
                    }
                    for id in &missing.odometry {
                        stats.late_inputs.fetch_add(1, Ordering::Relaxed);
                        warn!(robot = %id, stamp = t, "no odometry of this robot for the tick in time; not waiting for it until it comes");
                    }
                    state.barrier.give_up(t, missing);
                    return true;
                }
            }
        }
    }
}

/// What wakes the agent's loop.
enum Wake {
    /// A clock tick.
    Tick(Clock),
    /// A goal, cancel or status query.
    Request(Box<goals::Request>),
}

/// The agent's state from tick to tick.
struct Ticks {
    inputs: Inputs,
    barrier: Barrier,
    last_tick: Option<f64>,
    /// How much wider than where its robots look the board's states are taken in (see
    /// [`board_margin`]).
    board_margin: f64,
    /// The farthest the other robots look ([`widest_look`]).
    widest_peer_look: f64,
    /// On the lockstep clock: the robots whose odometry makes the ticks, and the step. Each
    /// robot runs on its own time in the simulator (it steps as soon as its command comes),
    /// so the agent ticks when its robots' odometry of a new tick comes, not on the fleet's
    /// clock, which waits for the slowest robot of the fleet.
    on_odometry: Option<(Vec<String>, f64)>,
}

impl Ticks {
    /// The ticks of an agent of `config` among the robots `peers` of other processes: from
    /// the start, or from the snapshot it resumes.
    fn start(config: &AgentConfig, peers: Vec<String>, hosted: &HashSet<&str>) -> Ticks {
        let scenario = &config.scenario;
        let bounds = bounds_of(scenario, &peers, &config.driver);
        let mut ticks = Ticks {
            inputs: Inputs::default(),
            board_margin: board_margin(&bounds, scenario.clock.step),
            widest_peer_look: widest_look(&bounds),
            barrier: Barrier::new(peers, &scenario.sensors)
                .with_odometry(scenario.clock.step, config.robots.clone())
                .with_bounds(bounds),
            last_tick: None,
            on_odometry: (!config.realtime).then(|| (config.robots.clone(), scenario.clock.step)),
        };
        if let Some(snapshot) = &config.resume {
            ticks.resume(snapshot, hosted);
        }
        ticks
    }

    /// Starts from `snapshot`: the ticks the hosted robots already answered (a state
    /// stamped `t_k` answers tick `k`) are behind, the robots' states and the tracks are the
    /// first inputs.
    fn resume(&mut self, snapshot: &Snapshot, hosted: &HashSet<&str>) {
        self.last_tick = snapshot
            .states
            .iter()
            .filter(|s| hosted.contains(s.robot.as_str()))
            .map(|s| s.stamp)
            .reduce(f64::min);
        for state in &snapshot.states {
            self.inputs.take(Input::Peer(state.clone()));
        }
        if let Some(tracks) = &snapshot.tracks {
            self.inputs.take(Input::Tracks(tracks.clone()));
        }
    }

    /// On the lockstep clock, the tick the odometry in makes: the earliest newest odometry of
    /// a hosted robot past the last tick.
    fn odometry_tick(&self) -> Option<Clock> {
        let (hosted, step) = self.on_odometry.as_ref()?;
        let stamp = hosted
            .iter()
            .filter_map(|id| self.inputs.odometry(id))
            .map(|o| o.stamp)
            .filter(|&t| self.last_tick.is_none_or(|l| t > l + 1e-9))
            .reduce(f64::min)?;
        Some(Clock {
            version: proto::msg::PROTOCOL_VERSION,
            tick: (stamp / step).round().max(0.0) as u64,
            stamp,
        })
    }

    /// The step of tick `t`, or `None` for a tick that does not move forward (ignored). On a
    /// real-time clock the step is the time since the last tick, at most 5 steps.
    fn advance(&mut self, t: f64, realtime: bool, step: f64) -> Option<f64> {
        if self.last_tick.is_some_and(|l| t <= l + 1e-9) {
            debug!(stamp = t, "ignored a clock tick that does not move forward");
            return None;
        }
        let dt = match (realtime, self.last_tick) {
            (true, Some(l)) => (t - l).clamp(0.0, 5.0 * step),
            _ => step,
        };
        self.last_tick = Some(t);
        Some(dt)
    }
}

/// Gets the first path of every robot of `config` and opens its publishers; `None` on
/// shutdown.
async fn host(
    bus: &Bus,
    config: &AgentConfig,
    client: &PlanClient<'_>,
    stats: &AgentStats,
) -> Result<Option<Vec<Hosted>>, AgentError> {
    let scenario = &config.scenario;
    let mut hosted = Vec::new();
    for id in &config.robots {
        let robot = scenario
            .robot(id)
            .ok_or_else(|| AgentError::UnknownRobot(id.clone()))?;
        let mut driver = Driver::new(robot, scenario, config.driver.clone());
        let mut mission = Mission::new(id, robot.given_goal);
        let last = config.resume.as_ref().and_then(|s| s.state(id));
        let last_path = config.resume.as_ref().and_then(|s| s.path(id));
        if let Some(status) = config.resume.as_ref().and_then(|s| s.goal(id)) {
            mission.resume(status);
            if let Some(place) = mission.current() {
                driver.set_goal(place);
            }
        }
        match (last, last_path) {
            (Some(last), Some(plan)) => {
                driver.resume(&plan.waypoints, plan.min_clearance, last);
                info!(robot = %id, stamp = last.stamp, position = ?last.position, "resumed from the last state");
                hosted.push(Hosted::open(bus, driver, mission).await?);
                continue;
            }
            // A pose but no path: plan from where the robot is, not from its start.
            (Some(last), None) => driver.resume(&[], None, last),
            (None, _) => {}
        }
        if robot.given_goal.is_none() && mission.state().is_final() {
            // No goal: it waits where it is for one.
            let p = driver.position();
            driver.set_path(&[[p.x, p.y]], None);
            info!(robot = %id, "no goal; waiting for one");
            hosted.push(Hosted::open(bus, driver, mission).await?);
            continue;
        }
        let Some(plan) = client
            .plan(&driver, Around::ServiceMap, config.plan_patience)
            .await?
        else {
            return Ok(None);
        };
        info!(
            robot = %id, length = plan.length, method = ?plan.method,
            feasible = plan.feasible, "global path"
        );
        if !plan.feasible {
            warn!(robot = %id, "the planner found no collision-free path; driving its best attempt");
        }
        driver.set_path(&plan.waypoints, plan.min_clearance);
        stats.plans.fetch_add(1, Ordering::Relaxed);
        let h = Hosted::open(bus, driver, mission).await?;
        h.path.put(&plan).await?;
        hosted.push(h);
    }
    Ok(Some(hosted))
}

/// Where hosted robot `h` is at tick `t`, from `inputs`: `false` when its odometry has not
/// come or is older than `stale_after` (then it gets a zero command, mode `stopped`).
async fn locate(
    h: &mut Hosted,
    t: f64,
    inputs: &Inputs,
    config: &AgentConfig,
    stats: &AgentStats,
) -> Result<bool, AgentError> {
    let id = h.driver.id().to_owned();
    let Some(odom) = inputs.odometry(&id) else {
        stats.no_odometry.fetch_add(1, Ordering::Relaxed);
        if !h.told_no_odometry {
            h.told_no_odometry = true;
            warn!(robot = %id, stamp = t, "no odometry from this robot's base yet; not driving it");
        }
        return Ok(false);
    };
    if h.driver.odometry_stamp().is_none_or(|s| odom.stamp > s) {
        h.driver.observe(odom);
    }
    if t - odom.stamp > config.stale_after + 1e-9 {
        stats.no_odometry.fetch_add(1, Ordering::Relaxed);
        if !h.told_no_odometry {
            h.told_no_odometry = true;
            warn!(robot = %id, stamp = t, odometry = odom.stamp, "odometry stale; commanding zero");
        }
        let mut state = h.driver.state(t);
        state.mode = proto::msg::RobotMode::Stopped;
        state.velocity = [0.0, 0.0];
        // The state before the command (see `drive`).
        h.state.publish(&state).await?;
        h.cmd
            .put(&VelocityCommand::new(&id, t, Twist::ZERO))
            .await?;
        return Ok(false);
    }
    h.told_no_odometry = false;
    Ok(true)
}

/// Drives hosted robot `h` through tick `t` (step `dt`) among `movers`, replanning first when
/// it has been blocked too long: publishes its command and state of `t`, which it returns.
async fn drive(
    h: &mut Hosted,
    t: f64,
    dt: f64,
    movers: &TickMovers,
    config: &AgentConfig,
    client: &PlanClient<'_>,
    stats: &AgentStats,
) -> Result<RobotState, AgentError> {
    let id = h.driver.id().to_owned();
    let around = movers.around(&id, h.driver.position(), h.driver.reach());
    // Robots under way are no obstacles to plan around (they make way) unless they knot
    // round it (`Driver::knot`). The tracked movers near it are, and so are the robots that
    // arrived.
    if movers.fresh && h.driver.wants_replan(t) {
        stats.replans.fetch_add(1, Ordering::Relaxed);
        info!(robot = %id, stamp = t, "blocked; asking for a new path");
        let mut arrived: Vec<_> = around
            .robots
            .iter()
            .filter(|p| p.mode == proto::msg::RobotMode::Arrived)
            .map(|p| p.mover)
            .collect();
        arrived.extend(h.driver.knot(&around));
        let obstacles = replan_obstacles(&config.scenario, &h.driver, &around.tracks, &arrived);
        match client.plan(&h.driver, obstacles, config.input_wait()).await {
            Ok(Some(plan)) if plan.feasible => {
                stats.plans.fetch_add(1, Ordering::Relaxed);
                h.driver.set_path(&plan.waypoints, plan.min_clearance);
                h.path.put(&plan).await?;
            }
            Ok(_) => h.driver.retry_later(t),
            Err(e) => {
                warn!(robot = %id, error = %e, "replanning failed; staying on the old path");
                h.driver.retry_later(t);
            }
        }
    }
    if !movers.fresh {
        stats.stale.fetch_add(1, Ordering::Relaxed);
    }
    let (twist, state) = h.driver.step(t, dt, &around, movers.fresh);
    // The state before the command: on the lockstep clock a robot steps once its command is
    // in, so its state of tick t is on the state board (which wakes nobody) before it steps;
    // an agent that waits for it reads the board again (`BOARD_POLL`).
    h.state.publish(&state).await?;
    h.cmd.put(&VelocityCommand::new(&id, t, twist)).await?;
    Ok(state)
}

/// The robots of `scenario` that other processes drive.
fn peers_of(scenario: &Scenario, hosted: &HashSet<&str>) -> Vec<String> {
    scenario
        .robots
        .iter()
        .map(|r| r.id.clone())
        .filter(|id| !hosted.contains(id.as_str()))
        .collect()
}

/// Says, before tick `t` (after one of `dt`), where the `hosted` robots look: to the barrier,
/// which waits only for the peers that may come near, and to the board's reader, which
/// takes in the states near there (and others now and then).
fn look_around(hosted: &[Hosted], dt: f64, ticks: &mut Ticks, subs: &Subscriptions) {
    let look: Vec<Look> = hosted.iter().map(|h| look_of(&h.driver, dt)).collect();
    if let Some(interest) = &subs.interest {
        let shortest = look.iter().map(|l| l.radius).fold(f64::INFINITY, f64::min);
        let m = ticks.board_margin + (ticks.widest_peer_look - shortest).max(0.0);
        interest.look_at(look.iter().map(|l| (l.centre, l.radius + m)).collect());
    }
    ticks.barrier.look_at(look);
}

/// After tick `t`'s drive: the `states` published are inputs of the next tick, as every
/// process sees them (each says where its robot is going: the deadlock breaker's priority);
/// every hosted robot with odometry has had its command of `t` (see [`locate`]).
fn after_drive(hosted: &[Hosted], t: f64, states: Vec<RobotState>, ticks: &mut Ticks) {
    for h in hosted {
        if ticks.inputs.odometry(h.driver.id()).is_some() {
            ticks.barrier.commanded(h.driver.id(), t);
        }
    }
    for state in states {
        ticks.inputs.take(Input::Peer(state));
    }
}

/// Every robot's radius and the scenario's goal (where a robot whose state does not say where
/// it is going is taken to go).
fn fleet_info(scenario: &Scenario) -> FleetInfo<'_> {
    scenario
        .robots
        .iter()
        .map(|r| (r.id.as_str(), (r.radius, map::to_vector(r.goal()))))
        .collect()
}

/// Drives every hosted robot whose odometry is fresh through tick `t` (step `dt`) among
/// `movers`, and moves its goal on; returns the states published. Other processes wake once
/// for the states of all of them.
async fn drive_all(
    hosted: &mut [Hosted],
    t: f64,
    dt: f64,
    movers: &TickMovers,
    inputs: &Inputs,
    config: &AgentConfig,
    cx: &goals::Context<'_>,
) -> Result<Vec<RobotState>, AgentError> {
    let burst = cx.bus.hold_wakeups();
    let mut states = Vec::with_capacity(hosted.len());
    for h in hosted.iter_mut() {
        if locate(h, t, inputs, config, cx.stats).await? {
            states.push(drive(h, t, dt, movers, config, cx.client, cx.stats).await?);
        }
        goals::advance(h, t, cx).await?;
        if cx.scenario.run.serves() {
            leave_passage(h, t, movers);
        }
    }
    drop(burst);
    Ok(states)
}

/// Moves hosted robot `h` out of a passage it stands in without work (see [`crate::idle`]):
/// once at each place it comes to stand at, and again every [`Idle::AGAIN_AFTER`] while it
/// found no place to go.
fn leave_passage(h: &mut Hosted, t: f64, movers: &TickMovers) {
    let d = &h.driver;
    let without_work = matches!(h.mission.state(), GoalState::Succeeded | GoalState::Idle);
    let p = d.position();
    if !without_work || d.mode() != proto::msg::RobotMode::Arrived || !h.idle.should_look(p, t) {
        return;
    }
    h.idle.looked(p, t);
    let standing = idle::Standing {
        radius: d.radius(),
        gap: d.standing_gap(),
        clearance: d.clearance(),
    };
    if !idle::closes_passage(d.map(), p, &standing) {
        return;
    }
    let others: Vec<map::Vector> = movers
        .robots
        .iter()
        .filter(|r| r.id != d.id())
        .map(|r| r.mover.position)
        .filter(|q| (*q - p).length() <= idle::LOOK)
        .collect();
    match idle::spot(d.map(), p, &others, &standing) {
        Some(q) => {
            info!(robot = %d.id(), stamp = t, from = ?[p.x, p.y], to = ?[q.x, q.y], "without work in a passage; standing aside");
            h.driver.set_goal([q.x, q.y]);
            h.driver.set_path(&[[p.x, p.y], [q.x, q.y]], None);
        }
        None => {
            debug!(robot = %d.id(), stamp = t, "without work in a passage, and no place near to stand aside");
        }
    }
}

/// A zero command to every hosted robot at `t`: a base left with a moving command would go
/// on until its watchdog.
async fn stop_robots(hosted: &[Hosted], t: f64) {
    for h in hosted {
        if let Err(e) = h
            .cmd
            .put(&VelocityCommand::new(h.driver.id(), t, Twist::ZERO))
            .await
        {
            warn!(robot = %h.driver.id(), error = %e, "could not send the zero command");
        }
    }
}

/// The ROS 2 side of the robots it drives: the bridges of those with `base = "ros2"`, and
/// Nav2's `navigate_to_pose` on every one of them with `[ros2]`, whatever its base. All run
/// until `stop`.
async fn start_ros2(
    bus: &Arc<Bus>,
    scenario: &Scenario,
    hosted_ids: &HashSet<&str>,
    stop: &CancellationToken,
    stats: &AgentStats,
) -> Result<Vec<tokio::task::JoinHandle<()>>, TransportError> {
    let hosted: Vec<&proto::Robot> = scenario
        .robots
        .iter()
        .filter(|r| hosted_ids.contains(r.id.as_str()))
        .collect();
    let ros2_bases: Vec<&proto::Robot> = hosted
        .iter()
        .copied()
        .filter(|r| r.base == proto::settings::Base::Ros2)
        .collect();
    // Node and entity ids of the ROS 2 graph, distinct within the session.
    let ids = std::sync::atomic::AtomicU32::new(0);
    let mut handles = ros2_base::start(bus, scenario, &ros2_bases, &ids, stop, &stats.ros2).await?;
    if let Some(ros2) = &scenario.ros2 {
        handles.extend(
            navigate_server::start(bus, ros2.domain, &hosted, &ids, stop, &stats.navigate).await?,
        );
    }
    Ok(handles)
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
    if let Some(id) = config.robots.iter().find(|id| scenario.robot(id).is_none()) {
        return Err(AgentError::UnknownRobot(id.clone()));
    }
    let hosted_ids: HashSet<&str> = config.robots.iter().map(String::as_str).collect();
    let peer_ids = peers_of(scenario, &hosted_ids);
    // Inputs first, so that nothing published after our announcement is missed.
    let mut subs = Subscriptions::open(&bus, &peer_ids, &config).await?;
    let bridges_stop = CancellationToken::new();
    let bridges = start_ros2(&bus, scenario, &hosted_ids, &bridges_stop, &stats).await?;
    let client = PlanClient::new(&bus, config.plan_timeout, &shutdown);
    // 1. The global paths; goals at run time are taken from then on.
    let Some(mut hosted) = host(&bus, &config, &client, &stats).await? else {
        bridges_stop.cancel();
        return Ok(());
    };
    let goal_services = GoalServices::open(&bus).await?;
    // 2. Who they are.
    let mut tokens = Vec::new();
    for h in &hosted {
        tokens.push(bus.announce(Role::Agent, h.driver.id()).await?);
    }
    info!(robots = ?config.robots, realtime = config.realtime, "agent running");
    // 3. The ticks.
    let step = scenario.clock.step;
    let mut ticks = Ticks::start(&config, peer_ids, &hosted_ids);
    let fleet = fleet_info(scenario);
    let cx = goals::Context {
        bus: &bus,
        scenario,
        client: &client,
        stats: &stats,
    };
    while let Some(wake) = subs
        .next_tick(&mut ticks, &goal_services, &shutdown, &stats)
        .await
    {
        let tick = match wake {
            Wake::Tick(tick) => tick,
            Wake::Request(request) => {
                let t = ticks.last_tick.unwrap_or(0.0);
                goals::handle(*request, &mut hosted, t, &cx).await?;
                continue;
            }
        };
        let t = tick.stamp;
        let Some(dt) = ticks.advance(t, config.realtime, scenario.clock.step) else {
            continue;
        };
        if !config.realtime {
            look_around(&hosted, dt, &mut ticks, &subs);
            ticks.barrier.begin(t, &ticks.inputs);
            if !subs
                .wait_inputs(&mut ticks, t, config.input_wait(), &shutdown, &stats)
                .await
            {
                break;
            }
        }
        ticks.barrier.end(&ticks.inputs);
        let movers = TickMovers::at(
            t,
            step,
            &ticks.inputs,
            &fleet,
            config.stale_after,
            scenario.morphin.horizon,
        );
        ticks.inputs.forget_tracks_before(t);
        let states = drive_all(&mut hosted, t, dt, &movers, &ticks.inputs, &config, &cx).await?;
        after_drive(&hosted, t, states, &mut ticks);
        stats.ticks.fetch_add(1, Ordering::Relaxed);
    }
    stop_robots(&hosted, ticks.last_tick.unwrap_or(0.0)).await;
    bridges_stop.cancel();
    for b in bridges {
        let _ = b.await;
    }
    drop(tokens);
    stats.malformed.fetch_add(
        subs.inputs.refused() + ticks.inputs.refused,
        Ordering::Relaxed,
    );
    let skipped = subs.interest.as_ref().map_or(0, |i| i.skipped());
    info!(
        ticks = stats.ticks.load(Ordering::Relaxed),
        far_states_skipped = skipped,
        "agent stopped"
    );
    Ok(())
}
