//! ROS 2 on the [`Bus`]: publishers that speak rmw_zenoh (CDR payload, the attachment every
//! sample must carry, a liveliness token per node and per publisher or subscription), and
//! subscriptions that hand over each sample with its key and attachment, so that the receiver
//! checks type, hash and attachment and counts what it drops ([`proto::ros2`]); and service
//! servers ([`Ros2Server`]): a complete queryable on the service's key whose replies carry
//! the request's sequence number and the client's GID, as rmw_zenoh's client matches them.

use std::sync::atomic::{AtomicI64, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

use proto::codec::CodecError;
use proto::ros2::{self, Attachment, Entity, Node, RosType};
use zenoh::liveliness::LivelinessToken;
use zenoh::qos::CongestionControl;

use crate::bus::stream::Queue;
use crate::{Bus, TransportError, zenoh_err};

/// The zenoh encoding rmw_zenoh marks its samples with: none in particular.
const ENCODING: zenoh::bytes::Encoding = zenoh::bytes::Encoding::ZENOH_BYTES;

/// A ROS 2 publisher of `T` on one topic, with its liveliness token.
pub struct Ros2Publisher<T> {
    publisher: zenoh::pubsub::Publisher<'static>,
    gid: [u8; 16],
    sequence: AtomicI64,
    _token: LivelinessToken,
    _message: std::marker::PhantomData<fn(&T)>,
}

impl<T: RosType> Ros2Publisher<T> {
    /// Publishes `message`: CDR, then the attachment (next sequence number, now, the GID).
    ///
    /// # Errors
    /// An encoding or zenoh failure.
    pub async fn put(&self, message: &T) -> Result<(), TransportError> {
        let payload = ros2::encode(message)?;
        let attachment = Attachment {
            sequence: self.sequence.fetch_add(1, Ordering::Relaxed) + 1,
            source_time_ns: now_ns(),
            gid: self.gid,
        };
        self.publisher
            .put(payload)
            .encoding(ENCODING)
            .attachment(attachment.to_bytes().to_vec())
            .await
            .map_err(zenoh_err("ros2 put"))
    }
}

/// One sample from a ROS 2 topic as it came: its key, payload and attachment (if any).
#[derive(Clone, Debug)]
pub struct Ros2Sample {
    /// The key it came on (type and hash included).
    pub key: String,
    /// The CDR payload.
    pub payload: Vec<u8>,
    /// Its attachment's bytes; `None` without one.
    pub attachment: Option<Vec<u8>>,
}

impl Ros2Sample {
    /// The message, once the sample proves to be one of `topic` in ROS domain `domain`: its
    /// key names `T`'s type and hash, it carries a readable rmw_zenoh attachment (rmw_zenoh
    /// sends one with every sample) and its payload is `T`'s CDR.
    ///
    /// # Errors
    /// Which of those it is not.
    pub fn message<T: RosType>(&self, domain: u32, topic: &str) -> Result<T, CodecError> {
        ros2::graph::check_type(&self.key, domain, topic, &T::INFO)?;
        let Some(attachment) = &self.attachment else {
            return Err(CodecError::Malformed {
                message: "rmw_zenoh attachment",
                reason: "missing (rmw_zenoh sends one with every sample)".into(),
            });
        };
        Attachment::from_bytes(attachment)?;
        ros2::decode(&self.payload)
    }
}

/// The samples of a ROS 2 subscription, in a bounded queue.
pub type Ros2Inbox = Queue<Ros2Sample>;

/// Nanoseconds since the UNIX epoch (0 before it).
fn now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

impl Bus {
    /// Announces `node` to the ROS 2 graph; the node is there while the token lives.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn ros2_node(&self, node: &Node) -> Result<LivelinessToken, TransportError> {
        self.token(node.token()).await
    }

    /// A publisher for `entity` (a [`proto::ros2::EntityKind::Publisher`] of type `T`),
    /// announced with its token.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn ros2_publisher<T: RosType>(
        &self,
        entity: &Entity,
    ) -> Result<Ros2Publisher<T>, TransportError> {
        let publisher = self
            .session()
            .declare_publisher(entity.key())
            .congestion_control(CongestionControl::Block)
            .await
            .map_err(zenoh_err("ros2 publisher"))?;
        Ok(Ros2Publisher {
            publisher,
            gid: entity.gid(),
            sequence: AtomicI64::new(0),
            _token: self.token(entity.token()).await?,
            _message: std::marker::PhantomData,
        })
    }

    /// Subscribes to every sample on `key` (wildcards allowed: a topic of any type), keeping
    /// key and attachment; announces `entity` (a subscription) with its token, which the
    /// returned token keeps alive. At most `capacity` samples wait; past that they are dropped
    /// and counted.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn ros2_subscribe(
        &self,
        entity: &Entity,
        key: &str,
        capacity: usize,
    ) -> Result<(Ros2Inbox, LivelinessToken), TransportError> {
        let inbox = self
            .queue(key, capacity, |sample| Ros2Sample {
                key: sample.key_expr().as_str().to_owned(),
                payload: sample.payload().to_bytes().into_owned(),
                attachment: sample.attachment().map(|a| a.to_bytes().into_owned()),
            })
            .await?;
        Ok((inbox, self.token(entity.token()).await?))
    }

    /// The session's id as the ROS 2 graph writes it.
    pub fn zid(&self) -> String {
        self.session().zid().to_string()
    }

    async fn token(&self, key: String) -> Result<LivelinessToken, TransportError> {
        self.session()
            .liveliness()
            .declare_token(key)
            .await
            .map_err(zenoh_err("ros2 liveliness token"))
    }
}

