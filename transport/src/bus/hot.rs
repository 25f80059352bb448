//! Hot streams between processes on one host: iceoryx2 zero-copy shared memory beside zenoh.
//!
//! A [`HotPublisher`] writes each message twice: into an iceoryx2 publish-subscribe service
//! (a `#[repr(C)]` sample, service name = the key expression; for robot states the namespace's
//! one *state board*, `fleet/<ns>/shm-states`) for subscribers on this host,
//! woken through the namespace's one event service (one reader thread per process; the state
//! board wakes nobody, its readers drain it when they need it: see [`crate::bus::wake`]), and
//! onto zenoh for everybody else, with an attachment that says who sent it: the sender's *host*
//! (see [`host_id`]), whether it also went through shared memory, and which service. A
//! [`HotSubscriber`] reads
//! iceoryx2 samples and zenoh samples and drops a zenoh sample when it came from its own host
//! *and* was also sent through a shared-memory service *that it reads itself*: that sample
//! already arrived, or will, zero-copy. Every other zenoh sample is delivered. So no sample is
//! seen twice, and a process with iceoryx2 off (`--no-shm`) on the same host still gets
//! everything through zenoh.

use std::collections::HashSet;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use proto::codec::{self, WireEncoding};
use proto::msg::RobotState;
use tokio::sync::mpsc;
use tracing::{debug, warn};

use crate::bus::wake::{Drain, Pull, Stream, Waker, event_of};
use crate::ipc::{S, shm_err};
use crate::shm::{
    BoardSeat, HotMessage, PortFactoryPubSub, RobotStateSample, attachment, host_id,
    parse_attachment, receive, stream_id,
};
use crate::wire;
use crate::{Bus, StateInterest, TransportError, zenoh_err};

/// The iceoryx2 side of a [`HotPublisher`]: the publisher (its own, or its process's one on
/// the state board), the process's notifier that wakes readers, the stream's event id (none
/// on the state board, which wakes nobody) and the service's id for the attachment.
struct ShmPublisher<M: HotMessage> {
    publisher: Arc<Publisher<S, M::Sample, ()>>,
    waker: Arc<Waker>,
    event: Option<usize>,
    stream: u64,
    /// Its robot's seat on the state board, freed when it goes.
    _seat: Option<BoardSeat>,
}

/// Publishes one hot stream: iceoryx2 for this host, zenoh for the rest.
pub struct HotPublisher<M: HotMessage> {
    zenoh: zenoh::pubsub::Publisher<'static>,
    shm: Option<ShmPublisher<M>>,
    encoding: WireEncoding,
    host: u64,
}

impl<M: HotMessage> HotPublisher<M> {
    /// Publishes `message`.
    ///
    /// # Errors
    /// Encoding or zenoh failures; a shared-memory failure is logged and the sample still goes
    /// out through zenoh.
    pub async fn publish(&self, message: &M) -> Result<(), TransportError> {
        let mut via_shm = false;
        if let (Some(shm), Some(sample)) = (&self.shm, message.to_sample()) {
            match shm.publisher.loan_uninit() {
                Ok(slot) => match slot.write_payload(sample).send() {
                    Ok(_) => {
                        via_shm = true;
                        if let Some(event) = shm.event {
                            shm.waker.wake(event);
                        }
                    }
                    Err(e) => warn!(cause = ?e, "iceoryx2 send failed; zenoh only"),
                },
                Err(e) => warn!(cause = ?e, "iceoryx2 loan failed; zenoh only"),
            }
        }
        let payload = codec::encode(message, self.encoding)?;
        self.zenoh
            .put(payload)
            .encoding(wire::encoding(self.encoding))
            .attachment(attachment(
                self.host,
                via_shm,
                self.shm.as_ref().map_or(0, |s| s.stream),
            ))
            .await
            .map_err(zenoh_err("put"))
    }
}

/// Holds back the shared-memory wake-ups of this process's hot publishers while it lives
/// ([`Bus::hold_wakeups`]); when the last hold goes, each stream that published is woken once.
#[must_use = "the wake-ups are sent when the hold is dropped"]
pub struct WakeHold(Option<Arc<Waker>>);

impl Drop for WakeHold {
    fn drop(&mut self) {
        if let Some(waker) = self.0.take() {
            waker.release();
        }
    }
}

