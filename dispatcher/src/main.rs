//! `dispatcher`: takes tasks for a fleet and gives each to the free robot with the shortest
//! way there.
//!
//! ```text
//! dispatcher --scenario F --store tasks.redb [--namespace NS] [--connect ...]
//! ```
//!
//! The launcher starts it for a run that serves goals (`fleet run --serve`) and starts it
//! again where it was when it dies: the queue is in `--store`. Ctrl-C stops it; it prints its
//! counters then.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use anyhow::{Context, Result};
use clap::Parser;
use dispatcher::{DispatchConfig, DispatchStats};
use proto::Scenario;
use proto::keys::Role;
use transport::TransportConfig;

#[derive(Parser)]
#[command(
    name = "dispatcher",
    version,
    about = "Tasks for the fleet: queued, stored, given to the nearest free robot"
)]
struct Cli {
    /// The scenario (the same file the other processes read): its robots and its map.
    #[arg(long)]
    scenario: PathBuf,
    /// The task database (created when missing; a restarted dispatcher goes on from it).
    #[arg(long, default_value = "tasks.redb")]
    store: PathBuf,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn run(cli: Cli) -> Result<ExitCode> {
    let config = DispatchConfig {
        scenario: Scenario::load(&cli.scenario)?,
        store: cli.store,
    };
    let transport = TransportConfig::from(&cli.transport);
    cli::run_with_bus(transport, Role::Dispatcher, |bus, shutdown| async move {
        let stats = Arc::new(DispatchStats::default());
        let result = dispatcher::run(config, bus, shutdown, stats.clone()).await;
        eprintln!(
            "dispatcher: {} tasks accepted, {} reloaded, {} refused, {} goals sent, {} succeeded, {} failed",
            stats.accepted.load(Relaxed),
            stats.reloaded.load(Relaxed),
            stats.refused.load(Relaxed),
            stats.assigned.load(Relaxed),
            stats.succeeded.load(Relaxed),
            stats.failed.load(Relaxed),
        );
        result.context("dispatcher")?;
        Ok(ExitCode::SUCCESS)
    })
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("dispatcher", run(Cli::parse()))
}
