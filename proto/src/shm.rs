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
//!
//! iceoryx2 endpoints live in one node per [`Shm`], created with signal handling off (the
//! process's own shutdown token handles Ctrl-C) and after removing the resources of dead nodes
//! (a process killed with SIGKILL leaves them behind).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::node::NodeView;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use tokio::sync::mpsc;
use tracing::{debug, warn};
use zenoh::bytes::ZBytes;

use crate::codec::{self, WireEncoding};
use crate::msg::{Message, PROTOCOL_VERSION, RobotMode, RobotState, Track, TrackBatch};
use crate::transport::{Bus, TransportError, zenoh_err};

type S = ipc_threadsafe::Service;

/// The most tracks one shared-memory sample holds; larger batches go through zenoh only.
pub const MAX_TRACKS: usize = 256;

/// The longest robot id a shared-memory robot state holds.
pub const MAX_ROBOT_ID: usize = 64;

fn shm_err(what: &'static str) -> impl Fn(String) -> TransportError {
    move |reason| TransportError::Shm { what, reason }
}

/// An id of this host's shared-memory domain: FNV-1a of `/etc/machine-id` (or the hostname).
pub fn host_id() -> u64 {
    let text = std::fs::read_to_string("/etc/machine-id")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .unwrap_or_else(|_| "unknown-host".to_owned());
    text.trim().bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    })
}

/// One track in shared memory.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, ZeroCopySend)]
#[type_name("fleet::TrackSample")]
pub struct TrackSample {
    /// Track id.
    pub id: u64,
    /// Position.
    pub position: [f64; 2],
    /// Velocity.
    pub velocity: [f64; 2],
    /// Radius.
    pub radius: f64,
    /// Covariance `[xx, xy, yx, yy]`, valid when `has_covariance` is 1.
    pub covariance: [f64; 4],
    /// 1 when `covariance` is set.
    pub has_covariance: u64,
}

/// A [`TrackBatch`] in shared memory.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet::TrackBatchSample")]
pub struct TrackBatchSample {
    /// Protocol version.
    pub version: u32,
    /// Tracks in use.
    pub len: u32,
    /// Fleet clock.
    pub stamp: f64,
    /// The tracks; the first `len` are valid.
    pub tracks: [TrackSample; MAX_TRACKS],
}

/// A [`RobotState`] in shared memory.
#[repr(C)]
#[derive(Clone, Copy, Debug, ZeroCopySend)]
#[type_name("fleet::RobotStateSample")]
pub struct RobotStateSample {
    /// Protocol version.
    pub version: u32,
    /// Bytes of `robot` in use.
    pub robot_len: u32,
    /// The robot id, UTF-8.
    pub robot: [u8; MAX_ROBOT_ID],
    /// Fleet clock.
    pub stamp: f64,
    /// Position.
    pub position: [f64; 2],
    /// Velocity.
    pub velocity: [f64; 2],
    /// Heading.
    pub heading: f64,
    /// [`RobotMode`] as a number.
    pub mode: u32,
    /// Padding.
    pub _pad: u32,
}

/// A message with a fixed-size shared-memory form.
pub trait HotMessage: Message + Clone + Send + 'static {
    /// The `#[repr(C)]` sample.
    type Sample: ZeroCopySend + Copy + std::fmt::Debug + Send + 'static;
    /// The sample of a message; `None` when it does not fit (then zenoh carries it alone).
    fn to_sample(&self) -> Option<Self::Sample>;
    /// The message of a sample; `None` for a sample that makes no sense.
    fn from_sample(sample: &Self::Sample) -> Option<Self>;
    /// The protocol version a sample carries.
    fn sample_version(sample: &Self::Sample) -> u32;
}

impl HotMessage for TrackBatch {
    type Sample = TrackBatchSample;

    fn to_sample(&self) -> Option<TrackBatchSample> {
        if self.tracks.len() > MAX_TRACKS {
            return None;
        }
        let mut tracks = [TrackSample::default(); MAX_TRACKS];
        for (slot, t) in tracks.iter_mut().zip(&self.tracks) {
            *slot = TrackSample {
                id: t.id,
                position: t.position,
                velocity: t.velocity,
                radius: t.radius,
                covariance: t.covariance.unwrap_or_default(),
                has_covariance: u64::from(t.covariance.is_some()),
            };
        }
        Some(TrackBatchSample {
            version: self.version,
            len: self.tracks.len() as u32,
            stamp: self.stamp,
            tracks,
        })
    }

    fn sample_version(s: &TrackBatchSample) -> u32 {
        s.version
    }

    fn from_sample(s: &TrackBatchSample) -> Option<TrackBatch> {
        let n = (s.len as usize).min(MAX_TRACKS);
        Some(TrackBatch {
            version: s.version,
            stamp: s.stamp,
            tracks: s.tracks[..n]
                .iter()
                .map(|t| Track {
                    id: t.id,
                    position: t.position,
                    velocity: t.velocity,
                    radius: t.radius,
                    covariance: (t.has_covariance == 1).then_some(t.covariance),
                })
                .collect(),
        })
    }
}

