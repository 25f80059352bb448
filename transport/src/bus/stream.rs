//! Plain (zenoh-only) typed streams and liveliness watching on the [`Bus`].
//!
//! The hot streams go through [`super::hot`]; everything else (detections, ground truth, the
//! clock) is a zenoh publication decoded by its encoding. A subscriber hands the receiver
//! every sample, well-formed or not, so that the receiver counts and logs what it drops: bad
//! input from outside is never silently swallowed and never a panic.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

use proto::codec::{self, CodecError, WireEncoding};
use proto::keys::Role;
use proto::msg::Message;

use crate::wire;
use crate::{Bus, TransportError, zenoh_err};

/// Publishes one message type on one key, in the bus's encoding.
pub struct MessagePublisher<M> {
    publisher: zenoh::pubsub::Publisher<'static>,
    encoding: WireEncoding,
    _message: std::marker::PhantomData<fn(&M)>,
}

impl<M: Message> MessagePublisher<M> {
    /// Publishes `message`.
    ///
    /// # Errors
    /// An encoding or zenoh failure.
    pub async fn put(&self, message: &M) -> Result<(), TransportError> {
        let payload = codec::encode(message, self.encoding)?;
        self.publisher
            .put(payload)
            .encoding(wire::encoding(self.encoding))
            .await
            .map_err(zenoh_err("put"))
    }
}

/// Publishes payloads already encoded (a replay), marked with their wire encoding.
pub struct RawPublisher {
    publisher: zenoh::pubsub::Publisher<'static>,
}

impl RawPublisher {
    /// Publishes `payload`, encoded in `encoding`.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn put(
        &self,
        payload: Vec<u8>,
        encoding: WireEncoding,
    ) -> Result<(), TransportError> {
        self.publisher
            .put(payload)
            .encoding(wire::encoding(encoding))
            .await
            .map_err(zenoh_err("put"))
    }

    /// Whether a subscriber of its key is there now.
    pub async fn matched(&self) -> bool {
        self.publisher
            .matching_status()
            .await
            .is_ok_and(|m| m.matching())
    }
}

/// Whether key expression `expr` (wildcards allowed) matches `key`; `false` when either is not
/// a key expression.
pub fn key_matches(expr: &str, key: &str) -> bool {
    match (
        zenoh::key_expr::KeyExpr::try_from(expr),
        zenoh::key_expr::KeyExpr::try_from(key),
    ) {
        (Ok(e), Ok(k)) => e.intersects(&k),
        _ => false,
    }
}

/// One sample of a subscription: a message, or why its payload could not be read.
#[derive(Debug)]
pub enum Incoming<M> {
    /// A well-formed message.
    Message {
        /// The key it came on.
        key: String,
        /// The message.
        message: M,
    },
    /// A payload that is not a readable `M` (garbage, wrong encoding, wrong version).
    Malformed {
        /// The key it came on.
        key: String,
        /// Why.
        error: CodecError,
    },
}

/// A sample as a subscriber hands it on: decoded by its encoding, or why it could not be.
fn incoming<M: Message>(sample: &zenoh::sample::Sample) -> Incoming<M> {
    let key = sample.key_expr().as_str().to_owned();
    match wire::decode_marked::<M>(&sample.payload().to_bytes(), sample.encoding()) {
        Ok((message, _)) => Incoming::Message { key, message },
        Err(error) => Incoming::Malformed { key, error },
    }
}

/// The receiving end of a subscription: at most a capacity of items wait; past that they are
/// dropped and counted.
pub struct Queue<T> {
    rx: mpsc::Receiver<T>,
    overflow: Arc<AtomicU64>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    _keys: Vec<zenoh::key_expr::KeyExpr<'static>>,
}

/// The receiving end of [`Bus::subscribe`].
pub type Inbox<M> = Queue<Incoming<M>>;

/// The receiving end of [`Bus::subscribe_raw`].
pub type RawInbox = Queue<RawSample>;

impl<T> Queue<T> {
    /// The next item; `None` once the session is closed.
    pub async fn recv(&mut self) -> Option<T> {
        self.rx.recv().await
    }

