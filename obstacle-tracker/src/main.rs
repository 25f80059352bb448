//! `obstacle-tracker`: detections from any source in, tracks out.
//!
//! ```text
//! obstacle-tracker [--measurement-std 0.5] [--gate 13.8] [--namespace NS] [--connect ...]
//! ```
//!
//! Reads `fleet/<ns>/detections/**` (bincode or JSON), publishes `fleet/<ns>/tracks`.
//! Ctrl-C stops it; it prints its counters then.

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;

use anyhow::{Context, Result, bail};
use clap::Parser;
use obstacle_tracker::{ServiceStats, TrackerConfig, TrackerService};
use proto::keys::Role;
use transport::TransportConfig;

#[derive(Parser)]
#[command(
    name = "obstacle-tracker",
    version,
    about = "Detections in, tracks out"
)]
struct Cli {
    /// Standard deviation of the detections' position noise.
    #[arg(long, default_value_t = TrackerConfig::default().measurement_std, value_parser = cli::positive)]
    measurement_std: f64,
    /// Acceleration noise density of the constant-velocity model (units²/s³).
    #[arg(long, default_value_t = TrackerConfig::default().process_noise, value_parser = cli::positive)]
    process_noise: f64,
    /// Gate on the squared Mahalanobis distance.
    #[arg(long, default_value_t = TrackerConfig::default().gate, value_parser = cli::positive)]
    gate: f64,
    /// Hits that confirm a new track ...
    #[arg(long, default_value_t = TrackerConfig::default().birth_hits)]
    birth_hits: u32,
    /// ... within this many frames.
    #[arg(long, default_value_t = TrackerConfig::default().birth_window)]
    birth_window: u32,
    /// Consecutive misses that end a track.
    #[arg(long, default_value_t = TrackerConfig::default().max_misses)]
    max_misses: u32,
    /// Seconds without a detection that end a track.
    #[arg(long, default_value_t = TrackerConfig::default().max_coast, value_parser = cli::positive)]
    max_coast: f64,
    /// The largest batch accepted.
    #[arg(long, default_value_t = TrackerConfig::default().max_detections)]
    max_detections: usize,
    /// This instance's id in its liveliness token.
    #[arg(long, default_value = "tracker")]
    id: String,
    /// Resume a run under way from this snapshot (written by the launcher that restarts the
    /// tracker): its last tracks go on, same ids.
    #[arg(long)]
    resume_from: Option<std::path::PathBuf>,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn run(cli: Cli) -> Result<ExitCode> {
    if cli.birth_hits == 0 || cli.birth_window < cli.birth_hits {
        bail!("--birth-hits must be >= 1 and at most --birth-window");
    }
    let config = TrackerService {
        tracker: TrackerConfig {
            measurement_std: cli.measurement_std,
            process_noise: cli.process_noise,
            gate: cli.gate,
            birth_hits: cli.birth_hits,
            birth_window: cli.birth_window,
            max_misses: cli.max_misses.max(1),
            max_coast: cli.max_coast,
            max_detections: cli.max_detections,
            ..TrackerConfig::default()
        },
        id: cli.id,
        resume: cli
            .resume_from
            .as_deref()
            .map(proto::snapshot::Snapshot::load)
            .transpose()?
            .and_then(|s| s.tracks),
    };
    let transport = TransportConfig::from(&cli.transport);
    cli::run_with_bus(transport, Role::Tracker, |bus, shutdown| async move {
        let stats = Arc::new(ServiceStats::default());
        let result = obstacle_tracker::run(config, bus, shutdown, stats.clone()).await;
        eprintln!(
            "obstacle-tracker: {} batches, {} published, {} malformed, {} refused",
            stats.batches.load(Relaxed),
            stats.published.load(Relaxed),
            stats.malformed.load(Relaxed),
            stats.rejected.load(Relaxed)
        );
        result.context("obstacle tracker")?;
        Ok(ExitCode::SUCCESS)
    })
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("obstacle-tracker", run(Cli::parse()))
}
