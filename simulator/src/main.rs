//! `simulator`: the simulated world of a scenario on the fleet bus.
//!
//! ```text
//! simulator --scenario scenarios/dynamic.toml [--until 60] [--wait-agents 30] [--resume-from F]
//!     [--realism typical]
//! ```
//!
//! It publishes detections on `fleet/<ns>/detections/sim`, ground truth on `fleet/<ns>/truth`
//! the robots' odometry on `fleet/<ns>/robots/<id>/odom` and the clock on `fleet/<ns>/clock`,
//! and moves the robots by their velocity commands (`fleet/<ns>/robots/<id>/cmd`). Ctrl-C stops it.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::Parser;
use proto::Scenario;
use proto::keys::Role;
use simulator::{SimConfig, SimStats};
use transport::TransportConfig;

#[derive(Parser)]
#[command(
    name = "simulator",
    version,
    about = "The simulated world of a fleet scenario"
)]
struct Cli {
    /// The scenario file.
    #[arg(long)]
    scenario: PathBuf,
    /// Stop at this fleet time, in seconds (default: run until Ctrl-C).
    #[arg(long, value_parser = cli::non_negative)]
    until: Option<f64>,
    /// Before the first tick, wait this many seconds for an agent of every robot.
    #[arg(long, value_parser = cli::non_negative)]
    wait_agents: Option<f64>,
    /// Resume a run under way from this snapshot (written by the launcher that restarts the
    /// simulator): the world at the tick after the snapshot's.
    #[arg(long)]
    resume_from: Option<PathBuf>,
    /// Apply this `[realism]` preset (`typical`) over the scenario's: latency, motor lag,
    /// slip, odometry drift and localisation error.
    #[arg(long)]
    realism: Option<proto::settings::RealismPreset>,
    /// The detection source's name.
    #[arg(long, default_value = "sim")]
    source: String,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn run(cli: Cli) -> Result<ExitCode> {
    let mut scenario = Scenario::load(&cli.scenario)?;
    if let Some(preset) = cli.realism {
        preset.apply(&mut scenario.realism);
    }
    let mut config = SimConfig::new(scenario);
    config.source = cli.source;
    config.until = cli.until;
    config.wait_agents = cli.wait_agents.map(Duration::from_secs_f64);
    config.resume = cli
        .resume_from
        .as_deref()
        .map(proto::snapshot::Snapshot::load)
        .transpose()?;
    let transport = TransportConfig::from(&cli.transport);
    cli::run_with_bus(transport, Role::Simulator, |bus, shutdown| async move {
        let stats = Arc::new(SimStats::default());
        let result = simulator::run(config, bus, shutdown, stats.clone()).await;
        tracing::info!(
            ticks = stats.ticks.load(Relaxed),
            readings = stats.readings.load(Relaxed),
            commands = stats.commands.load(Relaxed),
            clamped = stats.clamped.load(Relaxed),
            rejected = stats.rejected.load(Relaxed),
            timeouts = stats.timeouts.load(Relaxed),
            contacts = stats.contacts.load(Relaxed),
            "simulator stopped"
        );
        result.context("simulator")?;
        Ok(ExitCode::SUCCESS)
    })
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("simulator", run(Cli::parse()))
}
