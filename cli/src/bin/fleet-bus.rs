//! `fleet-bus`: publish or listen to the fleet's hot streams, for checks, tests and benchmarks.
//!
//! ```text
//! fleet-bus publish-tracks --count 100 --interval-ms 100 --namespace demo
//! fleet-bus listen-tracks --count 100 --namespace demo      # JSON Lines: stamp, via_shm
//! ```

use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use cli::{TransportArgs, tracks};
use proto::keys::Role;
use transport::{Bus, TransportConfig};

#[derive(Parser)]
#[command(
    name = "fleet-bus",
    version,
    about = "Publish or listen to the fleet's hot streams"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    transport: TransportArgs,
    /// This process's id in its liveliness token (`alive/client/<id>`).
    #[arg(long, default_value = "fleet-bus")]
    id: String,
}

#[derive(Subcommand)]
enum Command {
    /// Publish track batches; batch i has stamp i, and its first track's id is the send time
    /// in nanoseconds since the Unix epoch (for latency measurements).
    PublishTracks {
        /// Batches to publish (0: until killed).
        #[arg(long, default_value_t = 100)]
        count: u64,
        /// Pause between batches, milliseconds (may be fractional).
        #[arg(long, default_value_t = 100.0)]
        interval_ms: f64,
        /// Tracks per batch.
        #[arg(long, default_value_t = 256)]
        tracks: usize,
        /// Wait until a client with this id is alive before publishing.
        #[arg(long)]
        after: Option<String>,
    },
    /// Print each received track batch as a JSON line: stamp, via_shm, latency_us.
    ListenTracks {
        /// Stop after this many batches.
        #[arg(long, default_value_t = 100)]
        count: u64,
        /// Stop after this many seconds.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
        /// Print each whole batch (the TrackBatch JSON) instead of the latency line.
        #[arg(long)]
        full: bool,
    },
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    let cli = Cli::parse();
    let runtime = match cli::runtime_for(TransportConfig::from(&cli.transport).uses_tls()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("fleet-bus: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    match runtime.block_on(run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fleet-bus: {e:#}");
            ExitCode::FAILURE
        }
    }
}

async fn run(cli: Cli) -> Result<()> {
    let bus = Bus::open(TransportConfig::from(&cli.transport), Role::Client)
        .await
        .context("opening the transport")?;
    let shutdown = transport::harness::shutdown_token();
    match cli.command {
        Command::PublishTracks {
            count,
            interval_ms,
            tracks,
            after,
        } => {
            let how = tracks::Publish {
                count,
                interval: Duration::from_secs_f64(interval_ms.max(0.0) / 1e3),
                tracks,
                after,
                id: cli.id,
            };
            tracks::publish(&bus, how, &shutdown).await?;
        }
        Command::ListenTracks {
            count,
            timeout,
            full,
        } => {
            let how = tracks::Listen {
                count,
                timeout: Duration::from_secs_f64(timeout.max(0.0)),
                full,
                id: cli.id,
            };
            tracks::listen(&bus, how, &shutdown).await?;
        }
    }
    bus.close().await;
    Ok(())
}