/// Receives one hot stream from both sides, each sample once.
///
/// Dropping it closes its channel: the process's reader thread lets its iceoryx2 subscriber go
/// the next time it looks at the stream (a wake-up of it, or a sweep: within 500 ms), and at the
/// latest when the [`Bus`] closes.
pub struct HotSubscriber<M: HotMessage> {
    rx: mpsc::Receiver<Received<M>>,
    refused: Arc<AtomicU64>,
    zenoh: ZenohHalf,
}

/// The zenoh half of a hot stream: its subscriber, and the exact keys it reads declared to
/// the session (see [`Bus::declare_keys`]), both let go when it is dropped; and the way to
/// drain its shared-memory half now, for the state board, which wakes nobody.
pub(crate) struct ZenohHalf {
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _keys: Vec<zenoh::key_expr::KeyExpr<'static>>,
    pub(crate) pull: Option<Pull>,
}

/// How often a [`HotSubscriber`] of robot states looks at the state board while it waits.
pub const BOARD_POLL: std::time::Duration = std::time::Duration::from_millis(5);

/// A message and the way it came.
#[derive(Clone, Debug)]
pub struct Received<M> {
    /// The message.
    pub message: M,
    /// True when it came through iceoryx2, false through zenoh.
    pub via_shm: bool,
}

impl<M: HotMessage> HotSubscriber<M> {
    /// The next message; `None` when the subscriber is closed. A subscriber of robot states
    /// looks at the state board (which wakes nobody) every [`BOARD_POLL`] while it waits.
    pub async fn recv(&mut self) -> Option<Received<M>> {
        let Some(pull) = self.zenoh.pull.clone() else {
            return self.rx.recv().await;
        };
        loop {
            pull.now();
            if let Ok(received) = self.rx.try_recv() {
                return Some(received);
            }
            tokio::select! {
                received = self.rx.recv() => return received,
                _ = tokio::time::sleep(BOARD_POLL) => {}
            }
        }
    }

    /// The counter of samples refused so far (undecodable, another version, bad values),
    /// shared with the readers.
    pub fn refused(&self) -> Arc<AtomicU64> {
        self.refused.clone()
    }

    /// A subscriber whose halves `start` makes, given the sink of its channel and its
    /// refusal counter.
    async fn made_by<F>(
        start: impl FnOnce(Arc<dyn Sink<M>>, Arc<AtomicU64>) -> F,
    ) -> Result<Self, TransportError>
    where
        F: std::future::Future<Output = Result<ZenohHalf, TransportError>>,
    {
        let (tx, rx) = mpsc::channel::<Received<M>>(1024);
        let refused = Arc::new(AtomicU64::new(0));
        let zenoh = start(Arc::new(tx), refused.clone()).await?;
        Ok(HotSubscriber { rx, refused, zenoh })
    }
}

/// A shared-memory-only reader of one hot stream that the caller polls: no reader thread, no
/// channel, no wake-up. For a control loop that runs its own cadence (or spins) on a host
/// where the publisher is local. Samples from other hosts do not come this way; pair it with
/// a [`HotSubscriber`] for those, or use a [`HotSubscriber`] alone.
pub struct HotPoller<M: HotMessage> {
    subscriber: Subscriber<S, M::Sample, ()>,
    key: String,
    refused: AtomicU64,
}

impl<M: HotMessage> HotPoller<M> {
    /// The next local sample, if one is waiting; malformed and other-version samples are
    /// logged and skipped.
    pub fn try_recv(&self) -> Option<M> {
        receive::<M>(&self.subscriber, &self.key, &self.refused, |_| true)
    }

    /// Samples refused so far (another version, malformed, bad values).
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }
}

impl Bus {
    /// Whether this bus moves hot streams through iceoryx2.
    pub fn shm_enabled(&self) -> bool {
        self.shm().is_some()
    }

    /// Holds back the shared-memory wake-ups of this process's hot publishers until the
    /// returned guard goes: for a burst, such as the states of every robot an agent drives in
    /// one tick, so that each reader wakes once for all of it. Samples are written at once; only
    /// the notifications wait. With shared memory off it does nothing.
    pub fn hold_wakeups(&self) -> WakeHold {
        let waker = self.shm().and_then(|shm| shm.waker().ok());
        if let Some(w) = &waker {
            w.hold();
        }
        WakeHold(waker)
    }

