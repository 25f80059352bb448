//! The live view: the scene ([`crate::recording::scene`]) served over the Foxglove WebSocket protocol
//! (`fleet run --foxglove [ADDR]`, `fleet record --foxglove [ADDR]`), by the `foxglove`
//! crate's server.
//!
//! It binds [`DEFAULT_ADDR`] (loopback) unless told another address: open Foxglove, "Open
//! connection", `ws://127.0.0.1:8765`. The fixed scene topics are advertised as soon as the
//! server is up; each robot's path topic when its first path comes. A client that connects
//! late gets the map within [`crate::recording::scene::MAP_EVERY`] fleet seconds and every robot at its
//! next state.

use std::collections::HashMap;
use std::net::SocketAddr;
use std::sync::Arc;

use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Context, PartialMetadata, RawChannel, WebSocketServer, WebSocketServerHandle};
use tokio::sync::Notify;
use tracing::{info, warn};

use crate::FleetError;
use crate::recording::scene::{
    MAP_TOPIC, MOVERS_TOPIC, ROBOTS_TOPIC, SceneMessage, SceneSchema, TF_TOPIC, TRACKS_TOPIC,
};

/// Where the live view listens unless told otherwise: loopback only.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// Wakes whoever waits for a viewer when a client subscribes to anything.
struct Subscribed(Arc<Notify>);

impl ServerListener for Subscribed {
    fn on_subscribe(&self, _client: Client, channel: ChannelView) {
        info!(topic = channel.topic(), "a live viewer subscribed");
        self.0.notify_one();
    }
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
}

impl LiveView {
    /// Starts the server on `addr` (port 0: any free port; [`LiveView::addr`] says which).
    ///
    /// # Errors
    /// The address cannot be bound.
    pub async fn start(addr: SocketAddr, name: &str) -> Result<LiveView, FleetError> {
        let context = Context::new();
        let subscribed = Arc::new(Notify::new());
        let server = WebSocketServer::new()
            .name(name)
            .bind(addr.ip().to_string(), addr.port())
            .context(&context)
            .listener(Arc::new(Subscribed(subscribed.clone())))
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
    }
}
