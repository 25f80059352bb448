//! The [`Bus`]: the one transport every binary opens.
//!
//! It is a zenoh session in peer mode with multicast scouting off: processes find each other
//! through explicit endpoints (`--listen`, `--connect`, or a zenoh JSON5 file with `--config`),
//! which is what the launcher hands out on one host and what `zenohd` routers give across hosts.
//! With no endpoint at all, a server role listens on [`DEFAULT_ENDPOINT`] and a client connects to
//! it, so `planner serve` and `planner request` find each other on one machine without flags.
//!
//! The hot, fixed-size streams (tracks, robot states) additionally go through iceoryx2 shared
//! memory between processes on one host ([`crate::shm`]); see [`Bus::shm_enabled`].

use std::path::PathBuf;
use std::time::Duration;

use tracing::debug;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::liveliness::LivelinessToken;

use crate::codec::{self, CodecError, WireEncoding};
use crate::keys::{InvalidName, Keys, Role};
use crate::msg::{PlanError, PlanReply, PlanRequest};

/// Where a server listens, and a client connects, when no endpoint is given.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Errors of the transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The zenoh configuration is invalid.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// The zenoh session could not be opened.
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    /// A zenoh declaration or operation failed.
    #[error("zenoh {what}: {reason}")]
    Zenoh {
        /// What was attempted.
        what: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// A namespace or id is not usable in a key expression.
    #[error(transparent)]
    Name(#[from] InvalidName),
    /// A payload could not be encoded or decoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// iceoryx2 shared memory failed.
    #[error("iceoryx2 {what}: {reason}")]
    Shm {
        /// What was attempted.
        what: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// Nobody answered in time.
    #[error("{0}")]
    Timeout(String),
}

/// Maps a zenoh error of operation `what` into [`TransportError::Zenoh`].
pub(crate) fn zenoh_err(what: &'static str) -> impl Fn(zenoh::Error) -> TransportError {
    move |e| TransportError::Zenoh {
        what,
        reason: e.to_string(),
    }
}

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

/// The transport of one process: a zenoh session and, for the hot streams, iceoryx2.
pub struct Bus {
    session: zenoh::Session,
    keys: Keys,
    config: TransportConfig,
    shm: Option<crate::shm::Shm>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("keys", &self.keys)
            .field("config", &self.config)
            .finish()
    }
}

impl Bus {
    /// Opens the transport for a process of `role`.
    ///
    /// # Errors
    /// A bad namespace, a bad zenoh configuration, or a session that cannot be opened (e.g. a
    /// listen endpoint already in use).
    pub async fn open(config: TransportConfig, role: Role) -> Result<Bus, TransportError> {
        let keys = Keys::new(&config.namespace)?;
        let zconfig = config.zenoh(role)?;
        let session = zenoh::open(zconfig)
            .await
            .map_err(|e| TransportError::Open(e.to_string()))?;
        debug!(namespace = %config.namespace, zid = %session.zid(), "zenoh session open");
        let shm = if config.shm {
            match crate::shm::Shm::open() {
                Ok(shm) => Some(shm),
                Err(e) => {
                    tracing::warn!(cause = %e, "iceoryx2 unavailable: hot streams go through zenoh only");
                    None
                }
            }
        } else {
            None
        };
        Ok(Bus {
            session,
            keys,
            config,
            shm,
        })
    }

    /// The iceoryx2 node, when shared memory is on.
    pub(crate) fn shm(&self) -> Option<&crate::shm::Shm> {
        self.shm.as_ref()
    }

    /// The zenoh session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The namespace's key expressions.
    pub fn keys(&self) -> &Keys {
        &self.keys
    }

    /// The configuration it was opened with.
    pub fn config(&self) -> &TransportConfig {
        &self.config
    }

    /// The encoding this process publishes in.
    pub fn encoding(&self) -> WireEncoding {
        self.config.encoding
    }

    /// Announces this process with a liveliness token `fleet/<ns>/alive/<role>/<id>`; it lasts
    /// as long as the token (and the process).
    ///
    /// # Errors
    /// A bad id or a zenoh failure.
    pub async fn announce(&self, role: Role, id: &str) -> Result<LivelinessToken, TransportError> {
        let key = self.keys.alive(role, id)?;
        self.session
            .liveliness()
            .declare_token(key)
            .await
            .map_err(zenoh_err("liveliness token"))
    }

    /// The ids of the processes of `role` alive now.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn alive(&self, role: Role) -> Result<Vec<String>, TransportError> {
        let replies = self
            .session
            .liveliness()
            .get(self.keys.all_alive(role))
            .timeout(Duration::from_millis(500))
            .await
            .map_err(zenoh_err("liveliness query"))?;
        let mut ids = Vec::new();
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                ids.push(crate::keys::id_of(sample.key_expr().as_str()));
            }
        }
        ids.sort();
        ids.dedup();
        Ok(ids)
    }

    /// Waits until a process of `role` is alive, for at most `deadline`.
    ///
    /// # Errors
    /// [`TransportError::Timeout`] when none appeared in time.
    pub async fn wait_for(
        &self,
        role: Role,
        deadline: Duration,
    ) -> Result<Vec<String>, TransportError> {
        let until = tokio::time::Instant::now() + deadline;
        let subscriber = self
            .session
            .liveliness()
            .declare_subscriber(self.keys.all_alive(role))
            .history(true)
            .await
            .map_err(zenoh_err("liveliness subscriber"))?;
        loop {
            let ids = self.alive(role).await?;
            if !ids.is_empty() {
                return Ok(ids);
            }
            match tokio::time::timeout_at(until, subscriber.recv_async()).await {
                Ok(Ok(sample)) if sample.kind() == zenoh::sample::SampleKind::Put => {
                    return Ok(vec![crate::keys::id_of(sample.key_expr().as_str())]);
                }
                Ok(_) => continue,
                Err(_) => {
                    return Err(TransportError::Timeout(format!(
                        "no {role} alive in namespace `{}` after {deadline:?}",
                        self.config.namespace
                    )));
                }
            }
        }
    }

    /// Sends a plan request to `fleet/<ns>/planner/plan` and waits at most `timeout` for the
    /// reply, in the bus's encoding.
    ///
    /// # Errors
    /// [`PlanCallError::Rejected`] with the service's [`PlanError`], or a transport failure.
    pub async fn request_plan(
        &self,
        request: &PlanRequest,
        timeout: Duration,
    ) -> Result<PlanReply, PlanCallError> {
        let encoding = self.config.encoding;
        let payload = codec::encode(request, encoding).map_err(TransportError::from)?;
        let replies = self
            .session
            .get(self.keys.plan())
            .payload(payload)
            .encoding(encoding.zenoh())
            .timeout(timeout)
            .await
            .map_err(zenoh_err("plan query"))?;
        match replies.recv_async().await {
            Ok(reply) => match reply.result() {
                Ok(sample) => {
                    let (m, _) = codec::decode_marked::<PlanReply>(
                        &sample.payload().to_bytes(),
                        sample.encoding(),
                    )
                    .map_err(TransportError::from)?;
                    Ok(m)
                }
                Err(err) => {
                    let (m, _) = codec::decode_marked::<PlanError>(
                        &err.payload().to_bytes(),
                        err.encoding(),
                    )
                    .map_err(TransportError::from)?;
                    Err(PlanCallError::Rejected(m))
                }
            },
            Err(_) => Err(PlanCallError::Transport(TransportError::Timeout(format!(
                "no planner answered on {} within {timeout:?} (is `planner serve` running in namespace `{}`?)",
                self.keys.plan(),
                self.config.namespace
            )))),
        }
    }

    /// Publishes `payload` on `key` with `encoding` (for tools and tests).
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn put_raw(
        &self,
        key: &str,
        payload: Vec<u8>,
        encoding: Encoding,
    ) -> Result<(), TransportError> {
        self.session
            .put(key, ZBytes::from(payload))
            .encoding(encoding)
            .await
            .map_err(zenoh_err("put"))
    }

    /// Closes the session.
    pub async fn close(self) {
        if let Err(e) = self.session.close().await {
            debug!(cause = %e, "closing the zenoh session");
        }
    }
}

/// Why a plan request got no plan.
#[derive(Debug, thiserror::Error)]
pub enum PlanCallError {
    /// The service answered with an error.
    #[error("{}: {}", .0.error, .0.message)]
    Rejected(PlanError),
    /// The request did not get through.
    #[error(transparent)]
    Transport(#[from] TransportError),
}