const MODES: [RobotMode; 6] = [
    RobotMode::Idle,
    RobotMode::Following,
    RobotMode::EarlyWarning,
    RobotMode::Avoiding,
    RobotMode::Stopped,
    RobotMode::Arrived,
];

impl HotMessage for RobotState {
    type Sample = RobotStateSample;

    fn to_sample(&self) -> Option<RobotStateSample> {
        let id = self.robot.as_bytes();
        if id.len() > MAX_ROBOT_ID {
            return None;
        }
        let mut robot = [0u8; MAX_ROBOT_ID];
        robot[..id.len()].copy_from_slice(id);
        Some(RobotStateSample {
            version: self.version,
            robot_len: id.len() as u32,
            robot,
            stamp: self.stamp,
            position: self.position,
            velocity: self.velocity,
            heading: self.heading,
            mode: MODES.iter().position(|m| *m == self.mode).unwrap_or(0) as u32,
            _pad: 0,
        })
    }

    fn sample_version(s: &RobotStateSample) -> u32 {
        s.version
    }

    fn from_sample(s: &RobotStateSample) -> Option<RobotState> {
        let id = std::str::from_utf8(s.robot.get(..s.robot_len as usize)?).ok()?;
        Some(RobotState {
            version: s.version,
            robot: id.to_owned(),
            stamp: s.stamp,
            position: s.position,
            velocity: s.velocity,
            heading: s.heading,
            mode: *MODES.get(s.mode as usize)?,
        })
    }
}

/// The process ids of the dead iceoryx2 nodes (of crashed processes) on this host, whose
/// resources nobody has cleaned yet. A node whose details cannot be read is listed as 0.
pub fn dead_nodes() -> Vec<i64> {
    let mut dead = Vec::new();
    let _ = Node::<S>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            let pid = view
                .details()
                .as_ref()
                .map_or(0, |d| i64::from(d.process_id().value()));
            dead.push(pid);
        }
        CallbackProgression::Continue
    });
    dead
}

/// The iceoryx2 node of a process.
pub struct Shm {
    node: Node<S>,
}

impl std::fmt::Debug for Shm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shm").finish_non_exhaustive()
    }
}

impl Shm {
    /// Creates the node, after removing what dead nodes left behind.
    ///
    /// # Errors
    /// [`TransportError::Shm`] when iceoryx2 cannot create a node (no /dev/shm, say).
    pub fn open() -> Result<Shm, TransportError> {
        set_log_level(LogLevel::Error);
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| shm_err("node")(format!("{e:?}")))?;
        let cleaned = node.try_cleanup_dead_nodes();
        debug!(?cleaned, "iceoryx2 node created; dead nodes cleaned");
        Ok(Shm { node })
    }

    fn pubsub<T: ZeroCopySend + std::fmt::Debug>(
        &self,
        key: &str,
    ) -> Result<(PortFactoryPubSub<T>, PortFactoryEvent), TransportError> {
        let name =
            ServiceName::new(key).map_err(|e| shm_err("service name")(format!("{key}: {e:?}")))?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(16)
            .max_subscribers(32)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            .open_or_create()
            .map_err(|e| shm_err("publish-subscribe service")(format!("{key}: {e:?}")))?;
        let event_name = ServiceName::new(&format!("{key}/event"))
            .map_err(|e| shm_err("service name")(format!("{e:?}")))?;
        let event = self
            .node
            .service_builder(&event_name)
            .event()
            .max_notifiers(16)
            .max_listeners(32)
            .open_or_create()
            .map_err(|e| shm_err("event service")(format!("{key}: {e:?}")))?;
        Ok((pubsub, event))
    }
}

type PortFactoryPubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
type PortFactoryEvent = iceoryx2::service::port_factory::event::PortFactory<S>;

/// The attachment of a hot zenoh sample: host id, 1 if also sent through shared memory.
fn attachment(host: u64, via_shm: bool) -> ZBytes {
    let mut bytes = host.to_le_bytes().to_vec();
    bytes.push(u8::from(via_shm));
    ZBytes::from(bytes)
}

fn parse_attachment(a: Option<&ZBytes>) -> Option<(u64, bool)> {
    let bytes = a?.to_bytes();
    if bytes.len() != 9 {
        return None;
    }
    let host = u64::from_le_bytes(bytes[..8].try_into().ok()?);
    Some((host, bytes[8] == 1))
}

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
            .encoding(self.encoding.zenoh())
            .attachment(attachment(self.host, via_shm))
            .await
            .map_err(zenoh_err("put"))
    }
}

/// Receives one hot stream from both sides, each sample once.
pub struct HotSubscriber<M: HotMessage> {
    rx: mpsc::Receiver<Received<M>>,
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
}

