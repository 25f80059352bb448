//! [`TransportConfig`]: how a process reaches the rest of the fleet, turned into a zenoh
//! configuration.
//!
//! Peer mode, multicast scouting off: processes find each other through explicit endpoints
//! (`listen`, `connect`, or a zenoh JSON5 file), which is what the launcher hands out on one
//! host and what `zenohd` routers give across hosts. With no endpoint at all, the planner
//! listens on [`DEFAULT_ENDPOINT`] and every other role connects to it, so `planner serve` and
//! `planner request` find each other on one machine without flags.

use std::path::PathBuf;

use proto::codec::WireEncoding;
use proto::keys::Role;

use crate::TransportError;

/// Where a server listens, and a client connects, when no endpoint is given.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// How to reach the rest of the fleet.
#[derive(Clone, Debug)]
pub struct TransportConfig {
    /// The fleet namespace: every key lives under `fleet/<namespace>/`.
    pub namespace: String,
    /// zenoh endpoints to listen on, e.g. `tcp/127.0.0.1:7447` or `unixsock-stream//tmp/f.sock`.
    pub listen: Vec<String>,
    /// zenoh endpoints to connect to.
    pub connect: Vec<String>,
    /// A zenoh JSON5 configuration file; `listen`/`connect` are added to it.
    pub zenoh_config: Option<PathBuf>,
    /// Use iceoryx2 shared memory for the hot streams between processes on this host.
    pub shm: bool,
    /// The encoding of what this process publishes.
    pub encoding: WireEncoding,
}

impl TransportConfig {
    /// Namespace `ns`, no endpoints, shared memory on, bincode.
    pub fn new(ns: impl Into<String>) -> Self {
        TransportConfig {
            namespace: ns.into(),
            listen: Vec::new(),
            connect: Vec::new(),
            zenoh_config: None,
            shm: true,
            encoding: WireEncoding::Bincode,
        }
    }

    /// The zenoh configuration for a process of `role`.
    ///
    /// # Errors
    /// [`TransportError::Config`] for an unreadable file or a rejected endpoint.
    pub fn zenoh(&self, role: Role) -> Result<zenoh::Config, TransportError> {
        let cfg_err = |e: zenoh::Error| TransportError::Config(e.to_string());
        let mut config = match &self.zenoh_config {
            Some(path) => zenoh::Config::from_file(path)
                .map_err(|e| TransportError::Config(format!("{}: {e}", path.display())))?,
            None => {
                let mut c = zenoh::Config::default();
                c.insert_json5("mode", "\"peer\"").map_err(cfg_err)?;
                c.insert_json5("scouting/multicast/enabled", "false")
                    .map_err(cfg_err)?;
                c
            }
        };
        let (mut listen, mut connect) = (self.listen.clone(), self.connect.clone());
        if listen.is_empty() && connect.is_empty() && self.zenoh_config.is_none() {
            if role == Role::Planner {
                listen.push(DEFAULT_ENDPOINT.to_owned());
            } else {
                connect.push(DEFAULT_ENDPOINT.to_owned());
            }
        }
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !listen.is_empty() {
            config
                .insert_json5("listen/endpoints", &list(&listen))
                .map_err(cfg_err)?;
        }
        if !connect.is_empty() {
            config
                .insert_json5("connect/endpoints", &list(&connect))
                .map_err(cfg_err)?;
        }
        Ok(config)
    }
}
