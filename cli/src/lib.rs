//! What every binary of the fleet shares on its command line and around its `main`: the
//! transport flags (`--namespace`, `--listen`, `--connect`, `--config`, `--no-shm`,
//! `--encoding`) flattened into each binary's clap parser, logging, the runtime with the bus
//! and the signals, and the exit code. This is the one library whose job is the command line,
//! so the other libraries never depend on clap; it also holds the `fleet-bus` tool.

use std::future::Future;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use proto::codec::WireEncoding;
use proto::keys::Role;
use tokio_util::sync::CancellationToken;
use transport::{Bus, TransportConfig, ZenohMode, harness};

pub mod tracks;

/// Transport flags.
#[derive(Clone, Debug, clap::Args)]
pub struct TransportArgs {
    /// The fleet namespace (keys live under `fleet/<ns>/`).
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
    /// The most processes on this host that share one hot stream (sizes the iceoryx2
    /// services); every process of a fleet gives the same number. The launcher sets it for
    /// its children from the scenario.
    #[arg(long, default_value_t = transport::DEFAULT_SHM_PEERS)]
    pub shm_peers: usize,
    /// The most robots of one process whose states go through shared memory (sizes the
    /// state board's buffers); every process of a fleet gives the same number. The launcher
    /// sets it for its children from `--robots-per-agent`.
    #[arg(long, default_value_t = transport::DEFAULT_SHM_BURST)]
    pub shm_burst: usize,
    /// Encoding of what this process sends.
    #[arg(long, default_value = "bincode")]
    pub encoding: WireEncoding,
    /// The zenoh mode: peer (default without --config), client (of one router: what the
    /// launcher's children are) or router.
    #[arg(long)]
    pub mode: Option<ZenohMode>,
    /// TLS identity `DIR/NAME` made by `fleet certs DIR --name NAME`: `DIR/ca.pem` as the
    /// authority, `DIR/NAME.pem` and `DIR/NAME.key` for listening and connecting on `tls/`
    /// endpoints, with mutual authentication.
    #[arg(long, value_name = "DIR/NAME")]
    pub tls: Option<PathBuf>,
}

impl From<&TransportArgs> for TransportConfig {
    fn from(a: &TransportArgs) -> Self {
        TransportConfig {
            namespace: a.namespace.clone(),
            listen: a.listen.clone(),
            connect: a.connect.clone(),
            zenoh_config: a.config.clone(),
            shm: !a.no_shm,
            shm_peers: a.shm_peers,
            shm_burst: a.shm_burst,
            encoding: a.encoding,
            mode: a.mode,
            tls: a.tls.as_deref().map(transport::TlsIdentity::at),
            access: None,
        }
    }
}

/// Logs to stderr, filtered by `RUST_LOG` (default `warn`, or `default` when given), and
/// counts zenoh's access-control refusals whatever the filter ([`transport::access`]).
pub fn init_tracing(default: &str) {
    use tracing_subscriber::Layer as _;
    use tracing_subscriber::layer::SubscriberExt as _;
    use tracing_subscriber::util::SubscriberInitExt as _;
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    tracing_subscriber::registry()
        .with(
            tracing_subscriber::fmt::layer()
                .with_writer(std::io::stderr)
                .with_filter(filter),
        )
        .with(transport::access::Refusals::layer())
        .init();
}

/// The exit code of a binary's `run`: its own, or failure after printing the error chain as
/// `name: error: cause: ...` on stderr.
pub fn exit_code(name: &str, result: anyhow::Result<ExitCode>) -> ExitCode {
    result.unwrap_or_else(|err| {
        eprintln!("{name}: {err:#}");
        ExitCode::FAILURE
    })
}

/// The multi-threaded tokio runtime of a binary (zenoh's blocking calls need several threads).
///
/// # Errors
/// The runtime cannot start.
pub fn runtime() -> anyhow::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .context("starting the tokio runtime")
}

/// The environment variable of zenoh's runtimes.
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// zenoh's receive tasks on its transmit runtime, one thread: see [`serial_tls_links`].
pub const SERIAL_TLS_RUNTIME: &str = "(rx: (handover: tx))";

/// The runtime of a process whose transport may open `tls/` links ([`TransportConfig::uses_tls`]):
/// [`serial_tls_links`] first when it may, then [`runtime`]. Call it before any thread starts.
///
/// # Errors
/// The runtime cannot start.
pub fn runtime_for(uses_tls: bool) -> anyhow::Result<tokio::runtime::Runtime> {
    if uses_tls {
        serial_tls_links();
    }
    runtime()
}

