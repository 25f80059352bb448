//! `fleet run`: one scenario, and its report on stdout.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use fleet::{Ending, LaunchConfig};
use proto::codec::WireEncoding;
use proto::settings::RestartPolicy;

#[derive(clap::Args)]
pub(crate) struct RunArgs {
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
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = fleet::recording::live::DEFAULT_ADDR)]
    foxglove: Option<std::net::SocketAddr>,
    /// With --foxglove: start the fleet only once a viewer has subscribed to a topic.
    #[arg(long, requires = "foxglove")]
    wait_for_viewer: bool,
    /// What to do when a child dies, instead of the scenario's `[run] restart`: `on-failure`
    /// (start it again where the fleet is) or `never` (end the run).
    #[arg(long)]
    restart: Option<RestartPolicy>,
    /// Run until stopped (Ctrl-C, SIGTERM), as `[run] until = "stopped"`: no time limit;
    /// robots take goals (`fleet goal`) and the dispatcher tasks (`fleet task`) at run time.
    #[arg(long)]
    serve: bool,
    /// The world's imperfections in the simulator, over the scenario's `[realism]`: `typical`
    /// (0.1 s command latency, 0.1 s motor lag, 5 % slip, odometry drift, 3 cm localisation
    /// error).
    #[arg(long)]
    realism: Option<proto::settings::RealismPreset>,
}

pub(crate) fn run(args: RunArgs) -> Result<ExitCode> {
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
    options.serve = args.serve;
    options.realism = args.realism;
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
    print_run_notes(r);
    println!("  written to {}", outcome.dir.display());
    Ok(match (r.success, r.ending) {
        (true, _) => ExitCode::SUCCESS,
        (false, Ending::Interrupted) => ExitCode::from(130),
        (false, _) => ExitCode::from(1),
    })
}

/// What the report says beyond the robots: the recording, access control, restarts,
/// problems and warnings.
fn print_run_notes(r: &fleet::record::report::Report) {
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
    for w in &r.warnings {
        println!("  warning: {w}");
    }
}