    /// A publisher of the hot stream on `key`.
    ///
    /// # Errors
    /// zenoh or iceoryx2 failures.
    pub async fn hot_publisher<M: HotMessage>(
        &self,
        key: &str,
    ) -> Result<HotPublisher<M>, TransportError> {
        let shm = match self.shm() {
            Some(shm) => {
                let publisher = shm
                    .pubsub::<M::Sample>(key)?
                    .publisher_builder()
                    .max_loaned_samples(4)
                    .create()
                    .map_err(|e| shm_err("publisher")(format!("{e:?}")))?;
                Some(ShmPublisher {
                    publisher: Arc::new(publisher),
                    waker: shm.waker()?,
                    event: Some(event_of(key)),
                    stream: stream_id(key),
                    _seat: None,
                })
            }
            None => None,
        };
        self.hot_publisher_with(key, shm).await
    }

    /// The publisher of robot `id`'s states: zenoh on `robots/<id>/state`, and this host
    /// through the state board (`fleet/<ns>/shm-states`), one iceoryx2 publisher per
    /// process for all its robots.
    ///
    /// # Errors
    /// A bad id, zenoh or iceoryx2 failures.
    pub async fn robot_state_publisher(
        &self,
        id: &str,
    ) -> Result<HotPublisher<RobotState>, TransportError> {
        let key = self.keys().robot_state(id)?;
        let shm = match self.shm().map(|shm| (shm, shm.board_seat())) {
            Some((shm, Ok(Some((publisher, seat))))) => Some(ShmPublisher {
                publisher,
                waker: shm.waker()?,
                event: None,
                stream: stream_id(shm.board_name()),
                _seat: Some(seat),
            }),
            Some((_, Ok(None))) => {
                warn!(robot = %id, "more robots in this process than --shm-burst: its states go through zenoh only");
                None
            }
            Some((_, Err(e))) => {
                warn!(robot = %id, cause = %e, "no state board (another --shm-burst?): its states go through zenoh only");
                None
            }
            None => None,
        };
        self.hot_publisher_with(&key, shm).await
    }

    async fn hot_publisher_with<M: HotMessage>(
        &self,
        key: &str,
        shm: Option<ShmPublisher<M>>,
    ) -> Result<HotPublisher<M>, TransportError> {
        let zenoh = self
            .session()
            .declare_publisher(key.to_owned())
            .await
            .map_err(zenoh_err("publisher"))?;
        Ok(HotPublisher {
            zenoh,
            shm,
            encoding: self.encoding(),
            host: host_id(),
        })
    }

    /// A polled shared-memory reader of the hot stream on `key` (an exact key).
    ///
    /// # Errors
    /// [`TransportError::Shm`]-like failures, or shared memory is off on this bus.
    pub fn hot_poller<M: HotMessage>(&self, key: &str) -> Result<HotPoller<M>, TransportError> {
        let shm = self
            .shm()
            .ok_or_else(|| shm_err("poller")("shared memory is off on this bus".into()))?;
        let subscriber = shm
            .pubsub::<M::Sample>(key)?
            .subscriber_builder()
            .create()
            .map_err(|e| shm_err("subscriber")(format!("{e:?}")))?;
        Ok(HotPoller {
            subscriber,
            key: key.to_owned(),
            refused: AtomicU64::new(0),
        })
    }

    /// A subscriber of the hot stream on `key` (wildcards allowed for zenoh; shared memory is
    /// read only for an exact key).
    ///
    /// # Errors
    /// zenoh or iceoryx2 failures.
    pub async fn hot_subscriber<M: HotMessage>(
        &self,
        key: &str,
    ) -> Result<HotSubscriber<M>, TransportError> {
        self.hot_subscriber_on(key, true).await
    }

    /// A subscriber of the hot stream on `key` through zenoh alone, for an observer that
    /// nothing waits for, such as the launcher's recorder. iceoryx2 keeps 16 samples per
    /// subscriber and overwrites the oldest when a reader falls behind (a loaded host), while
    /// zenoh queues far more: an observer that must see every sample reads zenoh.
    ///
    /// # Errors
    /// zenoh failures.
    pub async fn hot_observer<M: HotMessage>(
        &self,
        key: &str,
    ) -> Result<HotSubscriber<M>, TransportError> {
        self.hot_subscriber_on(key, false).await
    }

    /// A subscriber of the states of the robots `ids`: this host's through the state board,
    /// the others' through zenoh, each state once.
    ///
    /// # Errors
    /// A bad robot id, zenoh or iceoryx2 failures.
    pub async fn robot_states_subscriber(
        &self,
        ids: &[&str],
    ) -> Result<HotSubscriber<RobotState>, TransportError> {
        HotSubscriber::made_by(|sink, refused| self.robot_states_into(ids, true, sink, refused))
            .await
    }

