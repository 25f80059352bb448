//! The simulator process: the world, the sensors and the fleet clock on the bus.
//!
//! Each tick `k` (fleet time `t_k = k · step`) the simulator publishes, in this order: the
//! detections when a sensor reading is due (`fleet/<ns>/detections/sim`), the ground truth
//! (`fleet/<ns>/truth`), then the [`Clock`] tick `k` (`fleet/<ns>/clock`). An agent answers a
//! tick with the [`proto::msg::RobotState`] of each robot it drives at `t_{k+1}`. Then the
//! world steps to `t_{k+1}`:
//!
//! - `lockstep`: as soon as every robot in the barrier has reported a state stamped
//!   `t_{k+1}` or later. The barrier holds the robots whose agents are alive (liveliness
//!   `fleet/<ns>/alive/agent/<robot>`); a robot silent for `agent_timeout` wall seconds is
//!   logged and dropped from it, and rejoins with its next report. With no agent at all the
//!   clock runs free.
//! - `realtime` / `scaled`: on the wall clock, one tick every `step / factor` seconds,
//!   whatever the agents do.

use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use proto::Scenario;
use proto::keys::Role;
use proto::msg::{Clock, DetectionBatch, GroundTruth, PROTOCOL_VERSION, RobotState};
use proto::settings::ClockMode;
use tokio::sync::mpsc;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::Liveliness;
use transport::{Bus, TransportError};

use crate::sensor::Sensor;
use crate::world::SimWorld;

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The agents did not all come up in time.
    #[error("{0}")]
    Startup(String),
}

/// What the simulator runs.
#[derive(Clone, Debug)]
pub struct SimConfig {
    /// The scenario (validated).
    pub scenario: Scenario,
    /// The detection source's name (`fleet/<ns>/detections/<source>`).
    pub source: String,
    /// Stop at this fleet time (seconds); run until shut down when `None`.
    pub until: Option<f64>,
    /// Before the first tick, wait at most this long for an agent of every scenario robot.
    pub wait_agents: Option<Duration>,
}

impl SimConfig {
    /// Source `sim`, no time limit, no wait.
    pub fn new(scenario: Scenario) -> SimConfig {
        SimConfig {
            scenario,
            source: "sim".into(),
            until: None,
            wait_agents: None,
        }
    }
}

/// Counters of a run, readable while it goes.
#[derive(Debug, Default)]
pub struct SimStats {
    /// Ticks stepped.
    pub ticks: AtomicU64,
    /// Detection batches published.
    pub readings: AtomicU64,
    /// Robot states applied.
    pub states: AtomicU64,
    /// Robot states refused (unknown robot, bad values, malformed).
    pub rejected: AtomicU64,
    /// Agents dropped from the lockstep barrier after the timeout.
    pub timeouts: AtomicU64,
    /// Contacts recorded.
    pub contacts: AtomicU64,
}

/// A robot in the lockstep barrier.
#[derive(Debug)]
struct Member {
    /// The stamp of its latest state.
    reported: f64,
    /// When the current tick began waiting for it.
    since: Instant,
}

