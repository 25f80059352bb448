//! The live view: the scene ([`crate::recording::scene`]) served over the Foxglove WebSocket protocol
//! (`fleet run --foxglove [ADDR]`, `fleet record --foxglove [ADDR]`), by the `foxglove`
//! crate's server.
//!
//! It binds [`DEFAULT_ADDR`] (loopback) unless told another address: open Foxglove, "Open
//! connection", `ws://127.0.0.1:8765`. The fixed scene topics are advertised as soon as the
//! server is up; each robot's path topic when its first path comes. A client that connects
//! late gets the map within [`crate::recording::scene::MAP_EVERY`] fleet seconds and every robot at its
//! next state.
//!
//! Given somewhere to send them ([`LiveView::start`]'s `poses`), it advertises client
//! publishing (JSON): a client's `geometry_msgs/msg/PoseStamped` on `/goal_pose` or
//! `/<robot ns>/goal_pose` (Foxglove's 3D panel, "Publish pose") goes on to
//! [`crate::launch::goal_pose`], which makes it a task or a goal. A message on another topic,
//! in another encoding or that is no pose is dropped, counted and logged (the first one at
//! warning level).

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

use std::sync::atomic::{AtomicU64, Ordering};

use foxglove::websocket::{Capability, ChannelView, Client, ClientChannel, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle};
use proto::ros2::msgs;
use serde::Deserialize;
use tokio::sync::{Notify, mpsc};
use tracing::{debug, info, warn};

use crate::FleetError;
use crate::launch::goal_pose::GoalPose;
use crate::recording::scene::{
    MAP_TOPIC, MOVERS_TOPIC, ROBOTS_TOPIC, SceneMessage, SceneSchema, TF_TOPIC, TRACKS_TOPIC,
};

/// Where the live view listens unless told otherwise: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Wakes whoever waits for a viewer when a client subscribes to anything; hands on the goal
/// poses clients publish.
struct Listener {
    subscribed: Arc<Notify>,
    poses: Option<mpsc::Sender<GoalPose>>,
    dropped: Arc<AtomicU64>,
}

impl ServerListener for Listener {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        info!(topic = channel.topic(), "a live viewer subscribed");
        self.subscribed.notify_one();
    }

    fn on_client_advertise(&self, _client: Client, channel: &ClientChannel) {
        info!(
            topic = %channel.topic,
            encoding = %channel.encoding,
            schema = %channel.schema_name,
            "a live viewer advertised a channel"
        );
    }

    fn on_message_data(&self, _client: Client, channel: &ClientChannel, payload: &[u8]) {
        let Some(poses) = &self.poses else { return };
        let sent = client_pose(channel, payload).and_then(|pose| {
            poses
                .try_send((channel.topic.clone(), pose))
                .map_err(|e| format!("not sent: {e}"))
        });
        if let Err(why) = sent {
            if self.dropped.fetch_add(1, Ordering::Relaxed) == 0 {
                warn!(topic = %channel.topic, why, "live view: a client's message dropped (further ones at debug level)");
            } else {
                debug!(topic = %channel.topic, why, "live view: a client's message dropped");
            }
        }
    }
}

/// A pose as a Foxglove client writes it in JSON: the header's stamp (`nsec` or `nanosec`)
/// is not needed and not read.
#[derive(Deserialize)]
struct JsonPose {
    #[serde(default)]
    header: JsonHeader,
    pose: msgs::Pose,
}

#[derive(Default, Deserialize)]
struct JsonHeader {
    #[serde(default)]
    frame_id: String,
}

/// The pose of a client's message on a `goal_pose` topic, or why it is none.
fn client_pose(channel: &ClientChannel, payload: &[u8]) -> Result<msgs::PoseStamped, String> {
    if !channel.topic.ends_with("goal_pose") {
        return Err("only goal_pose topics are taken".into());
    }
    if channel.encoding != "json" {
        return Err(format!("encoding `{}`, not json", channel.encoding));
    }
    let p: JsonPose =
        serde_json::from_slice(payload).map_err(|e| format!("no PoseStamped: {e}"))?;
    Ok(msgs::PoseStamped {
        header: msgs::Header {
            stamp: msgs::Time::default(),
            frame_id: p.header.frame_id,
        },
        pose: p.pose,
    })
}

