//! The simulator process: the world, the sensors and the fleet clock on the bus.
//!
//! Each tick `k` of the world (fleet time `t_k = k · step`) the simulator publishes, in this
//! order: the detections when a sensor reading is due (`fleet/<ns>/detections/sim`), the
//! ground truth (`fleet/<ns>/truth`), the [`Odometry`] at `t_k` of the robots that stepped with
//! the world (`fleet/<ns>/robots/<id>/odom`), then the [`Clock`] tick `k` (`fleet/<ns>/clock`).
//! An agent answers a robot's tick with its [`VelocityCommand`], stamped with the tick's time
//! (`fleet/<ns>/robots/<id>/cmd`), and the robot steps, following its latest command within
//! its limits ([`SimWorld::step_robot`]):
//!
//! - `lockstep`: each robot on its own time. A robot steps as soon as its command for its
//!   tick comes and its odometry of the next tick goes out at once (`Sim::try_step`), up to
//!   [`MAX_LEAD`] ahead of the world ([`SERVED_LEAD`] when the fleet serves); the readings
//!   of a tick go out when the first robot reaches it. The world (moving obstacles, contacts, truth, clock) steps once every robot in
//!   the [`Barrier`] has stepped past its tick: robots without an agent in it step with the
//!   world. A robot that holds the world for `agent_timeout` wall seconds is logged and
//!   dropped from the barrier, and rejoins with its next report. With no agent at all the
//!   clock runs free. Under a supervisor (the launcher's `supervised` tokens) a robot whose
//!   agent died stays in the barrier until the restarted agent answers, and neither the world
//!   nor a robot steps while a supervised tracker is being restarted (a command stamped past
//!   its robot's tick answers the ticks up to it); when an agent comes (back) up, the
//!   latest odometry and the tick are published again. A restarted simulator resumes from a
//!   [`proto::snapshot::Snapshot`].
//! - `realtime` / `scaled`: on the wall clock, one tick every `step / factor` seconds,
//!   whatever the agents do.
//!
//! The tick loop is [`run`]; what a tick publishes, what it acts on and what it waits for are
//! small types beside it; the world, the sensors and the barrier are plain, synchronous code.

use std::collections::HashMap;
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

/// Seconds of fleet time a robot may run ahead of the world (the moving obstacles, the
/// contacts, the clock) on the lockstep clock: its agent need not wait for robots far away,
/// but the world keeps its poses since the world's tick, and this bounds them.
pub const MAX_LEAD: f64 = 60.0;

/// [`MAX_LEAD`] of a fleet that serves (`[run] until = "stopped"`): goals and tasks come from
/// clients on the wall clock (a dispatcher, an operator) and are taken at the robot's time,
/// so the robots keep within a second of the world, the fleet's time the clients see. With
/// a minute of lead, an idle robot of an agent whose other robots were busy could run up to
/// the limit while its next task was on its way. (It does not mend the slower hour of a
/// random world of 50 robots, 10 per agent, on robots with their own time: docs/missions.md.)
pub const SERVED_LEAD: f64 = 1.0;

/// Wall time the world waits for a robot before its latest odometry is published again.
const NUDGE: Duration = Duration::from_millis(500);

