//! The simulator process: the world, the sensors and the fleet clock on the bus.
//!
//! Each tick `k` (fleet time `t_k = k · step`) the simulator publishes, in this order: the
//! detections when a sensor reading is due (`fleet/<ns>/detections/sim`), the ground truth
//! (`fleet/<ns>/truth`), every robot's [`Odometry`] at `t_k` (`fleet/<ns>/robots/<id>/odom`),
//! then the [`Clock`] tick `k` (`fleet/<ns>/clock`). An agent answers a tick with the
//! [`VelocityCommand`] of each robot it drives, stamped `t_k`
//! (`fleet/<ns>/robots/<id>/cmd`). Then the world steps to `t_{k+1}`, each robot following
//! its latest command within its limits ([`SimWorld::step`]):
//!
//! - `lockstep`: as soon as every robot in the [`Barrier`] has its command stamped `t_k` or
//!   later; a robot silent for `agent_timeout` wall seconds is logged and dropped
//!   from it, and rejoins with its next report. With no agent at all the clock runs free.
//!   Under a supervisor (the launcher's `supervised` tokens) a robot whose agent died stays
//!   in the barrier until the restarted agent answers, and no tick steps while a supervised
//!   tracker is being restarted; when an agent comes (back) up, the tick is published again.
//!   A restarted simulator resumes from a [`proto::snapshot::Snapshot`].
//! - `realtime` / `scaled`: on the wall clock, one tick every `step / factor` seconds,
//!   whatever the agents do.
//!
//! The tick loop is [`run`]; what a tick publishes and what it waits for are two small types
//! beside it; the world, the sensors and the barrier are plain, synchronous code.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use proto::Scenario;
use proto::keys::Role;
use proto::msg::{Clock, DetectionBatch, GroundTruth, Odometry, PROTOCOL_VERSION, VelocityCommand};
use proto::settings::{Base, ClockMode};
use proto::snapshot::Snapshot;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::{AliveWatch, Bus, Inbox, Incoming, Liveliness, MessagePublisher, TransportError};

use crate::barrier::{Barrier, Change};
use crate::sensor::Sensor;
use crate::world::SimWorld;

/// Errors of the simulator.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The snapshot to resume from does not fit the scenario.
    #[error("cannot resume from the snapshot: {0}")]
    Resume(String),
    /// The agents did not all come up in time.
    #[error("no agent announced robots {missing:?} within {wait:?}")]
    Startup {
        /// The robots without an agent.
        missing: Vec<String>,
        /// How long the simulator waited.
        wait: Duration,
    },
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
    /// Where the run is, for a simulator restarted in the middle of it.
    pub resume: Option<Snapshot>,
}

