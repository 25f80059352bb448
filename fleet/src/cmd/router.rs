//! `fleet router`: a host's zenoh router.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;

use super::Links;

#[derive(clap::Args)]
pub(crate) struct RouterArgs {
    /// Where it listens (at least one --listen) and what it links to.
    #[command(flatten)]
    links: Links,
    /// The scenario whose `[security]` it enforces on every link but its unix socket: each
    /// peer may do only what its certificate's role grants (docs/security.md).
    #[arg(long)]
    scenario: Option<PathBuf>,
}

pub(crate) fn router(args: RouterArgs) -> Result<ExitCode> {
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