/// A ROS 2 service's server: a queryable on the service's key (complete, as rmw_zenoh's),
/// announced with its `SS` token while it lives.
pub struct Ros2Server {
    queryable: zenoh::query::Queryable<zenoh::handlers::FifoChannelHandler<zenoh::query::Query>>,
    _token: LivelinessToken,
}

/// One request to a [`Ros2Server`]: its CDR payload and attachment as they came, and the
/// query to answer.
pub struct Ros2Request {
    query: zenoh::query::Query,
}

impl Ros2Request {
    /// The request's CDR payload (empty without one).
    pub fn payload(&self) -> Vec<u8> {
        self.query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default()
    }

    /// The client's attachment, read; `None` when it has none or an unreadable one (rmw_zenoh
    /// drops such a request: the fleet answers nothing either, and counts it).
    pub fn attachment(&self) -> Option<Attachment> {
        self.query
            .attachment()
            .and_then(|a| Attachment::from_bytes(&a.to_bytes()).ok())
    }

    /// The key the request was sent on.
    pub fn key(&self) -> String {
        self.query.key_expr().as_str().to_owned()
    }

    /// Answers with `payload` (CDR), on the server's key, with the attachment rmw_zenoh's
    /// client matches replies by: the request's sequence number and the client's GID, and
    /// now as the source time.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn reply(
        &self,
        key: &str,
        payload: Vec<u8>,
        request: &Attachment,
    ) -> Result<(), TransportError> {
        let attachment = Attachment {
            sequence: request.sequence,
            source_time_ns: now_ns(),
            gid: request.gid,
        };
        self.query
            .reply(key, payload)
            .encoding(ENCODING)
            .attachment(attachment.to_bytes().to_vec())
            .await
            .map_err(zenoh_err("ros2 reply"))
    }
}

impl Ros2Server {
    /// The next request; `None` once the session is closed.
    pub async fn recv(&self) -> Option<Ros2Request> {
        self.queryable
            .recv_async()
            .await
            .ok()
            .map(|query| Ros2Request { query })
    }
}

impl Bus {
    /// Serves `entity` (a [`proto::ros2::EntityKind::ServiceServer`]) on its key, at most
    /// `capacity` requests waiting, announced with its token.
    ///
    /// # Errors
    /// A zenoh failure.
    pub async fn ros2_server(
        &self,
        entity: &Entity,
        capacity: usize,
    ) -> Result<Ros2Server, TransportError> {
        let queryable = self
            .session()
            .declare_queryable(entity.key())
            .complete(true)
            .with(zenoh::handlers::FifoChannel::new(capacity))
            .await
            .map_err(zenoh_err("ros2 service"))?;
        Ok(Ros2Server {
            queryable,
            _token: self.token(entity.token()).await?,
        })
    }
}
