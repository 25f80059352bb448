//! What every process of the fleet does around its work: a shutdown token cancelled by Ctrl-C
//! or SIGTERM, and following its parent's liveliness token, so that children never outlive the
//! launcher, even one killed with SIGKILL.

use std::time::Duration;

use proto::keys::Role;
use tokio_util::sync::CancellationToken;

use crate::Bus;
use crate::bus::stream::Liveliness;

/// The environment variable that names a parent process's liveliness token (role `client`).
/// A process started with it stops gracefully when that token goes away: the launcher sets it,
/// so that its children do not outlive it even when it is killed with SIGKILL.
pub const PARENT_ENV: &str = "FLEET_PARENT";

/// How long a process waits to see its parent's token before it takes the parent for gone.
const PARENT_GRACE: Duration = Duration::from_secs(10);

/// How long after its token went a parent is looked for again before it is taken for gone.
pub const PARENT_CONFIRM: Duration = Duration::from_secs(1);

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
pub fn shutdown_token() -> CancellationToken {
    let token = CancellationToken::new();
    let signal = token.clone();
    tokio::spawn(async move {
        tokio::select! {
            _ = shutdown_signal() => signal.cancel(),
            _ = signal.cancelled() => {}
        }
    });
    token
}

/// Cancels `shutdown` when the `client` token `parent` goes away, or is not seen within
/// ten seconds. A token that goes is looked for again [`PARENT_CONFIRM`] later, and the parent
/// is taken for gone only when no reply names it: a link that drops for a moment between
/// hosts, or a route recomputed as a router joins, can report a token gone that is still
/// there. The watch is a task that ends with `shutdown`; its handle is returned (`None` when
/// the parent cannot be watched) for the caller to join.
pub async fn follow_parent(
    bus: &Bus,
    parent: String,
    shutdown: CancellationToken,
) -> Option<tokio::task::JoinHandle<()>> {
    let mut watch = match bus.watch_alive(Role::Client).await {
        Ok(w) => w,
        Err(e) => {
            tracing::warn!(error = %e, "cannot watch the parent process; it will not be followed");
            return None;
        }
    };
    let session = bus.session().clone();
    let key = match bus.keys().alive(Role::Client, &parent) {
        Ok(k) => k,
        Err(e) => {
            tracing::warn!(error = %e, "the parent's name is not a key; it will not be followed");
            return None;
        }
    };
    Some(tokio::spawn(async move {
        // A parent that is never seen (it died before this process could reach it) is gone too.
        let grace = tokio::time::sleep(PARENT_GRACE);
        tokio::pin!(grace);
        let mut seen = false;
        // When the token went: look again at this moment.
        let mut confirm: Option<tokio::time::Instant> = None;
        loop {
            let check = async {
                match confirm {
                    Some(at) => tokio::time::sleep_until(at).await,
                    None => std::future::pending().await,
                }
            };
            tokio::select! {
                _ = shutdown.cancelled() => return,
                change = watch.recv() => match change {
                    Some(Liveliness::Up(id)) if id == parent => {
                        seen = true;
                        confirm = None;
                    }
                    Some(Liveliness::Down(id)) if id == parent => {
                        confirm = Some(tokio::time::Instant::now() + PARENT_CONFIRM);
                    }
                    Some(_) => {}
                    None => return,
                },
                _ = check => {
                    let found = crate::bus::alive_ids(&session, &key, PARENT_CONFIRM).await;
                    if found.is_ok_and(|ids| !ids.is_empty()) {
                        tracing::info!(%parent, "the parent's token went and is there again");
                        confirm = None;
                    } else {
                        break;
                    }
                }
                _ = &mut grace, if !seen => break,
            }
        }
        tracing::warn!(%parent, seen, "the parent process is gone; stopping");
        shutdown.cancel();
    }))
}

/// Follows the parent named by [`PARENT_ENV`], if the environment names one; the watch's
/// handle, as [`follow_parent`].
pub async fn follow_parent_from_env(
    bus: &Bus,
    shutdown: CancellationToken,
) -> Option<tokio::task::JoinHandle<()>> {
    let parent = std::env::var(PARENT_ENV).ok()?;
    follow_parent(bus, parent, shutdown).await
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::TransportConfig;

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn a_parent_token_that_comes_back_is_followed_and_one_that_goes_is_not() {
        let dir = std::env::temp_dir().join(format!("parent-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let socket = dir.join("p.sock");
        let _ = std::fs::remove_file(&socket);
        let mut p = TransportConfig::new("parent-test");
        p.listen = vec![format!("unixsock-stream/{}", socket.display())];
        p.shm = false;
        let parent = Bus::open(p, Role::Client).await.expect("parent bus");
        let mut c = TransportConfig::new("parent-test");
        c.connect = vec![format!("unixsock-stream/{}", socket.display())];
        c.shm = false;
        let child = Bus::open(c, Role::Agent).await.expect("child bus");
        let token = parent
            .announce(Role::Client, "launcher")
            .await
            .expect("token");
        child
            .wait_for(Role::Client, Duration::from_secs(10))
            .await
            .expect("the child sees the parent");
        let shutdown = CancellationToken::new();
        let watch = follow_parent(&child, "launcher".into(), shutdown.clone())
            .await
            .expect("followed");
        // The token goes and is there again at once: a flap, not an end.
        drop(token);
        let token = parent
            .announce(Role::Client, "launcher")
            .await
            .expect("token");
        tokio::time::sleep(PARENT_CONFIRM * 3).await;
        assert!(
            !shutdown.is_cancelled(),
            "a token back within the confirm is followed"
        );
        // The token goes for good: the child stops.
        drop(token);
        tokio::time::timeout(Duration::from_secs(20), shutdown.cancelled())
            .await
            .expect("the child stops once the parent is gone");
        watch.await.expect("the watch ends");
        child.close().await;
        parent.close().await;
        let _ = std::fs::remove_dir_all(&dir);
    }
}
