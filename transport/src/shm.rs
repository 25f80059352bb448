//! The iceoryx2 side of the hot streams: one node per process, the `#[repr(C)]` samples of
//! the hot messages, the attachment that marks a zenoh copy of a sample, and clean-up after
//! processes that died.
//!
//! The node is created with signal handling off (the process's own shutdown token handles
//! Ctrl-C) and after removing the resources of dead nodes (a process killed with SIGKILL
//! leaves them behind).

use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use proto::msg::{Message, PROTOCOL_VERSION, RobotMode, RobotState, Track, TrackBatch};
use tracing::{debug, warn};
use zenoh::bytes::ZBytes;

use crate::TransportError;
use crate::bus::wake::{self, Reader, Stream, Waker};
use crate::ipc::{S, fnv1a, shm_err};

/// The most tracks one shared-memory sample holds; larger batches go through zenoh only.
pub const MAX_TRACKS: usize = 256;

/// The longest robot id a shared-memory robot state holds.
pub const MAX_ROBOT_ID: usize = 64;

/// An id of this host's shared-memory domain: FNV-1a of `/etc/machine-id` (or the hostname)
/// and of the directories iceoryx2 works in, `/dev/shm` (the segments) and `/tmp/iceoryx2`
/// (its node and service files; it exists once this process's node does). Two processes whose
/// samples can meet through iceoryx2 have the same id; a container or a mount namespace with a
/// `/dev/shm` or `/tmp` of its own is a host of its own although it shares the machine id, so
/// its zenoh copies are not taken for samples that come through shared memory too.
pub fn host_id() -> u64 {
    let machine = std::fs::read_to_string("/etc/machine-id")
        .or_else(|_| std::fs::read_to_string("/etc/hostname"))
        .unwrap_or_else(|_| "unknown-host".to_owned());
    domain_id(
        machine.trim(),
        &["/dev/shm".as_ref(), "/tmp/iceoryx2".as_ref()],
    )
}

/// FNV-1a of `machine` and of the device and inode of each of `dirs` that exists.
fn domain_id(machine: &str, dirs: &[&std::path::Path]) -> u64 {
    use std::os::unix::fs::MetadataExt;
    let mut text = machine.to_owned();
    for dir in dirs {
        if let Ok(m) = std::fs::metadata(dir) {
            text.push_str(&format!(" {}:{}:{}", dir.display(), m.dev(), m.ino()));
        }
    }
    fnv1a(text.as_bytes())
}

