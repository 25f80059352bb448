//! `robot-agent`: drives one robot of a scenario (or several, with `--robots`).
//!
//! ```text
//! robot-agent --scenario F [--robots r1,r2] [--realtime] [--realism typical] [--namespace NS] [--connect ...]
//! ```
//!
//! Gets the robot's global path from the planner service, then answers the fleet clock with
//! its state, avoiding moving obstacles and the other robots with Morphin. Ctrl-C stops it; it
//! prints its counters then.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use anyhow::{Context, Result, bail};
use clap::Parser;
use proto::Scenario;
use proto::keys::Role;
use robot_agent::{AgentConfig, AgentStats};
use transport::TransportConfig;

#[derive(Parser)]
#[command(
    name = "robot-agent",
    version,
    about = "A robot of the fleet: global path, Morphin avoidance"
)]
struct Cli {
    /// The scenario (the same file the other processes read).
    #[arg(long)]
    scenario: PathBuf,
    /// The robots this process drives, comma-separated (default: the scenario's only robot).
    #[arg(long, value_delimiter = ',')]
    robots: Vec<String>,
    /// The clock is real time (live trackers, no simulator): never wait for a tick's inputs.
    #[arg(long)]
    realtime: bool,
    /// The `[realism]` preset the simulator applies over the scenario's (`typical`): the
    /// agent is told its base's latency and motor lag from it, as the simulator's base has.
    #[arg(long)]
    realism: Option<proto::settings::RealismPreset>,
    /// Tracks older than this many seconds of fleet time are stale: the robot stops.
    #[arg(long, default_value_t = 0.5, value_parser = cli::positive)]
    stale_after: f64,
    /// Seconds of fleet time blocked (every arc colliding) before asking for a new path.
    #[arg(long, default_value_t = 3.0, value_parser = cli::positive)]
    replan_after: f64,
    /// Resume a run under way from this snapshot (written by the launcher that restarts the
    /// agent): each robot goes on from its last state, on its last path.
    #[arg(long)]
    resume_from: Option<std::path::PathBuf>,
    /// The other robots' agents are on this host and publish on its state board (as a
    /// launcher's agents do): read their states there alone, not through zenoh as well; a
    /// robot whose state does not come in time is then read through zenoh.
    #[arg(long)]
    peers_on_board: bool,
    /// A robot driven from elsewhere (another host, or an agent the launcher does not start),
    /// whose states come through zenoh even with `--peers-on-board`; repeatable.
    #[arg(long)]
    zenoh_peer: Vec<String>,
    /// Wall seconds to keep trying to get the first path.
    #[arg(long, default_value_t = 120.0, value_parser = cli::positive)]
    plan_patience: f64,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn run(cli: Cli) -> Result<ExitCode> {
    let mut scenario = Scenario::load(&cli.scenario)?;
    if let Some(preset) = cli.realism {
        preset.apply(&mut scenario.realism);
    }
    let robots = if cli.robots.is_empty() {
        match scenario.robots.as_slice() {
            [only] => vec![only.id.clone()],
            [] => bail!("{}: the scenario has no robot", cli.scenario.display()),
            _ => bail!(
                "{}: the scenario has {} robots; say which with --robots",
                cli.scenario.display(),
                scenario.robots.len()
            ),
        }
    } else {
        cli.robots.clone()
    };
    if let Some(unknown) = robots.iter().find(|id| scenario.robot(id).is_none()) {
        bail!(
            "{}: robot `{unknown}` is not in the scenario",
            cli.scenario.display()
        );
    }
    let mut config = AgentConfig::new(scenario, robots);
    config.realtime |= cli.realtime;
    config.stale_after = cli.stale_after;
    config.driver.replan_after = cli.replan_after;
    config.plan_patience = std::time::Duration::from_secs_f64(cli.plan_patience);
    config.peers_on_board = cli.peers_on_board;
    config.zenoh_peers = cli.zenoh_peer;
    config.resume = cli
        .resume_from
        .as_deref()
        .map(proto::snapshot::Snapshot::load)
        .transpose()?;
    let transport = TransportConfig::from(&cli.transport);
    cli::run_with_bus(transport, Role::Agent, |bus, shutdown| async move {
        let stats = Arc::new(AgentStats::default());
        let result = robot_agent::run(config, bus, shutdown, stats.clone()).await;
        eprintln!(
            "robot-agent: {} ticks, {} plans, {} replans, {} malformed, {} stale, {} late inputs",
            stats.ticks.load(Relaxed),
            stats.plans.load(Relaxed),
            stats.replans.load(Relaxed),
            stats.malformed.load(Relaxed),
            stats.stale.load(Relaxed),
            stats.late_inputs.load(Relaxed),
        );
        let ros2 = &stats.ros2;
        if ros2.odometry.load(Relaxed) + ros2.dropped.load(Relaxed) + ros2.commands.load(Relaxed)
            > 0
        {
            eprintln!(
                "robot-agent: ROS 2: {} odometry taken, {} samples dropped, {} commands sent",
                ros2.odometry.load(Relaxed),
                ros2.dropped.load(Relaxed),
                ros2.commands.load(Relaxed),
            );
        }
        let nav = &stats.navigate;
        if nav.goals.load(Relaxed) + nav.dropped.load(Relaxed) + nav.goal_poses.load(Relaxed) > 0 {
            eprintln!(
                "robot-agent: navigate_to_pose: {} goals, {} goal poses, {} dropped",
                nav.goals.load(Relaxed),
                nav.goal_poses.load(Relaxed),
                nav.dropped.load(Relaxed),
            );
        }
        result.context("robot agent")?;
        Ok(ExitCode::SUCCESS)
    })
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("robot-agent", run(Cli::parse()))
}
