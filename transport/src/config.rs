//! [`TransportConfig`]: how a process reaches the rest of the fleet, turned into a zenoh
//! configuration.
//!
//! Multicast scouting off: processes find each other through explicit endpoints (`listen`,
//! `connect`, or a zenoh JSON5 file), which is what the launcher hands out on one host and
//! what `zenohd` routers give across hosts. With no endpoint at all, the planner listens on
//! [`DEFAULT_ENDPOINT`] and every other role connects to it, so `planner serve` and
//! `planner request` find each other on one machine without flags.
//!
//! Nothing listens on a network interface unless asked: a peer with no `listen` endpoint of its
//! own listens on loopback only (`tcp/127.0.0.1:0`, so that the peers of one host can mesh), a
//! client or a router with none listens nowhere. Under `fleet run` the launcher is the host's
//! router on a unix socket and its children are its clients ([`ZenohMode`]).

use std::path::PathBuf;

use proto::codec::WireEncoding;
use proto::keys::Role;

use crate::TransportError;

/// Where a server listens, and a client connects, when no endpoint is given.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Where a peer listens when it is given no endpoint: loopback only.
pub const LOOPBACK_LISTENER: &str = "tcp/127.0.0.1:0";

/// The zenoh mode of a session.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ZenohMode {
    /// A peer: talks to the peers it reaches directly (the default of a standalone process).
    #[default]
    Peer,
    /// A client of one router, through which all its traffic goes (a launcher's child).
    Client,
    /// A router: routes for its clients and peers, as `zenohd` does (the launcher).
    Router,
}

impl ZenohMode {
    /// The name zenoh and the command line use.
    pub fn name(self) -> &'static str {
        match self {
            ZenohMode::Peer => "peer",
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
        }
    }
}

impl std::fmt::Display for ZenohMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for ZenohMode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [ZenohMode::Peer, ZenohMode::Client, ZenohMode::Router]
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| format!("unknown zenoh mode `{s}` (expected peer, client or router)"))
    }
}

/// [`TransportConfig::shm_peers`] when nobody says: a fleet of up to about 24 agent processes
/// on one host.
pub const DEFAULT_SHM_PEERS: usize = 32;

/// [`TransportConfig::shm_burst`] when nobody says.
pub const DEFAULT_SHM_BURST: usize = 16;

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
    /// The most processes on this host that share one hot stream: it sizes each iceoryx2
    /// service (nodes, subscribers, listeners). The processes of one fleet must agree on it
    /// (the launcher passes its own `--shm-peers` to its children); [`DEFAULT_SHM_PEERS`] when
    /// nobody says.
    pub shm_peers: usize,
    /// The most robots of one process whose states go through shared memory: it sizes the
    /// buffers of the state board (the launcher passes the most robots it gives one agent
    /// process, `--shm-burst`); the states of more go through zenoh. [`DEFAULT_SHM_BURST`]
    /// when nobody says.
    pub shm_burst: usize,
    /// The encoding of what this process publishes.
    pub encoding: WireEncoding,
    /// The zenoh mode; `None`: the file's, or peer without a file.
    pub mode: Option<ZenohMode>,
    /// The certificate, key and authority of this process's `tls/` links.
    pub tls: Option<TlsIdentity>,
    /// Access control by role (`[security]`), for a router: every link but the host's unix
    /// socket may do only what its certificate's role grants ([`crate::access`]).
    pub access: Option<proto::security::Security>,
}

/// The files of a TLS identity made by `fleet certs DIR --name NAME`: the authority every peer
/// must be signed by (`DIR/ca.pem`), and this process's certificate (`DIR/NAME.pem`) and private
/// key (`DIR/NAME.key`). They serve both for listening and for connecting, with mutual
/// authentication: a peer with no certificate, or one of another authority, is refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TlsIdentity {
    /// `DIR/ca.pem`.
    pub ca: PathBuf,
    /// `DIR/NAME.pem`.
    pub certificate: PathBuf,
    /// `DIR/NAME.key`.
    pub key: PathBuf,
}

