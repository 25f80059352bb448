//! `fleet run`: one scenario, start to finish.
//!
//! 1. The launcher opens its own bus, listening on a unix socket of its own; every child gets
//!    `--connect` to it and the run's namespace, so a run needs no router, no multicast and no
//!    fixed port, and several runs share a host without seeing each other.
//! 2. It starts the planner service and the tracker, waits for their liveliness tokens, then
//!    starts the agents (one per robot, or `robots_per_agent` per process), which get their
//!    paths and announce themselves, then the simulator, which waits for every agent before
//!    its first tick. With `no_sim` there is no simulator: the launcher ticks a real-time
//!    clock (UNIX seconds) and live sources feed the tracker.
//! 3. It records every robot state, path and contact ([`crate::record`]) and shows progress.
//! 4. It stops every child when all robots have arrived, at the time limit, on Ctrl-C or when
//!    a child dies, and writes `report.json`, `trajectory.csv` and `run.svg` whatever the
//!    ending.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use indicatif::{ProgressBar, ProgressStyle};
use proto::Scenario;
use proto::codec::WireEncoding;
use proto::keys::Role;
use proto::msg::{Clock, GroundTruth, PROTOCOL_VERSION, Plan, RobotState};
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use transport::Incoming;
use transport::{Bus, TransportConfig, TransportError};

use crate::FleetError;
use crate::launch::Children;
use crate::record::{Ending, Recorder, Report};

/// What to run.
#[derive(Clone, Debug)]
pub struct RunOptions {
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
    /// A zenoh configuration file for the launcher's session.
    pub zenoh_config: Option<PathBuf>,
    /// What the processes send.
    pub encoding: WireEncoding,
    /// Show a progress bar (on a terminal).
    pub progress: bool,
    /// How long the planner and tracker may take to come up.
    pub startup: Duration,
}

