//! The subcommands of `fleet`, one file each: its arguments and what it does with them.

pub(crate) mod bench;
pub(crate) mod certs;
pub(crate) mod mission;
pub(crate) mod record;
pub(crate) mod replay;
pub(crate) mod router;
pub(crate) mod run;
pub(crate) mod scenario;

use std::path::PathBuf;

/// Where a tool's zenoh session listens and connects (no shared memory of its own).
#[derive(clap::Args)]
pub(crate) struct Links {
    /// An endpoint to listen on (repeatable), e.g. unixsock-stream//run/fleet.sock for this
    /// host's processes, tls/10.0.0.2:7447 for other hosts.
    #[arg(long)]
    listen: Vec<String>,
    /// An endpoint to connect to (repeatable), e.g. another host's router or a launcher's
    /// --listen: tls/10.0.0.1:7447.
    #[arg(long)]
    connect: Vec<String>,
    /// The TLS identity `DIR/NAME` for `tls/` endpoints (`fleet certs`).
    #[arg(long, value_name = "DIR/NAME")]
    tls: Option<PathBuf>,
    /// A zenoh JSON5 configuration file underneath the flags.
    #[arg(long)]
    config: Option<PathBuf>,
}

impl Links {
    pub(crate) fn config(self, namespace: &str) -> transport::TransportConfig {
        let mut config = transport::TransportConfig::new(namespace);
        config.listen = self.listen;
        config.connect = self.connect;
        config.tls = self.tls.as_deref().map(transport::TlsIdentity::at);
        config.zenoh_config = self.config;
        config.shm = false;
        config
    }
}
