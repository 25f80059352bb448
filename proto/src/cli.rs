//! The transport flags every binary takes (`--namespace`, `--listen`, `--connect`, `--config`,
//! `--no-shm`, `--encoding`), flattened into each binary's clap parser. Behind the `cli`
//! feature, so that libraries do not depend on clap.

use std::path::PathBuf;

use crate::codec::WireEncoding;
use crate::transport::TransportConfig;

/// Transport flags.
#[derive(Clone, Debug, clap::Args)]
pub struct TransportArgs {
    /// The fleet namespace (keys live under fleet/<ns>/).
    #[arg(long, default_value = "default")]
    pub namespace: String,
    /// A zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long)]
    pub listen: Vec<String>,
    /// A zenoh endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable).
    #[arg(long)]
    pub connect: Vec<String>,
    /// A zenoh JSON5 configuration file (e.g. to reach a zenohd router).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Do not use iceoryx2 shared memory (zenoh only), for hosts without /dev/shm.
    #[arg(long)]
    pub no_shm: bool,
    /// Encoding of what this process sends.
    #[arg(long, default_value = "bincode")]
    pub encoding: WireEncoding,
}

impl From<&TransportArgs> for TransportConfig {
    fn from(a: &TransportArgs) -> Self {
        TransportConfig {
            namespace: a.namespace.clone(),
            listen: a.listen.clone(),
            connect: a.connect.clone(),
            zenoh_config: a.config.clone(),
            shm: !a.no_shm,
            encoding: a.encoding,
        }
    }
}

/// Logs to stderr, filtered by `RUST_LOG` (default `warn`, or `default` when given).
pub fn init_tracing(default: &str) {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default)),
        )
        .with_writer(std::io::stderr)
        .init();
}

/// The exit code of a binary's `run`: its own, or failure after printing the error chain as
/// `name: error: cause: ...` on stderr.
pub fn exit_code(
    name: &str,
    result: anyhow::Result<std::process::ExitCode>,
) -> std::process::ExitCode {
    result.unwrap_or_else(|err| {
        eprintln!("{name}: {err:#}");
        std::process::ExitCode::FAILURE
    })
}

/// Resolves on Ctrl-C (SIGINT) or SIGTERM: the signal of a graceful stop.
pub async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
}

/// A token cancelled by [`shutdown_signal`]. Call inside a tokio runtime.
pub fn shutdown_token() -> tokio_util::sync::CancellationToken {
    let token = tokio_util::sync::CancellationToken::new();
    let signal = token.clone();
    tokio::spawn(async move {
        shutdown_signal().await;
        signal.cancel();
    });
    token
}

/// The environment variable that names a parent process's liveliness token (role `client`).
/// A process started with it stops gracefully when that token goes away: the launcher sets it,
/// so that its children do not outlive it even when it is killed with SIGKILL.
pub const PARENT_ENV: &str = "FLEET_PARENT";

/// How long a process waits to see its parent's token before it takes the parent for gone.
const PARENT_GRACE: std::time::Duration = std::time::Duration::from_secs(10);

/// Cancels `shutdown` when the `client` token `parent` goes away, or is not seen within
/// [`PARENT_GRACE`].
async fn watch_parent(
    bus: &crate::transport::Bus,
    parent: String,
    shutdown: tokio_util::sync::CancellationToken,
) {
    let mut watch = match bus.watch_alive(crate::keys::Role::Client).await {
        Ok(w) => w,
        Err(e) => {
            tracing::warn!(error = %e, "cannot watch the parent process; it will not be followed");
            return;
        }
    };
    tokio::spawn(async move {
        // A parent that is never seen (it died before this process could reach it) is gone too.
        let grace = tokio::time::sleep(PARENT_GRACE);
        tokio::pin!(grace);
        let mut seen = false;
        loop {
            tokio::select! {
                change = watch.recv() => match change {
                    Some(crate::stream::Liveliness::Up(id)) if id == parent => seen = true,
                    Some(crate::stream::Liveliness::Down(id)) if id == parent => break,
                    Some(_) => {}
                    None => return,
                },
                _ = &mut grace, if !seen => break,
            }
        }
        tracing::warn!(%parent, seen, "the parent process is gone; stopping");
        shutdown.cancel();
    });
}

/// Runs `body` on a multi-threaded tokio runtime with an open [`Bus`] of `role` and a
/// shutdown token cancelled by Ctrl-C, SIGTERM, or the end of the parent named by
/// [`PARENT_ENV`]; closes the bus afterwards.
///
/// # Errors
/// The runtime or the bus cannot start, or `body` fails.
pub fn run_with_bus<T, F, Fut>(
    transport: crate::transport::TransportConfig,
    role: crate::keys::Role,
    body: F,
) -> anyhow::Result<T>
where
    F: FnOnce(std::sync::Arc<crate::transport::Bus>, tokio_util::sync::CancellationToken) -> Fut,
    Fut: std::future::Future<Output = anyhow::Result<T>>,
{
    use anyhow::Context;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    runtime.block_on(async move {
        let bus = std::sync::Arc::new(
            crate::transport::Bus::open(transport, role)
                .await
                .context("opening the transport")?,
        );
        let shutdown = shutdown_token();
        if let Ok(parent) = std::env::var(PARENT_ENV) {
            watch_parent(&bus, parent, shutdown.clone()).await;
        }
        let result = body(bus.clone(), shutdown).await;
        if let Ok(bus) = std::sync::Arc::try_unwrap(bus) {
            bus.close().await;
        }
        result
    })
}
