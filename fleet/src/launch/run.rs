//! `fleet run`: one scenario, start to finish.
//!
//! 1. The launcher opens its own bus as the host's zenoh router (in-process, the routing
//!    `zenohd` does), listening on a unix socket of its own and on nothing else unless told;
//!    every child is a client of it (`--connect` to the socket, `--mode client`) in the run's
//!    namespace, so a run needs no external router, no multicast, no port, and several runs
//!    share a host without seeing each other.
//! 2. It starts the planner service and the tracker, waits for their liveliness tokens, then
//!    starts the agents (one per robot, or `robots_per_agent` per process), which get their
//!    paths and announce themselves, then the simulator, which waits for every agent before
//!    its first tick. With `no_sim` there is no simulator: the launcher ticks a real-time
//!    clock ([`crate::launch::clock::LiveClock`]) and live sources feed the tracker.
//! 3. It hands every robot state, path, contact and tick to its event sinks
//!    ([`crate::record::sink`]) and shows progress.
//! 4. A child that dies is started again by the run's restart policy ([`crate::launch::supervisor`]):
//!    the simulator and the agents resume from a snapshot of where the fleet is
//!    ([`crate::launch::restart`]); while an agent is away the lockstep clock waits for its robots
//!    (the launcher's `supervised` tokens). Each restart is logged, shown and reported.
//! 5. It stops every child when all robots have arrived, at the time limit, on Ctrl-C or when
//!    a child dies for good (with `[run] until = "stopped"` or `--serve`: only on Ctrl-C,
//!    SIGTERM or a death for good; the dispatcher of tasks runs beside the planner then), and finishes every sink (`report.json`, `trajectory.csv`,
//!    `run.svg`) whatever the ending.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use indicatif::{ProgressBar, ProgressStyle};
use proto::Scenario;
use proto::codec::WireEncoding;
use proto::keys::{Keys, Role};
use proto::mission::GoalStatus;
use proto::msg::{Clock, GroundTruth, Odometry, Plan, TrackBatch, VelocityCommand};
use proto::settings::RestartPolicy;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use transport::{Bus, FanIn, Incoming, TransportConfig, TransportError, ZenohMode};

use crate::FleetError;
use crate::launch::clock::LiveClock;
use crate::launch::goal_pose::Intake;
use crate::launch::restart::Latest;
use crate::launch::spec::{BINARIES, ChildSpec, common_args};
use crate::launch::supervisor::{Supervisor, Verdict};
use crate::record::report::{Ending, Report, Restart};
use crate::record::run_record::RunRecord;
use crate::record::sink::{Event, EventSink, TrajectoryCsv};
use crate::recording::mcap::RecordStats;
use crate::recording::ros2_view::Ros2View;
use crate::recording::tap::{Tap, TapOptions};

/// What to run.
#[derive(Clone, Debug)]
pub struct LaunchConfig {
    /// The scenario file.
    pub scenario: PathBuf,
    /// The namespace; `<scenario>-<pid>` when `None`.
    pub namespace: Option<String>,
    /// Where the report goes; `runs/<scenario>-<time>` when `None`.
    pub out: Option<PathBuf>,
    /// No simulator: live tracks, real-time clock.
    pub no_sim: bool,
    /// Where the other binaries are; beside this one when `None`.
    pub bin_dir: Option<PathBuf>,
    /// Robots per agent process.
    pub robots_per_agent: usize,
    /// iceoryx2 off.
    pub no_shm: bool,
    /// Endpoints the launcher connects to besides its own socket (a router, a live source).
    pub connect: Vec<String>,
    /// Endpoints the launcher listens on besides its own socket, for other hosts; none by
    /// default, so that a run listens on no network interface unless asked.
    pub listen: Vec<String>,
    /// The launcher's TLS identity for `tls/` endpoints (`fleet certs`).
    pub tls: Option<transport::TlsIdentity>,
    /// Robots whose agents run elsewhere (another host): the launcher does not start them, and
    /// the simulator's barrier waits for them as for its own. `["all"]`: every robot.
    pub external_agents: Vec<String>,
    /// A zenoh configuration file for the launcher's session.
    pub zenoh_config: Option<PathBuf>,
    /// What the processes send.
    pub encoding: WireEncoding,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// How long the planner and tracker may take to come up.
    pub startup: Duration,
    /// The restart policy, instead of the scenario's.
    pub restart: Option<RestartPolicy>,
    /// Record the bus to `<out>/run.mcap` ([`crate::recording::mcap`]).
    pub record: bool,
    /// Serve the live view ([`crate::recording::live`]) on this address.
    pub foxglove: Option<std::net::SocketAddr>,
    /// Start the fleet only once a live viewer has subscribed (with `foxglove`).
    pub wait_for_viewer: bool,
    /// Run until stopped, taking goals and tasks (`[run] until = "stopped"`).
    pub serve: bool,
    /// A `[realism]` preset over the scenario's, in the simulator.
    pub realism: Option<proto::settings::RealismPreset>,
}

