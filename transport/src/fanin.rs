//! [`FanIn`]: many subscriptions into one channel, the reader tasks owned by it.
//!
//! The agent, the simulator and the launcher each subscribe to one stream per robot (and a few
//! others) and handle everything in one loop. A `FanIn` forwards each subscription into a
//! bounded channel, so that nothing is left running once the `FanIn` is dropped. A zenoh
//! stream goes through a task of its own [`JoinSet`]; a hot stream (tracks, robot states) has
//! no task: both its halves (the process's shared-memory reader and the zenoh callback) put
//! its messages straight into the channel, which saves a task wake-up per message.
//!
//! Robot states on this host come from the state board, which wakes nobody: the owner of a
//! `FanIn` calls [`FanIn::pull`] when it needs them (an agent at each tick), and the process's
//! reader thread drains the board at its own wake-ups and sweeps.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use proto::msg::{Message, RobotState};
use tokio::sync::mpsc;
use tokio::task::JoinSet;
use tracing::warn;

use crate::bus::hot::{Received, Sink};
use crate::bus::stream::{Inbox, Incoming};
use crate::bus::wake::Pull;
use crate::shm::HotMessage;
use crate::{Bus, StateInterest, TransportError};

/// Many subscriptions read as one stream of `T`.
pub struct FanIn<T> {
    tx: mpsc::Sender<T>,
    rx: mpsc::Receiver<T>,
    readers: JoinSet<()>,
    /// The zenoh halves of the hot streams delivered straight into `tx`, with no task between;
    /// their shared-memory halves stop with `stopped`.
    direct: Vec<crate::bus::hot::ZenohHalf>,
    stopped: Arc<AtomicBool>,
    /// The refusal counters of the hot subscriptions.
    refused: Vec<Arc<AtomicU64>>,
    /// The state boards read, drained by [`FanIn::pull`].
    pulls: Vec<Pull>,
    /// The zenoh subscriptions delivered straight into `tx` ([`FanIn::add_subscription`]).
    subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
}

impl<T> std::fmt::Debug for FanIn<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FanIn")
            .field("readers", &self.readers.len())
            .finish()
    }
}

