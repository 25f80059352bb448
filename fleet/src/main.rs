//! `fleet`: runs a whole scenario with one command.
//!
//! ```text
//! fleet run SCENARIO [--namespace NS] [--out DIR] [--no-sim] [--robots-per-agent N]
//! fleet router --listen EP [--connect EP] [--tls DIR/NAME] [--scenario FILE]
//! fleet record --namespace NS [--connect EP] [--out FILE] [--keys EXPR]
//! fleet replay FILE [--namespace NS] [--listen EP | --connect EP] [--rate X] [--keys EXPR] [--loop]
//! fleet certs DIR --name NAME [--ip ADDR]
//! fleet bench restarts [--robots N]
//! fleet bench nav [--episodes N] [--circles 8,16] [--doorways 4] [--json]
//! fleet scenario random --seed S | circle --robots N | doorway --robots N | map --map M
//! ```
//!
//! Exit status: 0 when every robot arrived without a collision within `[run] time_limit`, 1
//! when not (the report says why), 2 on an error before or outside the run, 130 on Ctrl-C.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};
use fleet::{Ending, LaunchConfig};
use proto::codec::WireEncoding;
use proto::settings::RestartPolicy;

#[derive(Parser)]
#[command(name = "fleet", version, about = "Runs a fleet scenario end to end")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario: planner, tracker, agents and simulator as child processes.
    Run(RunArgs),
    /// Benchmarks of whole runs.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Write a certificate authority (DIR/ca.pem, DIR/ca.key; reused when there) and, per name,
    /// DIR/NAME.pem and DIR/NAME.key for `--tls DIR/NAME` (private keys mode 0600).
    Certs(CertsArgs),
    /// A host's zenoh router, as zenohd is: the host's processes connect to it (e.g. over a
    /// unix socket) and it links them to the other hosts (tcp/ or tls/). Runs until Ctrl-C.
    Router(RouterArgs),
    /// Record a live fleet's bus to an MCAP file (as `ros2 bag record` does), until Ctrl-C.
    Record(RecordArgs),
    /// Put a recording's messages back on the bus at their recorded pace.
    Replay(ReplayArgs),
    /// Print a generated scenario (TOML) on stdout.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
}