impl TlsIdentity {
    /// The files of identity `DIR/NAME` (as given to `--tls`); [`TlsIdentity::check`] says
    /// whether they are there.
    pub fn at(prefix: &std::path::Path) -> TlsIdentity {
        let name = prefix
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dir = prefix.parent().unwrap_or_else(|| std::path::Path::new("."));
        TlsIdentity {
            ca: dir.join("ca.pem"),
            certificate: dir.join(format!("{name}.pem")),
            key: dir.join(format!("{name}.key")),
        }
    }

    /// Whether the three files are there.
    ///
    /// # Errors
    /// [`TransportError::Config`] naming the first file that is missing.
    pub fn check(&self) -> Result<(), TransportError> {
        for file in [&self.ca, &self.certificate, &self.key] {
            if !file.is_file() {
                return Err(TransportError::Config(format!(
                    "TLS: {} is missing (`fleet certs DIR --name NAME` writes DIR/ca.pem, \
                     DIR/NAME.pem and DIR/NAME.key; `--tls DIR/NAME` uses them)",
                    file.display()
                )));
            }
        }
        Ok(())
    }
}

/// Whether a process with TLS identity `tls` and these endpoints may open `tls/` links: it has
/// an identity or a `tls/` endpoint.
pub fn may_use_tls(tls: Option<&TlsIdentity>, listen: &[String], connect: &[String]) -> bool {
    tls.is_some() || listen.iter().chain(connect).any(|e| e.starts_with("tls/"))
}

impl TransportConfig {
    /// Whether this process may open `tls/` links ([`may_use_tls`]).
    pub fn uses_tls(&self) -> bool {
        may_use_tls(self.tls.as_ref(), &self.listen, &self.connect)
    }