/// Keeps zenoh from reading and writing a `tls/` link at the same time.
///
/// zenoh 1.10's `tls/` link hands one rustls connection to its receive runtime (two threads)
/// and to its transmit runtime (one thread), which then read and write it at once; rustls does
/// not allow that (zenoh issue 2557, open in the latest release, 1.10.2). A launcher listening
/// on `tls/` died of it, SIGILL in rustls on zenoh's `tx-0` thread, in about one run in ten
/// of the two-host test. This runs zenoh's receive tasks on its transmit runtime instead
/// (`ZENOH_RUNTIME="(rx: (handover: tx))"`): one thread, so a link is never read and written
/// at once; in the same test that run never crashed and was faster, not slower.
///
/// A `ZENOH_RUNTIME` already in the environment is kept (it is the user's). The environment
/// may only change while the process has one thread, so this does nothing, with a warning,
/// when it has more: call it first in `main`, before any runtime starts. Children started
/// afterwards inherit the variable.
#[allow(unsafe_code)]
pub fn serial_tls_links() {
    if std::env::var_os(ZENOH_RUNTIME_ENV).is_some() {
        return;
    }
    let threads = std::fs::read_dir("/proc/self/task").map_or(0, Iterator::count);
    if threads != 1 {
        tracing::warn!(
            threads,
            "cannot set {ZENOH_RUNTIME_ENV} with more than one thread; set \
             {ZENOH_RUNTIME_ENV}='{SERIAL_TLS_RUNTIME}' for tls/ links"
        );
        return;
    }
    // SAFETY: the process has a single thread (counted above), so no other thread reads or
    // writes the environment while it changes.
    unsafe { std::env::set_var(ZENOH_RUNTIME_ENV, SERIAL_TLS_RUNTIME) };
}

/// Runs `body` on a multi-threaded tokio runtime with an open [`Bus`] of `role` and a
/// shutdown token cancelled by Ctrl-C, SIGTERM, or the end of the parent named by
/// [`harness::PARENT_ENV`]; closes the bus afterwards.
///
/// # Errors
/// The runtime or the bus cannot start, or `body` fails.
pub fn run_with_bus<T, F, Fut>(transport: TransportConfig, role: Role, body: F) -> anyhow::Result<T>
where
    F: FnOnce(Arc<Bus>, CancellationToken) -> Fut,
    Fut: Future<Output = anyhow::Result<T>>,
{
    runtime_for(transport.uses_tls())?.block_on(async move {
        let bus = Arc::new(
            Bus::open(transport, role)
                .await
                .context("opening the transport")?,
        );
        let shutdown = harness::shutdown_token();
        let parent = harness::follow_parent_from_env(&bus, shutdown.clone()).await;
        let result = body(bus.clone(), shutdown.clone()).await;
        shutdown.cancel();
        if let Some(watch) = parent {
            let _ = watch.await;
        }
        if let Ok(bus) = Arc::try_unwrap(bus) {
            bus.close().await;
        }
        result
    })
}

/// A clap value parser: a finite number > 0 (`#[arg(value_parser = cli::positive)]`).
///
/// # Errors
/// The reason, for clap to print beside the flag.
pub fn positive(s: &str) -> Result<f64, String> {
    number(s).and_then(|v| {
        proto::validate::positive("", v)
            .map(|()| v)
            .map_err(|e| e.reason)
    })
}

/// A clap value parser: a finite number >= 0 (`#[arg(value_parser = cli::non_negative)]`).
///
/// # Errors
/// The reason, for clap to print beside the flag.
pub fn non_negative(s: &str) -> Result<f64, String> {
    number(s).and_then(|v| {
        proto::validate::non_negative("", v)
            .map(|()| v)
            .map_err(|e| e.reason)
    })
}

fn number(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|e| format!("`{s}` is not a number: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_checked_where_they_are_parsed() {
        assert_eq!(positive("0.5"), Ok(0.5));
        assert!(positive("0").unwrap_err().contains("> 0"));
        assert!(positive("NaN").unwrap_err().contains("finite"));
        assert!(positive("soon").unwrap_err().contains("not a number"));
        assert_eq!(non_negative("0"), Ok(0.0));
        assert!(non_negative("-1").is_err());
    }
}