impl SimConfig {
    /// Source `sim`, no time limit, no wait.
    pub fn new(scenario: Scenario) -> SimConfig {
        SimConfig {
            scenario,
            source: "sim".into(),
            until: None,
            wait_agents: None,
            resume: None,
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
    /// Velocity commands taken.
    pub commands: AtomicU64,
    /// Velocity commands beyond their robot's limits (clamped, never obeyed as they were).
    pub clamped: AtomicU64,
    /// Velocity commands refused (unknown robot, bad values, malformed, out of order).
    pub rejected: AtomicU64,
    /// Agents dropped from the lockstep barrier after the timeout.
    pub timeouts: AtomicU64,
    /// Contacts recorded.
    pub contacts: AtomicU64,
}

/// What a tick publishes.
struct Outputs {
    detections: MessagePublisher<DetectionBatch>,
    truth: MessagePublisher<GroundTruth>,
    clock: MessagePublisher<Clock>,
    /// Each robot's odometry publisher, in the world's robot order.
    odometry: Vec<MessagePublisher<Odometry>>,
    /// The odometry of the current tick, as published (noise included): published again to
    /// an agent that rejoins.
    last_odometry: Vec<Odometry>,
    odom_noise: Option<(Normal<f64>, Pcg64Mcg)>,
}

impl Outputs {
    async fn open(bus: &Bus, source: &str, scenario: &Scenario) -> Result<Outputs, SimError> {
        let keys = bus.keys();
        let mut ids: Vec<&str> = scenario
            .robots
            .iter()
            .filter(|r| r.base == Base::Fleet)
            .map(|r| r.id.as_str())
            .collect();
        ids.sort_unstable();
        let mut odometry = Vec::new();
        for id in ids {
            let key = keys.robot_odom(id).map_err(TransportError::from)?;
            odometry.push(bus.publisher(&key).await?);
        }
        let sensors = &scenario.sensors;
        let odom_noise = (sensors.odom_noise > 0.0)
            .then(|| Normal::new(0.0, sensors.odom_noise).ok())
            .flatten()
            .map(|n| (n, Pcg64Mcg::seed_from_u64(sensors.seed ^ 0x6f64_6f6d)));
        Ok(Outputs {
            detections: bus
                .publisher(&keys.detections(source).map_err(TransportError::from)?)
                .await?,
            truth: bus.publisher(&keys.truth()).await?,
            clock: bus.publisher(&keys.clock()).await?,
            odometry,
            last_odometry: Vec::new(),
            odom_noise,
        })
    }

    /// Publishes every robot's odometry of the current tick: the truth, plus the
    /// `[sensors] odom_noise` on the pose.
    async fn publish_odometry(&mut self, world: &SimWorld) -> Result<(), SimError> {
        let mut all = world.odometry();
        if let Some((noise, rng)) = &mut self.odom_noise {
            for o in &mut all {
                o.pose[0] += noise.sample(rng);
                o.pose[1] += noise.sample(rng);
                o.pose[2] = map::motion::wrap(o.pose[2] + 0.1 * noise.sample(rng));
            }
        }
        self.last_odometry = all;
        self.republish_odometry().await
    }

    /// Publishes the odometry of the current tick again, as it was.
    async fn republish_odometry(&self) -> Result<(), SimError> {
        for (publisher, odom) in self.odometry.iter().zip(&self.last_odometry) {
            publisher.put(odom).await?;
        }
        Ok(())
    }

    /// Publishes the world at its current tick: the detections when a reading is due, the
    /// ground truth with the contacts since the last tick, then the clock.
    async fn publish(
        &mut self,
        world: &mut SimWorld,
        sensor: &mut Sensor,
        source: &str,
        stats: &SimStats,
    ) -> Result<(), SimError> {
        let (tick, now) = (world.tick(), world.time());
        let obstacles = world.truth();
        if sensor.due(now) {
            self.detections
                .put(&sensor.read(source, now, &obstacles))
                .await?;
            stats.readings.fetch_add(1, Ordering::Relaxed);
        }
        self.truth
            .put(&GroundTruth {
                version: PROTOCOL_VERSION,
                tick,
                stamp: now,
                obstacles,
                contacts: world.take_contacts(),
                robots: world.true_robots(),
            })
            .await?;
        self.publish_odometry(world).await?;
        self.tick(world).await
    }

    /// Publishes the clock tick the world is at.
    async fn tick(&self, world: &SimWorld) -> Result<(), SimError> {
        self.clock
            .put(&Clock {
                version: PROTOCOL_VERSION,
                tick: world.tick(),
                stamp: world.time(),
            })
            .await?;
        Ok(())
    }
}

/// What the simulator hears: the robots' velocity commands, the agents' liveliness and the
/// supervisor's tokens.
struct Inputs {
    commands: Inbox<VelocityCommand>,
    alive: AliveWatch,
    supervised: AliveWatch,
    trackers: AliveWatch,
    supervised_tracker: AliveWatch,
}

/// When a tick may step: in lockstep when the barrier is complete, else at a wall-clock
/// deadline.
#[derive(Clone, Copy, Debug)]
struct Pace {
    lockstep: bool,
    wall_deadline: Option<Instant>,
}

/// How a wait for the barrier ended.
enum Waited {
    /// The tick may step.
    Step,
    /// An agent came (back) up: it may have missed the tick, which is published again before
    /// the wait goes on.
    Rejoined,
    /// Shutdown, or the bus closed.
    Stop,
}

impl Inputs {
    /// Applies a liveliness change to the barrier, with a log line; `true` when an agent of
    /// the scenario came up.
    fn follow(barrier: &mut Barrier, change: Liveliness) -> bool {
        match change {
            Liveliness::Up(id) => {
                if barrier.up(id.clone()) == Change::Up {
                    debug!(robot = %id, "agent up");
                    return true;
                }
                warn!(robot = %id, "an agent announced a robot the scenario does not have");
            }
            Liveliness::Down(id) => match barrier.down(&id) {
                Change::Left => info!(robot = %id, "agent gone; dropped from the lockstep barrier"),
                Change::Away => info!(robot = %id, "agent gone; the clock waits for its restart"),
                Change::Up | Change::Unknown | Change::Gone => {}
            },
        }
        false
    }

    /// Applies a tracker's liveliness, or the supervisor's token for it, to the barrier.
    fn follow_tracker(barrier: &mut Barrier, change: Liveliness, supervisor: bool) {
        let was_away = barrier.tracker_away();
        match (change, supervisor) {
            (Liveliness::Up(id), false) => barrier.tracker(&id, true),
            (Liveliness::Down(id), false) => barrier.tracker(&id, false),
            (Liveliness::Up(_), true) => barrier.supervise_tracker(true),
            (Liveliness::Down(_), true) => barrier.supervise_tracker(false),
        }
        match (was_away, barrier.tracker_away()) {
            (false, true) => info!("the tracker is gone; the clock waits for its restart"),
            (true, false) => info!("the clock goes on"),
            _ => {}
        }
    }

    /// Applies a supervisor's token change to the barrier.
    fn follow_supervisor(barrier: &mut Barrier, change: Liveliness) {
        match change {
            Liveliness::Up(id) => barrier.supervise(&id, true),
            Liveliness::Down(id) => {
                let away = barrier.away().contains(&id.as_str());
                barrier.supervise(&id, false);
                if away {
                    warn!(robot = %id, "its supervisor is gone while its agent is away; not waiting for it");
                }
            }
        }
    }

    /// Gives a robot's velocity command to the world and reports it to the barrier of the
    /// tick that began at `tick_start`: a command stamped `t_k` answers tick `k`, whose
    /// step ends at `t_k + step`. A command the world refuses is counted and logged, one
    /// beyond the robot's limits is counted, logged and clamped.
    fn apply(
        world: &mut SimWorld,
        barrier: &mut Barrier,
        incoming: Incoming<VelocityCommand>,
        tick_start: Instant,
        stats: &SimStats,
    ) {
        let (key, cmd) = match incoming {
            Incoming::Message { key, message } => (key, message),
            Incoming::Malformed { key, error } => {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                warn!(%key, %error, "refused a velocity command");
                return;
            }
        };
        if proto::keys::robot_of(&key) != Some(cmd.robot.as_str()) {
            stats.rejected.fetch_add(1, Ordering::Relaxed);
            warn!(%key, robot = %cmd.robot, "refused a velocity command for another robot than its key's");
            return;
        }
        if world.is_external(&cmd.robot) {
            return;
        }
        match world.command(&cmd) {
            Err(reason) => {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                warn!(%reason, "dropped a velocity command");
                return;
            }
            Ok(true) => {
                stats.clamped.fetch_add(1, Ordering::Relaxed);
                warn!(robot = %cmd.robot, stamp = cmd.stamp, linear = ?cmd.linear, angular = cmd.angular, "a command beyond the robot's limits; clamped");
            }
            Ok(false) => {}
        }
        stats.commands.fetch_add(1, Ordering::Relaxed);
        barrier.reported(&cmd.robot, cmd.stamp + world.step_length(), tick_start);
    }

    /// Waits at most `wait` for an agent of every robot; `Ok(false)` on shutdown.
    async fn wait_agents(
        &mut self,
        barrier: &mut Barrier,
        wait: Duration,
        shutdown: &CancellationToken,
    ) -> Result<bool, SimError> {
        let until = Instant::now() + wait;
        while !barrier.all_up() {
            tokio::select! {
                _ = shutdown.cancelled() => return Ok(false),
                change = self.alive.recv() => match change {
                    Some(change) => {
                        Self::follow(barrier, change);
                    }
                    None => return Ok(false),
                },
                change = self.supervised.recv() => match change {
                    Some(change) => Self::follow_supervisor(barrier, change),
                    None => return Ok(false),
                },
                _ = tokio::time::sleep_until(until) => {
                    return Err(SimError::Startup {
                        missing: barrier.missing().into_iter().map(str::to_owned).collect(),
                        wait,
                    });
                }
            }
        }
        Ok(true)
    }

    /// Applies the states that come to `world` and waits until the tick towards `next` may
    /// step, at the `pace` of the clock.
    async fn wait(
        &mut self,
        world: &mut SimWorld,
        barrier: &mut Barrier,
        next: f64,
        pace: Pace,
        shutdown: &CancellationToken,
        stats: &SimStats,
    ) -> Waited {
        let Pace {
            lockstep,
            wall_deadline,
        } = pace;
        let tick_start = Instant::now();
        // What already came counts before the barrier is judged: an agent that came up while
        // the barrier was empty (a free-running clock never waits) joins at this tick.
        while let Some(change) = self.supervised.try_recv() {
            Self::follow_supervisor(barrier, change);
        }
        while let Some(change) = self.supervised_tracker.try_recv() {
            Self::follow_tracker(barrier, change, true);
        }
        while let Some(change) = self.trackers.try_recv() {
            Self::follow_tracker(barrier, change, false);
        }
        let mut rejoined = false;
        while let Some(change) = self.alive.try_recv() {
            rejoined |= Self::follow(barrier, change);
        }
        while let Some(cmd) = self.commands.try_recv() {
            Self::apply(world, barrier, cmd, tick_start, stats);
        }
        barrier.begin(tick_start);
        loop {
            if lockstep && rejoined {
                return Waited::Rejoined;
            }
            if lockstep && barrier.complete(next) {
                return Waited::Step;
            }
            let wake = if lockstep {
                // With nobody to time out, only an event ends the wait.
                barrier
                    .deadline(next)
                    .unwrap_or_else(|| tick_start + Duration::from_secs(86_400))
            } else {
                wall_deadline.unwrap_or(tick_start)
            };
            tokio::select! {
                _ = shutdown.cancelled() => return Waited::Stop,
                change = self.alive.recv() => match change {
                    Some(change) => rejoined = Self::follow(barrier, change),
                    None => return Waited::Stop,
                },
                change = self.supervised.recv() => match change {
                    Some(change) => Self::follow_supervisor(barrier, change),
                    None => return Waited::Stop,
                },
                change = self.trackers.recv() => match change {
                    Some(change) => Self::follow_tracker(barrier, change, false),
                    None => return Waited::Stop,
                },
                change = self.supervised_tracker.recv() => match change {
                    Some(change) => Self::follow_tracker(barrier, change, true),
                    None => return Waited::Stop,
                },
                cmd = self.commands.recv() => {
                    let Some(cmd) = cmd else { return Waited::Stop };
                    Self::apply(world, barrier, cmd, tick_start, stats);
                },
                _ = tokio::time::sleep_until(wake) => {
                    if !lockstep {
                        return Waited::Step;
                    }
                    for id in barrier.drop_late(next, Instant::now()) {
                        stats.timeouts.fetch_add(1, Ordering::Relaxed);
                        warn!(robot = %id, tick = world.tick(), timeout = ?barrier.timeout(), "agent silent; dropped from the lockstep barrier until it reports again");
                    }
                }
            }
        }
    }
}

/// The world of `config`'s scenario: at its start, or where the snapshot it resumes left it.
fn world_of(config: &SimConfig) -> Result<SimWorld, SimError> {
    let scenario = &config.scenario;
    let mut world = SimWorld::new(scenario);
    if let Some(snapshot) = &config.resume {
        let (tick, stamp) = snapshot.next_tick(scenario.clock.step);
        world
            .resume(
                tick,
                &snapshot.odometry,
                &snapshot.commands,
                &snapshot.states,
            )
            .map_err(SimError::Resume)?;
        info!(
            tick,
            stamp,
            robots = snapshot.states.len(),
            "resuming the world of a run under way"
        );
    }
    Ok(world)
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
    let mut outputs = Outputs::open(&bus, &config.source, scenario).await?;
    let keys = bus.keys();
    let ids = scenario.robots.iter().map(|r| r.id.as_str());
    let cmd_keys = keys
        .for_robots(ids, proto::keys::Keys::robot_cmd)
        .map_err(transport::TransportError::from)?;
    let commands = bus
        .subscribe_among::<VelocityCommand>(&keys.all_robot_cmds(), &cmd_keys, 4096)
        .await?;
    let mut inputs = Inputs {
        commands,
        alive: bus.watch_alive(Role::Agent).await?,
        supervised: bus.watch_alive(Role::Supervised).await?,
        trackers: bus.watch_alive(Role::Tracker).await?,
        supervised_tracker: bus.watch_alive(Role::SupervisedTracker).await?,
    };
    let _token = bus.announce(Role::Simulator, &config.source).await?;
    let timeout = Duration::from_secs_f64(scenario.clock.agent_timeout);
    let mut barrier = Barrier::new(scenario.robots.iter().map(|r| r.id.as_str()), timeout);
    if let Some(wait) = config.wait_agents
        && !inputs.wait_agents(&mut barrier, wait, &shutdown).await?
    {
        return Ok(());
    }
    let mut world = world_of(&config)?;
    let first_tick = world.tick();
    let mut sensor = Sensor::new(&scenario.sensors);
    let step = scenario.clock.step;
    let lockstep = scenario.clock.mode == ClockMode::Lockstep;
    let period = scenario.clock.wall_period().map(Duration::from_secs_f64);
    let started = Instant::now();
    info!(
        mode = ?scenario.clock.mode, step, moving = scenario.moving.len(),
        robots = scenario.robots.len(), "simulator running"
    );
    while !shutdown.is_cancelled() {
        outputs
            .publish(&mut world, &mut sensor, &config.source, &stats)
            .await?;
        let (tick, now) = (world.tick(), world.time());
        if config.until.is_some_and(|u| now >= u - 1e-9) {
            break;
        }
        let pace = Pace {
            lockstep,
            wall_deadline: period.map(|p| started + p.mul_f64((tick - first_tick + 1) as f64)),
        };
        let waited = loop {
            match inputs
                .wait(
                    &mut world,
                    &mut barrier,
                    now + step,
                    pace,
                    &shutdown,
                    &stats,
                )
                .await
            {
                Waited::Rejoined => {
                    outputs.republish_odometry().await?;
                    outputs.tick(&world).await?
                }
                other => break other,
            }
        };
        if let Waited::Stop = waited {
            break;
        }
        world.step();
        // The ground truth of the next tick carries them.
        for c in world.pending_contacts() {
            warn!(robot = %c.robot, other = %c.other, stamp = c.stamp, "contact");
            stats.contacts.fetch_add(1, Ordering::Relaxed);
        }
        stats.ticks.fetch_add(1, Ordering::Relaxed);
        if lockstep && barrier.is_empty() {
            tokio::task::yield_now().await;
        }
    }
    info!(
        ticks = world.tick(),
        robots = barrier.robots_seen(),
        "simulator stopped"
    );
    Ok(())
}
