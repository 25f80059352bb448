"""A Foxglove WebSocket client that publishes goal poses, as Foxglove's 3D panel does with
"Publish pose", written from the protocol alone (subprotocol `foxglove.sdk.v1`,
https://github.com/foxglove/ws-protocol): it shares no code with the fleet.

It checks that the server offers client publishing in JSON (`serverInfo`'s capabilities and
supportedEncodings), advertises one channel per topic (`geometry_msgs/msg/PoseStamped`,
encoding json), first publishes what the fleet must drop and go on (a pose in frame `odom`,
a message that is no pose), then each goal pose (binary op 0x01, the channel id, the JSON).

    python foxglove_client.py --url ws://127.0.0.1:PORT --goal /r1/goal_pose=12,6
        [--goal /goal_pose=28,34 ...] --summary OUT.json
"""

import argparse
import json
import struct
import sys

from websockets.sync.client import connect

SCHEMA = "geometry_msgs/msg/PoseStamped"


def pose(x, y, frame="map"):
    return {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": frame},
            "pose": {"position": {"x": x, "y": y, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}}


def message_data(channel, payload):
    """Client message data: op 0x01, the channel id (u32, little-endian), the payload."""
    return bytes([0x01]) + struct.pack("<I", channel) + payload


def server_info(ws, problems):
    """The server's first text message, checked."""
    info = json.loads(ws.recv(timeout=30))
    if info.get("op") != "serverInfo":
        problems.append(f"first message is not serverInfo: {info}")
    if "clientPublish" not in info.get("capabilities", []):
        problems.append(f"no clientPublish capability: {info.get('capabilities')}")
    if "json" not in info.get("supportedEncodings", []):
        problems.append(f"json is not a supported encoding: {info.get('supportedEncodings')}")
    return info


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--url", required=True)
    ap.add_argument("--goal", action="append", required=True, help="TOPIC=X,Y")
    ap.add_argument("--summary", required=True)
    args = ap.parse_args()
    goals = []
    for g in args.goal:
        topic, xy = g.split("=")
        x, y = (float(v) for v in xy.split(","))
        goals.append((topic, x, y))
    problems = []
    with connect(args.url, subprotocols=["foxglove.sdk.v1"], open_timeout=30) as ws:
        if ws.subprotocol != "foxglove.sdk.v1":
            problems.append(f"subprotocol {ws.subprotocol}")
        info = server_info(ws, problems)
        topics = sorted({t for t, _, _ in goals})
        channels = {t: i + 1 for i, t in enumerate(topics)}
        ws.send(json.dumps({"op": "advertise", "channels": [
            {"id": i, "topic": t, "encoding": "json", "schemaName": SCHEMA}
            for t, i in channels.items()]}))
        first = channels[topics[0]]
        ws.send(message_data(first, json.dumps(pose(1.0, 1.0, "odom")).encode()))
        ws.send(message_data(first, b"{\"no\": \"pose\"}"))
        for topic, x, y in goals:
            ws.send(message_data(channels[topic], json.dumps(pose(x, y)).encode()))
        ws.send(json.dumps({"op": "unadvertise", "channelIds": list(channels.values())}))
    with open(args.summary, "w") as f:
        json.dump({"problems": problems, "server": info, "sent": goals}, f, indent=1)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