    /// Namespace `ns`, no endpoints, shared memory on, bincode.
    pub fn new(ns: impl Into<String>) -> Self {
        TransportConfig {
            namespace: ns.into(),
            listen: Vec::new(),
            connect: Vec::new(),
            zenoh_config: None,
            shm: true,
            shm_peers: DEFAULT_SHM_PEERS,
            shm_burst: DEFAULT_SHM_BURST,
            encoding: WireEncoding::Bincode,
            mode: None,
            tls: None,
            access: None,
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
                c.insert_json5("scouting/multicast/enabled", "false")
                    .map_err(cfg_err)?;
                c
            }
        };
        if self.zenoh_config.is_none() {
            // A fleet starts all its processes at once: with one agent per robot, more of them
            // may knock at the launcher's router than zenoh lets wait (100), and on a loaded
            // host a handshake takes longer than its default 10 s.
            let pending = (2 * self.shm_peers).max(100);
            for (key, value) in [
                ("transport/unicast/accept_pending", pending.to_string()),
                ("transport/unicast/accept_timeout", "30000".to_owned()),
                ("transport/unicast/open_timeout", "30000".to_owned()),
            ] {
                config.insert_json5(key, &value).map_err(cfg_err)?;
            }
        }
        let mode = match (self.mode, &self.zenoh_config) {
            (Some(mode), _) => Some(mode),
            (None, None) => Some(ZenohMode::Peer),
            (None, Some(_)) => None,
        };
        if let Some(mode) = mode {
            config
                .insert_json5("mode", &format!("\"{mode}\""))
                .map_err(cfg_err)?;
        }
        if mode == Some(ZenohMode::Router) && self.zenoh_config.is_none() {
            // Like a peer, the router joins the peers it hears of (a live site's sources on a
            // network it connects to); zenohd's default leaves that to the peers.
            config
                .insert_json5(
                    "scouting/gossip/autoconnect",
                    r#"{"router": ["router", "peer"], "peer": ["router", "peer"]}"#,
                )
                .map_err(cfg_err)?;
        }
        let (mut listen, mut connect) = (self.listen.clone(), self.connect.clone());
        if listen.is_empty() && connect.is_empty() && self.zenoh_config.is_none() {
            if role == Role::Planner {
                listen.push(DEFAULT_ENDPOINT.to_owned());
            } else {
                connect.push(DEFAULT_ENDPOINT.to_owned());
            }
        }
        // zenoh's own defaults listen on every interface (`tcp/[::]:0` for a peer,
        // `tcp/[::]:7447` for a router); ours do not.
        if listen.is_empty() && self.zenoh_config.is_none() && mode == Some(ZenohMode::Peer) {
            listen.push(LOOPBACK_LISTENER.to_owned());
        }
        let list = |v: &[String]| serde_json::to_string(v).unwrap_or_else(|_| "[]".into());
        if !listen.is_empty() || self.zenoh_config.is_none() {
            config
                .insert_json5("listen/endpoints", &list(&listen))
                .map_err(cfg_err)?;
        }
        if !connect.is_empty() {
            config
                .insert_json5("connect/endpoints", &list(&connect))
                .map_err(cfg_err)?;
        }
        if let Some(tls) = &self.tls {
            tls.check()?;
            let path =
                |p: &PathBuf| serde_json::to_string(&p.display().to_string()).unwrap_or_default();
            for (key, value) in [
                ("root_ca_certificate", path(&tls.ca)),
                ("listen_certificate", path(&tls.certificate)),
                ("listen_private_key", path(&tls.key)),
                ("connect_certificate", path(&tls.certificate)),
                ("connect_private_key", path(&tls.key)),
                ("enable_mtls", "true".to_owned()),
            ] {
                config
                    .insert_json5(&format!("transport/link/tls/{key}"), &value)
                    .map_err(cfg_err)?;
            }
        }
        if let Some(security) = &self.access {
            let acl = crate::access::zenoh_access_control(security).to_string();
            config
                .insert_json5("access_control", &acl)
                .map_err(cfg_err)?;
            crate::access::watch();
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn json(config: &TransportConfig, role: Role, key: &str) -> String {
        config
            .zenoh(role)
            .expect("config")
            .get_json(key)
            .expect("key")
    }

    #[test]
    fn nothing_listens_beyond_loopback_unless_asked() {
        let mut c = TransportConfig::new("ns");
        c.connect = vec!["unixsock-stream//tmp/x.sock".into()];
        assert_eq!(json(&c, Role::Agent, "mode"), r#""peer""#);
        assert_eq!(
            json(&c, Role::Agent, "listen/endpoints"),
            r#"["tcp/127.0.0.1:0"]"#
        );
        c.mode = Some(ZenohMode::Client);
        assert_eq!(json(&c, Role::Agent, "mode"), r#""client""#);
        assert_eq!(json(&c, Role::Agent, "listen/endpoints"), "[]");
        let mut r = TransportConfig::new("ns");
        r.mode = Some(ZenohMode::Router);
        r.listen = vec!["unixsock-stream//tmp/x.sock".into()];
        assert_eq!(
            json(&r, Role::Client, "listen/endpoints"),
            r#"["unixsock-stream//tmp/x.sock"]"#
        );
        // The standalone planner still listens where its clients look by default.
        let p = TransportConfig::new("ns");
        assert_eq!(
            json(&p, Role::Planner, "listen/endpoints"),
            format!(r#"["{DEFAULT_ENDPOINT}"]"#)
        );
        assert_eq!(
            json(&p, Role::Agent, "connect/endpoints"),
            format!(r#"["{DEFAULT_ENDPOINT}"]"#)
        );
        let mut big = TransportConfig::new("ns");
        big.shm_peers = 212;
        assert_eq!(
            json(&big, Role::Client, "transport/unicast/accept_pending"),
            "424"
        );
        assert_eq!(
            json(&p, Role::Client, "transport/unicast/accept_pending"),
            "100"
        );
        assert!("router".parse::<ZenohMode>() == Ok(ZenohMode::Router));
        assert!("hub".parse::<ZenohMode>().is_err());
    }
}