#[derive(Subcommand)]
enum ScenarioCommand {
    /// A seeded random episode: 200 x 200, 3-7 static obstacles, 2-6 movers slower than the
    /// robots, 1-4 robots (the generator of `fleet bench nav`).
    Random {
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// N robots on a circle of radius max(80, 1.8 N), each going to the opposite point.
    Circle {
        /// Robots.
        #[arg(long, default_value_t = 16)]
        robots: usize,
    },
    /// N robots on each side of a wall swap sides through one gap 6 wide.
    Doorway {
        /// Robots a side.
        #[arg(long, default_value_t = 4)]
        robots: usize,
    },
    /// A scale episode: N robots in a square of side 64 sqrt(N), 0.6 N static obstacles,
    /// N/10 movers.
    Scale {
        /// Robots.
        #[arg(long, default_value_t = 100)]
        robots: usize,
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// N robots (radius 0.3, clearance 0.2, 1 m/s) on random connected start–goal pairs of
    /// a map made by a robot (the generator of `fleet bench nav --map`).
    Map {
        /// The map_server YAML file.
        #[arg(long)]
        map: PathBuf,
        /// Robots.
        #[arg(long, default_value_t = 8)]
        robots: usize,
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

fn scenario(command: ScenarioCommand) -> Result<ExitCode> {
    let text = match command {
        ScenarioCommand::Random { seed } => {
            fleet::generate::random(seed, &fleet::generate::RandomParams::default())
        }
        ScenarioCommand::Circle { robots } => fleet::generate::circle(robots.max(1)),
        ScenarioCommand::Doorway { robots } => fleet::generate::doorway(robots.max(1)),
        ScenarioCommand::Scale { robots, seed } => {
            fleet::generate::random(seed, &fleet::generate::RandomParams::scale(robots))
        }
        ScenarioCommand::Map { map, robots, seed } => {
            let params = fleet::generate::MapParams {
                robots,
                ..fleet::generate::MapParams::default()
            };
            fleet::generate::on_map(&map, seed, &params)?
        }
    };
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct ReplayArgs {
    /// The MCAP file (from --record or fleet record).
    file: PathBuf,
    /// Speed-up: 2 plays twice as fast as recorded.
    #[arg(long, default_value_t = 1.0, value_parser = cli::positive)]
    rate: f64,
    /// Only the recorded keys this key expression matches, e.g. 'fleet/site1/detections/**'.
    #[arg(long)]
    keys: Option<String>,
    /// Play again from the start when done, until Ctrl-C.
    #[arg(long = "loop")]
    looped: bool,
    /// Seconds to wait for a subscriber of the keys before playing anyway.
    #[arg(long, default_value_t = 10.0, value_parser = cli::non_negative)]
    wait: f64,
    /// The namespace to play in (default: the recorded one).
    #[arg(long)]
    namespace: Option<String>,
    #[command(flatten)]
    links: Links,
}

/// Where a tool's zenoh session listens and connects (no shared memory of its own).
#[derive(clap::Args)]
struct Links {
    /// An endpoint to listen on (repeatable), e.g. unixsock-stream//run/fleet.sock for this
    /// host's processes, tls/10.0.0.2:7447 for other hosts.
    #[arg(long)]
    listen: Vec<String>,
    /// An endpoint to connect to (repeatable), e.g. another host's router or a launcher's
    /// --listen: tls/10.0.0.1:7447.
    #[arg(long)]
    connect: Vec<String>,
    /// The TLS identity `DIR/NAME` for `tls/` endpoints (`fleet certs`).
    #[arg(long, value_name = "DIR/NAME")]
    tls: Option<PathBuf>,
    /// A zenoh JSON5 configuration file underneath the flags.
    #[arg(long)]
    config: Option<PathBuf>,
}

impl Links {
    fn config(self, namespace: &str) -> transport::TransportConfig {
        let mut config = transport::TransportConfig::new(namespace);
        config.listen = self.listen;
        config.connect = self.connect;
        config.tls = self.tls.as_deref().map(transport::TlsIdentity::at);
        config.zenoh_config = self.config;
        config.shm = false;
        config
    }
}

fn replay(args: ReplayArgs) -> Result<ExitCode> {
    let config = args
        .links
        .config(args.namespace.as_deref().unwrap_or("replay"));
    let options = fleet::replay::ReplayOptions {
        file: args.file,
        namespace: args.namespace,
        rate: args.rate,
        keys: args.keys,
        looped: args.looped,
        wait: std::time::Duration::from_secs_f64(args.wait),
    };
    let runtime = cli::runtime_for(config.uses_tls())?;
    let stats = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        let bus = transport::Bus::open(config, proto::keys::Role::Client).await?;
        let stats = fleet::replay::replay(&bus, &options, shutdown).await;
        bus.close().await;
        anyhow::Ok(stats?)
    })?;
    println!(
        "{}: {} messages replayed ({} rounds)",
        options.file.display(),
        stats.messages,
        stats.rounds
    );
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct RecordArgs {
    /// The file to write (default: record-<namespace>.mcap).
    #[arg(long)]
    out: Option<PathBuf>,
    /// The keys to record (default: every key of the namespace, fleet/<ns>/**).
    #[arg(long)]
    keys: Option<String>,
    /// Stop after this many wall seconds (default: at Ctrl-C).
    #[arg(long, value_parser = cli::positive)]
    duration: Option<f64>,
    /// The fleet's scenario: the scene channels then have its map, its movers' shapes and
    /// its robots' footprints.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Also serve the scene live over the Foxglove WebSocket protocol (default address
    /// 127.0.0.1:8765).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = fleet::live::DEFAULT_ADDR)]
    foxglove: Option<std::net::SocketAddr>,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn record(args: RecordArgs) -> Result<ExitCode> {
    let mut config = transport::TransportConfig::from(&args.transport);
    if config.mode.is_none() && config.zenoh_config.is_none() && !config.connect.is_empty() {
        config.mode = Some(transport::ZenohMode::Client);
    }
    config.shm = false;
    let out = args
        .out
        .unwrap_or_else(|| PathBuf::from(format!("record-{}.mcap", config.namespace)));
    let scenario = match &args.scenario {
        Some(path) => Some(proto::scenario::Scenario::load(path)?),
        None => None,
    };
    let options = fleet::tap::TapOptions {
        record: Some(out),
        foxglove: args.foxglove,
        keys: args.keys,
        scenario,
    };
    let runtime = cli::runtime_for(config.uses_tls())?;
    let stats = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        if let Some(seconds) = args.duration {
            let stop = shutdown.clone();
            tokio::spawn(async move {
                tokio::time::sleep(std::time::Duration::from_secs_f64(seconds)).await;
                stop.cancel();
            });
        }
        let bus = transport::Bus::open(config, proto::keys::Role::Client).await?;
        let stats = match fleet::tap::Tap::start(&bus, &options).await {
            Ok(tap) => tap.run(shutdown).await,
            Err(e) => Err(e),
        };
        bus.close().await;
        anyhow::Ok(stats?)
    })?;
    let Some(stats) = stats else {
        return Ok(ExitCode::SUCCESS);
    };
    println!(
        "{}: {} messages on {} keys, {} scene messages ({} malformed, {} foreign, {} dropped)",
        stats.file.display(),
        stats.messages,
        stats.per_key.len(),
        stats.scene_messages,
        stats.malformed,
        stats.foreign,
        stats.overflowed
    );
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct RouterArgs {
    /// Where it listens (at least one --listen) and what it links to.
    #[command(flatten)]
    links: Links,
    /// The scenario whose `[security]` it enforces on every link but its unix socket: each
    /// peer may do only what its certificate's role grants (docs/security.md).
    #[arg(long)]
    scenario: Option<PathBuf>,
}

fn router(args: RouterArgs) -> Result<ExitCode> {
    let access = match &args.scenario {
        Some(path) => {
            let scenario = proto::Scenario::load(path)?;
            let security = scenario.security.ok_or_else(|| {
                anyhow::anyhow!("{}: no [security] table to enforce", path.display())
            })?;
            Some(security)
        }
        None => None,
    };
    let mut config = args.links.config("router");
    config.access = access;
    let runtime = cli::runtime_for(config.uses_tls())?;
    let stats = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        transport::router::run_router(&config, shutdown).await
    })?;
    eprintln!(
        "fleet router: {} links up, {} gone",
        stats.links_up, stats.links_down
    );
    if let Some(r) = stats.refused {
        eprintln!(
            "fleet router: access control refused {} messages of named peers, shut out {} peers",
            r.messages, r.peers_shut_out
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct CertsArgs {
    /// The folder of the authority and the certificates.
    dir: PathBuf,
    /// A host or process to certify (repeatable); its certificate is valid for NAME,
    /// localhost, 127.0.0.1 and every --ip.
    #[arg(long = "name", required = true)]
    names: Vec<String>,
    /// An address the certified hosts are reached at (repeatable).
    #[arg(long = "ip")]
    ips: Vec<std::net::IpAddr>,
}

fn certs(args: CertsArgs) -> Result<ExitCode> {
    let written = fleet::certs::make(&args.dir, &args.names, &args.ips)?;
    if !written.new_ca {
        println!("reused the authority in {}", args.dir.display());
    }
    for f in &written.files {
        println!("wrote {}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Kill each kind of child (planner, tracker, simulator, an agent) with SIGKILL at a
    /// seeded moment of an N-robot run, one run per victim, and tabulate how the runs end.
    Restarts(RestartsArgs),
    /// What --record costs: an N-robot lanes run without and with recording, in turns.
    Record(BenchRecordArgs),
    /// The navigation benchmark: seeded random episodes, circles and doorway swaps; success
    /// rate, contacts by kind, arrival time over straight-line time, driven over planned
    /// length, smallest clearance, wall over fleet time.
    Nav(NavArgs),
}

#[derive(clap::Args)]
struct NavArgs {
    /// Random episodes (seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// The first episode's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Circles of these many robots (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "8,16")]
    circles: Vec<usize>,
    /// Doorway swaps of these many robots a side (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "4")]
    doorways: Vec<usize>,
    /// Scale episodes of these many robots: a square of side 64 sqrt(N), 0.6 N static
    /// obstacles, N/10 movers (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    scale: Vec<usize>,
    /// Robots per agent process.
    #[arg(long, default_value_t = 8)]
    robots_per_agent: usize,
    /// Maps made by robots (map_server YAML, repeatable): one episode each of --robots robots
    /// (radius 0.3, clearance 0.2, 1 m/s) on random connected pairs, seed --seed.
    #[arg(long)]
    map: Vec<PathBuf>,
    /// Robots of each --map episode.
    #[arg(long, default_value_t = 8)]
    robots: usize,
    /// Let the random episodes' movers drive over starts and goals (by default their paths
    /// keep d_c from them): a robot that has arrived must step aside.
    #[arg(long)]
    movers_over_goals: bool,
    /// Print the summary and every run as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Where the scenarios and runs go.
    #[arg(long, default_value = "runs/bench-nav")]
    out: PathBuf,
}

fn bench_nav(args: NavArgs) -> Result<ExitCode> {
    let options = fleet::bench::NavOptions {
        episodes: args.episodes,
        seed: args.seed,
        random: fleet::generate::RandomParams {
            mover_gap: if args.movers_over_goals {
                0.0
            } else {
                fleet::generate::RandomParams::default().mover_gap
            },
            ..fleet::generate::RandomParams::default()
        },
        circles: args.circles.into_iter().filter(|n| *n > 0).collect(),
        doorways: args.doorways.into_iter().filter(|n| *n > 0).collect(),
        scale: args.scale.into_iter().filter(|n| *n > 0).collect(),
        per_agent: args.robots_per_agent.max(1),
        maps: args.map.clone(),
        map_params: fleet::generate::MapParams {
            robots: args.robots,
            ..fleet::generate::MapParams::default()
        },
        out: args.out.clone(),
    };
    let total = options.episodes
        + options.circles.len()
        + options.doorways.len()
        + options.scale.len()
        + options.maps.len();
    let runtime = cli::runtime()?;
    let mut done = 0;
    let runs = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::navigation(&options, &shutdown, |r| {
            done += 1;
            eprintln!(
                "[{done}/{total}] {}: {:?}, {}/{} arrived, contacts {}/{}/{}, {:.1} s fleet, {:.1} s wall",
                r.scenario,
                r.ending,
                r.arrived,
                r.robots,
                r.static_contacts,
                r.mover_contacts,
                r.robot_contacts,
                r.fleet_time,
                r.wall_time
            );
        })
        .await
    })?;
    let summary = fleet::bench::nav_summary(&runs);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "summary": summary, "runs": runs }))?
        );
    } else {
        println!("runs in {}", args.out.display());
        print!("{}", fleet::bench::nav_table(&summary));
    }
    let clean = runs.iter().all(|r| {
        r.arrived == r.robots
            && r.limits_kept == r.robots
            && r.static_contacts + r.mover_contacts + r.robot_contacts == 0
            && r.grid_touches.unwrap_or(0) == 0
    });
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(clap::Args)]
struct BenchRecordArgs {
    /// Robots in the generated lanes scenario.
    #[arg(long, default_value_t = 100)]
    robots: usize,
    /// Robots per agent process.
    #[arg(long, default_value_t = 10)]
    robots_per_agent: usize,
    /// Runs of each kind.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Where the runs go.
    #[arg(long, default_value = "runs/bench-record")]
    out: PathBuf,
}