/// The id of the iceoryx2 service `name` in a zenoh copy's attachment ([`attachment`]).
pub(crate) fn stream_id(name: &str) -> u64 {
    fnv1a(name.as_bytes())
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
    /// 1 when `arc` holds the end of the chosen arc.
    pub has_arc: u32,
    /// The footprint radius.
    pub radius: f64,
    /// The end of the arc Morphin chose (when `has_arc` is 1).
    pub arc: [f64; 2],
    /// 1 when `intent` holds the wanted velocity.
    pub has_intent: u64,
    /// The velocity the robot wants (when `has_intent` is 1).
    pub intent: [f64; 2],
    /// 1 when `goal` holds where the robot is going.
    pub has_goal: u64,
    /// Where the robot is going now (when `has_goal` is 1).
    pub goal: [f64; 2],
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

const MODES: [RobotMode; 7] = [
    RobotMode::Idle,
    RobotMode::Following,
    RobotMode::EarlyWarning,
    RobotMode::Avoiding,
    RobotMode::Stopped,
    RobotMode::Arrived,
    RobotMode::Yielding,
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
            has_arc: u32::from(self.arc.is_some()),
            radius: self.radius,
            arc: self.arc.unwrap_or_default(),
            has_intent: u64::from(self.intent.is_some()),
            intent: self.intent.unwrap_or_default(),
            has_goal: u64::from(self.goal.is_some()),
            goal: self.goal.unwrap_or_default(),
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
            radius: s.radius,
            arc: (s.has_arc == 1).then_some(s.arc),
            intent: (s.has_intent == 1).then_some(s.intent),
            goal: (s.has_goal == 1).then_some(s.goal),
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

/// Publishers one hot stream may have at once (one, and those of processes restarted while
/// their dead predecessor is not cleaned up yet).
const MAX_PUBLISHERS: usize = 16;

/// The iceoryx2 node of a process, and its one notifier and reader thread of the namespace's
/// wake service (see the `wake` module of [`crate::bus`]), made when first needed.
pub struct Shm {
    // Dropped in this order: the reader thread with its ports, the notifier, the node.
    reader: Mutex<Option<Reader>>,
    waker: Mutex<Option<Arc<Waker>>>,
    node: Node<S>,
    /// Processes that may share one service: its subscribers and listeners.
    peers: usize,
    /// The most robots of one process whose states go through the state board.
    burst: usize,
    /// The name of the wake service.
    wake: String,
    /// The name of the state board, the one service of every robot state of the namespace.
    board: String,
    /// This process's one publisher on the state board, made on first use, and the robots
    /// publishing through it now.
    board_publisher: Mutex<Option<BoardPublisher>>,
    board_users: Arc<AtomicUsize>,
}

/// The process's publisher on the state board.
pub(crate) type BoardPublisher = Arc<Publisher<S, RobotStateSample, ()>>;

/// A robot's place on its process's state board publisher; dropping it frees the place.
pub(crate) struct BoardSeat(Arc<AtomicUsize>);

impl Drop for BoardSeat {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

impl std::fmt::Debug for Shm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Shm").finish_non_exhaustive()
    }
}

impl Shm {
    /// Creates the node, after removing what dead nodes left behind, for services shared by
    /// at most [`crate::DEFAULT_SHM_PEERS`] processes.
    ///
    /// # Errors
    /// [`TransportError::Shm`] when iceoryx2 cannot create a node (no /dev/shm, say).
    pub fn open() -> Result<Shm, TransportError> {
        Shm::with_peers(crate::DEFAULT_SHM_PEERS, crate::DEFAULT_SHM_BURST)
    }

    /// Creates the node for services shared by at most `peers` processes of this host, with
    /// up to `burst` robots of one process on the state board (every process of a fleet gives
    /// the same numbers: a service keeps the limits of the process that created it, and
    /// refuses one that asks for more).
    ///
    /// # Errors
    /// [`TransportError::Shm`] when iceoryx2 cannot create a node (no /dev/shm, say).
    pub fn with_peers(peers: usize, burst: usize) -> Result<Shm, TransportError> {
        set_log_level(LogLevel::Error);
        let node = NodeBuilder::new()
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<S>()
            .map_err(|e| shm_err("node")(format!("{e:?}")))?;
        let cleaned = node.try_cleanup_dead_nodes();
        debug!(?cleaned, peers, "iceoryx2 node created; dead nodes cleaned");
        Ok(Shm {
            reader: Mutex::new(None),
            waker: Mutex::new(None),
            node,
            peers: peers.max(1),
            burst: burst.max(1),
            wake: "fleet/shm-wake".to_owned(),
            board: "fleet/shm-states".to_owned(),
            board_publisher: Mutex::new(None),
            board_users: Arc::new(AtomicUsize::new(0)),
        })
    }

    /// Wakes readers through the wake service of the namespace whose keys start with `root`
    /// (`fleet/<ns>`), so that fleets side by side do not wake each other.
    pub(crate) fn in_namespace(mut self, root: &str) -> Shm {
        self.wake = format!("{root}/shm-wake");
        self.board = format!("{root}/shm-states");
        self
    }

    /// The name of the state board.
    pub(crate) fn board_name(&self) -> &str {
        &self.board
    }

    /// The state board: one service for the states of every robot of the namespace on this
    /// host, with one publisher per process (each sample says its robot) and one subscriber
    /// per reader that keeps the robots it wants. A service per robot, read by every agent,
    /// made N × A connections and mappings; the board makes A × A. Each connection buffers 16
    /// samples per robot of its publisher, as a robot's own service did.
    pub(crate) fn board(&self) -> Result<PortFactoryPubSub<RobotStateSample>, TransportError> {
        let name = ServiceName::new(&self.board)
            .map_err(|e| shm_err("service name")(format!("{}: {e:?}", self.board)))?;
        self.node
            .service_builder(&name)
            .publish_subscribe::<RobotStateSample>()
            .max_publishers(self.peers + MAX_PUBLISHERS)
            .max_subscribers(self.peers)
            .max_nodes(self.peers + MAX_PUBLISHERS)
            .subscriber_max_buffer_size(16 * self.burst)
            .history_size(0)
            .open_or_create()
            .map_err(|e| shm_err("state board")(format!("{}: {e:?}", self.board)))
    }

    /// A seat for one more robot on this process's state board publisher (made on first use);
    /// `None` when the process already publishes `burst` robots through it (the others go
    /// through zenoh alone: a connection's buffer holds no more).
    pub(crate) fn board_seat(&self) -> Result<Option<(BoardPublisher, BoardSeat)>, TransportError> {
        let mut publisher = self
            .board_publisher
            .lock()
            .unwrap_or_else(|e| e.into_inner());
        if self.board_users.load(Ordering::Relaxed) >= self.burst {
            return Ok(None);
        }
        let p = match publisher.as_ref() {
            Some(p) => p.clone(),
            None => {
                let p = Arc::new(
                    self.board()?
                        .publisher_builder()
                        .max_loaned_samples(4)
                        .create()
                        .map_err(|e| shm_err("board publisher")(format!("{e:?}")))?,
                );
                *publisher = Some(p.clone());
                p
            }
        };
        self.board_users.fetch_add(1, Ordering::Relaxed);
        Ok(Some((p, BoardSeat(self.board_users.clone()))))
    }

    /// The wake service: every process of the namespace has at most one notifier and one
    /// listener on it.
    fn wake_service(&self) -> Result<PortFactoryEvent, TransportError> {
        let name = ServiceName::new(&self.wake)
            .map_err(|e| shm_err("service name")(format!("{}: {e:?}", self.wake)))?;
        self.node
            .service_builder(&name)
            .event()
            .event_id_max_value(wake::EVENT_IDS - 1)
            .max_notifiers(self.peers + MAX_PUBLISHERS)
            .max_listeners(self.peers + MAX_PUBLISHERS)
            .max_nodes(self.peers + MAX_PUBLISHERS)
            .disable_notifier_created_event()
            .disable_notifier_dropped_event()
            .disable_notifier_dead_event()
            .open_or_create()
            .map_err(|e| shm_err("wake service")(format!("{}: {e:?}", self.wake)))
    }

    /// The notifier of this process, made on first use.
    pub(crate) fn waker(&self) -> Result<Arc<Waker>, TransportError> {
        let mut waker = self.waker.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(w) = waker.as_ref() {
            return Ok(w.clone());
        }
        let notifier = self
            .wake_service()?
            .notifier_builder()
            .create()
            .map_err(|e| shm_err("notifier")(format!("{e:?}")))?;
        let w = Arc::new(Waker::new(notifier));
        *waker = Some(w.clone());
        Ok(w)
    }

    /// Hands `stream` to this process's reader thread, started on first use.
    pub(crate) fn read(&self, stream: Stream) -> Result<(), TransportError> {
        let mut reader = self.reader.lock().unwrap_or_else(|e| e.into_inner());
        let started = match reader.take() {
            Some(r) => r,
            None => Reader::start(
                self.wake_service()?
                    .listener_builder()
                    .create()
                    .map_err(|e| shm_err("listener")(format!("{e:?}")))?,
            )?,
        };
        let added = started.add(stream);
        *reader = Some(started);
        added
    }

    pub(crate) fn pubsub<T: ZeroCopySend + std::fmt::Debug>(
        &self,
        key: &str,
    ) -> Result<PortFactoryPubSub<T>, TransportError> {
        let name =
            ServiceName::new(key).map_err(|e| shm_err("service name")(format!("{key}: {e:?}")))?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .max_publishers(MAX_PUBLISHERS)
            .max_subscribers(self.peers)
            .max_nodes(self.peers + MAX_PUBLISHERS)
            .subscriber_max_buffer_size(16)
            .history_size(0)
            .open_or_create()
            .map_err(|e| shm_err("publish-subscribe service")(format!("{key}: {e:?}")))?;
        Ok(pubsub)
    }
}

pub(crate) type PortFactoryPubSub<T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;
pub(crate) type PortFactoryEvent = iceoryx2::service::port_factory::event::PortFactory<S>;

/// The attachment of a hot zenoh sample: host id, 1 if also sent through shared memory, and
/// the id of the iceoryx2 service it went to ([`stream_id`]). A subscriber drops the zenoh copy
/// only when it reads that very service on that host.
pub(crate) fn attachment(host: u64, via_shm: bool, stream: u64) -> ZBytes {
    let mut bytes = host.to_le_bytes().to_vec();
    bytes.push(u8::from(via_shm));
    bytes.extend_from_slice(&stream.to_le_bytes());
    ZBytes::from(bytes)
}

/// `(host, via_shm, stream)` of an attachment made by [`attachment`].
pub(crate) fn parse_attachment(a: Option<&ZBytes>) -> Option<(u64, bool, u64)> {
    let bytes = a?.to_bytes();
    if bytes.len() != 17 {
        return None;
    }
    let host = u64::from_le_bytes(bytes[..8].try_into().ok()?);
    let stream = u64::from_le_bytes(bytes[9..].try_into().ok()?);
    Some((host, bytes[8] == 1, stream))
}

/// Reads the next valid sample of `subscriber` that `keep` keeps (it looks at the raw sample,
/// before anything is decoded): samples of another protocol version, malformed ones and ones
/// whose values do not pass [`Message::check`] are logged, counted in `refused` and skipped.
/// `None` when there is none now.
pub(crate) fn receive<M: HotMessage>(
    subscriber: &Subscriber<S, M::Sample, ()>,
    key: &str,
    refused: &AtomicU64,
    keep: impl Fn(&M::Sample) -> bool,
) -> Option<M> {
    loop {
        match subscriber.receive() {
            Ok(Some(sample)) => {
                if !keep(sample.payload()) {
                    continue;
                }
                let payload = *sample.payload();
                if M::sample_version(&payload) != PROTOCOL_VERSION {
                    refused.fetch_add(1, Ordering::Relaxed);
                    warn!(%key, "dropped a shared-memory sample of another protocol version");
                    continue;
                }
                match M::from_sample(&payload) {
                    Some(message) => match message.check() {
                        Ok(()) => return Some(message),
                        Err(e) => {
                            refused.fetch_add(1, Ordering::Relaxed);
                            warn!(%key, cause = %e, "dropped a shared-memory sample with bad values")
                        }
                    },
                    None => {
                        refused.fetch_add(1, Ordering::Relaxed);
                        warn!(%key, "dropped a malformed shared-memory sample")
                    }
                }
            }
            Ok(None) => return None,
            Err(e) => {
                warn!(%key, cause = ?e, "iceoryx2 receive");
                return None;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_system_of_its_own_is_a_host_of_its_own() {
        let base = std::env::temp_dir().join(format!("fleet-domain-{}", std::process::id()));
        let (a, b) = (base.join("a"), base.join("b"));
        std::fs::create_dir_all(&a).expect("dir a");
        std::fs::create_dir_all(&b).expect("dir b");
        let id = |dir: &std::path::Path| domain_id("m1", &["/dev/shm".as_ref(), dir]);
        assert_eq!(id(&a), id(&a), "the same directory: the same host");
        assert_ne!(
            id(&a),
            id(&b),
            "another directory in its place: another host"
        );
        assert_ne!(
            domain_id("m1", &[a.as_ref()]),
            domain_id("m2", &[a.as_ref()]),
            "another machine"
        );
        std::fs::remove_dir_all(&base).expect("clean up");
    }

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
            radius: 0.5,
            arc: Some([7.0, 1.5]),
            intent: Some([2.0, 0.5]),
            goal: Some([9.0, -4.0]),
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
            parse_attachment(Some(&attachment(42, true, 9))),
            Some((42, true, 9))
        );
        assert_eq!(
            parse_attachment(Some(&attachment(7, false, u64::MAX))),
            Some((7, false, u64::MAX))
        );
        assert_eq!(parse_attachment(Some(&ZBytes::from(vec![1u8, 2]))), None);
        assert_eq!(parse_attachment(None), None);
    }
}