/// Runs the simulator until `until`, shutdown, or the bus closes.
///
/// # Errors
/// [`SimError`] when the bus fails or the agents do not come up.
pub async fn run(
    config: SimConfig,
    bus: Arc<Bus>,
    shutdown: CancellationToken,
    stats: Arc<SimStats>,
) -> Result<(), SimError> {
    let scenario = &config.scenario;
    let keys = bus.keys().clone();
    let detections = bus
        .publisher::<DetectionBatch>(
            &keys
                .detections(&config.source)
                .map_err(TransportError::from)?,
        )
        .await?;
    let truth = bus.publisher::<GroundTruth>(&keys.truth()).await?;
    let clock = bus.publisher::<Clock>(&keys.clock()).await?;
    let (state_tx, mut states) = mpsc::channel::<RobotState>(4096);
    let mut readers = Vec::new();
    for robot in &scenario.robots {
        let mut sub = bus
            .hot_subscriber::<RobotState>(
                &keys.robot_state(&robot.id).map_err(TransportError::from)?,
            )
            .await?;
        let tx = state_tx.clone();
        readers.push(tokio::spawn(async move {
            while let Some(r) = sub.recv().await {
                if tx.send(r.message).await.is_err() {
                    break;
                }
            }
        }));
    }
    // Kept, so that the channel stays open with no robot at all.
    let _state_tx = state_tx;
    let mut alive = bus.watch_alive(Role::Agent).await?;
    let _token = bus.announce(Role::Simulator, &config.source).await?;
    let known: HashSet<&str> = scenario.robots.iter().map(|r| r.id.as_str()).collect();
    let mut up: HashSet<String> = HashSet::new();

    if let Some(wait) = config.wait_agents {
        let until = Instant::now() + wait;
        while !known.iter().all(|id| up.contains(*id)) {
            tokio::select! {
                _ = shutdown.cancelled() => return Ok(()),
                change = alive.recv() => match change {
                    Some(Liveliness::Up(id)) => { up.insert(id); }
                    Some(Liveliness::Down(id)) => { up.remove(&id); }
                    None => return Ok(()),
                },
                _ = tokio::time::sleep_until(until) => {
                    let missing: Vec<&str> = known.iter().copied().filter(|id| !up.contains(*id)).collect();
                    return Err(SimError::Startup(format!(
                        "no agent announced robots {missing:?} within {wait:?}"
                    )));
                }
            }
        }
    }

    let mut world = SimWorld::new(scenario);
    let mut sensor = Sensor::new(&scenario.sensors);
    let step = scenario.clock.step;
    let timeout = Duration::from_secs_f64(scenario.clock.agent_timeout);
    let lockstep = scenario.clock.mode == ClockMode::Lockstep;
    let period = scenario.clock.wall_period().map(Duration::from_secs_f64);
    let mut members: HashMap<String, Member> = HashMap::new();
    // Robots dropped after the timeout: out of the barrier until they report again.
    let mut silent: HashSet<String> = HashSet::new();
    let mut latest: HashMap<String, RobotState> = HashMap::new();
    let started = Instant::now();
    info!(
        mode = ?scenario.clock.mode, step, moving = scenario.moving.len(),
        robots = scenario.robots.len(), "simulator running"
    );
    'ticks: loop {
        if shutdown.is_cancelled() {
            break;
        }
        let (tick, now) = (world.tick(), world.time());
        let obstacles = world.truth();
        if sensor.due(now) {
            detections
                .put(&sensor.read(&config.source, now, &obstacles))
                .await?;
            stats.readings.fetch_add(1, Ordering::Relaxed);
        }
        truth
            .put(&GroundTruth {
                version: PROTOCOL_VERSION,
                tick,
                stamp: now,
                obstacles,
                contacts: world.take_contacts(),
            })
            .await?;
        clock
            .put(&Clock {
                version: PROTOCOL_VERSION,
                tick,
                stamp: now,
            })
            .await?;
        if config.until.is_some_and(|u| now >= u - 1e-9) {
            break;
        }
        let next = now + step;
        let tick_start = Instant::now();
        // Every live agent's robot is in the barrier, unless it went silent.
        for id in up.iter().filter(|id| !silent.contains(*id)) {
            members.entry(id.clone()).or_insert(Member {
                reported: latest.get(id).map_or(f64::NEG_INFINITY, |s| s.stamp),
                since: tick_start,
            });
        }
        for m in members.values_mut() {
            m.since = tick_start;
        }
        let wall_deadline = period.map(|p| started + p.mul_f64((tick + 1) as f64));
        loop {
            // Lockstep: done when every member has reported the next tick.
            if lockstep && members.values().all(|m| m.reported >= next - 1e-9) {
                break;
            }
            let wake = if lockstep {
                members
                    .values()
                    .map(|m| m.since + timeout)
                    .min()
                    .unwrap_or(tick_start)
            } else {
                wall_deadline.unwrap_or(tick_start)
            };
            tokio::select! {
                _ = shutdown.cancelled() => break 'ticks,
                change = alive.recv() => match change {
                    Some(Liveliness::Up(id)) if known.contains(id.as_str()) => {
                        debug!(robot = %id, "agent up");
                        up.insert(id);
                    }
                    Some(Liveliness::Up(id)) => warn!(robot = %id, "an agent announced a robot the scenario does not have"),
                    Some(Liveliness::Down(id)) => {
                        if members.remove(&id).is_some() {
                            info!(robot = %id, "agent gone; dropped from the lockstep barrier");
                        }
                        up.remove(&id);
                        silent.remove(&id);
                    }
                    None => break 'ticks,
                },
                state = states.recv() => {
                    let Some(state) = state else { break 'ticks };
                    if !state.stamp.is_finite() {
                        stats.rejected.fetch_add(1, Ordering::Relaxed);
                        warn!(robot = %state.robot, "dropped a robot state with a non-finite stamp");
                        continue;
                    }
                    if let Err(reason) = world.set_robot(&state) {
                        stats.rejected.fetch_add(1, Ordering::Relaxed);
                        warn!(%reason, "dropped a robot state");
                        continue;
                    }
                    stats.states.fetch_add(1, Ordering::Relaxed);
                    if up.contains(&state.robot) {
                        silent.remove(&state.robot);
                        let m = members.entry(state.robot.clone()).or_insert(Member {
                            reported: f64::NEG_INFINITY,
                            since: tick_start,
                        });
                        m.reported = m.reported.max(state.stamp);
                    }
                    latest.insert(state.robot.clone(), state);
                },
                _ = tokio::time::sleep_until(wake) => {
                    if !lockstep {
                        break;
                    }
                    let late: Vec<String> = members
                        .iter()
                        .filter(|(_, m)| m.reported < next - 1e-9 && m.since + timeout <= Instant::now())
                        .map(|(id, _)| id.clone())
                        .collect();
                    for id in late {
                        members.remove(&id);
                        silent.insert(id.clone());
                        stats.timeouts.fetch_add(1, Ordering::Relaxed);
                        warn!(robot = %id, tick, ?timeout, "agent silent; dropped from the lockstep barrier until it reports again");
                    }
                }
            }
        }
        world.step();
        // The ground truth of the next tick carries them.
        for c in world.pending_contacts() {
            warn!(robot = %c.robot, other = %c.other, stamp = c.stamp, "contact");
            stats.contacts.fetch_add(1, Ordering::Relaxed);
        }
        stats.ticks.fetch_add(1, Ordering::Relaxed);
        if lockstep && members.is_empty() {
            tokio::task::yield_now().await;
        }
    }
    for r in readers {
        r.abort();
    }
    info!(
        ticks = world.tick(),
        robots = latest.len(),
        "simulator stopped"
    );
    Ok(())
}
