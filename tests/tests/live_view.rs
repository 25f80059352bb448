//! The live view: `fleet run --foxglove 127.0.0.1:0 --wait-for-viewer` serves the scene over
//! the Foxglove WebSocket protocol. A client that speaks the protocol (subprotocol
//! `foxglove.sdk.v1`: the server's `advertise`, the client's `subscribe`, binary message data)
//! receives `foxglove.SceneUpdate`s of the map and of the robot, and the run then completes.

use std::process::Stdio;
use std::time::Duration;

use foxglove::Decode;
use foxglove::messages::SceneUpdate;
use futures_util::{SinkExt, StreamExt};
use serde_json::{Value, json};
use tests::launcher::{fleet, live_view_url, report, wait};
use tests::{Child, TempDir, unique_namespace};
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;

/// Far more than the launcher takes to come up on 2 cores.
const DEADLINE: Duration = Duration::from_secs(300);

#[tokio::test(flavor = "multi_thread")]
async fn a_websocket_client_receives_the_live_scene() {
    let dir = TempDir::new("live-view");
    let out = dir.0.join("run");
    let ns = unique_namespace("live");
    let mut cmd = fleet(
        "scenarios/paper-dynamic.toml",
        &out,
        &ns,
        &["--foxglove", "127.0.0.1:0", "--wait-for-viewer"],
    );
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    let mut child = Child(cmd.spawn().expect("fleet starts"));
    // The launcher logs the address it bound (port 0: a free one); its log goes on to ours.
    let url = live_view_url(&mut child);
    let mut request = url.as_str().into_client_request().expect("a request");
    request.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        "foxglove.sdk.v1".parse().expect("a header"),
    );
    let (mut ws, _) = tokio_tungstenite::connect_async(request)
        .await
        .expect("the client connects");
    // The server advertises the scene channels; subscribe to the map and the robots.
    let mut subscriptions: Vec<(u32, String)> = Vec::new();
    let (mut map_entities, mut robots) = (0, Vec::new());
    let until = tokio::time::Instant::now() + DEADLINE;
    while map_entities == 0 || robots.is_empty() {
        let message = tokio::time::timeout_at(until, ws.next())
            .await
            .expect("scene updates within the deadline")
            .expect("the connection stays open")
            .expect("a message");
        match message {
            Message::Text(text) => {
                let v: Value = serde_json::from_str(&text).expect("JSON");
                if v["op"] != "advertise" {
                    continue;
                }
                let mut subscribe = Vec::new();
                for c in v["channels"].as_array().expect("channels") {
                    let topic = c["topic"].as_str().expect("topic").to_owned();
                    if topic == "/scene/map" || topic == "/scene/robots" {
                        assert_eq!(c["schemaName"], "foxglove.SceneUpdate");
                        assert_eq!(c["encoding"], "protobuf");
                        let id = subscriptions.len() as u32 + 1;
                        subscribe.push(json!({"id": id, "channelId": c["id"]}));
                        subscriptions.push((id, topic));
                    }
                }
                if !subscribe.is_empty() {
                    let m = json!({"op": "subscribe", "subscriptions": subscribe});
                    ws.send(Message::text(m.to_string())).await.expect("sent");
                }
            }
            Message::Binary(data) => {
                // Opcode 1: message data, then subscription id (u32) and log time (u64).
                if data.len() < 13 || data[0] != 1 {
                    continue;
                }
                let id = u32::from_le_bytes(data[1..5].try_into().expect("4 bytes"));
                let update = SceneUpdate::decode(&data[13..]).expect("a SceneUpdate");
                let topic = &subscriptions
                    .iter()
                    .find(|(s, _)| *s == id)
                    .expect("a subscription of ours")
                    .1;
                if topic == "/scene/map" {
                    map_entities = update.entities.len();
                } else {
                    robots.extend(update.entities.into_iter().map(|e| e.id));
                }
            }
            _ => {}
        }
    }
    assert!(map_entities > 1, "the bounds and paper-dynamic's obstacles");
    assert!(robots.iter().all(|id| id == "r1"), "{robots:?}");
    drop(ws);
    let status = wait(&mut child, DEADLINE);
    let r = report(&out);
    assert!(status.success(), "the run completes: {r:#}");
}
