"""A stand-in ROS 2 robot that speaks only what rmw_zenoh speaks on zenoh, with no ROS
installed: eclipse-zenoh for the bus, rosbags for CDR and type hashes (neither shares code
with the fleet). It is a TurtleBot-like unicycle that

- announces its node `/robot1/turtlebot` with rmw_zenoh liveliness tokens (a publisher on
  `odom`, a subscription on `cmd_vel`);
- publishes `nav_msgs/msg/Odometry` on `<ns>/odom` at 20 Hz, in its odom frame (0 where it
  starts), each sample with rmw_zenoh's 33-byte attachment;
- follows every `cmd_vel` it receives, ramping at its limits, with a 0.5 s watchdog;
- once commanded, sends four bad odometry samples (no attachment, garbage CDR, NaN, a wrong
  type hash), which the fleet must drop and count;
- checks everything it receives: the key's type and hash, the attachment (33 bytes, 0x10,
  sequence numbers rising per publisher), the CDR (rosbags decodes it); the same for `plan`
  and the fleet's markers and clock;
- reads the ROS 2 graph (`@ros2_lv/<domain>/**`) and parses every token of the fleet as
  rmw_zenoh's `Entity::make` does.

    python ros2_robot.py --connect ENDPOINT --summary OUT.json [--ns /robot1] [--domain 0]
        [--stamped] [--duration 90] [--until-file PATH]

It stops once commands have come and none came for 3 s (the fleet is done), or after
--duration; with --until-file, once that file exists (a robot that waits for goals between
commands); then writes what it saw to OUT.json.
"""

import argparse
import json
import math
import os
import struct
import threading
import time

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)
T = STORE.types


def dds(name):
    pkg, _, typ = name.split("/")
    return f"{pkg}::msg::dds_::{typ}_"


def key(domain, topic, name):
    return f"{domain}/{topic.strip('/')}/{dds(name)}/{STORE.hash_rihs01(name)}"


def stamp(t):
    sec = math.floor(t)
    return T["builtin_interfaces/msg/Time"](sec=sec, nanosec=int((t - sec) * 1e9))