impl<M: HotMessage> HotPoller<M> {
    /// The next local sample, if one is waiting; malformed and other-version samples are
    /// logged and skipped.
    pub fn try_recv(&self) -> Option<M> {
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let payload = *sample.payload();
                    if M::sample_version(&payload) != PROTOCOL_VERSION {
                        warn!(key = %self.key, "dropped a shared-memory sample of another protocol version");
                        continue;
                    }
                    match M::from_sample(&payload) {
                        Some(message) => return Some(message),
                        None => warn!(key = %self.key, "dropped a malformed shared-memory sample"),
                    }
                }
                Ok(None) => return None,
                Err(e) => {
                    warn!(key = %self.key, cause = ?e, "iceoryx2 receive");
                    return None;
                }
            }
        }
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
        let (tx, rx) = mpsc::channel::<Received<M>>(1024);
        let stop = Arc::new(AtomicBool::new(false));
        let exact = !key.contains('*');
        let shm = self.shm().filter(|_| exact);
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
                    key.to_owned(),
                )?);
            }
        }
        let host = host_id();
        let ztx = tx;
        let subscriber = self
            .session()
            .declare_subscriber(key.to_owned())
            .callback(move |sample| {
                if local_shm && parse_attachment(sample.attachment()) == Some((host, true)) {
                    return; // delivered zero-copy
                }
                match codec::decode_marked::<M>(&sample.payload().to_bytes(), sample.encoding()) {
                    Ok((message, _)) => {
                        if ztx.try_send(Received { message, via_shm: false }).is_err() {
                            debug!("hot subscriber full; sample dropped");
                        }
                    }
                    Err(e) => warn!(key = %sample.key_expr(), cause = %e, "dropped a malformed hot sample"),
                }
            })
            .await
            .map_err(zenoh_err("subscriber"))?;
        Ok(HotSubscriber {
            rx,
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
    key: String,
) -> Result<std::thread::JoinHandle<()>, TransportError> {
    std::thread::Builder::new()
        .name("shm-reader".into())
        .spawn(move || {
            while !stop.load(Ordering::Relaxed) && !tx.is_closed() {
                loop {
                    match subscriber.receive() {
                        Ok(Some(sample)) => {
                            let payload = *sample.payload();
                            if M::sample_version(&payload) != PROTOCOL_VERSION {
                                warn!(%key, "dropped a shared-memory sample of another protocol version");
                                continue;
                            }
                            match M::from_sample(&payload) {
                                Some(message) => {
                                    if tx.try_send(Received { message, via_shm: true }).is_err() {
                                        debug!("hot subscriber full; sample dropped");
                                    }
                                }
                                None => warn!(%key, "dropped a malformed shared-memory sample"),
                            }
                        }
                        Ok(None) => break,
                        Err(e) => {
                            warn!(%key, cause = ?e, "iceoryx2 receive");
                            break;
                        }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_round_trip_and_refuse_what_does_not_fit() {
        let batch = TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: 1.5,
            tracks: vec![
                Track {
                    id: 7,
                    position: [1.0, 2.0],
                    velocity: [0.5, -0.5],
                    radius: 2.0,
                    covariance: Some([1.0, 0.0, 0.0, 1.0]),
                },
                Track {
                    id: 8,
                    position: [3.0, 4.0],
                    velocity: [0.0, 0.0],
                    radius: 1.0,
                    covariance: None,
                },
            ],
        };
        let sample = batch.to_sample().expect("fits");
        assert_eq!(TrackBatch::from_sample(&sample), Some(batch.clone()));
        let big = TrackBatch {
            tracks: vec![batch.tracks[0].clone(); MAX_TRACKS + 1],
            ..batch
        };
        assert!(big.to_sample().is_none(), "too many tracks: zenoh only");

        let state = RobotState {
            version: PROTOCOL_VERSION,
            robot: "r-17".into(),
            stamp: 3.0,
            position: [1.0, 1.0],
            velocity: [2.0, 0.0],
            heading: 0.25,
            mode: RobotMode::Avoiding,
        };
        let sample = state.to_sample().expect("fits");
        assert_eq!(RobotState::from_sample(&sample), Some(state.clone()));
        let long = RobotState {
            robot: "x".repeat(MAX_ROBOT_ID + 1),
            ..state
        };
        assert!(long.to_sample().is_none());
        let mut broken = sample;
        broken.mode = 99;
        assert!(
            RobotState::from_sample(&broken).is_none(),
            "a nonsense mode is dropped"
        );
        broken.mode = 0;
        broken.robot_len = 200;
        assert!(
            RobotState::from_sample(&broken).is_none(),
            "a bad length is dropped"
        );
    }

    #[test]
    fn attachments_round_trip() {
        assert_eq!(
            parse_attachment(Some(&attachment(42, true))),
            Some((42, true))
        );
        assert_eq!(
            parse_attachment(Some(&attachment(7, false))),
            Some((7, false))
        );
        assert_eq!(parse_attachment(Some(&ZBytes::from(vec![1u8, 2]))), None);
        assert_eq!(parse_attachment(None), None);
    }
}
