//! A host's zenoh router, as `zenohd` is, with the fleet's defaults (`fleet router`).
//!
//! The processes of a host connect to it (as clients, over a unix socket or loopback) and it
//! carries their traffic to the other hosts' routers, over `tcp/` or `tls/`. It holds no bus
//! of its own: shared memory stays between the host's processes, and what crosses hosts goes
//! through zenoh only. It listens only on the endpoints it is given, and it logs each router or
//! peer that comes or goes, so a dropped link between hosts shows in its log.

use std::collections::BTreeSet;
use std::time::Duration;

use proto::keys::Role;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};

use crate::{TransportConfig, TransportError, ZenohMode};

/// How often the router looks at which routers and peers it is linked to.
const LINK_POLL: Duration = Duration::from_millis(500);

/// What a router saw while it ran.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct RouterStats {
    /// Routers and peers that came up (first links and links back).
    pub links_up: u64,
    /// Routers and peers that went away.
    pub links_down: u64,
    /// What access control refused (with `[security]`).
    pub refused: Option<crate::access::RefusalCount>,
}

/// A router or peer linked to a [`Router`], or no longer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LinkChange {
    /// A router or peer is linked: its zenoh id and kind (`router` or `peer`).
    Up(String, &'static str),
    /// A router or peer went away.
    Down(String, &'static str),
}

/// A zenoh session in router mode and the links it had when last looked at.
pub struct Router {
    session: zenoh::Session,
    linked: BTreeSet<(String, &'static str)>,
}

impl Router {
    /// Opens a router on `config` (its mode is set to router).
    ///
    /// # Errors
    /// [`TransportError::Config`] when `config` names no endpoint to listen on or is rejected,
    /// [`TransportError::Open`] when the session cannot be opened (e.g. the port is taken).
    pub async fn open(config: &TransportConfig) -> Result<Router, TransportError> {
        if config.listen.is_empty() && config.zenoh_config.is_none() {
            return Err(TransportError::Config(
                "a router listens on at least one endpoint (--listen ENDPOINT)".into(),
            ));
        }
        let mut config = config.clone();
        config.mode = Some(ZenohMode::Router);
        let session = zenoh::open(config.zenoh(Role::Client)?)
            .await
            .map_err(|e| TransportError::Open(e.to_string()))?;
        info!(zid = %session.zid(), listen = ?config.listen, connect = ?config.connect, "router up");
        Ok(Router {
            session,
            linked: BTreeSet::new(),
        })
    }

    /// The zenoh session.
    pub fn session(&self) -> &zenoh::Session {
        &self.session
    }

    /// The routers and peers that came or went since the last call.
    pub async fn changes(&mut self) -> Vec<LinkChange> {
        let info = self.session.info();
        let mut now: BTreeSet<(String, &'static str)> = info
            .routers_zid()
            .await
            .map(|z| (z.to_string(), "router"))
            .collect();
        now.extend(info.peers_zid().await.map(|z| (z.to_string(), "peer")));
        let mut changes: Vec<LinkChange> = self
            .linked
            .difference(&now)
            .map(|(z, k)| LinkChange::Down(z.clone(), k))
            .collect();
        changes.extend(
            now.difference(&self.linked)
                .map(|(z, k)| LinkChange::Up(z.clone(), k)),
        );
        self.linked = now;
        changes
    }

    /// Closes the session.
    pub async fn close(self) {
        let _ = self.session.close().await;
    }
}

/// Runs a [`Router`] on `config` until `shutdown`, logging every link that comes or goes.
///
/// # Errors
/// As [`Router::open`].
pub async fn run_router(
    config: &TransportConfig,
    shutdown: CancellationToken,
) -> Result<RouterStats, TransportError> {
    let mut router = Router::open(config).await?;
    let mut stats = RouterStats::default();
    let refusals = config.access.is_some().then(|| {
        let stop = shutdown.child_token();
        (
            stop.clone(),
            tokio::spawn(crate::access::log_refusals(stop)),
        )
    });
    loop {
        for change in router.changes().await {
            match change {
                LinkChange::Up(zid, kind) => {
                    stats.links_up += 1;
                    info!(%zid, kind, "link up");
                }
                LinkChange::Down(zid, kind) => {
                    stats.links_down += 1;
                    warn!(%zid, kind, "link gone");
                }
            }
        }
        tokio::select! {
            _ = shutdown.cancelled() => break,
            _ = tokio::time::sleep(LINK_POLL) => {}
        }
    }
    if let Some((stop, task)) = refusals {
        stop.cancel();
        let _ = task.await;
        stats.refused = Some(crate::access::refusals());
    }
    info!(?stats, "router stopping");
    router.close().await;
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_router_needs_an_endpoint() {
        let config = TransportConfig::new("ns");
        let err = run_router(&config, CancellationToken::new())
            .await
            .expect_err("no endpoint");
        assert!(err.to_string().contains("--listen"), "{err}");
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_router_sees_a_router_come_and_go() {
        let dir = std::env::temp_dir().join(format!("router-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let socket = dir.join("r.sock");
        let _ = std::fs::remove_file(&socket);
        let endpoint = format!("unixsock-stream/{}", socket.display());
        let mut a = TransportConfig::new("ns");
        a.listen = vec![endpoint.clone()];
        let mut router = Router::open(&a).await.expect("router");
        assert_eq!(router.changes().await, [], "nothing linked yet");
        // A second router connects to the first, then goes.
        let mut b = TransportConfig::new("ns");
        b.mode = Some(ZenohMode::Router);
        b.listen = vec![format!("unixsock-stream/{}", dir.join("b.sock").display())];
        b.connect = vec![endpoint];
        let other = zenoh::open(b.zenoh(Role::Client).expect("config"))
            .await
            .expect("the second router connects");
        let zid = other.zid().to_string();
        let until = tokio::time::Instant::now() + Duration::from_secs(30);
        let mut seen = Vec::new();
        while !seen.contains(&LinkChange::Up(zid.clone(), "router")) {
            assert!(
                tokio::time::Instant::now() < until,
                "never linked: {seen:?}"
            );
            seen.extend(router.changes().await);
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        other.close().await.expect("close");
        while !seen.contains(&LinkChange::Down(zid.clone(), "router")) {
            assert!(tokio::time::Instant::now() < until, "never gone: {seen:?}");
            seen.extend(router.changes().await);
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        router.close().await;
        let _ = std::fs::remove_dir_all(&dir);
    }
}