def odometry(t, pose, v, w):
    Header, Pose, Point, Quat = (T["std_msgs/msg/Header"], T["geometry_msgs/msg/Pose"],
                                 T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"])
    Vec3, Twist = T["geometry_msgs/msg/Vector3"], T["geometry_msgs/msg/Twist"]
    x, y, h = pose
    return T["nav_msgs/msg/Odometry"](
        header=Header(stamp=stamp(t), frame_id="odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](
            pose=Pose(position=Point(x=x, y=y, z=0.0),
                      orientation=Quat(x=0.0, y=0.0, z=math.sin(h / 2), w=math.cos(h / 2))),
            covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](
            twist=Twist(linear=Vec3(x=v, y=0.0, z=0.0), angular=Vec3(x=0.0, y=0.0, z=w)),
            covariance=np.zeros(36)))


class Attacher:
    """rmw_zenoh's attachment: i64 sequence, i64 source time (ns), 0x10, 16-byte GID."""

    def __init__(self):
        self.seq, self.gid = 0, os.urandom(16)

    def __call__(self):
        self.seq += 1
        return struct.pack("<qqB", self.seq, time.time_ns(), 16) + self.gid


def check_attachment(sample, last_seq):
    """Whether the sample has a valid attachment with a rising sequence for its GID."""
    a = sample.attachment
    if a is None:
        return "no attachment"
    a = a.to_bytes()
    if len(a) != 33 or a[16] != 0x10:
        return f"attachment of {len(a)} bytes"
    seq, _ns = struct.unpack("<qq", a[:16])
    gid = a[17:]
    if seq <= last_seq.get(gid, 0):
        return f"sequence {seq} after {last_seq.get(gid)}"
    last_seq[gid] = seq
    return None


QOS_PARTS = 6


def parse_token(k):
    """rmw_zenoh's Entity::make: the fields of a liveliness token, or why it is refused."""
    parts = k.split("/")
    if len(parts) < 9 or any(p == "" for p in parts) or parts[0] != "@ros2_lv":
        return None, f"bad token {k}"
    kind = parts[5]
    if kind not in ("NN", "MP", "MS", "SS", "SC"):
        return None, f"bad entity {kind}"
    int(parts[1])
    entity = {"domain": parts[1], "zid": parts[2], "nid": parts[3], "id": parts[4],
              "kind": kind, "enclave": parts[6].replace("%", "/"),
              "namespace": parts[7].replace("%", "/"), "node": parts[8].replace("%", "/")}
    if kind != "NN":
        if len(parts) < 13:
            return None, f"entity without topic: {k}"
        qos = parts[12].split(":")
        if len(qos) < QOS_PARTS or len(qos[2].split(",")) < 2 or len(qos[5].split(",")) < 3:
            return None, f"bad qos {parts[12]}"
        entity.update(topic=parts[9].replace("%", "/"), type=parts[10], hash=parts[11],
                      qos=parts[12])
    return entity, None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--connect", required=True)
    ap.add_argument("--summary", required=True)
    ap.add_argument("--ns", default="/robot1")
    ap.add_argument("--domain", type=int, default=0)
    ap.add_argument("--stamped", action="store_true")
    ap.add_argument("--duration", type=float, default=90.0)
    ap.add_argument("--until-file")
    args = ap.parse_args()
    ns, d = args.ns, args.domain
    cmd_type = "geometry_msgs/msg/TwistStamped" if args.stamped else "geometry_msgs/msg/Twist"
    seen = {"commands": 0, "bad": [], "plans": 0, "robot_markers": 0, "track_markers": 0,
            "clock": 0, "tokens": [], "token_errors": [], "last_pose": None}
    lock = threading.Lock()
    twist, last_cmd = [0.0, 0.0], [0.0]
    seqs = {}

    def checked(name, topic, sample):
        """The decoded sample, or None after noting why it is bad."""
        err = None
        if str(sample.key_expr) != key(d, topic, name):
            err = f"key {sample.key_expr} is not {topic} of {name}"
        err = err or check_attachment(sample, seqs)
        msg = None
        if err is None:
            try:
                msg = STORE.deserialize_cdr(sample.payload.to_bytes(), name)
            except Exception as e:  # noqa: BLE001 - any decoding failure is a finding
                err = f"CDR: {e}"
        if err:
            with lock:
                seen["bad"].append(err)
        return msg

    def on_cmd(sample):
        m = checked(cmd_type, f"{ns}/cmd_vel", sample)
        if m is None:
            return
        t = m.twist if args.stamped else m
        with lock:
            twist[:] = [t.linear.x, t.angular.z]
            last_cmd[0] = time.monotonic()
            seen["commands"] += 1

    def counter(name, topic, field):
        def on(sample):
            if checked(name, topic, sample) is not None:
                with lock:
                    seen[field] += 1
        return on

    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    # No shared-memory segment left in /dev/shm by this test process.
    conf.insert_json5("transport/shared_memory/enabled", "false")
    with zenoh.open(conf) as session:
        zid = str(session.zid())
        node = f"@ros2_lv/{d}/{zid}/0/0/NN/%/{ns.replace('/', '%')}/turtlebot"
        odom_topic, cmd_topic = f"{ns}/odom", f"{ns}/cmd_vel"
        odom_name = "nav_msgs/msg/Odometry"
        tokens = [session.liveliness().declare_token(node)]
        for i, (kind, topic, name) in enumerate([("MP", odom_topic, odom_name),
                                                 ("MS", cmd_topic, cmd_type)]):
            tokens.append(session.liveliness().declare_token(
                f"@ros2_lv/{d}/{zid}/0/{i + 1}/{kind}/%/{ns.replace('/', '%')}/turtlebot/"
                f"{topic.replace('/', '%')}/{dds(name)}/{STORE.hash_rihs01(name)}/::,10:,:,:,,"))
        subs = [
            session.declare_subscriber(f"{d}/{cmd_topic.strip('/')}/**", on_cmd),
            session.declare_subscriber(f"{d}/{ns.strip('/')}/plan/**",
                                       counter("nav_msgs/msg/Path", f"{ns}/plan", "plans")),
            session.declare_subscriber(f"{d}/fleet/robots/**", counter(
                "visualization_msgs/msg/MarkerArray", "/fleet/robots", "robot_markers")),
            session.declare_subscriber(f"{d}/fleet/tracks/**", counter(
                "visualization_msgs/msg/MarkerArray", "/fleet/tracks", "track_markers")),
            session.declare_subscriber(f"{d}/clock/**",
                                       counter("rosgraph_msgs/msg/Clock", "/clock", "clock")),
        ]
        odom = session.declare_publisher(key(d, odom_topic, odom_name))
        attach = Attacher()
        def bad_samples():
            """Four bad odometry samples: the fleet must drop and count each, and go on."""
            good = bytes(STORE.serialize_cdr(odometry(time.time(), pose, v, w), odom_name))
            nan = bytes(STORE.serialize_cdr(
                odometry(time.time(), (float("nan"), 0, 0), 0, 0), odom_name))
            odom.put(good)                                      # no attachment
            odom.put(b"\x00\x01\x00\x00garbage", attachment=attach())
            odom.put(nan, attachment=attach())
            wrong = key(d, odom_topic, odom_name)[:-64] + "0" * 64
            session.put(wrong, good, attachment=attach())
        pose, v, w, dt = [0.0, 0.0, 0.0], 0.0, 0.0, 0.05
        accel, decel, yaw_accel = 12.0, 24.0, 10.0
        start = time.monotonic()
        graph_read = bad_sent = False
        while time.monotonic() - start < args.duration:
            time.sleep(dt)
            with lock:
                want = twist if time.monotonic() - last_cmd[0] <= 0.5 else [0.0, 0.0]
                if args.until_file:
                    done = os.path.exists(args.until_file)
                else:
                    done = seen["commands"] > 0 and time.monotonic() - last_cmd[0] > 3.0
            if done:
                break
            v += max(-decel * dt, min(accel * dt, want[0] - v))
            w += max(-yaw_accel * dt, min(yaw_accel * dt, want[1] - w))
            pose[0] += v * math.cos(pose[2]) * dt
            pose[1] += v * math.sin(pose[2]) * dt
            pose[2] = math.atan2(math.sin(pose[2] + w * dt), math.cos(pose[2] + w * dt))
            odom.put(bytes(STORE.serialize_cdr(odometry(time.time(), pose, v, w), odom_name)),
                     attachment=attach())
            if not bad_sent and seen["commands"] > 0:
                bad_sent = True                 # the agent listens: it commands
                bad_samples()
            if not graph_read and seen["commands"] > 5:
                graph_read = True
                for reply in session.liveliness().get(f"@ros2_lv/{d}/**", timeout=5.0):
                    k = str(reply.ok.key_expr)
                    if f"/{zid}/" in k:
                        continue
                    entity, err = parse_token(k)
                    with lock:
                        if err:
                            seen["token_errors"].append(err)
                        else:
                            seen["tokens"].append(entity)
        seen["last_pose"] = pose
        del subs, tokens
    with open(args.summary, "w") as f:
        json.dump(seen, f, indent=1)


if __name__ == "__main__":
    main()