fn bench_record(args: BenchRecordArgs) -> Result<ExitCode> {
    let runtime = cli::runtime()?;
    let rows = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::recording(
            args.robots.max(1),
            args.robots_per_agent.max(1),
            args.runs.max(1),
            &args.out,
            &shutdown,
        )
        .await
    })?;
    println!(
        "{} robots, {} per agent; runs in {}",
        args.robots,
        args.robots_per_agent,
        args.out.display()
    );
    print!("{}", fleet::bench::record_table(&rows));
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
struct RestartsArgs {
    /// Robots in the generated lanes scenario.
    #[arg(long, default_value_t = 24)]
    robots: usize,
    /// Robots per agent process.
    #[arg(long, default_value_t = 4)]
    robots_per_agent: usize,
    /// Seed of the kill moments and of the agent killed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where the runs go.
    #[arg(long, default_value = "runs/bench-restarts")]
    out: PathBuf,
}

fn bench_restarts(args: RestartsArgs) -> Result<ExitCode> {
    let runtime = cli::runtime()?;
    let rows = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::restarts(
            args.robots.max(1),
            args.robots_per_agent.max(1),
            args.seed,
            &args.out,
            &shutdown,
        )
        .await
    })?;
    println!(
        "{} robots, {} per agent, seed {}; runs in {}",
        args.robots,
        args.robots_per_agent,
        args.seed,
        args.out.display()
    );
    print!("{}", fleet::bench::table(&rows));
    let all_good = rows
        .iter()
        .all(|r| r.ending == Ending::Completed && r.arrived.0 == r.arrived.1 && r.contacts == 0);
    Ok(if all_good {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(clap::Args)]
struct RunArgs {
    /// The scenario file.
    scenario: PathBuf,
    /// The fleet namespace (default: the scenario's name and this process's id).
    #[arg(long)]
    namespace: Option<String>,
    /// Where report.json, trajectory.csv, run.svg and logs/ go (default runs/<scenario>-<time>).
    #[arg(long)]
    out: Option<PathBuf>,
    /// No simulator: the agents drive on live tracks, the clock is real time (UNIX seconds).
    #[arg(long)]
    no_sim: bool,
    /// Robots driven by one agent process.
    #[arg(long, default_value_t = 1)]
    robots_per_agent: usize,
    /// Where the fleet's binaries are (default: beside this one).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
    /// An endpoint the launcher listens on besides its own unix socket, for the processes of
    /// other hosts, e.g. tcp/10.0.0.1:7447 or tls/10.0.0.1:7447 (repeatable; none by default:
    /// a run listens on no network interface unless asked).
    #[arg(long)]
    listen: Vec<String>,
    /// Robots whose agents run on another host (a comma list, or `all`): the launcher does not
    /// start them, and the simulator waits for them as for its own.
    #[arg(long, value_delimiter = ',')]
    external_agents: Vec<String>,
    /// The launcher's TLS identity `DIR/NAME` for `tls/` endpoints (`fleet certs`).
    #[arg(long, value_name = "DIR/NAME")]
    tls: Option<PathBuf>,
    /// A zenoh endpoint the launcher connects to besides its own socket, e.g. a zenohd router
    /// or a live source's listener (repeatable). The children reach it through the launcher.
    #[arg(long)]
    connect: Vec<String>,
    /// A zenoh JSON5 configuration file for the launcher's session.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Do not use iceoryx2 shared memory (zenoh only).
    #[arg(long)]
    no_shm: bool,
    /// Encoding of what the processes send.
    #[arg(long, default_value = "bincode")]
    encoding: WireEncoding,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
    /// Record every message on the fleet's keys to `<out>/run.mcap` (MCAP, JSON messages
    /// with JSON schemas; any MCAP reader, Foxglove among them, opens it).
    #[arg(long)]
    record: bool,
    /// Serve the run live over the Foxglove WebSocket protocol (default address
    /// 127.0.0.1:8765; port 0 picks a free one). In Foxglove: Open connection, ws://ADDR.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = fleet::live::DEFAULT_ADDR)]
    foxglove: Option<std::net::SocketAddr>,
    /// With --foxglove: start the fleet only once a viewer has subscribed to a topic.
    #[arg(long, requires = "foxglove")]
    wait_for_viewer: bool,
    /// What to do when a child dies, instead of the scenario's `[run] restart`: `on-failure`
    /// (start it again where the fleet is) or `never` (end the run).
    #[arg(long)]
    restart: Option<RestartPolicy>,
}

fn run(args: RunArgs) -> Result<ExitCode> {
    let mut options = LaunchConfig::new(args.scenario);
    options.namespace = args.namespace;
    options.out = args.out;
    options.no_sim = args.no_sim;
    options.robots_per_agent = args.robots_per_agent.max(1);
    options.bin_dir = args.bin_dir;
    options.no_shm = args.no_shm;
    options.connect = args.connect;
    options.listen = args.listen;
    options.external_agents = args.external_agents;
    options.tls = args.tls.as_deref().map(transport::TlsIdentity::at);
    options.zenoh_config = args.config;
    options.encoding = args.encoding;
    options.progress = !args.quiet;
    options.restart = args.restart;
    options.record = args.record;
    options.foxglove = args.foxglove;
    options.wait_for_viewer = args.wait_for_viewer;
    let runtime = cli::runtime_for(transport::config::may_use_tls(
        options.tls.as_ref(),
        &options.listen,
        &options.connect,
    ))?;
    let outcome = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::run(options, shutdown).await
    })?;
    let r = &outcome.report;
    println!(
        "{}: {:?} after {:.1} s of fleet time ({:.1} s wall)",
        r.scenario, r.ending, r.fleet_time, r.wall_time
    );
    for robot in &r.robots {
        let distances: Vec<String> = robot
            .min_distance
            .iter()
            .map(|(id, d)| {
                let initial = r
                    .initial
                    .robots
                    .get(&robot.id)
                    .and_then(|i| i.min_distance.get(id))
                    .map_or(String::new(), |d| format!(" (initial path {d:.2})"));
                format!("{id} {d:.2}{initial}")
            })
            .collect();
        println!(
            "  {}: {}, {:.1} s, driven {:.1}, {} collisions, min distance: {}",
            robot.id,
            if robot.arrived {
                "arrived"
            } else {
                "NOT arrived"
            },
            robot.time,
            robot.length,
            robot.collisions,
            if distances.is_empty() {
                "-".into()
            } else {
                distances.join(", ")
            }
        );
    }
    if let Some(rec) = &r.recording {
        println!(
            "  recorded {} messages and {} scene messages to {} ({} malformed left out, {} dropped)",
            rec.messages,
            rec.scene_messages,
            rec.file.display(),
            rec.malformed,
            rec.overflowed
        );
    }
    if let Some(a) = &r.access {
        println!(
            "  access control: {} messages of named peers refused, {} peers shut out",
            a.refused_messages, a.peers_shut_out
        );
    }
    if let Some(d) = r.min_robot_distance {
        println!("  smallest robot-robot distance: {d:.2}");
    }
    for x in &r.restarts {
        println!(
            "  restarted {} (restart {}) at fleet time {:.1} s: {}",
            x.child, x.attempt, x.stamp, x.reason
        );
    }
    for p in &r.problems {
        println!("  problem: {p}");
    }
    println!("  written to {}", outcome.dir.display());
    Ok(match (r.success, r.ending) {
        (true, _) => ExitCode::SUCCESS,
        (false, Ending::Interrupted) => ExitCode::from(130),
        (false, _) => ExitCode::from(1),
    })
}

fn main() -> ExitCode {
    let Cli { command } = Cli::parse();
    // A router's log is its links coming and going.
    cli::init_tracing(match command {
        Command::Router(_) => "warn,transport=info",
        // The live view's address (port 0 picks one) and its viewers.
        Command::Run(_) | Command::Record(_) => "warn,fleet::live=info",
        _ => "warn",
    });
    let result = match command {
        Command::Run(args) => run(args),
        Command::Bench(BenchCommand::Restarts(args)) => bench_restarts(args),
        Command::Bench(BenchCommand::Record(args)) => bench_record(args),
        Command::Bench(BenchCommand::Nav(args)) => bench_nav(args),
        Command::Scenario(command) => scenario(command),
        Command::Certs(args) => certs(args),
        Command::Router(args) => router(args),
        Command::Record(args) => record(args),
        Command::Replay(args) => replay(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("fleet: {err:#}");
            ExitCode::from(2)
        }
    }
}