/// A running live view.
pub struct LiveView {
    context: Arc<Context>,
    server: Option<WebSocketServerHandle>,
    channels: HashMap<String, Arc<RawChannel>>,
    subscribed: Arc<Notify>,
    addr: SocketAddr,
    /// Messages the server refused (a channel that could not be made).
    refused: u64,
    /// Clients' messages dropped.
    dropped: Arc<AtomicU64>,
}

impl LiveView {
    /// Starts the server on `addr` (port 0: any free port; [`LiveView::addr`] says which);
    /// with `poses`, clients may publish goal poses, which go there.
    ///
    /// # Errors
    /// The address cannot be bound.
    pub async fn start(
        addr: SocketAddr,
        name: &str,
        poses: Option<mpsc::Sender<GoalPose>>,
    ) -> Result<LiveView, FleetError> {
        let context = Context::new();
        let subscribed = Arc::new(Notify::new());
        let dropped = Arc::new(AtomicU64::new(0));
        let mut server = WebSocketServer::new();
        if poses.is_some() {
            server = server
                .capabilities([Capability::ClientPublish])
                .supported_encodings(["json"]);
        }
        let listener = Listener {
            subscribed: subscribed.clone(),
            poses,
            dropped: dropped.clone(),
        };
        let server = server
            .name(name)
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .listener(Arc::new(listener))
            .start()
            .await
            .map_err(|e| FleetError::LiveView {
                addr: addr.to_string(),
                message: e.to_string(),
            })?;
        let addr = SocketAddr::new(addr.ip(), server.port());
        let mut view = LiveView {
            context,
            server: Some(server),
            channels: HashMap::new(),
            subscribed,
            addr,
            refused: 0,
            dropped,
        };
        for (topic, schema) in [
            (MAP_TOPIC, SceneSchema::SceneUpdate),
            (MOVERS_TOPIC, SceneSchema::SceneUpdate),
            (TRACKS_TOPIC, SceneSchema::SceneUpdate),
            (ROBOTS_TOPIC, SceneSchema::SceneUpdate),
            (TF_TOPIC, SceneSchema::FrameTransforms),
        ] {
            view.channel(topic, schema);
        }
        info!(url = %view.url(), "live view (Foxglove WebSocket) serving");
        Ok(view)
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The URL to open in Foxglove.
    pub fn url(&self) -> String {
        format!("ws://{}", self.addr)
    }

    /// Resolves once a client has subscribed to a topic (at once if one already has).
    pub fn viewer(&self) -> impl Future<Output = ()> + Send + 'static {
        let subscribed = self.subscribed.clone();
        info!(url = %self.url(), "waiting for a live viewer");
        async move {
            subscribed.notified().await;
            // Leave the permit for the next waiter: a viewer is there.
            subscribed.notify_one();
        }
    }

    fn channel(&mut self, topic: &str, schema: SceneSchema) -> Option<Arc<RawChannel>> {
        if let Some(c) = self.channels.get(topic) {
            return Some(c.clone());
        }
        match self
            .context
            .channel_builder(topic)
            .message_encoding("protobuf")
            .schema(schema.schema())
            .build_raw()
        {
            Ok(c) => {
                self.channels.insert(topic.to_owned(), c.clone());
                Some(c)
            }
            Err(e) => {
                warn!(topic, error = %e, "live view: no channel");
                None
            }
        }
    }

    /// Sends `message` to the clients subscribed to its topic.
    pub fn send(&mut self, message: &SceneMessage) {
        match self.channel(&message.topic, message.schema) {
            Some(c) => c.log_with_meta(
                &message.data,
                PartialMetadata::with_log_time(message.log_time),
            ),
            None => self.refused += 1,
        }
    }

    /// Stops the server and closes the clients' connections.
    pub async fn stop(mut self) {
        if let Some(server) = self.server.take() {
            server.stop().wait().await;
        }
        if self.refused > 0 {
            warn!(
                refused = self.refused,
                "live view: messages without a channel"
            );
        }
        let dropped = self.dropped.load(Ordering::Relaxed);
        if dropped > 0 {
            warn!(dropped, "live view: clients' messages dropped");
        }
    }
}
