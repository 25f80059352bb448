//! `fleet record`: a live fleet's bus recorded to MCAP.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

#[derive(clap::Args)]
pub(crate) struct RecordArgs {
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
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = fleet::recording::live::DEFAULT_ADDR)]
    foxglove: Option<std::net::SocketAddr>,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

pub(crate) fn record(args: RecordArgs) -> Result<ExitCode> {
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
    let options = fleet::recording::tap::TapOptions {
        record: Some(out),
        foxglove: args.foxglove,
        keys: args.keys,
        scenario,
        poses: None,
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
        let stats = match fleet::recording::tap::Tap::start(&bus, &options).await {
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
