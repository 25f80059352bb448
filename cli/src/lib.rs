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
            encoding: a.encoding,
            mode: a.mode,
            tls: a.tls.as_deref().map(transport::TlsIdentity::at),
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
    runtime()?.block_on(async move {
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