impl LaunchConfig {
    /// Defaults for `scenario`.
    pub fn new(scenario: impl Into<PathBuf>) -> LaunchConfig {
        LaunchConfig {
            scenario: scenario.into(),
            namespace: None,
            out: None,
            no_sim: false,
            bin_dir: None,
            robots_per_agent: 1,
            no_shm: false,
            connect: Vec::new(),
            listen: Vec::new(),
            tls: None,
            external_agents: Vec::new(),
            zenoh_config: None,
            encoding: WireEncoding::Bincode,
            progress: true,
            startup: Duration::from_secs(60),
            restart: None,
            record: false,
            foxglove: None,
            wait_for_viewer: false,
            serve: false,
            realism: None,
        }
    }
}

/// The result of a run.
#[derive(Debug)]
pub struct Outcome {
    /// The report (also in `dir/report.json`).
    pub report: Report,
    /// The run's folder.
    pub dir: PathBuf,
}

/// What the launcher hears: an event, the tracks (kept for restarts), or a sample it could
/// not read.
enum Heard {
    Event(Event),
    Tracks(TrackBatch),
    Goal(GoalStatus),
    Command(Incoming<VelocityCommand>),
    Malformed(String),
}

fn heard<M>(incoming: Incoming<M>, wrap: fn(M) -> Event) -> Heard {
    match incoming {
        Incoming::Message { message, .. } => Heard::Event(wrap(message)),
        Incoming::Malformed { key, error } => Heard::Malformed(format!("{key}: {error}")),
    }
}

/// A namespace-safe form of `s`: lowercase letters, digits and `-`.
fn slug(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect();
    out.truncate(40);
    if out.is_empty() { "run".into() } else { out }
}