impl RunOptions {
    /// Defaults for `scenario`.
    pub fn new(scenario: impl Into<PathBuf>) -> RunOptions {
        RunOptions {
            scenario: scenario.into(),
            namespace: None,
            out: None,
            no_sim: false,
            bin_dir: None,
            robots_per_agent: 1,
            no_shm: false,
            connect: Vec::new(),
            zenoh_config: None,
            encoding: WireEncoding::Bincode,
            progress: true,
            startup: Duration::from_secs(60),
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

enum Event {
    State(RobotState),
    Path(Plan),
    Truth(GroundTruth),
    Tick(Clock),
    Malformed(String),
}

/// What [`record`] did with an event.
enum Recorded {
    /// A clock tick, this many seconds into the run.
    Tick(f64),
    /// A robot state.
    State,
    /// A sample that could not be read (logged).
    Malformed,
    /// A path or contacts.
    Other,
}

/// Hands `event` to the recorder.
fn record(recorder: &mut Recorder, event: Event) -> Recorded {
    match event {
        Event::State(s) => {
            recorder.state(&s);
            Recorded::State
        }
        Event::Path(p) => {
            recorder.path(&p);
            Recorded::Other
        }
        Event::Truth(t) => {
            recorder.contacts(&t.contacts);
            Recorded::Other
        }
        Event::Tick(c) => Recorded::Tick(recorder.tick(c.stamp)),
        Event::Malformed(what) => {
            warn!(%what, "refused a malformed sample");
            Recorded::Malformed
        }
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

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// A fresh folder for the run.
fn run_dir(options: &RunOptions, stem: &str) -> Result<PathBuf, FleetError> {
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

/// Writes `report.json` and `run.svg` into `dir`.
fn write_outputs(
    dir: &Path,
    scenario: &Scenario,
    recorder: &mut Recorder,
    report: &Report,
) -> Result<(), FleetError> {
    let csv = dir.join("trajectory.csv");
    recorder.flush().map_err(|e| FleetError::io(&csv, e))?;
    let path = dir.join("report.json");
    let json = serde_json::to_string_pretty(report).map_err(|e| FleetError::io(&path, e.into()))?;
    std::fs::write(&path, json + "\n").map_err(|e| FleetError::io(&path, e))?;
    let until = recorder.fleet_time().max(scenario.clock.step);
    let title = format!(
        "{}: initial paths dashed, driven paths solid, moving obstacles every 10 s",
        report.scenario
    );
    crate::figure::run_svg(
        &dir.join("run.svg"),
        &title,
        scenario,
        &recorder.paths(),
        until,
    )
}

/// Forwards a subscription into the event channel.
fn forward<M: Send + 'static>(
    mut inbox: transport::Inbox<M>,
    tx: mpsc::Sender<Event>,
    wrap: fn(M) -> Event,
) {
    tokio::spawn(async move {
        while let Some(incoming) = inbox.recv().await {
            let event = match incoming {
                Incoming::Message { message, .. } => wrap(message),
                Incoming::Malformed { key, error } => Event::Malformed(format!("{key}: {error}")),
            };
            if tx.send(event).await.is_err() {
                break;
            }
        }
    });
}

/// Runs `options`' scenario until it ends; `shutdown` is Ctrl-C.
///
/// # Errors
/// [`FleetError`] when the scenario is bad, a binary is missing, or the bus or the run folder
/// fails. A run that ends badly (a collision, a robot late, a dead child) is not an error: its
/// report says so.
pub async fn run(options: RunOptions, shutdown: CancellationToken) -> Result<Outcome, FleetError> {
    let started = Instant::now();
    let scenario = Scenario::load(&options.scenario)?;
    if scenario.robots.is_empty() {
        return Err(FleetError::NoRobots(options.scenario.clone()));
    }
    let stem = options
        .scenario
        .file_stem()
        .map_or_else(|| "run".into(), |s| s.to_string_lossy().into_owned());
    let namespace = options
        .namespace
        .clone()
        .unwrap_or_else(|| format!("{}-{}", slug(&stem), std::process::id()));
    let dir = run_dir(&options, &slug(&stem))?;
    let bin_dir = match &options.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    // A socket path must be short (108 bytes): it goes in the temporary folder.
    let socket = std::env::temp_dir().join(format!("fleet-{namespace}.sock"));
    let _ = std::fs::remove_file(&socket);
    let endpoint = format!("unixsock-stream/{}", socket.display());
    let mut config = TransportConfig::new(namespace.clone());
    config.listen = vec![endpoint.clone()];
    config.connect = options.connect.clone();
    config.zenoh_config = options.zenoh_config.clone();
    config.shm = !options.no_shm;
    config.encoding = options.encoding;
    let bus = Arc::new(Bus::open(config, Role::Client).await?);
    let keys = bus.keys().clone();
    // The children follow this token: if the launcher dies, even by SIGKILL, they stop.
    let parent = format!("launcher-{}", std::process::id());
    let _parent_token = bus.announce(Role::Client, &parent).await?;

    let (tx, mut events) = mpsc::channel::<Event>(65_536);
    for robot in &scenario.robots {
        let mut sub = bus
            .hot_subscriber::<RobotState>(
                &keys.robot_state(&robot.id).map_err(TransportError::from)?,
            )
            .await?;
        let tx = tx.clone();
        tokio::spawn(async move {
            while let Some(r) = sub.recv().await {
                if tx.send(Event::State(r.message)).await.is_err() {
                    break;
                }
            }
        });
    }
    forward(
        bus.subscribe::<Plan>(&keys.all_robot_paths(), 1024).await?,
        tx.clone(),
        Event::Path,
    );
    forward(
        bus.subscribe::<GroundTruth>(&keys.truth(), 65_536).await?,
        tx.clone(),
        Event::Truth,
    );
    forward(
        bus.subscribe::<Clock>(&keys.clock(), 65_536).await?,
        tx.clone(),
        Event::Tick,
    );
    drop(tx);

    let mut common = vec![
        "--namespace".to_owned(),
        namespace.clone(),
        "--connect".to_owned(),
        endpoint.clone(),
        "--encoding".to_owned(),
        options.encoding.to_string(),
    ];
    if options.no_shm {
        common.push("--no-shm".into());
    }
    let mut children = Children::new(&bin_dir, &dir.join("logs"), common, parent.clone())?;
    // Check them all before starting any.
    for b in ["planner", "obstacle-tracker", "robot-agent", "simulator"] {
        children.binary(b)?;
    }
    let scenario_arg = options.scenario.display().to_string();
    let mut recorder = Recorder::new(&scenario, &dir)?;
    let mut problems = Vec::new();
    info!(%namespace, dir = %dir.display(), "fleet run starting");

    let ending = 'run: {
        children.spawn(
            "planner",
            "planner",
            &["serve".into(), "--scenario".into(), scenario_arg.clone()],
        )?;
        // The tracker is told the simulated sensor's noise; live sources set their own.
        let tracker_args = if options.no_sim {
            Vec::new()
        } else {
            vec![
                "--measurement-std".to_owned(),
                format!("{}", scenario.sensors.noise_std.max(0.05)),
            ]
        };
        children.spawn("tracker", "obstacle-tracker", &tracker_args)?;
        for role in [Role::Planner, Role::Tracker] {
            tokio::select! {
                _ = shutdown.cancelled() => break 'run Ending::Interrupted,
                exit = children.next_exit() => {
                    if let Some(exit) = exit {
                        problems.push(format!("{} exited during start-up ({:?}); see {}", exit.name, exit.status, children.log_of(&exit.name).display()));
                    }
                    break 'run Ending::ChildDied;
                }
                up = bus.wait_for(role, options.startup) => if let Err(e) = up {
                    problems.push(format!("start-up: {e}"));
                    break 'run Ending::ChildDied;
                }
            }
        }
        let ids: Vec<String> = scenario.robots.iter().map(|r| r.id.clone()).collect();
        for group in ids.chunks(options.robots_per_agent.max(1)) {
            let mut args = vec![
                "--scenario".to_owned(),
                scenario_arg.clone(),
                "--robots".to_owned(),
                group.join(","),
            ];
            if options.no_sim {
                args.push("--realtime".into());
            }
            children.spawn(&format!("agent-{}", group.join("-")), "robot-agent", &args)?;
        }
        let limit = scenario.run.time_limit;
        let mut clock_task = None;
        if options.no_sim {
            // The fleet clock of a live run: UNIX seconds, one tick per step.
            let clock = bus.publisher::<Clock>(&keys.clock()).await?;
            let step = scenario.clock.step;
            let stop = shutdown.child_token();
            let guard = stop.clone();
            clock_task = Some((
                guard,
                tokio::spawn(async move {
                    let mut interval = tokio::time::interval(Duration::from_secs_f64(step));
                    interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
                    let mut tick = 0u64;
                    loop {
                        tokio::select! {
                            _ = stop.cancelled() => break,
                            _ = interval.tick() => {}
                        }
                        let c = Clock {
                            version: PROTOCOL_VERSION,
                            tick,
                            stamp: unix_now(),
                        };
                        if clock.put(&c).await.is_err() {
                            break;
                        }
                        tick += 1;
                    }
                }),
            ));
        } else {
            children.spawn(
                "simulator",
                "simulator",
                &[
                    "--scenario".into(),
                    scenario_arg.clone(),
                    "--wait-agents".into(),
                    "300".into(),
                    "--until".into(),
                    format!("{}", limit + 1.0),
                ],
            )?;
        }
        let bar = if options.progress {
            let bar = ProgressBar::new((limit * 10.0).ceil() as u64);
            bar.set_style(
                ProgressStyle::with_template("{spinner} fleet time {msg} [{bar:30}] {elapsed}")
                    .unwrap_or_else(|_| ProgressStyle::default_bar())
                    .progress_chars("=> "),
            );
            bar
        } else {
            ProgressBar::hidden()
        };
        let mut malformed = 0u64;
        let mut last_shown = Instant::now();
        let total = scenario.robots.len();
        let ending = loop {
            tokio::select! {
                _ = shutdown.cancelled() => break Ending::Interrupted,
                exit = children.next_exit() => {
                    // Ctrl-C on a terminal reaches the children too.
                    if shutdown.is_cancelled() {
                        break Ending::Interrupted;
                    }
                    // The simulator ends by itself only at `--until`, past the time limit; the
                    // ticks that say so may still be queued behind its exit.
                    if let Some(exit) = &exit
                        && exit.name == "simulator"
                        && exit.status.is_some_and(|s| s.success())
                    {
                        break Ending::TimeLimit;
                    }
                    if let Some(exit) = exit {
                        problems.push(format!(
                            "{} exited ({}) before the run ended; see {}",
                            exit.name,
                            exit.status.map_or("unknown status".into(), |s| s.to_string()),
                            children.log_of(&exit.name).display()
                        ));
                    }
                    break Ending::ChildDied;
                }
                event = events.recv() => {
                    let Some(event) = event else { break Ending::Interrupted };
                    match record(&mut recorder, event) {
                        Recorded::Tick(t) => {
                            if last_shown.elapsed() > Duration::from_millis(100) {
                                bar.set_position((t * 10.0) as u64);
                                bar.set_message(format!("{t:6.1} s, {}/{total} arrived", recorder.arrived()));
                                last_shown = Instant::now();
                            }
                            if t > limit + 1e-9 {
                                break Ending::TimeLimit;
                            }
                        }
                        Recorded::State if recorder.all_arrived() => break Ending::Completed,
                        Recorded::Malformed => malformed += 1,
                        Recorded::State | Recorded::Other => {}
                    }
                }
            }
        };
        bar.finish_and_clear();
        if malformed > 0 {
            problems.push(format!("{malformed} malformed samples refused"));
        }
        if let Some((stop, task)) = clock_task {
            stop.cancel();
            let _ = task.await;
        }
        ending
    };
    let killed = children.stop(Duration::from_secs(10)).await;
    if !killed.is_empty() {
        problems.push(format!(
            "killed after the grace period: {}",
            killed.join(", ")
        ));
    }
    // A child that was killed (by us, or by someone else: the death that ended the run) left
    // its iceoryx2 resources behind; opening a node removes those of dead nodes.
    if !options.no_shm
        && let Err(e) = transport::shm::Shm::open()
    {
        warn!(error = %e, "could not clean up after dead iceoryx2 nodes");
    }
    // States still in flight.
    while let Ok(event) = events.try_recv() {
        record(&mut recorder, event);
    }
    let report = recorder.report(
        &options.scenario.display().to_string(),
        &namespace,
        ending,
        started.elapsed().as_secs_f64(),
        problems,
    );
    write_outputs(&dir, &scenario, &mut recorder, &report)?;
    if let Ok(bus) = Arc::try_unwrap(bus) {
        bus.close().await;
    }
    let _ = std::fs::remove_file(&socket);
    info!(?ending, success = report.success, "fleet run finished");
    Ok(Outcome { report, dir })
}