impl<T: Send + 'static> FanIn<T> {
    /// An empty fan-in whose channel holds `capacity` items. Call inside a tokio runtime.
    pub fn new(capacity: usize) -> FanIn<T> {
        let (tx, rx) = mpsc::channel(capacity.max(1));
        FanIn {
            tx,
            rx,
            readers: JoinSet::new(),
            direct: Vec::new(),
            stopped: Arc::new(AtomicBool::new(false)),
            refused: Vec::new(),
            pulls: Vec::new(),
            subscribers: Vec::new(),
        }
    }

    /// Forwards every sample of a zenoh subscription, well-formed or not, wrapped by `wrap`.
    pub fn add_inbox<M: Send + 'static>(
        &mut self,
        mut inbox: Inbox<M>,
        wrap: fn(Incoming<M>) -> T,
    ) {
        let tx = self.tx.clone();
        self.readers.spawn(async move {
            while let Some(incoming) = inbox.recv().await {
                if tx.send(wrap(incoming)).await.is_err() {
                    break;
                }
            }
        });
    }

    /// Forwards every sample on `key` (wildcards allowed), well-formed or not, wrapped by
    /// `wrap`, straight from zenoh's receiving thread into the channel: no task between, so
    /// the owner wakes once for it. A sample that finds the channel full is dropped (and
    /// logged).
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn add_subscription<M: Message + Send + 'static>(
        &mut self,
        bus: &Bus,
        key: &str,
        wrap: fn(Incoming<M>) -> T,
    ) -> Result<(), TransportError> {
        let tx = self.tx.clone();
        let stopped = self.stopped.clone();
        let subscriber = bus
            .subscribe_with(key, move |incoming| {
                if !stopped.load(Ordering::Relaxed) && tx.try_send(wrap(incoming)).is_err() {
                    warn!("fan-in full; a sample dropped");
                }
            })
            .await?;
        self.subscribers.push(subscriber);
        Ok(())
    }

    /// The next item, in arrival order. It never ends while the `FanIn` lives, even with no
    /// subscription left.
    pub async fn recv(&mut self) -> Option<T> {
        self.rx.recv().await
    }

    /// The next item if one is waiting.
    pub fn try_recv(&mut self) -> Option<T> {
        self.rx.try_recv().ok()
    }

    /// Moves the robot states waiting on this host's state board into the channel now (the
    /// board wakes nobody; without a call they come at the process's next shared-memory
    /// wake-up or sweep, within 50 ms).
    pub fn pull(&self) {
        for pull in &self.pulls {
            pull.now();
        }
    }

    /// Samples the hot subscriptions refused so far (undecodable, another version, bad
    /// values); the zenoh ones hand theirs over as [`Incoming::Malformed`].
    pub fn refused(&self) -> u64 {
        self.refused.iter().map(|c| c.load(Ordering::Relaxed)).sum()
    }

    /// Stops the readers; items already queued can still be taken with [`FanIn::try_recv`].
    pub fn stop(&mut self) {
        self.readers.abort_all();
        self.stopped.store(true, Ordering::Relaxed);
        self.direct.clear();
        self.pulls.clear();
        self.subscribers.clear();
    }

    /// Subscribes to the hot state stream of each robot of `ids` and forwards them wrapped by
    /// `wrap`.
    ///
    /// # Errors
    /// A bad robot id, or a subscription that cannot be made.
    pub async fn add_robot_states<'a>(
        &mut self,
        bus: &Bus,
        ids: impl IntoIterator<Item = &'a str>,
        wrap: fn(RobotState) -> T,
    ) -> Result<(), TransportError> {
        self.robot_states(bus, ids, wrap, true).await
    }

    /// The states of the robots `ids` from this host's state board alone, for a reader that
    /// knows their publishers are on this host with shared memory (the agents one launcher
    /// starts): with no zenoh subscription the router sends it none of the zenoh copies,
    /// which it would only drop. With an `interest`, only the states it takes (see
    /// [`StateInterest`]). Without a board to read, through both sides as
    /// [`FanIn::add_robot_states`] (every state), with a warning.
    ///
    /// # Errors
    /// A bad robot id, or a subscription that cannot be made.
    pub async fn add_board_robot_states<'a>(
        &mut self,
        bus: &Bus,
        ids: impl IntoIterator<Item = &'a str>,
        wrap: fn(RobotState) -> T,
        interest: Option<Arc<StateInterest>>,
    ) -> Result<(), TransportError> {
        let ids: Vec<&str> = ids.into_iter().collect();
        let refused = Arc::new(AtomicU64::new(0));
        let sink = self.sink(wrap);
        if let Some(pull) = bus.board_states_into(&ids, sink, refused.clone(), interest)? {
            self.refused.push(refused);
            self.pulls.push(pull);
            return Ok(());
        }
        warn!("no state board to read: the robots' states through zenoh");
        self.robot_states(bus, ids, wrap, true).await
    }

    /// As [`FanIn::add_robot_states`], through zenoh alone ([`Bus::hot_observer`]): for an
    /// observer that must see every state, such as a recorder.
    ///
    /// # Errors
    /// A bad robot id, or a subscription that cannot be made.
    pub async fn observe_robot_states<'a>(
        &mut self,
        bus: &Bus,
        ids: impl IntoIterator<Item = &'a str>,
        wrap: fn(RobotState) -> T,
    ) -> Result<(), TransportError> {
        self.robot_states(bus, ids, wrap, false).await
    }

    async fn robot_states<'a>(
        &mut self,
        bus: &Bus,
        ids: impl IntoIterator<Item = &'a str>,
        wrap: fn(RobotState) -> T,
        use_shm: bool,
    ) -> Result<(), TransportError> {
        let ids: Vec<&str> = ids.into_iter().collect();
        let refused = Arc::new(AtomicU64::new(0));
        self.refused.push(refused.clone());
        let sink = self.sink(wrap);
        let half = bus.robot_states_into(&ids, use_shm, sink, refused).await?;
        self.pulls.extend(half.pull.clone());
        self.direct.push(half);
        Ok(())
    }

    /// The channel as the sink of one kind of hot stream, each message wrapped by `wrap`.
    fn sink<M: HotMessage>(&self, wrap: fn(M) -> T) -> Arc<dyn Sink<M>> {
        Arc::new(Wrapped {
            tx: self.tx.clone(),
            wrap,
            stopped: self.stopped.clone(),
        })
    }

    /// Forwards every message of the hot stream on `key` (shared memory for an exact key on
    /// this host, zenoh otherwise, each sample once), wrapped by `wrap`.
    ///
    /// # Errors
    /// A subscription that cannot be made.
    pub async fn add_hot_stream<M: HotMessage>(
        &mut self,
        bus: &Bus,
        key: &str,
        wrap: fn(M) -> T,
    ) -> Result<(), TransportError> {
        self.hot_stream(bus, key, wrap, true).await
    }

    /// As [`FanIn::add_hot_stream`], through zenoh alone ([`Bus::hot_observer`]).
    ///
    /// # Errors
    /// A subscription that cannot be made.
    pub async fn observe_hot_stream<M: HotMessage>(
        &mut self,
        bus: &Bus,
        key: &str,
        wrap: fn(M) -> T,
    ) -> Result<(), TransportError> {
        self.hot_stream(bus, key, wrap, false).await
    }

    /// Delivers the hot stream on `key` straight into the channel, from both halves.
    async fn hot_stream<M: HotMessage>(
        &mut self,
        bus: &Bus,
        key: &str,
        wrap: fn(M) -> T,
        use_shm: bool,
    ) -> Result<(), TransportError> {
        let refused = Arc::new(AtomicU64::new(0));
        self.refused.push(refused.clone());
        let sink = self.sink(wrap);
        self.direct
            .push(bus.hot_into(key, use_shm, sink, refused).await?);
        Ok(())
    }
}

/// A fan-in's channel as the sink of one kind of hot stream: messages wrapped on the way in.
struct Wrapped<M, T> {
    tx: mpsc::Sender<T>,
    wrap: fn(M) -> T,
    stopped: Arc<AtomicBool>,
}

impl<M: Send + 'static, T: Send + 'static> Sink<M> for Wrapped<M, T> {
    fn deliver(&self, received: Received<M>) {
        if self.stopped.load(Ordering::Relaxed) {
            return;
        }
        if self.tx.try_send((self.wrap)(received.message)).is_err() {
            tracing::debug!("fan-in full; sample dropped");
        }
    }

    fn closed(&self) -> bool {
        self.stopped.load(Ordering::Relaxed) || self.tx.is_closed()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[tokio::test]
    async fn an_empty_fan_in_stays_open_and_stops_its_readers() {
        let mut fan = FanIn::<u32>::new(4);
        assert!(fan.try_recv().is_none());
        let tx = fan.tx.clone();
        tx.send(3).await.expect("open");
        assert_eq!(fan.recv().await, Some(3));
        fan.readers.spawn(std::future::pending());
        fan.stop();
        while fan.readers.join_next().await.is_some() {}
        assert!(fan.readers.is_empty());
    }
}