/// What a tick publishes.
struct Outputs {
    detections: MessagePublisher<DetectionBatch>,
    truth: MessagePublisher<GroundTruth>,
    clock: MessagePublisher<Clock>,
    /// Each robot's odometry publisher, in the world's robot order.
    odometry: Vec<MessagePublisher<Odometry>>,
    /// A robot's place in that order.
    index: HashMap<String, usize>,
    /// Each robot's latest odometry, as published (noise included): published again to an
    /// agent that rejoins.
    last_odometry: Vec<Option<Odometry>>,
    /// The `[sensors] odom_noise`, with one seeded stream per robot: a robot's noise does not
    /// depend on when the others step.
    odom_noise: Option<(Normal<f64>, Vec<Pcg64Mcg>)>,
    /// The last tick whose sensor reading was considered: readings go out in tick order, as
    /// soon as the first robot reaches a tick.
    sensed: Option<u64>,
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
        for id in &ids {
            let key = keys.robot_odom(id).map_err(TransportError::from)?;
            odometry.push(bus.publisher(&key).await?);
        }
        let sensors = &scenario.sensors;
        let seed = sensors.seed ^ 0x6f64_6f6d;
        let odom_noise = (sensors.odom_noise > 0.0)
            .then(|| Normal::new(0.0, sensors.odom_noise).ok())
            .flatten()
            .map(|n| {
                let streams = (0..ids.len() as u64)
                    .map(|i| {
                        Pcg64Mcg::seed_from_u64(
                            seed.wrapping_add(i.wrapping_mul(0x9e37_79b9_7f4a_7c15)),
                        )
                    })
                    .collect();
                (n, streams)
            });
        Ok(Outputs {
            detections: bus
                .publisher(&keys.detections(source).map_err(TransportError::from)?)
                .await?,
            truth: bus.publisher(&keys.truth()).await?,
            clock: bus.publisher(&keys.clock()).await?,
            index: ids
                .iter()
                .enumerate()
                .map(|(i, id)| ((*id).to_owned(), i))
                .collect(),
            last_odometry: vec![None; odometry.len()],
            odometry,
            odom_noise,
            sensed: None,
        })
    }

    /// Publishes robot `id`'s odometry at its own tick: the truth, plus the
    /// `[sensors] odom_noise` on the pose.
    async fn publish_odometry(&mut self, world: &SimWorld, id: &str) -> Result<(), SimError> {
        let (Some(&i), Some(mut o)) = (self.index.get(id), world.odometry_of(id)) else {
            return Ok(());
        };
        if let Some((noise, streams)) = &mut self.odom_noise {
            let rng = &mut streams[i];
            o.pose[0] += noise.sample(rng);
            o.pose[1] += noise.sample(rng);
            o.pose[2] = map::motion::wrap(o.pose[2] + 0.1 * noise.sample(rng));
        }
        self.odometry[i].put(&o).await?;
        self.last_odometry[i] = Some(o);
        Ok(())
    }

    /// Publishes robot `id`'s latest odometry again, as it was.
    async fn republish_odometry_of(&self, id: &str) -> Result<(), SimError> {
        let Some(&i) = self.index.get(id) else {
            return Ok(());
        };
        if let Some(odom) = &self.last_odometry[i] {
            self.odometry[i].put(odom).await?;
        }
        Ok(())
    }

    /// Publishes every robot's latest odometry again, as it was.
    async fn republish_odometry(&self) -> Result<(), SimError> {
        for (publisher, odom) in self.odometry.iter().zip(&self.last_odometry) {
            if let Some(odom) = odom {
                publisher.put(odom).await?;
            }
        }
        Ok(())
    }

    /// Publishes the sensor readings due up to tick `tick`, in tick order, each of the moving
    /// obstacles where their paths put them then.
    async fn sense_to(
        &mut self,
        world: &SimWorld,
        sensor: &mut Sensor,
        source: &str,
        tick: u64,
        stats: &SimStats,
    ) -> Result<(), SimError> {
        let from = self.sensed.map_or(0, |k| k + 1);
        for k in from..=tick {
            let t = k as f64 * world.step_length();
            if sensor.due(t) {
                let obstacles = world.truth_at(t);
                self.detections
                    .put(&sensor.read(source, t, &obstacles))
                    .await?;
                stats.readings.fetch_add(1, Ordering::Relaxed);
            }
        }
        self.sensed = Some(self.sensed.map_or(tick, |k| k.max(tick)));
        Ok(())
    }

    /// Publishes the world at its current tick: the detections due, the ground truth with the
    /// contacts since the last tick, the odometry of the robots `stepped` with it, then the
    /// clock.
    async fn publish(
        &mut self,
        world: &mut SimWorld,
        sensor: &mut Sensor,
        source: &str,
        stepped: &[String],
        stats: &SimStats,
    ) -> Result<(), SimError> {
        let (tick, now) = (world.tick(), world.time());
        self.sense_to(world, sensor, source, tick, stats).await?;
        self.truth
            .put(&GroundTruth {
                version: PROTOCOL_VERSION,
                tick,
                stamp: now,
                obstacles: world.truth(),
                contacts: world.take_contacts(),
                robots: world.true_robots(),
            })
            .await?;
        for id in stepped {
            self.publish_odometry(world, id).await?;
        }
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

/// The world and what it publishes: what the tick loop and its waits act on.
struct Sim {
    world: SimWorld,
    outputs: Outputs,
    sensor: Sensor,
    source: String,
    stats: Arc<SimStats>,
    /// On the lockstep clock each robot steps as soon as its command for its tick comes, up
    /// to this many ticks ahead of the world; otherwise every robot steps with the world.
    lead: Option<u64>,
    /// Robots that answered their tick at the lead's limit: they step once the world moves.
    held: Vec<String>,
}

impl Sim {
    /// Steps robot `id` while it has its command for its tick and is within the lead of the
    /// world (else holds it), and publishes its odometry and the readings it reached.
    ///
    /// A command stamped later than the robot's tick answers the ticks up to its stamp: a
    /// robot that fell a tick behind its agent (whose process was restarted between two of
    /// its robots' commands, or which gave up waiting for its odometry) catches up at once.
    async fn try_step(
        &mut self,
        id: &str,
        barrier: &mut Barrier,
        began: Instant,
    ) -> Result<(), SimError> {
        let Some(lead) = self.lead else { return Ok(()) };
        while self.world.answered(id) {
            let Some(tick) = self.world.robot_tick(id) else {
                return Ok(());
            };
            // While a supervised tracker is being restarted nothing moves (the readings of
            // the ticks a robot reached would go out to nobody).
            if tick >= self.world.tick() + lead || barrier.tracker_away() {
                if !self.held.iter().any(|h| h == id) {
                    self.held.push(id.to_owned());
                }
                return Ok(());
            }
            self.world.step_robot(id);
            let reached = tick + 1;
            let source = self.source.clone();
            self.outputs
                .sense_to(&self.world, &mut self.sensor, &source, reached, &self.stats)
                .await?;
            self.outputs.publish_odometry(&self.world, id).await?;
            barrier.reported(id, reached as f64 * self.world.step_length(), began);
        }
        Ok(())
    }

    /// Gives a robot's velocity command to the world and, on the lockstep clock, steps the
    /// robot with it (`Sim::try_step`); reports it to the barrier of the tick that began at
    /// `began`. A command stamped `t_k` answers tick `k`, whose step ends at `t_k + step`. A
    /// command the world refuses is counted and logged, one beyond the robot's limits is
    /// counted, logged and clamped.
    async fn command(
        &mut self,
        barrier: &mut Barrier,
        incoming: Incoming<VelocityCommand>,
        began: Instant,
    ) -> Result<(), SimError> {
        let stats = Arc::clone(&self.stats);
        let (key, cmd) = match incoming {
            Incoming::Message { key, message } => (key, message),
            Incoming::Malformed { key, error } => {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                warn!(%key, %error, "refused a velocity command");
                return Ok(());
            }
        };
        if proto::keys::robot_of(&key) != Some(cmd.robot.as_str()) {
            stats.rejected.fetch_add(1, Ordering::Relaxed);
            warn!(%key, robot = %cmd.robot, "refused a velocity command for another robot than its key's");
            return Ok(());
        }
        if self.world.is_external(&cmd.robot) {
            return Ok(());
        }
        match self.world.command(&cmd) {
            Err(reason) => {
                stats.rejected.fetch_add(1, Ordering::Relaxed);
                warn!(%reason, "dropped a velocity command");
                return Ok(());
            }
            Ok(true) => {
                stats.clamped.fetch_add(1, Ordering::Relaxed);
                warn!(robot = %cmd.robot, stamp = cmd.stamp, linear = ?cmd.linear, angular = cmd.angular, "a command beyond the robot's limits; clamped");
            }
            Ok(false) => {}
        }
        stats.commands.fetch_add(1, Ordering::Relaxed);
        if self.lead.is_some() {
            self.try_step(&cmd.robot, barrier, began).await
        } else {
            barrier.reported(&cmd.robot, cmd.stamp + self.world.step_length(), began);
            Ok(())
        }
    }

    /// After a wait on the wall clock: drops the members silent past the timeout, and at
    /// `nudge` publishes again the odometry of the robots the world still waits for (an
    /// agent that missed its robot's sample, as at a start, would wait for it until the
    /// timeout); returns when to do that again.
    async fn waited(
        &mut self,
        barrier: &mut Barrier,
        next: f64,
        nudge: Instant,
    ) -> Result<Instant, SimError> {
        let now = Instant::now();
        for id in barrier.drop_late(next, now) {
            self.stats.timeouts.fetch_add(1, Ordering::Relaxed);
            warn!(robot = %id, tick = self.world.tick(), timeout = ?barrier.timeout(), "agent silent; dropped from the lockstep barrier until it reports again");
        }
        if now < nudge {
            return Ok(nudge);
        }
        for id in barrier.late(next) {
            self.outputs.republish_odometry_of(&id).await?;
        }
        Ok(now + NUDGE)
    }

    /// Steps the robots held at the lead's limit, now that the world moved.
    async fn release_held(
        &mut self,
        barrier: &mut Barrier,
        began: Instant,
    ) -> Result<(), SimError> {
        for id in std::mem::take(&mut self.held) {
            self.try_step(&id, barrier, began).await?;
        }
        Ok(())
    }

    /// Advances the world a tick (the robots still at its tick step with it) and publishes it.
    async fn advance(&mut self) -> Result<(), SimError> {
        let stepped = self.world.advance();
        // The ground truth of the next tick carries them.
        for c in self.world.pending_contacts() {
            warn!(robot = %c.robot, other = %c.other, stamp = c.stamp, "contact");
            self.stats.contacts.fetch_add(1, Ordering::Relaxed);
        }
        self.stats.ticks.fetch_add(1, Ordering::Relaxed);
        self.publish(&stepped).await
    }

    /// Publishes the world at its tick, with the odometry of the robots `stepped` with it.
    async fn publish(&mut self, stepped: &[String]) -> Result<(), SimError> {
        self.outputs
            .publish(
                &mut self.world,
                &mut self.sensor,
                &self.source,
                stepped,
                &self.stats,
            )
            .await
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

    /// Applies a tracker's liveliness, or the supervisor's token for it, to the barrier;
    /// `true` when the tracker the clock waited for is back.
    fn follow_tracker(barrier: &mut Barrier, change: Liveliness, supervisor: bool) -> bool {
        let was_away = barrier.tracker_away();
        match (change, supervisor) {
            (Liveliness::Up(id), false) => barrier.tracker(&id, true),
            (Liveliness::Down(id), false) => barrier.tracker(&id, false),
            (Liveliness::Up(_), true) => barrier.supervise_tracker(true),
            (Liveliness::Down(_), true) => barrier.supervise_tracker(false),
        }
        match (was_away, barrier.tracker_away()) {
            (false, true) => info!("the tracker is gone; the clock waits for its restart"),
            (true, false) => {
                info!("the clock goes on");
                return true;
            }
            _ => {}
        }
        false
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

    /// Gives the commands that come to the world (on the lockstep clock each robot steps
    /// with its own) and waits until the world's tick towards `next` may step, at the `pace`
    /// of the clock.
    async fn wait(
        &mut self,
        sim: &mut Sim,
        barrier: &mut Barrier,
        next: f64,
        pace: Pace,
        shutdown: &CancellationToken,
    ) -> Result<Waited, SimError> {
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
            _ = Self::follow_tracker(barrier, change, true);
        }
        while let Some(change) = self.trackers.try_recv() {
            _ = Self::follow_tracker(barrier, change, false);
        }
        let mut rejoined = false;
        while let Some(change) = self.alive.try_recv() {
            rejoined |= Self::follow(barrier, change);
        }
        while let Some(cmd) = self.commands.try_recv() {
            sim.command(barrier, cmd, tick_start).await?;
        }
        barrier.begin(tick_start);
        sim.release_held(barrier, tick_start).await?;
        let mut nudge = tick_start + NUDGE;
        loop {
            if lockstep && rejoined {
                return Ok(Waited::Rejoined);
            }
            if lockstep && barrier.complete(next) {
                return Ok(Waited::Step);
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
                _ = shutdown.cancelled() => return Ok(Waited::Stop),
                change = self.alive.recv() => match change {
                    Some(change) => rejoined = Self::follow(barrier, change),
                    None => return Ok(Waited::Stop),
                },
                change = self.supervised.recv() => match change {
                    Some(change) => Self::follow_supervisor(barrier, change),
                    None => return Ok(Waited::Stop),
                },
                change = self.trackers.recv() => match change {
                    Some(change) => {
                        if Self::follow_tracker(barrier, change, false) {
                            sim.release_held(barrier, tick_start).await?;
                        }
                    }
                    None => return Ok(Waited::Stop),
                },
                change = self.supervised_tracker.recv() => match change {
                    Some(change) => {
                        if Self::follow_tracker(barrier, change, true) {
                            sim.release_held(barrier, tick_start).await?;
                        }
                    }
                    None => return Ok(Waited::Stop),
                },
                cmd = self.commands.recv() => {
                    let Some(cmd) = cmd else { return Ok(Waited::Stop) };
                    sim.command(barrier, cmd, tick_start).await?;
                },
                _ = tokio::time::sleep_until(if lockstep { wake.min(nudge) } else { wake }) => {
                    if !lockstep {
                        return Ok(Waited::Step);
                    }
                    nudge = sim.waited(barrier, next, nudge).await?;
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
    let outputs = Outputs::open(&bus, &config.source, scenario).await?;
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
    let world = world_of(&config)?;
    let first_tick = world.tick();
    let step = scenario.clock.step;
    let lockstep = scenario.clock.mode == ClockMode::Lockstep;
    let mut sim = Sim {
        world,
        outputs,
        sensor: Sensor::new(&scenario.sensors),
        source: config.source.clone(),
        stats,
        lead: lockstep.then(|| {
            let lead = if scenario.run.serves() {
                SERVED_LEAD
            } else {
                MAX_LEAD
            };
            (lead / step).ceil().max(1.0) as u64
        }),
        held: Vec::new(),
    };
    let period = scenario.clock.wall_period().map(Duration::from_secs_f64);
    let started = Instant::now();
    info!(
        mode = ?scenario.clock.mode, step, moving = scenario.moving.len(),
        robots = scenario.robots.len(), "simulator running"
    );
    let everyone: Vec<String> = sim.world.robots().map(|(id, _)| id.to_owned()).collect();
    sim.publish(&everyone).await?;
    while !shutdown.is_cancelled() {
        let (tick, now) = (sim.world.tick(), sim.world.time());
        if config.until.is_some_and(|u| now >= u - 1e-9) {
            break;
        }
        let pace = Pace {
            lockstep,
            wall_deadline: period.map(|p| started + p.mul_f64((tick - first_tick + 1) as f64)),
        };
        let waited = loop {
            match inputs
                .wait(&mut sim, &mut barrier, now + step, pace, &shutdown)
                .await?
            {
                Waited::Rejoined => {
                    sim.outputs.republish_odometry().await?;
                    sim.outputs.tick(&sim.world).await?
                }
                other => break other,
            }
        };
        if let Waited::Stop = waited {
            break;
        }
        sim.advance().await?;
        if lockstep && barrier.is_empty() {
            tokio::task::yield_now().await;
        }
    }
    info!(
        ticks = sim.world.tick(),
        robots = barrier.robots_seen(),
        "simulator stopped"
    );
    Ok(())
}