    /// An item that is already waiting, if any.
    pub fn try_recv(&mut self) -> Option<T> {
        self.rx.try_recv().ok()
    }

    /// Items dropped because the receiver fell behind by more than the capacity.
    pub fn overflowed(&self) -> u64 {
        self.overflow.load(Ordering::Relaxed)
    }
}

/// A sample as it crossed the bus, not decoded: for recorders.
#[derive(Clone, Debug)]
pub struct RawSample {
    /// The key it came on.
    pub key: String,
    /// Its wire encoding, when it is one of ours (`None`: another encoding).
    pub encoding: Option<WireEncoding>,
    /// The payload.
    pub payload: Vec<u8>,
    /// When it was received (wall clock).
    pub received: std::time::SystemTime,
}

/// A change of the processes alive in one role.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Liveliness {
    /// A process announced itself (or was already there when the watch began).
    Up(String),
    /// Its token went away: it stopped or died.
    Down(String),
}

/// The receiving end of [`Bus::watch_alive`].
pub struct AliveWatch {
    rx: mpsc::UnboundedReceiver<Liveliness>,
    _subscriber: zenoh::pubsub::Subscriber<()>,
}

impl AliveWatch {
    /// The next change; `None` once the session is closed.
    pub async fn recv(&mut self) -> Option<Liveliness> {
        self.rx.recv().await
    }

    /// A change that is already waiting, if any.
    pub fn try_recv(&mut self) -> Option<Liveliness> {
        self.rx.try_recv().ok()
    }
}

