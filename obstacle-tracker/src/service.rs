//! The tracker process on the bus.
//!
//! Every sample on `fleet/<ns>/detections/**` is decoded by its encoding and fed to the
//! [`Tracker`]; after each accepted batch the confirmed tracks, predicted to the batch's
//! stamp, go out on `fleet/<ns>/tracks` through the hot path (iceoryx2 on this host, zenoh
//! beyond). Tracks are thus published at the sensors' rate. What cannot be used — a payload
//! that does not decode, another protocol version, a refused batch ([`crate::Rejection`]) —
//! is counted in [`ServiceStats`], logged (the first ten of each kind, then at powers of two)
//! and dropped; the valid streams beside it go on.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use proto::keys::Role;
use proto::msg::{DetectionBatch, PROTOCOL_VERSION, TrackBatch};
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::Incoming;
use transport::{Bus, TransportError};

use crate::tracker::{Tracker, TrackerConfig};

/// What the service runs.
#[derive(Clone, Debug)]
pub struct TrackerService {
    /// The tracker's tuning.
    pub tracker: TrackerConfig,
    /// This instance's id in its liveliness token.
    pub id: String,
    /// The tracks to go on from, for a tracker restarted in the middle of a run.
    pub resume: Option<TrackBatch>,
}

impl Default for TrackerService {
    fn default() -> Self {
        TrackerService {
            tracker: TrackerConfig::default(),
            id: "tracker".into(),
            resume: None,
        }
    }
}

/// Counters of the service.
#[derive(Debug, Default)]
pub struct ServiceStats {
    /// Batches accepted.
    pub batches: AtomicU64,
    /// Payloads that did not decode (garbage, wrong encoding, another protocol version).
    pub malformed: AtomicU64,
    /// Batches refused by the tracker.
    pub rejected: AtomicU64,
    /// Track batches published.
    pub published: AtomicU64,
}

/// Whether the `n`-th occurrence of something is worth a log line.
fn worth_logging(n: u64) -> bool {
    n <= 10 || n.is_power_of_two()
}

/// Runs the tracker until shutdown or the bus closes.
///
/// # Errors
/// A transport failure while setting up or publishing.
pub async fn run(
    config: TrackerService,
    bus: Arc<Bus>,
    shutdown: CancellationToken,
    stats: Arc<ServiceStats>,
) -> Result<(), TransportError> {
    let keys = bus.keys().clone();
    let mut inbox = bus
        .subscribe::<DetectionBatch>(&keys.all_detections(), 1024)
        .await?;
    let publisher = bus.hot_publisher::<TrackBatch>(&keys.tracks()).await?;
    let _token = bus.announce(Role::Tracker, &config.id).await?;
    let mut tracker = match &config.resume {
        Some(batch) => {
            info!(
                tracks = batch.tracks.len(),
                stamp = batch.stamp,
                "resuming the tracks of a run under way"
            );
            Tracker::resumed(config.tracker, batch)
        }
        None => Tracker::new(config.tracker),
    };
    info!(key = %keys.all_detections(), "obstacle tracker ready");
    loop {
        let incoming = tokio::select! {
            _ = shutdown.cancelled() => break,
            i = inbox.recv() => match i {
                Some(i) => i,
                None => break,
            },
        };
        match incoming {
            Incoming::Malformed { key, error } => {
                let n = stats.malformed.fetch_add(1, Ordering::Relaxed) + 1;
                if worth_logging(n) {
                    warn!(%key, cause = %error, count = n, "dropped an unreadable detection sample");
                }
            }
            Incoming::Message { key, message } => match tracker.update(&message) {
                Ok(summary) => {
                    stats.batches.fetch_add(1, Ordering::Relaxed);
                    debug!(%key, stamp = message.stamp, ?summary, "batch");
                    let batch = TrackBatch {
                        version: PROTOCOL_VERSION,
                        stamp: message.stamp,
                        tracks: tracker.tracks(message.stamp),
                    };
                    publisher.publish(&batch).await?;
                    stats.published.fetch_add(1, Ordering::Relaxed);
                }
                Err(rejection) => {
                    let n = stats.rejected.fetch_add(1, Ordering::Relaxed) + 1;
                    if worth_logging(n) {
                        warn!(%key, source = %message.source, cause = %rejection, count = n, "refused a detection batch");
                    }
                }
            },
        }
    }
    let overflowed = inbox.overflowed();
    if overflowed > 0 {
        warn!(
            overflowed,
            "detection samples dropped because the tracker fell behind"
        );
    }
    Ok(())
}