    async fn hot_subscriber_on<M: HotMessage>(
        &self,
        key: &str,
        use_shm: bool,
    ) -> Result<HotSubscriber<M>, TransportError> {
        HotSubscriber::made_by(|sink, refused| self.hot_into(key, use_shm, sink, refused)).await
    }

    /// Delivers the hot stream on `key` into `sink` from both sides (shared memory only when
    /// `use_shm` and `key` is exact), each sample once; samples refused are counted in
    /// `refused`. The stream lasts as long as the returned zenoh subscriber and the sink is
    /// open.
    pub(crate) async fn hot_into<M: HotMessage>(
        &self,
        key: &str,
        use_shm: bool,
        sink: Arc<dyn Sink<M>>,
        refused: Arc<AtomicU64>,
    ) -> Result<ZenohHalf, TransportError> {
        let exact = !key.contains('*');
        let local = match self.shm() {
            Some(shm) if exact && use_shm => {
                let service = shm.pubsub::<M::Sample>(key)?;
                self.shm_into(service, key, None, &sink, &refused, false)?;
                Some(stream_id(key))
            }
            _ => None,
        };
        let subscriber = self.zenoh_into(key, None, local, sink, refused).await?;
        Ok(ZenohHalf {
            _subscriber: subscriber,
            _keys: Vec::new(),
            pull: None,
        })
    }

    /// The states of the robots `ids` into `sink`, each once: this host's from the state
    /// board (when `use_shm`), the rest through one zenoh subscriber on every robot's state
    /// (a zenoh session matches every sample it receives against each of its subscribers, so
    /// one per robot cost an agent N² matches a tick), both keeping the robots of `ids` only.
    pub(crate) async fn robot_states_into(
        &self,
        ids: &[&str],
        use_shm: bool,
        sink: Arc<dyn Sink<RobotState>>,
        refused: Arc<AtomicU64>,
    ) -> Result<ZenohHalf, TransportError> {
        let keys = ids
            .iter()
            .map(|id| self.keys().robot_state(id))
            .collect::<Result<HashSet<_>, _>>()?;
        let pull = match use_shm {
            true => self.board_states_into(ids, sink.clone(), refused.clone(), None)?,
            false => None,
        };
        let local = pull
            .as_ref()
            .and(self.shm())
            .map(|shm| stream_id(shm.board_name()));
        let declared = self.declare_keys(keys.iter().map(String::as_str)).await?;
        let all = self.keys().all_robot_states();
        let subscriber = self
            .zenoh_into(&all, Some(keys), local, sink, refused)
            .await?;
        Ok(ZenohHalf {
            _subscriber: subscriber,
            _keys: declared,
            pull,
        })
    }

    /// The states of the robots `ids` into `sink` from this host's state board alone, for a
    /// reader that knows their publishers are on this host with shared memory (the agents a
    /// launcher starts): no zenoh subscription, so the router sends it none of the zenoh
    /// copies, which it would only drop. The board wakes nobody: the reader drains it with
    /// the returned [`Pull`] when it needs the states (and the reader thread at its wake-ups
    /// and sweeps). `None` (and nothing started) when there is no board to read: shared
    /// memory off, or a board that cannot be opened.
    pub(crate) fn board_states_into(
        &self,
        ids: &[&str],
        sink: Arc<dyn Sink<RobotState>>,
        refused: Arc<AtomicU64>,
        interest: Option<Arc<StateInterest>>,
    ) -> Result<Option<Pull>, TransportError> {
        let Some(shm) = self.shm() else {
            return Ok(None);
        };
        let board = match shm.board() {
            Ok(board) => board,
            Err(e) => {
                warn!(cause = %e, "no state board (another --shm-burst?): robot states through zenoh only");
                return Ok(None);
            }
        };
        let wanted: HashSet<String> = ids.iter().map(|id| (*id).to_owned()).collect();
        let keep: Keep<RobotState> = Box::new(move |s: &RobotStateSample| {
            // A malformed id is kept: decoding refuses it, and counts it.
            let id = s.robot.get(..s.robot_len as usize).map(std::str::from_utf8);
            let Some(Ok(id)) = id else {
                return true;
            };
            wanted.contains(id)
                && interest
                    .as_ref()
                    .is_none_or(|i| i.takes(id, s.stamp, s.position))
        });
        self.shm_into(board, shm.board_name(), Some(keep), &sink, &refused, true)
    }

