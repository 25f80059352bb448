//! The fleet's transport: the [`Bus`] every process opens, and the process harness.
//!
//! A [`Bus`] is a zenoh session in peer mode with multicast scouting off (processes find each
//! other through explicit endpoints) plus, for the hot fixed-size streams (tracks, robot
//! states) between processes on one host, iceoryx2 zero-copy shared memory. Multi-host is
//! zenoh's job (routers); nothing here is a network layer of its own.
//!
//! # Layout
//! - [`config`]: [`TransportConfig`], how to reach the rest of the fleet, as a zenoh
//!   configuration.
//! - [`bus`]: the [`Bus`] and all its methods: liveliness ([`bus`]), typed zenoh streams
//!   ([`bus::stream`]), the hot streams ([`bus::hot`]), both halves of the plan call
//!   ([`bus::plan`]) and of the other request–reply services ([`bus::service`]: goals, tasks).
//! - [`shm`]: the iceoryx2 side of the hot streams: the node, the `#[repr(C)]` samples, clean-up
//!   after dead processes.
//! - [`wire`]: the zenoh encodings of the two wire encodings, and decoding a marked payload.
//! - [`fanin`]: many subscriptions into one channel, with the reader tasks owned.
//! - [`access`]: access control by role (`[security]`) as zenoh's, and its refusals counted.
//! - [`router`]: a host's zenoh router (`fleet router`), as zenohd is, logging its links.
//! - [`harness`]: what a process of the fleet does around its work: signals, a shutdown token,
//!   following its parent's liveliness token.
//!
//! Messages, keys and codecs are the `proto` crate's; this crate carries them.

pub mod access;
pub mod bus;
pub mod config;
pub mod fanin;
pub mod harness;
pub mod interest;
mod ipc;
pub mod router;
pub mod shm;
pub mod wire;

pub use bus::Bus;
pub use bus::hot::{HotPoller, HotPublisher, HotSubscriber, Received, WakeHold};
pub use bus::plan::{PlanCall, PlanCallError, PlanServer};
pub use bus::ros2::{Ros2Inbox, Ros2Publisher, Ros2Request, Ros2Sample, Ros2Server};
pub use bus::service::{Call, CallError, RawAnswer, Service};
pub use bus::stream::{
    AliveWatch, Inbox, Incoming, Liveliness, MessagePublisher, Queue, RawInbox, RawPublisher,
    RawSample, key_matches,
};
pub use config::{
    DEFAULT_ENDPOINT, DEFAULT_SHM_BURST, DEFAULT_SHM_PEERS, TlsIdentity, TransportConfig, ZenohMode,
};
pub use fanin::FanIn;
pub use interest::{Discs, StateInterest};
pub use shm::HotMessage;
/// A liveliness token: what it announces lasts while it lives.
pub use zenoh::liveliness::LivelinessToken;

use proto::codec::CodecError;
use proto::keys::InvalidName;

/// Errors of the transport.
#[derive(Debug, thiserror::Error)]
pub enum TransportError {
    /// The zenoh configuration is invalid.
    #[error("zenoh configuration: {0}")]
    Config(String),
    /// The zenoh session could not be opened.
    #[error("cannot open the zenoh session: {0}")]
    Open(String),
    /// A zenoh declaration or operation failed.
    #[error("zenoh {what}: {reason}")]
    Zenoh {
        /// What was attempted.
        what: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// A namespace or id is not usable in a key expression.
    #[error(transparent)]
    Name(#[from] InvalidName),
    /// A payload could not be encoded or decoded.
    #[error(transparent)]
    Codec(#[from] CodecError),
    /// iceoryx2 shared memory failed.
    #[error("iceoryx2 {what}: {reason}")]
    Shm {
        /// What was attempted.
        what: &'static str,
        /// Why it failed.
        reason: String,
    },
    /// Nobody answered in time.
    #[error("{0}")]
    Timeout(String),
}

/// Maps a zenoh error of operation `what` into [`TransportError::Zenoh`].
pub(crate) fn zenoh_err(what: &'static str) -> impl Fn(zenoh::Error) -> TransportError {
    move |e| TransportError::Zenoh {
        what,
        reason: e.to_string(),
    }
}
