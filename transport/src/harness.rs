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
/// ten seconds. The watch is a task that ends with `shutdown`; its handle is returned (`None`
/// when the parent cannot be watched) for the caller to join.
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
    Some(tokio::spawn(async move {
        // A parent that is never seen (it died before this process could reach it) is gone too.
        let grace = tokio::time::sleep(PARENT_GRACE);
        tokio::pin!(grace);
        let mut seen = false;
        loop {
            tokio::select! {
                _ = shutdown.cancelled() => return,
                change = watch.recv() => match change {
                    Some(Liveliness::Up(id)) if id == parent => seen = true,
                    Some(Liveliness::Down(id)) if id == parent => break,
                    Some(_) => {}
                    None => return,
                },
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
