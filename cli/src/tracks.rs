//! The `fleet-bus` tool's two commands: publishing track batches stamped with their send time,
//! and listening to them (the latency each took, whether it came through shared memory).

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Result;
use proto::keys::Role;
use proto::msg::{PROTOCOL_VERSION, Track, TrackBatch};
use tokio_util::sync::CancellationToken;
use transport::Bus;

/// How `publish` sends: batch i has stamp i, and its first track's id is the send time in
/// nanoseconds since the Unix epoch.
#[derive(Clone, Debug)]
pub struct Publish {
    /// Batches to publish (0: until shutdown).
    pub count: u64,
    /// Pause between batches.
    pub interval: Duration,
    /// Tracks per batch.
    pub tracks: usize,
    /// Wait until a client with this id is alive before publishing.
    pub after: Option<String>,
    /// This process's id in its liveliness token.
    pub id: String,
}

/// How `listen` listens.
#[derive(Clone, Debug)]
pub struct Listen {
    /// Stop after this many batches.
    pub count: u64,
    /// Stop after this long.
    pub timeout: Duration,
    /// Print each whole batch (the TrackBatch JSON) instead of the latency line.
    pub full: bool,
    /// This process's id in its liveliness token.
    pub id: String,
}

/// Publishes track batches on the bus's tracks key as `how` says, until done or `shutdown`.
///
/// # Errors
/// The bus fails, or the client `how.after` does not appear within 30 s.
pub async fn publish(bus: &Bus, how: Publish, shutdown: &CancellationToken) -> Result<()> {
    let publisher = bus
        .hot_publisher::<TrackBatch>(&bus.keys().tracks())
        .await?;
    let _token = bus.announce(Role::Client, &how.id).await?;
    if let Some(id) = &how.after {
        wait_for_client(bus, id).await?;
    }
    let mut i = 0u64;
    while (how.count == 0 || i < how.count) && !shutdown.is_cancelled() {
        let batch = TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: i as f64,
            tracks: (0..how.tracks)
                .map(|k| Track {
                    id: if k == 0 { now_ns() } else { k as u64 },
                    position: [k as f64, i as f64],
                    velocity: [1.0, 0.0],
                    radius: 1.0,
                    covariance: None,
                })
                .collect(),
        };
        publisher.publish(&batch).await?;
        i += 1;
        if !how.interval.is_zero() {
            tokio::select! {
                _ = tokio::time::sleep(how.interval) => {}
                _ = shutdown.cancelled() => {}
            }
        }
    }
    // Let the last samples leave before the session closes.
    tokio::time::sleep(Duration::from_millis(200)).await;
    Ok(())
}

/// Prints each track batch received, up to `how.count` or for `how.timeout`, as a JSON line:
/// the whole batch when `how.full`, else its stamp, whether it came through shared memory,
/// its track count and its latency in microseconds.
///
/// # Errors
/// The bus fails.
pub async fn listen(bus: &Bus, how: Listen, shutdown: &CancellationToken) -> Result<()> {
    let Listen {
        count,
        timeout,
        full,
        id,
    } = how;
    let mut subscriber = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await?;
    let _token = bus.announce(Role::Client, &id).await?;
    let until = tokio::time::Instant::now() + timeout;
    let mut n = 0;
    while n < count {
        let received = tokio::select! {
            r = tokio::time::timeout_at(until, subscriber.recv()) => r,
            _ = shutdown.cancelled() => break,
        };
        let Ok(Some(r)) = received else {
            break;
        };
        if full {
            println!("{}", serde_json::to_string(&r.message)?);
        } else {
            let sent = r.message.tracks.first().map(|t| t.id).unwrap_or(0);
            let latency_us = now_ns().saturating_sub(sent) as f64 / 1e3;
            println!(
                "{{\"stamp\":{},\"via_shm\":{},\"tracks\":{},\"latency_us\":{latency_us:.2}}}",
                r.message.stamp,
                r.via_shm,
                r.message.tracks.len()
            );
        }
        n += 1;
    }
    Ok(())
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

async fn wait_for_client(bus: &Bus, id: &str) -> Result<()> {
    let until = tokio::time::Instant::now() + Duration::from_secs(30);
    loop {
        if bus.alive(Role::Client).await?.iter().any(|c| c == id) {
            return Ok(());
        }
        anyhow::ensure!(
            tokio::time::Instant::now() < until,
            "client `{id}` did not appear within 30 s"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}