    /// The iceoryx2 half of a hot stream: a subscriber of `service` (named `name`) drained by
    /// the process's reader thread into `sink`, keeping what `keep` keeps. A stream `quiet`
    /// (its publishers notify nobody) is drained at every wake-up of the reader thread and
    /// through the returned [`Pull`].
    fn shm_into<M: HotMessage>(
        &self,
        service: PortFactoryPubSub<M::Sample>,
        name: &str,
        keep: Option<Keep<M>>,
        sink: &Arc<dyn Sink<M>>,
        refused: &Arc<AtomicU64>,
        quiet: bool,
    ) -> Result<Option<Pull>, TransportError> {
        let Some(shm) = self.shm() else {
            return Ok(None);
        };
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| shm_err("subscriber")(format!("{e:?}")))?;
        let drain = ShmDrain::<M> {
            subscriber,
            sink: sink.clone(),
            refused: refused.clone(),
            key: name.to_owned(),
            keep,
        };
        if !quiet {
            let event = Some(event_of(name));
            shm.read(Stream {
                event,
                drain: Box::new(drain),
            })?;
            return Ok(None);
        }
        let (pull, drain) = Pull::new(drain);
        shm.read(Stream { event: None, drain })?;
        Ok(Some(pull))
    }

    /// The zenoh half of a hot stream: the samples on `key` (of the keys `only`, when given)
    /// into `sink`, but those of this host that went through the shared-memory service whose
    /// id is `local` (read by the iceoryx2 half, which delivers them).
    async fn zenoh_into<M: HotMessage>(
        &self,
        key: &str,
        only: Option<HashSet<String>>,
        local: Option<u64>,
        sink: Arc<dyn Sink<M>>,
        refused: Arc<AtomicU64>,
    ) -> Result<zenoh::pubsub::Subscriber<()>, TransportError> {
        let host = host_id();
        self.session()
            .declare_subscriber(key.to_owned())
            .callback(move |sample| {
                if local.is_some_and(|id| {
                    parse_attachment(sample.attachment()) == Some((host, true, id))
                }) {
                    return; // delivered zero-copy
                }
                if only
                    .as_ref()
                    .is_some_and(|only| !only.contains(sample.key_expr().as_str()))
                {
                    return;
                }
                match wire::decode_marked::<M>(&sample.payload().to_bytes(), sample.encoding()) {
                    Ok((message, _)) => sink.deliver(Received {
                        message,
                        via_shm: false,
                    }),
                    Err(e) => {
                        refused.fetch_add(1, Ordering::Relaxed);
                        warn!(key = %sample.key_expr(), cause = %e, "dropped a malformed hot sample")
                    }
                }
            })
            .await
            .map_err(zenoh_err("subscriber"))
    }
}

/// What a shared-memory reader keeps of a service that carries more than it wants (the state
/// board: every robot's), by the raw sample, before it is decoded.
type Keep<M> = Box<dyn Fn(&<M as HotMessage>::Sample) -> bool + Send>;

/// Where the messages of a hot stream go, from both sides.
pub(crate) trait Sink<M>: Send + Sync + 'static {
    /// Hands `received` on; when there is no room it is dropped (and logged).
    fn deliver(&self, received: Received<M>);
    /// Whether nobody reads any more.
    fn closed(&self) -> bool;
}

impl<M: Send + 'static> Sink<M> for mpsc::Sender<Received<M>> {
    fn deliver(&self, received: Received<M>) {
        if self.try_send(received).is_err() {
            debug!("hot subscriber full; sample dropped");
        }
    }

    fn closed(&self) -> bool {
        self.is_closed()
    }
}

/// One stream's iceoryx2 subscriber, drained by the process's reader thread into its sink.
struct ShmDrain<M: HotMessage> {
    subscriber: Subscriber<S, M::Sample, ()>,
    sink: Arc<dyn Sink<M>>,
    refused: Arc<AtomicU64>,
    key: String,
    keep: Option<Keep<M>>,
}

impl<M: HotMessage> Drain for ShmDrain<M> {
    fn drain(&mut self) -> bool {
        if self.sink.closed() {
            return false;
        }
        let keep = |s: &M::Sample| self.keep.as_ref().is_none_or(|keep| keep(s));
        while let Some(message) = receive::<M>(&self.subscriber, &self.key, &self.refused, keep) {
            self.sink.deliver(Received {
                message,
                via_shm: true,
            });
        }
        true
    }
}
