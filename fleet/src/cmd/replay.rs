//! `fleet replay`: a recording back on the bus.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::Links;

#[derive(clap::Args)]
pub(crate) struct ReplayArgs {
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

pub(crate) fn replay(args: ReplayArgs) -> Result<ExitCode> {
    let config = args
        .links
        .config(args.namespace.as_deref().unwrap_or("replay"));
    let options = fleet::recording::replay::ReplayOptions {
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
        let stats = fleet::recording::replay::replay(&bus, &options, shutdown).await;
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
