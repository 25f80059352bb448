//! The fleet clock of a live run (`--no-sim`): UNIX seconds, one tick per step, published by
//! the launcher while the run goes.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use proto::msg::{Clock, PROTOCOL_VERSION};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use transport::{Bus, TransportError};

/// A running live clock; [`LiveClock::stop`] ends it.
#[derive(Debug)]
pub struct LiveClock {
    stop: CancellationToken,
    task: JoinHandle<()>,
}

/// Seconds since the UNIX epoch.
pub fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The `tick`-th tick, stamped `stamp`.
fn tick(tick: u64, stamp: f64) -> Clock {
    Clock {
        version: PROTOCOL_VERSION,
        tick,
        stamp,
    }
}

impl LiveClock {
    /// Starts ticking every `step` seconds on `bus`'s clock key, until stopped or `shutdown`.
    ///
    /// # Errors
    /// The publisher cannot be declared.
    pub async fn start(
        bus: &Bus,
        step: f64,
        shutdown: &CancellationToken,
    ) -> Result<LiveClock, TransportError> {
        let clock = bus.publisher::<Clock>(&bus.keys().clock()).await?;
        let stop = shutdown.child_token();
        let guard = stop.clone();
        let task = tokio::spawn(async move {
            let mut interval = tokio::time::interval(Duration::from_secs_f64(step));
            interval.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
            for n in 0u64.. {
                tokio::select! {
                    _ = guard.cancelled() => break,
                    _ = interval.tick() => {}
                }
                if clock.put(&tick(n, unix_now())).await.is_err() {
                    break;
                }
            }
        });
        Ok(LiveClock { stop, task })
    }

    /// Stops the clock and waits for its task.
    pub async fn stop(self) {
        self.stop.cancel();
        let _ = self.task.await;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_count_up_on_unix_time() {
        let t = tick(3, unix_now());
        assert_eq!(t.tick, 3);
        assert!(t.stamp > 1.7e9, "UNIX seconds");
    }
}
