//! `fleet-bus`: publish or listen to the fleet's hot streams, for checks, tests and benchmarks.
//!
//! ```text
//! fleet-bus publish-tracks --count 100 --interval-ms 100 --namespace demo
//! fleet-bus listen-tracks --count 100 --namespace demo      # JSON Lines: stamp, via_shm
//! ```

use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use cli::TransportArgs;
use proto::keys::Role;
use proto::msg::{PROTOCOL_VERSION, Track, TrackBatch};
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

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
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
    let key = bus.keys().tracks();
    let shutdown = transport::harness::shutdown_token();
    match cli.command {
        Command::PublishTracks {
            count,
            interval_ms,
            tracks,
            after,
        } => {
            let publisher = bus.hot_publisher::<TrackBatch>(&key).await?;
            let _token = bus.announce(Role::Client, &cli.id).await?;
            if let Some(id) = after {
                wait_for_client(&bus, &id).await?;
            }
            let interval = Duration::from_secs_f64(interval_ms.max(0.0) / 1e3);
            let mut i = 0u64;
            while (count == 0 || i < count) && !shutdown.is_cancelled() {
                let batch = TrackBatch {
                    version: PROTOCOL_VERSION,
                    stamp: i as f64,
                    tracks: (0..tracks)
                        .map(|k| Track {
                            id: if k == 0 { now_ns() } else { k as u64 },
                            position: [k as f64, i as f64],
                            velocity: [1.0, 0.0],
                            radius: 1.0,
                            covariance: None,
                        })
                        .collect(),
                };
                publisher.publish(&batch).await?;
                i += 1;
                if !interval.is_zero() {
                    tokio::select! {
                        _ = tokio::time::sleep(interval) => {}
                        _ = shutdown.cancelled() => {}
                    }
                }
            }
            // Let the last samples leave before the session closes.
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        Command::ListenTracks {
            count,
            timeout,
            full,
        } => {
            let mut subscriber = bus.hot_subscriber::<TrackBatch>(&key).await?;
            let _token = bus.announce(Role::Client, &cli.id).await?;
            let until = tokio::time::Instant::now() + Duration::from_secs_f64(timeout.max(0.0));
            let mut n = 0;
            while n < count {
                let received = tokio::select! {
                    r = tokio::time::timeout_at(until, subscriber.recv()) => r,
                    _ = shutdown.cancelled() => break,
                };
                match received {
                    Ok(Some(r)) if full => {
                        println!("{}", serde_json::to_string(&r.message)?);
                        n += 1;
                    }
                    Ok(Some(r)) => {
                        let sent = r.message.tracks.first().map(|t| t.id).unwrap_or(0);
                        let latency_us = now_ns().saturating_sub(sent) as f64 / 1e3;
                        println!(
                            "{{\"stamp\":{},\"via_shm\":{},\"tracks\":{},\"latency_us\":{latency_us:.2}}}",
                            r.message.stamp,
                            r.via_shm,
                            r.message.tracks.len()
                        );
                        n += 1;
                    }
                    _ => break,
                }
            }
        }
    }
    bus.close().await;
    Ok(())
}

async fn wait_for_client(bus: &Bus, id: &str) -> Result<()> {
    let until = tokio::time::Instant::now() + Duration::from_secs(30);
    loop {
        if bus.alive(Role::Client).await?.iter().any(|c| c == id) {
            return Ok(());
        }
        anyhow::ensure!(
            tokio::time::Instant::now() < until,
            "client `{id}` did not appear within 30 s"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}