/// `YYYYMMDD-HHMMSS` (UTC) of `t`.
fn timestamp(t: SystemTime) -> String {
    let secs = t.duration_since(UNIX_EPOCH).map_or(0, |d| d.as_secs()) as i64;
    let (days, rem) = (secs.div_euclid(86_400), secs.rem_euclid(86_400));
    // Civil date from days since 1970-01-01 (H. Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}{m:02}{d:02}-{:02}{:02}{:02}",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// A fresh folder for the run.
fn run_dir(options: &LaunchConfig, stem: &str) -> Result<PathBuf, FleetError> {
    let dir = match &options.out {
        Some(d) => d.clone(),
        None => {
            let base =
                PathBuf::from("runs").join(format!("{stem}-{}", timestamp(SystemTime::now())));
            let mut dir = base.clone();
            let mut n = 2;
            while dir.exists() {
                dir = PathBuf::from(format!("{}-{n}", base.display()));
                n += 1;
            }
            dir
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| FleetError::io(&dir, e))?;
    Ok(dir)
}

/// The unix socket of the launcher of namespace `namespace` on this host, which its children
/// and the tools of this host (`fleet goal`, `fleet status`, ...) connect to. A socket path
/// must be short (108 bytes): it is in the temporary folder.
pub fn socket_of(namespace: &str) -> PathBuf {
    std::env::temp_dir().join(format!("fleet-{namespace}.sock"))
}

/// A run ready to start: its scenario, names and places.
struct Prepared {
    scenario: Scenario,
    namespace: String,
    dir: PathBuf,
    bin_dir: PathBuf,
    /// The launcher's unix socket; children connect to it.
    socket: PathBuf,
    /// The robots whose agents the launcher starts (the others' run elsewhere).
    local: Vec<String>,
    /// The size of the hot streams' iceoryx2 services ([`crate::launch::spec::shm_peers`]).
    shm_peers: usize,
    /// The robots of one process on the state board ([`crate::launch::spec::shm_burst`]).
    shm_burst: usize,
}

/// The robots of `scenario` not in `external` (`["all"]`: none), in scenario order.
///
/// # Errors
/// [`FleetError::UnknownRobot`] for an external id the scenario does not have.
fn local_robots(scenario: &Scenario, external: &[String]) -> Result<Vec<String>, FleetError> {
    let ids: Vec<String> = scenario.robots.iter().map(|r| r.id.clone()).collect();
    if external.iter().any(|e| e == "all") {
        return Ok(Vec::new());
    }
    if let Some(unknown) = external.iter().find(|e| !ids.contains(e)) {
        return Err(FleetError::UnknownRobot(unknown.clone()));
    }
    Ok(ids
        .into_iter()
        .filter(|id| !external.contains(id))
        .collect())
}

impl Prepared {
    fn new(options: &LaunchConfig) -> Result<Prepared, FleetError> {
        let mut scenario = Scenario::load(&options.scenario)?;
        if let Some(policy) = options.restart {
            scenario.run.restart = policy;
        }
        if options.serve {
            scenario.run.until = proto::settings::Until::Stopped;
        }
        if let Some(preset) = options.realism {
            preset.apply(&mut scenario.realism);
        }
        if scenario.robots.is_empty() {
            return Err(FleetError::NoRobots(options.scenario.clone()));
        }
        let local = local_robots(&scenario, &options.external_agents)?;
        let stem = options
            .scenario
            .file_stem()
            .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
        let namespace = options
            .namespace
            .clone()
            .unwrap_or_else(|| format!("{}-{}", slug(&stem), std::process::id()));
        let dir = run_dir(options, &slug(&stem))?;
        let bin_dir = match &options.bin_dir {
            Some(d) => d.clone(),
            None => std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(Path::to_path_buf))
                .unwrap_or_else(|| PathBuf::from(".")),
        };
        let socket = socket_of(&namespace);
        let agents = local.len().div_ceil(options.robots_per_agent.max(1));
        Ok(Prepared {
            shm_peers: crate::launch::spec::shm_peers(agents),
            shm_burst: crate::launch::spec::shm_burst(options.robots_per_agent),
            scenario,
            namespace,
            dir,
            bin_dir,
            socket,
            local,
        })
    }

    fn endpoint(&self) -> String {
        format!("unixsock-stream/{}", self.socket.display())
    }
}

/// Opens the launcher's bus: the host's router, listening on the run's socket.
async fn open_bus(prepared: &Prepared, options: &LaunchConfig) -> Result<Bus, FleetError> {
    let _ = std::fs::remove_file(&prepared.socket);
    let mut config = TransportConfig::new(prepared.namespace.clone());
    config.mode = Some(ZenohMode::Router);
    config.listen = vec![prepared.endpoint()];
    config.listen.extend(options.listen.iter().cloned());
    config.connect = options.connect.clone();
    config.tls = options.tls.clone();
    config.zenoh_config = options.zenoh_config.clone();
    config.shm = !options.no_shm;
    config.shm_peers = prepared.shm_peers;
    config.encoding = options.encoding;
    config.access = prepared.scenario.security.clone();
    Ok(Bus::open(config, Role::Client).await?)
}

/// Everything the launcher listens to: robot states, paths, ground truth, the clock, and the
/// tracks when children may be restarted (a restarted tracker or agent resumes them).
async fn listen(bus: &Bus, scenario: &Scenario) -> Result<FanIn<Heard>, FleetError> {
    let keys = bus.keys();
    let ids = || scenario.robots.iter().map(|r| r.id.as_str());
    let each = |key_of| keys.for_robots(ids(), key_of).map_err(TransportError::from);
    let mut heard_on = FanIn::new(65_536);
    heard_on
        // Through zenoh: the launcher is in no barrier and may fall behind on a loaded host,
        // and a recorder must see every state.
        .observe_robot_states(bus, ids(), |s| Heard::Event(Event::State(s)))
        .await?;
    heard_on.add_inbox(
        bus.subscribe_among::<Plan>(&keys.all_robot_paths(), &each(Keys::robot_path)?, 1024)
            .await?,
        |i| heard(i, Event::Path),
    );
    heard_on.add_inbox(
        bus.subscribe::<GroundTruth>(&keys.truth(), 65_536).await?,
        |i| heard(i, Event::Truth),
    );
    heard_on.add_inbox(bus.subscribe::<Clock>(&keys.clock(), 65_536).await?, |i| {
        heard(i, Event::Tick)
    });
    heard_on.add_inbox(
        bus.subscribe_among::<Odometry>(&keys.all_robot_odom(), &each(Keys::robot_odom)?, 65_536)
            .await?,
        |i| heard(i, Event::Odometry),
    );
    heard_on.add_inbox(
        bus.subscribe_among::<VelocityCommand>(
            &keys.all_robot_cmds(),
            &each(Keys::robot_cmd)?,
            65_536,
        )
        .await?,
        Heard::Command,
    );
    if scenario.run.restart == RestartPolicy::OnFailure {
        heard_on
            .observe_hot_stream::<TrackBatch>(bus, &keys.tracks(), Heard::Tracks)
            .await?;
        // A restarted agent goes on with its robots' goals.
        heard_on.add_inbox(
            bus.subscribe_among::<GoalStatus>(
                &keys.all_goal_statuses(),
                &each(Keys::robot_goal_status)?,
                65_536,
            )
            .await?,
            |i| match i {
                Incoming::Message { message, .. } => Heard::Goal(message),
                Incoming::Malformed { key, error } => Heard::Malformed(format!("{key}: {error}")),
            },
        );
    }
    Ok(heard_on)
}

/// The sinks of a run: its record, the others, and the latest of everything (for restarts).
struct Sinks {
    record: RunRecord,
    others: Vec<Box<dyn EventSink>>,
    latest: Latest,
}

impl Sinks {
    /// Hands `event` to every sink when the run accepts it; `false` when it does not.
    fn take(&mut self, event: &Event) -> Result<bool, FleetError> {
        if !self.record.accepts(event) {
            return Ok(false);
        }
        self.latest.take(event);
        self.record.event(event)?;
        for sink in &mut self.others {
            sink.event(event)?;
        }
        Ok(true)
    }

    /// Finishes every sink with `report`; the first failure is returned, after all tried.
    fn finish(&mut self, report: &Report) -> Result<(), FleetError> {
        let mut result = Ok(());
        for sink in &mut self.others {
            if let Err(e) = sink.finish(report) {
                result = result.and(Err(e));
            }
        }
        self.record.finish(report).and(result)
    }
}

/// The restarts of a run: those decided, and those waiting for their backoff.
struct Restarts {
    /// Where the snapshots go.
    dir: PathBuf,
    started: Instant,
    done: Vec<Restart>,
    pending: Vec<(tokio::time::Instant, String, u32)>,
}

impl Restarts {
    fn new(dir: PathBuf, started: Instant) -> Restarts {
        Restarts {
            dir,
            started,
            done: Vec::new(),
            pending: Vec::new(),
        }
    }

    /// Records (logs and reports) restart `attempt` of `name`, which died (`reason`) at fleet
    /// time `stamp`, to start after `after`.
    fn record(&mut self, name: &str, attempt: u32, after: Duration, reason: &str, stamp: f64) {
        warn!(child = %name, attempt, %reason, stamp, backoff = ?after, "a child died; restarting it");
        self.done.push(Restart {
            child: name.to_owned(),
            attempt,
            stamp,
            wall_time: self.started.elapsed().as_secs_f64(),
            reason: reason.to_owned(),
        });
    }

    /// Records restart `attempt` of `name` ([`Restarts::record`]) and starts it, from
    /// [`Restarts::start_due`], once `after` has passed.
    fn schedule(&mut self, name: &str, attempt: u32, after: Duration, reason: &str, stamp: f64) {
        self.record(name, attempt, after, reason, stamp);
        self.pending.push((
            tokio::time::Instant::now() + after,
            name.to_owned(),
            attempt,
        ));
    }

    /// When the next restart is due; far ahead with none.
    fn next_due(&self) -> tokio::time::Instant {
        self.pending
            .iter()
            .map(|p| p.0)
            .min()
            .unwrap_or_else(|| tokio::time::Instant::now() + Duration::from_secs(86_400))
    }

    /// Starts the children whose backoff is over; the simulator and the agents resume from a
    /// snapshot of `latest`.
    fn start_due(&mut self, children: &mut Supervisor, latest: &Latest) -> Result<(), FleetError> {
        let now = tokio::time::Instant::now();
        let (due, waiting) = std::mem::take(&mut self.pending)
            .into_iter()
            .partition(|p| p.0 <= now);
        self.pending = waiting;
        for (_, name, attempt) in due {
            let mut extra = Vec::new();
            if children.resumes(&name) {
                let file = latest.write(&self.dir, &name, attempt)?;
                extra = vec!["--resume-from".into(), file.display().to_string()];
            }
            children.restart(&name, attempt, &extra)?;
            info!(child = %name, attempt, "restarted");
        }
        Ok(())
    }
}

/// How the start of a run went.
enum Started {
    /// Every child is up; a live run's clock ticks.
    Running(Option<LiveClock>),
    /// The run ended before it began.
    Ended(Ending),
}

/// Starts the children in order: planner and tracker (and waits for them), the agents, then
/// the simulator or the live clock.
async fn start(
    children: &mut Supervisor,
    prepared: &Prepared,
    options: &LaunchConfig,
    bus: &Bus,
    shutdown: &CancellationToken,
    problems: &mut Vec<String>,
    restarts: &mut Restarts,
) -> Result<Started, FleetError> {
    let file = options.scenario.display().to_string();
    let scenario = &prepared.scenario;
    children.spawn(&ChildSpec::planner(&file))?;
    children.spawn(&ChildSpec::tracker(scenario, !options.no_sim))?;
    let mut roles = vec![Role::Planner, Role::Tracker];
    if scenario.run.serves() {
        let store = prepared.dir.join("tasks.redb").display().to_string();
        children.spawn(&ChildSpec::dispatcher(&file, &store))?;
        roles.push(Role::Dispatcher);
    }
    for role in roles {
        loop {
            tokio::select! {
                _ = shutdown.cancelled() => return Ok(Started::Ended(Ending::Interrupted)),
                exit = children.next_exit() => match children.verdict(exit.as_ref(), false) {
                    Verdict::Restart { name, attempt, after, reason } => {
                        restarts.record(&name, attempt, after, &reason, 0.0);
                        tokio::select! {
                            _ = shutdown.cancelled() => return Ok(Started::Ended(Ending::Interrupted)),
                            _ = tokio::time::sleep(after) => {}
                        }
                        children.restart(&name, attempt, &[])?;
                    }
                    Verdict::End(ending, problem) => {
                        problems.extend(problem.map(|p| format!("during start-up: {p}")));
                        return Ok(Started::Ended(ending));
                    }
                },
                up = bus.wait_for(role, options.startup) => {
                    if let Err(e) = up {
                        problems.push(format!("start-up: {e}"));
                        return Ok(Started::Ended(Ending::ChildDied));
                    }
                    break;
                }
            }
        }
    }
    let local = &prepared.local;
    let mut agents = ChildSpec::agents(
        &file,
        local,
        options.robots_per_agent,
        options.no_sim,
        options.realism,
    );
    if !options.no_shm {
        // The agents started here publish on this host's state board: each reads the others
        // there, and through zenoh only the robots driven from elsewhere.
        let here: std::collections::HashSet<&str> = local.iter().map(String::as_str).collect();
        let elsewhere = scenario
            .robots
            .iter()
            .filter(|r| !here.contains(r.id.as_str()));
        let mut args = vec!["--peers-on-board".to_owned()];
        for r in elsewhere {
            args.extend(["--zenoh-peer".to_owned(), r.id.clone()]);
        }
        for agent in &mut agents {
            agent.args.extend(args.iter().cloned());
        }
    }
    for agent in agents {
        children.spawn(&agent)?;
    }
    if options.no_sim {
        let clock = LiveClock::start(bus, scenario.clock.step, shutdown).await?;
        Ok(Started::Running(Some(clock)))
    } else {
        children.spawn(&ChildSpec::simulator(
            &file,
            scenario.run.limit(),
            options.realism,
        ))?;
        Ok(Started::Running(None))
    }
}

/// The progress bar of a run on a terminal.
struct Progress {
    bar: ProgressBar,
    last_shown: Instant,
    robots: usize,
}

impl Progress {
    fn new(show: bool, limit: f64, robots: usize) -> Progress {
        let bar = if show {
            let bar = if limit.is_finite() {
                ProgressBar::new((limit * 10.0).ceil() as u64)
            } else {
                ProgressBar::new_spinner()
            };
            bar.set_style(
                ProgressStyle::with_template("{spinner} fleet time {msg} [{bar:30}] {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            bar
        } else {
            ProgressBar::hidden()
        };
        Progress {
            bar,
            last_shown: Instant::now(),
            robots,
        }
    }

    /// Shows fleet time `t` and the robots arrived, at most ten times a second.
    fn show(&mut self, t: f64, arrived: usize) {
        if self.last_shown.elapsed() > Duration::from_millis(100) {
            self.bar.set_position((t * 10.0) as u64);
            self.bar
                .set_message(format!("{t:6.1} s, {arrived}/{} arrived", self.robots));
            self.last_shown = Instant::now();
        }
    }
}

/// Watches the run until it ends: every robot arrived, the time limit, Ctrl-C, or a child's
/// exit ([`Supervisor::verdict`]).
#[allow(clippy::too_many_arguments)]
async fn watch(
    children: &mut Supervisor,
    heard_on: &mut FanIn<Heard>,
    sinks: &mut Sinks,
    options: &LaunchConfig,
    limit: f64,
    shutdown: &CancellationToken,
    problems: &mut Vec<String>,
    restarts: &mut Restarts,
) -> Result<Ending, FleetError> {
    let mut progress = Progress::new(options.progress, limit, sinks.record.robots());
    let serves = !limit.is_finite();
    let mut malformed = 0u64;
    let ending = loop {
        let due = restarts.next_due();
        tokio::select! {
            _ = shutdown.cancelled() => break Ending::Interrupted,
            exit = children.next_exit() => match children.verdict(exit.as_ref(), shutdown.is_cancelled()) {
                Verdict::Restart { name, attempt, after, reason } => {
                    let stamp = sinks.record.fleet_time();
                    progress.bar.suspend(|| restarts.schedule(&name, attempt, after, &reason, stamp));
                }
                Verdict::End(ending, problem) => {
                    problems.extend(problem);
                    break ending;
                }
            },
            _ = tokio::time::sleep_until(due), if !restarts.pending.is_empty() => {
                restarts.start_due(children, &sinks.latest)?;
            }
            heard = heard_on.recv() => match heard {
                None => break Ending::Interrupted,
                Some(Heard::Tracks(batch)) => sinks.latest.tracks(batch),
                Some(Heard::Goal(status)) => sinks.latest.goal(status),
                Some(Heard::Command(Incoming::Message { message, .. })) => {
                    sinks.latest.command(message);
                }
                Some(Heard::Command(Incoming::Malformed { key, error })) => {
                    warn!(%key, %error, "refused a malformed velocity command");
                    malformed += 1;
                }
                Some(Heard::Malformed(what)) => {
                    warn!(%what, "refused a malformed sample");
                    malformed += 1;
                }
                Some(Heard::Event(event)) => {
                    if !sinks.take(&event)? {
                        continue;
                    }
                    match &event {
                        Event::Tick(c) => {
                            let t = sinks.record.since_first_tick(c.stamp);
                            progress.show(t, sinks.record.arrived());
                            if t > limit + 1e-9 {
                                break Ending::TimeLimit;
                            }
                        }
                        Event::State(_) if !serves && sinks.record.all_arrived() => {
                            break Ending::Completed;
                        }
                        _ => {}
                    }
                }
            },
        }
    };
    progress.bar.finish_and_clear();
    if malformed > 0 {
        problems.push(format!("{malformed} malformed samples refused"));
    }
    Ok(ending)
}

/// Stops the children, cleans up after dead iceoryx2 nodes and takes the states still in
/// flight.
async fn wind_down(
    children: &mut Supervisor,
    heard_on: &mut FanIn<Heard>,
    sinks: &mut Sinks,
    no_shm: bool,
    problems: &mut Vec<String>,
) -> Result<(), FleetError> {
    let killed = children.stop(Duration::from_secs(10)).await;
    if !killed.is_empty() {
        problems.push(format!(
            "killed after the grace period: {}",
            killed.join(", ")
        ));
    }
    // A child that was killed (by us, or by someone else: the death that ended the run) left
    // its iceoryx2 resources behind; opening a node removes those of dead nodes.
    if !no_shm && let Err(e) = transport::shm::Shm::open() {
        warn!(error = %e, "could not clean up after dead iceoryx2 nodes");
    }
    heard_on.stop();
    while let Some(heard) = heard_on.try_recv() {
        if let Heard::Event(event) = heard {
            sinks.take(&event)?;
        }
    }
    Ok(())
}

/// The tap of `--record` and `--foxglove`, running until its token is cancelled (none
/// without either); with `--wait-for-viewer`, once a viewer has subscribed.
async fn start_tap(
    bus: &Bus,
    prepared: &Prepared,
    options: &LaunchConfig,
    shutdown: &CancellationToken,
    intake: &Intake,
) -> Result<Option<TapTask>, FleetError> {
    let tap_options = TapOptions {
        record: options.record.then(|| prepared.dir.join("run.mcap")),
        foxglove: options.foxglove,
        keys: None,
        scenario: Some(prepared.scenario.clone()),
        poses: Some(intake.sender()),
    };
    if !tap_options.any() {
        return Ok(None);
    }
    let tap = Tap::start(bus, &tap_options).await?;
    if let Some(live) = tap.live()
        && options.wait_for_viewer
    {
        tokio::select! {
            () = live.viewer() => {}
            () = shutdown.cancelled() => {}
        }
    }
    let stop = CancellationToken::new();
    let until = stop.clone();
    Ok(Some((stop, tokio::spawn(tap.run(until)))))
}

/// A running tap: its stop token and its task.
type TapTask = (
    CancellationToken,
    tokio::task::JoinHandle<Result<Option<RecordStats>, FleetError>>,
);

/// Stops the tap and returns what it recorded; a failure becomes a problem of the run.
async fn stop_tap(tap: Option<TapTask>, problems: &mut Vec<String>) -> Option<RecordStats> {
    let (stop, task) = tap?;
    stop.cancel();
    match task.await {
        Ok(Ok(stats)) => stats,
        Ok(Err(e)) => {
            problems.push(format!("recording: {e}"));
            None
        }
        Err(e) => {
            problems.push(format!("recording: {e}"));
            None
        }
    }
}

/// With restarts on: the tokens that keep the lockstep clock waiting for a robot whose agent
/// died (and for the tracker) while it is restarted. Only the robots whose agents this
/// launcher restarts: the clock does not wait for an external agent that went away.
async fn announce_supervised(
    bus: &Bus,
    prepared: &Prepared,
) -> Result<Vec<transport::LivelinessToken>, FleetError> {
    let mut supervised = Vec::new();
    if prepared.scenario.run.restart == RestartPolicy::OnFailure {
        for id in &prepared.local {
            supervised.push(bus.announce(Role::Supervised, id).await?);
        }
        supervised.push(bus.announce(Role::SupervisedTracker, "tracker").await?);
    }
    Ok(supervised)
}

/// Access control's refusals logged while the run goes: the stop token and the task.
fn watch_refusals() -> (CancellationToken, tokio::task::JoinHandle<()>) {
    let stop = CancellationToken::new();
    (
        stop.clone(),
        tokio::spawn(transport::access::log_refusals(stop)),
    )
}

/// The run's supervisor: its children get the run's common arguments and follow `parent`.
fn supervisor(
    prepared: &Prepared,
    options: &LaunchConfig,
    parent: String,
) -> Result<Supervisor, FleetError> {
    let common = common_args(
        &prepared.namespace,
        &prepared.endpoint(),
        &options.encoding.to_string(),
        (!options.no_shm).then_some((prepared.shm_peers, prepared.shm_burst)),
    );
    Supervisor::new(
        &prepared.bin_dir,
        &prepared.dir.join("logs"),
        common,
        parent,
        prepared.scenario.run.clone(),
    )
}

/// Checks every binary the run needs before any starts; on a run that serves, says on a
/// terminal how to reach it.
fn check_binaries(children: &Supervisor, prepared: &Prepared) -> Result<(), FleetError> {
    for b in BINARIES {
        children.binary(b)?;
    }
    if prepared.scenario.run.serves() {
        children.binary(crate::launch::spec::DISPATCHER)?;
        if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
            eprintln!(
                "serving namespace {ns} until Ctrl-C: fleet status --namespace {ns}, fleet goal --namespace {ns} ROBOT X,Y, fleet task --namespace {ns} X,Y",
                ns = prepared.namespace
            );
        }
    }
    Ok(())
}

/// Runs `options`' scenario until it ends; `shutdown` is Ctrl-C.
///
/// # Errors
/// [`FleetError`] when the scenario is bad, a binary is missing, or the bus or the run folder
/// fails. A run that ends badly (a collision, a robot late, a dead child) is not an error: its
/// report says so.
pub async fn run(
    options: LaunchConfig,
    shutdown: CancellationToken,
) -> Result<Outcome, FleetError> {
    let started = Instant::now();
    let prepared = Prepared::new(&options)?;
    let bus = Arc::new(open_bus(&prepared, &options).await?);
    let refusals = prepared.scenario.security.is_some().then(watch_refusals);
    // The children follow this token: if the launcher dies, even by SIGKILL, they stop.
    let parent = format!("launcher-{}", std::process::id());
    let _parent_token = bus.announce(Role::Client, &parent).await?;
    let mut heard_on = listen(&bus, &prepared.scenario).await?;
    // The tap subscribes before any child starts: it has every message of the run.
    let intake = Intake::start(bus.clone(), &prepared.scenario);
    let recording = start_tap(&bus, &prepared, &options, &shutdown, &intake).await?;
    let ros2 = Ros2View::start(&bus, &prepared.scenario, intake.sender()).await?;
    let mut children = supervisor(&prepared, &options, parent)?;
    // While these are up, the lockstep clock waits for a robot whose agent died: the agent is
    // restarted and goes on from its last state.
    let supervised = announce_supervised(&bus, &prepared).await?;
    let mut restarts = Restarts::new(prepared.dir.join("snapshots"), started);
    check_binaries(&children, &prepared)?;
    let mut sinks = Sinks {
        others: vec![Box::new(TrajectoryCsv::create(&prepared.dir)?)],
        record: RunRecord::new(&prepared.scenario, &prepared.dir),
        latest: Latest::default(),
    };
    let mut problems = Vec::new();
    info!(namespace = %prepared.namespace, dir = %prepared.dir.display(), "fleet run starting");
    let ending = match start(
        &mut children,
        &prepared,
        &options,
        &bus,
        &shutdown,
        &mut problems,
        &mut restarts,
    )
    .await?
    {
        Started::Ended(ending) => ending,
        Started::Running(clock) => {
            let limit = prepared.scenario.run.limit();
            let ending = watch(
                &mut children,
                &mut heard_on,
                &mut sinks,
                &options,
                limit,
                &shutdown,
                &mut problems,
                &mut restarts,
            )
            .await?;
            if let Some(clock) = clock {
                clock.stop().await;
            }
            ending
        }
    };
    wind_down(
        &mut children,
        &mut heard_on,
        &mut sinks,
        options.no_shm,
        &mut problems,
    )
    .await?;
    drop(supervised);
    if let Some(view) = ros2 {
        view.stop().await;
    }
    let recorded = stop_tap(recording, &mut problems).await;
    intake.stop().await;
    let mut report = sinks.record.report(
        &options.scenario.display().to_string(),
        &prepared.namespace,
        ending,
        started.elapsed().as_secs_f64(),
        problems,
    );
    report.restarts = restarts.done;
    report.recording = recorded;
    if let Some((stop, task)) = refusals {
        stop.cancel();
        let _ = task.await;
        report.access = Some(transport::access::refusals().into());
    }
    sinks.finish(&report)?;
    drop(heard_on);
    if let Ok(bus) = Arc::try_unwrap(bus) {
        bus.close().await;
    }
    let _ = std::fs::remove_file(&prepared.socket);
    info!(?ending, success = report.success, "fleet run finished");
    Ok(Outcome {
        report,
        dir: prepared.dir,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_safe_for_keys_and_folders() {
        assert_eq!(slug("Paper Dynamic.v2"), "paper-dynamic-v2");
        assert_eq!(slug(""), "run");
        assert_eq!(slug(&"x".repeat(60)).len(), 40);
        let t = UNIX_EPOCH + Duration::from_secs(1_765_800_000);
        assert_eq!(timestamp(t), "20251215-120000");
    }
}