impl Bus {
    /// A publisher of `M` on `key`. It blocks rather than drops when the network is congested:
    /// these streams (detections, clock, ground truth) are the inputs of a reproducible run.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn publisher<M: Message>(
        &self,
        key: &str,
    ) -> Result<MessagePublisher<M>, TransportError> {
        self.publisher_in(key, self.encoding()).await
    }

    /// [`Bus::publisher`] in `encoding` whatever the bus's: the statuses of goals and tasks,
    /// low-rate and read by clients of any language, always go in JSON.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn publisher_in<M: Message>(
        &self,
        key: &str,
        encoding: WireEncoding,
    ) -> Result<MessagePublisher<M>, TransportError> {
        Ok(MessagePublisher {
            publisher: self.blocking_publisher(key).await?,
            encoding,
            _message: std::marker::PhantomData,
        })
    }

    /// A publisher of payloads already encoded on `key`; like [`Bus::publisher`] it blocks
    /// rather than drops when the network is congested.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn raw_publisher(&self, key: &str) -> Result<RawPublisher, TransportError> {
        Ok(RawPublisher {
            publisher: self.blocking_publisher(key).await?,
        })
    }

    /// A zenoh publisher on `key` that blocks rather than drops when congested.
    async fn blocking_publisher(
        &self,
        key: &str,
    ) -> Result<zenoh::pubsub::Publisher<'static>, TransportError> {
        self.session()
            .declare_publisher(key.to_owned())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(zenoh_err("publisher"))
    }

    /// Subscribes to `key` (wildcards allowed), decoding each sample by its encoding. At most
    /// `capacity` samples wait for the receiver; past that they are dropped and counted
    /// ([`Inbox::overflowed`]).
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn subscribe<M: Message + Send + 'static>(
        &self,
        key: &str,
        capacity: usize,
    ) -> Result<Inbox<M>, TransportError> {
        self.queue(key, capacity, |sample| incoming(&sample)).await
    }

    /// Subscribes to every sample on `key` (wildcards allowed) as it crossed the bus, not
    /// decoded. At most `capacity` samples wait for the receiver; past that they are dropped
    /// and counted ([`RawInbox::overflowed`]).
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn subscribe_raw(
        &self,
        key: &str,
        capacity: usize,
    ) -> Result<RawInbox, TransportError> {
        self.queue(key, capacity, |sample| RawSample {
            key: sample.key_expr().as_str().to_owned(),
            encoding: wire::wire_of(sample.encoding()),
            payload: sample.payload().to_bytes().into_owned(),
            received: std::time::SystemTime::now(),
        })
        .await
    }

    /// Subscribes to `key` (wildcards allowed), handing each sample, decoded by its encoding,
    /// to `deliver` on zenoh's receiving thread: for a reader that forwards it into a channel
    /// of its own ([`crate::FanIn::add_subscription`]), without a task between.
    ///
    /// # Errors
    /// A zenoh failure.
    pub(crate) async fn subscribe_with<M: Message + Send + 'static>(
        &self,
        key: &str,
        deliver: impl Fn(Incoming<M>) + Send + Sync + 'static,
    ) -> Result<zenoh::pubsub::Subscriber<()>, TransportError> {
        self.session()
            .declare_subscriber(key.to_owned())
            .callback(move |sample| deliver(incoming(&sample)))
            .await
            .map_err(zenoh_err("subscriber"))
    }

    /// A subscription to `key` whose samples `make` turns into the items of a [`Queue`] of
    /// `capacity`.
    pub(crate) async fn queue<T: Send + 'static>(
        &self,
        key: &str,
        capacity: usize,
        make: impl Fn(zenoh::sample::Sample) -> T + Send + Sync + 'static,
    ) -> Result<Queue<T>, TransportError> {
        let (tx, rx) = mpsc::channel(capacity.max(1));
        let overflow = Arc::new(AtomicU64::new(0));
        let counter = overflow.clone();
        let subscriber = self
            .session()
            .declare_subscriber(key.to_owned())
            .callback(move |sample| {
                if tx.try_send(make(sample)).is_err() {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            })
            .await
            .map_err(zenoh_err("subscriber"))?;
        Ok(Queue {
            rx,
            overflow,
            _subscriber: subscriber,
            _keys: Vec::new(),
        })
    }

    /// Declares each of the exact `keys` to the session, for a subscriber that reads them
    /// through a wildcard: the router then names each sample of them by the declaration's
    /// number, and the session routes it along a route it worked out once. Undeclared, a
    /// sample's key is matched against every key the session knows on each arrival (a
    /// simulator reading the commands of N robots, each also a key of its own states, made
    /// N² key comparisons a tick). The declarations last as long as what is returned.
    ///
    /// # Errors
    /// A key that is not a valid key expression, or a zenoh failure.
    pub async fn declare_keys<'a>(
        &self,
        keys: impl IntoIterator<Item = &'a str>,
    ) -> Result<Vec<zenoh::key_expr::KeyExpr<'static>>, TransportError> {
        let mut declared = Vec::new();
        for key in keys {
            declared.push(
                self.session()
                    .declare_keyexpr(key.to_owned())
                    .await
                    .map_err(zenoh_err("key declaration"))?,
            );
        }
        Ok(declared)
    }

    /// As [`Bus::subscribe`] on the wildcard `key`, with the exact keys `among` that it will
    /// carry declared (see [`Bus::declare_keys`]): cheaper per sample when they are many.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn subscribe_among<M: Message + Send + 'static>(
        &self,
        key: &str,
        among: &[String],
        capacity: usize,
    ) -> Result<Inbox<M>, TransportError> {
        let keys = self.declare_keys(among.iter().map(String::as_str)).await?;
        let mut inbox = self.subscribe::<M>(key, capacity).await?;
        inbox._keys = keys;
        Ok(inbox)
    }

    /// Watches the liveliness tokens of `role`: first an [`Liveliness::Up`] for each process
    /// alive now, then every change.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn watch_alive(&self, role: Role) -> Result<AliveWatch, TransportError> {
        let (tx, rx) = mpsc::unbounded_channel();
        let subscriber = self
            .session()
            .liveliness()
            .declare_subscriber(self.keys().all_alive(role))
            .history(true)
            .callback(move |sample| {
                let id = proto::keys::id_of(sample.key_expr().as_str());
                let change = match sample.kind() {
                    SampleKind::Put => Liveliness::Up(id),
                    SampleKind::Delete => Liveliness::Down(id),
                };
                let _ = tx.send(change);
            })
            .await
            .map_err(zenoh_err("liveliness subscriber"))?;
        Ok(AliveWatch {
            rx,
            _subscriber: subscriber,
        })
    }
}
