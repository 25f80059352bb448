//! `fleet replay`: a recording's messages back on the bus, at their recorded pace.
//!
//! Each message of an MCAP file written by [`crate::recording::mcap`] is published again on its
//! key, in its recorded encoding (JSON), `rate` times as fast as it was received (its log
//! times), optionally in another namespace (`fleet/<recorded>/…` becomes `fleet/<ns>/…`) and
//! only for the keys a key expression selects. A cut file (a recorder killed) replays up to its
//! last whole chunk. Playing starts once something subscribes to one of the keys (a tracker
//! fed recorded detections, a recorder), or after `wait` in any case, so that what is played
//! is not lost before its consumer is there.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use proto::codec::WireEncoding;
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use transport::{Bus, RawPublisher, key_matches};

use crate::FleetError;

/// How long the session stays open after the last message, for zenoh's queue to empty.
const LINGER: Duration = Duration::from_secs(1);

/// What to replay, and how.
#[derive(Clone, Debug)]
pub struct ReplayOptions {
    /// The MCAP file.
    pub file: PathBuf,
    /// The namespace to publish in (default: the recorded one).
    pub namespace: Option<String>,
    /// Speed-up: 2 plays twice as fast as recorded.
    pub rate: f64,
    /// Only the recorded keys this key expression matches.
    pub keys: Option<String>,
    /// Play again from the start when done, until stopped.
    pub looped: bool,
    /// The longest wait for a subscriber before playing anyway.
    pub wait: Duration,
}

/// What a replay did.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct ReplayStats {
    /// Messages published.
    pub messages: u64,
    /// Times the file was played through.
    pub rounds: u64,
}

/// A recorded message: its key (as recorded), log time and payload.
struct Recorded {
    key: String,
    log_time: u64,
    data: Vec<u8>,
}

/// The messages of `file` whose keys `keys` matches, in file order, and whether the file was
/// read to its end (`false`: cut, read to its last whole chunk).
fn read(file: &Path, keys: Option<&str>) -> Result<(Vec<Recorded>, bool), FleetError> {
    let bytes = std::fs::read(file).map_err(|e| FleetError::io(file, e))?;
    let bad = |message: String| FleetError::Recording {
        path: file.to_owned(),
        message,
    };
    let options = mcap::read::Options::IgnoreEndMagic.into();
    let stream =
        mcap::MessageStream::new_with_options(&bytes, options).map_err(|e| bad(e.to_string()))?;
    let mut out = Vec::new();
    for m in stream {
        match m {
            Ok(m) => {
                if m.channel.message_encoding != "json" {
                    continue;
                }
                if keys.is_some_and(|expr| !key_matches(expr, &m.channel.topic)) {
                    continue;
                }
                out.push(Recorded {
                    key: m.channel.topic.clone(),
                    log_time: m.log_time,
                    data: m.data.into_owned(),
                });
            }
            Err(e) if out.is_empty() => return Err(bad(e.to_string())),
            Err(e) => {
                warn!(file = %file.display(), error = %e, "the file is cut; replaying up to there");
                return Ok((out, false));
            }
        }
    }
    Ok((out, true))
}

/// `fleet/<recorded>/rest` in namespace `ns`, or as recorded.
fn rename(key: &str, ns: Option<&str>) -> String {
    match (
        ns,
        key.strip_prefix("fleet/").and_then(|r| r.split_once('/')),
    ) {
        (Some(ns), Some((_, rest))) => format!("fleet/{ns}/{rest}"),
        _ => key.to_owned(),
    }
}

/// Replays `options.file` on `bus` until it is played (or, looped, until `stop`).
///
/// # Errors
/// The file cannot be read or is no MCAP file, or a publisher cannot be declared.
pub async fn replay(
    bus: &Bus,
    options: &ReplayOptions,
    stop: CancellationToken,
) -> Result<ReplayStats, FleetError> {
    let (messages, whole) = read(&options.file, options.keys.as_deref())?;
    let mut publishers: HashMap<String, RawPublisher> = HashMap::new();
    let mut keys = Vec::with_capacity(messages.len());
    for m in &messages {
        let key = rename(&m.key, options.namespace.as_deref());
        if !publishers.contains_key(&key) {
            publishers.insert(key.clone(), bus.raw_publisher(&key).await?);
        }
        keys.push(key);
    }
    info!(
        file = %options.file.display(),
        messages = messages.len(),
        keys = publishers.len(),
        whole,
        "replaying"
    );
    let until = Instant::now() + options.wait;
    loop {
        let mut any = false;
        for p in publishers.values() {
            any |= p.matched().await;
        }
        if any || Instant::now() >= until || stop.is_cancelled() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let mut stats = ReplayStats::default();
    let rate = if options.rate.is_finite() && options.rate > 0.0 {
        options.rate
    } else {
        1.0
    };
    'rounds: loop {
        let (start, first) = (Instant::now(), messages.first().map_or(0, |m| m.log_time));
        for (m, key) in messages.iter().zip(&keys) {
            let offset = m.log_time.saturating_sub(first) as f64 / 1e9 / rate;
            tokio::select! {
                _ = stop.cancelled() => break 'rounds,
                _ = tokio::time::sleep_until(start + Duration::from_secs_f64(offset)) => {}
            }
            if let Some(p) = publishers.get(key) {
                p.put(m.data.clone(), WireEncoding::Json).await?;
                stats.messages += 1;
            }
        }
        stats.rounds += 1;
        if !options.looped || messages.is_empty() {
            break;
        }
    }
    // zenoh sends from a queue, and closing the session drops what is still in it: the last
    // messages get a moment to leave before the caller closes the bus.
    tokio::select! {
        _ = stop.cancelled() => {}
        _ = tokio::time::sleep(LINGER) => {}
    }
    info!(
        messages = stats.messages,
        rounds = stats.rounds,
        "replay done"
    );
    Ok(stats)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_move_to_the_namespace_asked() {
        assert_eq!(
            rename("fleet/a-1/robots/r1/state", Some("b")),
            "fleet/b/robots/r1/state"
        );
        assert_eq!(rename("fleet/a-1/clock", None), "fleet/a-1/clock");
        assert_eq!(rename("other/x", Some("b")), "other/x");
    }
}
