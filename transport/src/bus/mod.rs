//! The [`Bus`]: the one transport every binary opens, with all its methods in this module
//! tree: liveliness here, typed zenoh streams in [`stream`], the hot streams in [`hot`], the
//! plan call in [`plan`].
//!
//! The hot, fixed-size streams (tracks, robot states) go through iceoryx2 shared memory
//! between processes on one host besides zenoh ([`crate::shm`]); see [`Bus::shm_enabled`].

pub mod hot;
pub mod plan;
pub mod ros2;
pub mod service;
pub mod stream;
pub(crate) mod wake;

use std::time::Duration;

use proto::codec::WireEncoding;
use proto::keys::{Keys, Role};
use tracing::debug;
use zenoh::bytes::{Encoding, ZBytes};
use zenoh::liveliness::LivelinessToken;

use crate::shm::Shm;
use crate::{TransportConfig, TransportError, zenoh_err};

/// The transport of one process: a zenoh session and, for the hot streams, iceoryx2.
pub struct Bus {
    session: zenoh::Session,
    keys: Keys,
    config: TransportConfig,
    shm: Option<Shm>,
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
            match Shm::with_peers(config.shm_peers, config.shm_burst) {
                Ok(shm) => Some(shm.in_namespace(keys.root())),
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
    pub(crate) fn shm(&self) -> Option<&Shm> {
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
        alive_ids(
            &self.session,
            &self.keys.all_alive(role),
            Duration::from_millis(500),
        )
        .await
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
                    return Ok(vec![proto::keys::id_of(sample.key_expr().as_str())]);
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

/// The ids of the liveliness tokens `key` (wildcards allowed) matches now, sorted, asking for
/// at most `timeout`.
///
/// # Errors
/// A zenoh failure.
pub(crate) async fn alive_ids(
    session: &zenoh::Session,
    key: &str,
    timeout: Duration,
) -> Result<Vec<String>, TransportError> {
    let replies = session
        .liveliness()
        .get(key)
        .timeout(timeout)
        .await
        .map_err(zenoh_err("liveliness query"))?;
    let mut ids = Vec::new();
    while let Ok(reply) = replies.recv_async().await {
        if let Ok(sample) = reply.result() {
            ids.push(proto::keys::id_of(sample.key_expr().as_str()));
        }
    }
    ids.sort();
    ids.dedup();
    Ok(ids)
}
