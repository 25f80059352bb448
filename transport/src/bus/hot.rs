//! Hot streams between processes on one host: iceoryx2 zero-copy shared memory beside zenoh.
//!
//! A [`HotPublisher`] writes each message twice: into an iceoryx2 publish-subscribe service
//! (a `#[repr(C)]` sample, service name = the key expression) for subscribers on this host, and
//! onto zenoh for everybody else, with an attachment that says who sent it: the sender's *host*
//! (see [`host_id`]) and whether it also went through shared memory. A [`HotSubscriber`] reads
//! iceoryx2 samples and zenoh samples and drops a zenoh sample when it came from its own host
//! *and* was also sent through shared memory *and* it reads shared memory itself: that sample
//! already arrived, or will, zero-copy. Every other zenoh sample is delivered. So no sample is
//! seen twice, and a process with iceoryx2 off (`--no-shm`) on the same host still gets
//! everything through zenoh.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use proto::codec::{self, WireEncoding};
use tokio::sync::mpsc;
use tracing::{debug, warn};

use crate::shm::{HotMessage, S, attachment, host_id, parse_attachment, receive, shm_err};
use crate::wire;
use crate::{Bus, TransportError, zenoh_err};

/// The iceoryx2 side of a [`HotPublisher`]: the publisher and the notifier that wakes readers.
type ShmPublisher<M> = (Publisher<S, <M as HotMessage>::Sample, ()>, Notifier<S>);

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
        if let (Some((publisher, notifier)), Some(sample)) = (&self.shm, message.to_sample()) {
            match publisher.loan_uninit() {
                Ok(slot) => match slot.write_payload(sample).send() {
                    Ok(_) => {
                        via_shm = true;
                        if let Err(e) = notifier.notify() {
                            debug!(cause = ?e, "iceoryx2 notify");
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
            .attachment(attachment(self.host, via_shm))
            .await
            .map_err(zenoh_err("put"))
    }
}

/// Receives one hot stream from both sides, each sample once.
pub struct HotSubscriber<M: HotMessage> {
    rx: mpsc::Receiver<Received<M>>,
    refused: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    reader: Option<std::thread::JoinHandle<()>>,
    _zenoh: zenoh::pubsub::Subscriber<()>,
}

/// A message and the way it came.
#[derive(Clone, Debug)]
pub struct Received<M> {
    /// The message.
    pub message: M,
    /// True when it came through iceoryx2, false through zenoh.
    pub via_shm: bool,
}

impl<M: HotMessage> HotSubscriber<M> {
    /// The next message; `None` when the subscriber is closed.
    pub async fn recv(&mut self) -> Option<Received<M>> {
        self.rx.recv().await
    }

    /// The counter of samples refused so far (undecodable, another version, bad values),
    /// shared with the readers.
    pub fn refused(&self) -> Arc<AtomicU64> {
        self.refused.clone()
    }
}

impl<M: HotMessage> Drop for HotSubscriber<M> {
    /// Stops the shared-memory reader and waits for it (at most one 50 ms wait), so that its
    /// iceoryx2 ports are released before the node goes: nothing is left in /dev/shm.
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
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
        receive::<M>(&self.subscriber, &self.key, &self.refused)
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
                let (pubsub, event) = shm.pubsub::<M::Sample>(key)?;
                let publisher = pubsub
                    .publisher_builder()
                    .max_loaned_samples(4)
                    .create()
                    .map_err(|e| shm_err("publisher")(format!("{e:?}")))?;
                let notifier = event
                    .notifier_builder()
                    .create()
                    .map_err(|e| shm_err("notifier")(format!("{e:?}")))?;
                Some((publisher, notifier))
            }
            None => None,
        };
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
        let (pubsub, _) = shm.pubsub::<M::Sample>(key)?;
        let subscriber = pubsub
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

    async fn hot_subscriber_on<M: HotMessage>(
        &self,
        key: &str,
        use_shm: bool,
    ) -> Result<HotSubscriber<M>, TransportError> {
        let (tx, rx) = mpsc::channel::<Received<M>>(1024);
        let stop = Arc::new(AtomicBool::new(false));
        let refused = Arc::new(AtomicU64::new(0));
        let exact = !key.contains('*');
        let shm = self.shm().filter(|_| exact && use_shm);
        let local_shm = shm.is_some();
        let mut reader = None;
        if let Some(shm) = shm {
            {
                let (pubsub, event) = shm.pubsub::<M::Sample>(key)?;
                let subscriber = pubsub
                    .subscriber_builder()
                    .create()
                    .map_err(|e| shm_err("subscriber")(format!("{e:?}")))?;
                let listener = event
                    .listener_builder()
                    .create()
                    .map_err(|e| shm_err("listener")(format!("{e:?}")))?;
                reader = Some(spawn_shm_reader::<M>(
                    subscriber,
                    listener,
                    tx.clone(),
                    stop.clone(),
                    refused.clone(),
                    key.to_owned(),
                )?);
            }
        }
        let host = host_id();
        let ztx = tx;
        let zrefused = refused.clone();
        let subscriber = self
            .session()
            .declare_subscriber(key.to_owned())
            .callback(move |sample| {
                if local_shm && parse_attachment(sample.attachment()) == Some((host, true)) {
                    return; // delivered zero-copy
                }
                match wire::decode_marked::<M>(&sample.payload().to_bytes(), sample.encoding()) {
                    Ok((message, _)) => {
                        if ztx.try_send(Received { message, via_shm: false }).is_err() {
                            debug!("hot subscriber full; sample dropped");
                        }
                    }
                    Err(e) => {
                        zrefused.fetch_add(1, Ordering::Relaxed);
                        warn!(key = %sample.key_expr(), cause = %e, "dropped a malformed hot sample")
                    }
                }
            })
            .await
            .map_err(zenoh_err("subscriber"))?;
        Ok(HotSubscriber {
            rx,
            refused,
            stop,
            reader,
            _zenoh: subscriber,
        })
    }
}

fn spawn_shm_reader<M: HotMessage>(
    subscriber: Subscriber<S, M::Sample, ()>,
    listener: Listener<S>,
    tx: mpsc::Sender<Received<M>>,
    stop: Arc<AtomicBool>,
    refused: Arc<AtomicU64>,
    key: String,
) -> Result<std::thread::JoinHandle<()>, TransportError> {
    std::thread::Builder::new()
        .name("shm-reader".into())
        .spawn(move || {
            while !stop.load(Ordering::Relaxed) && !tx.is_closed() {
                while let Some(message) = receive::<M>(&subscriber, &key, &refused) {
                    if tx
                        .try_send(Received {
                            message,
                            via_shm: true,
                        })
                        .is_err()
                    {
                        debug!("hot subscriber full; sample dropped");
                    }
                }
                if let Err(e) = listener.timed_wait(|_| {}, Duration::from_millis(50)) {
                    warn!(%key, cause = ?e, "iceoryx2 listener");
                    std::thread::sleep(Duration::from_millis(50));
                }
            }
        })
        .map_err(|e| shm_err("reader thread")(e.to_string()))
}
