"""A Nav2 `navigate_to_pose` action client written from ROS 2's conventions only: eclipse-zenoh
for rmw_zenoh's wire format, rosbags for CDR and the REP 2011 type hashes (NavigateToPose
registered from its `.action` text, `type_hashes.py`); no ROS installation, no code of the
fleet. Against robot ROBOT of a running fleet it

- sends three goals in turn: each accepted, feedback at 1 Hz or more (of the fleet's time:
  its `navigation_time`) with the distance remaining falling, a SUCCEEDED result;
- sends a fourth and cancels it: CANCELED;
- sends a goal inside a wall: rejected, or ABORTED with an error code and message;
- checks that every reply's attachment carries its request's sequence number and the client's
  GID;
- first, sends bad requests, which must not take the server down: without an attachment,
  with a malformed (3-byte) one, with bytes that are not CDR, on a key with a wrong type hash (no answer to any of them, as
  from rmw_zenoh), a pose with NaN and one in frame `odom` (rejected: `accepted` false).

    python nav2_client.py --connect ENDPOINT --namespace /r1 --goals 'x,y;x,y;x,y' \
        --cancel x,y --wall x,y --summary OUT.json

It writes what went wrong (`problems`, empty when all is well) and what it saw to OUT.json and
exits 0 when nothing went wrong.
"""

import argparse
import json
import os
import queue
import struct
import sys
import time

import zenoh

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from type_hashes import store  # noqa: E402

ACTION = "nav2_msgs/action/NavigateToPose"
STATUS = {0: "UNKNOWN", 1: "ACCEPTED", 2: "EXECUTING", 3: "CANCELING", 4: "SUCCEEDED",
          5: "CANCELED", 6: "ABORTED"}


class Client:
    """One action client: its GID, its sequence numbers, the types and keys."""

    def __init__(self, session, domain, action):
        self.session = session
        self.ts = store()
        self.gid = os.urandom(16)
        self.sequence = 0
        self.action = action.strip("/")
        self.domain = domain
        self.problems = []

    def dds(self, name):
        pkg, kind, typ = name.split("/")
        return f"{pkg}::{kind}::dds_::{typ}_"

    def key(self, suffix, typename):
        return (f"{self.domain}/{self.action}/_action/{suffix}/{self.dds(typename)}/"
                f"{self.ts.hash_rihs01(typename)}")

    def attachment(self):
        self.sequence += 1
        return self.sequence, struct.pack("<qqB", self.sequence, time.time_ns(), 16) + self.gid

    def call(self, suffix, service, request_type, body, timeout=30.0):
        """Calls service `suffix` with `body` (a rosbags message); the decoded response or
        None. Checks the reply's attachment."""
        cls = self.ts.types[request_type]
        payload = self.ts.serialize_cdr(cls(**body), request_type)
        seq, att = self.attachment()
        replies = self.session.get(self.key(suffix, service), payload=bytes(payload),
                                   attachment=att, timeout=timeout)
        for reply in replies:
            if reply.ok is None:
                self.problems.append(f"{suffix}: an error reply")
                return None
            got = reply.ok.attachment
            if got is None:
                self.problems.append(f"{suffix}: a reply without attachment")
            else:
                raw = got.to_bytes()
                rseq, _, glen = struct.unpack("<qqB", raw[:17])
                if rseq != seq or glen != 16 or raw[17:] != self.gid:
                    self.problems.append(f"{suffix}: reply attachment seq {rseq} gid {raw[17:].hex()}, "
                                         f"sent seq {seq} gid {self.gid.hex()}")
            response_type = service + "_Response"
            return self.ts.deserialize_cdr(reply.ok.payload.to_bytes(), response_type)
        self.problems.append(f"{suffix}: no reply in {timeout} s")
        return None

    def uuid(self):
        cls = self.ts.types["unique_identifier_msgs/msg/UUID"]
        import numpy as np
        return cls(uuid=np.frombuffer(os.urandom(16), dtype=np.uint8))

    def pose(self, x, y):
        t = self.ts.types
        return t["geometry_msgs/msg/PoseStamped"](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id="map"),
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)))

    def answers(self, key, payload, attachment):
        """How many replies a raw request to `key` gets within 3 s."""
        return sum(1 for _ in self.session.get(key, payload=payload, attachment=attachment,
                                              timeout=3.0))

    def send(self, goal_id, x, y, frame="map"):
        pose = self.pose(x, y)
        pose.header.frame_id = frame
        goal = self.ts.types[ACTION + "_Goal"](pose=pose, behavior_tree="")
        return self.call("send_goal", ACTION + "_SendGoal", ACTION + "_SendGoal_Request",
                         {"goal_id": goal_id, "goal": goal})

    def result(self, goal_id, timeout):
        return self.call("get_result", ACTION + "_GetResult", ACTION + "_GetResult_Request",
                         {"goal_id": goal_id}, timeout=timeout)

    def cancel(self, goal_id):
        t = self.ts.types
        info = t["action_msgs/msg/GoalInfo"](
            goal_id=goal_id, stamp=t["builtin_interfaces/msg/Time"](sec=0, nanosec=0))
        return self.call("cancel_goal", "action_msgs/srv/CancelGoal",
                         "action_msgs/srv/CancelGoal_Request", {"goal_info": info})

    def feedback_inbox(self):
        inbox = queue.Queue()
        name = ACTION + "_FeedbackMessage"
        key = self.key("feedback", name)

        def take(sample):
            m = self.ts.deserialize_cdr(sample.payload.to_bytes(), name)
            nav = m.feedback.navigation_time
            inbox.put((nav.sec + nav.nanosec * 1e-9, bytes(m.goal_id.uuid),
                       m.feedback.distance_remaining))
        return inbox, self.session.declare_subscriber(key, take)


def drain(inbox, goal):
    out = []
    while True:
        try:
            t, g, d = inbox.get_nowait()
        except queue.Empty:
            return out
        if g == goal:
            out.append((t, d))


def settled(inbox, goal, wait=5.0):
    """The feedback of `goal`, once its distance remaining has fallen (or `wait` seconds passed):
    on a fast simulated clock the result can come back before the subscriber has taken the
    feedback published before it."""
    out = drain(inbox, goal)
    deadline = time.time() + wait
    while (len(out) < 2 or not out[-1][1] < out[0][1]) and time.time() < deadline:
        try:
            t, g, d = inbox.get(timeout=max(0.0, deadline - time.time()))
        except queue.Empty:
            break
        if g == goal:
            out.append((t, d))
    return out


def drain_one(inbox, goal):
    """Whether a feedback of `goal` is waiting (the others are dropped)."""
    return bool(drain(inbox, goal))


def point(text):
    x, y = text.split(",")
    return float(x), float(y)


def bad_requests(client, seen):
    """Requests the server must drop (no answer) or reject, and go on."""
    service = ACTION + "_SendGoal"
    key = client.key("send_goal", service)
    goal = client.ts.types[ACTION + "_Goal"](pose=client.pose(1.0, 1.0), behavior_tree="")
    good = bytes(client.ts.serialize_cdr(
        client.ts.types[service + "_Request"](goal_id=client.uuid(), goal=goal),
        service + "_Request"))
    wrong_hash = key[:-64] + "0" * 64
    for what, k, payload, attachment in [
            ("no attachment", key, good, None),
            ("a malformed attachment", key, good, b"\x01\x02\x03"),
            ("not CDR", key, b"\x00\x01\x00\x00garbage", client.attachment()[1]),
            ("a wrong type hash", wrong_hash, good, client.attachment()[1])]:
        got = client.answers(k, payload, attachment)
        seen.append({"bad": what, "answers": got})
        if got:
            client.problems.append(f"a request with {what} got {got} answers")
    for what, x, frame in [("NaN", float("nan"), "map"), ("frame odom", 1.0, "odom")]:
        answer = client.send(client.uuid(), x, 1.0, frame)
        seen.append({"bad": what, "accepted": answer and bool(answer.accepted)})
        if answer is None or answer.accepted:
            client.problems.append(f"a goal with {what}: {answer}")


def run(client, args, seen):
    bad_requests(client, seen)
    inbox, _sub = client.feedback_inbox()
    for i, (x, y) in enumerate(point(p) for p in args.goals.split(";")):
        goal = client.uuid()
        answer = client.send(goal, x, y)
        if answer is None or not answer.accepted:
            client.problems.append(f"goal {i} to ({x}, {y}) not accepted")
            continue
        started = time.time()
        result = client.result(goal, timeout=args.deadline)
        took = time.time() - started
        feedback = settled(inbox, bytes(goal.uuid))
        status = STATUS.get(result.status) if result else None
        seen.append({"goal": [x, y], "status": status, "seconds": took,
                     "feedback": len(feedback),
                     "distance": [round(d, 2) for _, d in feedback[:: max(1, len(feedback) // 8)]]})
        if status != "SUCCEEDED":
            client.problems.append(f"goal {i}: {status}, {result.result.error_msg if result else ''}")
        # At 1 Hz or more of the fleet's time (navigation_time), which a simulated clock runs
        # faster than the wall's.
        gaps = [b[0] - a[0] for a, b in zip(feedback, feedback[1:])]
        if not feedback or (gaps and max(gaps) > 1.05):
            client.problems.append(f"goal {i}: feedback at {len(feedback)} navigation times "
                                   f"{[round(t, 2) for t, _ in feedback]}")
        if feedback and not feedback[-1][1] < feedback[0][1]:
            client.problems.append(f"goal {i}: distance remaining did not fall {feedback[0][1]} -> {feedback[-1][1]}")
    # A fourth, cancelled on its way.
    goal = client.uuid()
    x, y = point(args.cancel)
    answer = client.send(goal, x, y)
    if answer is None or not answer.accepted:
        client.problems.append("the goal to cancel was not accepted")
    else:
        # Cancel once it is under way (its first feedback), not after a wall-clock sleep: a
        # simulated clock may run many times faster than the wall's.
        until = time.time() + args.deadline
        while time.time() < until and not drain_one(inbox, bytes(goal.uuid)):
            time.sleep(0.01)
        c = client.cancel(goal)
        if c is None or c.return_code != 0 or len(c.goals_canceling) != 1:
            client.problems.append(f"cancel answered {c}")
        result = client.result(goal, timeout=args.deadline)
        status = STATUS.get(result.status) if result else None
        seen.append({"cancel": [x, y], "status": status})
        if status != "CANCELED":
            client.problems.append(f"cancelled goal: {status}")
        again = client.cancel(goal)
        if again is None or again.return_code != 3:
            client.problems.append(f"cancel of an ended goal answered {again and again.return_code}")
    # A goal in a wall.
    goal = client.uuid()
    x, y = point(args.wall)
    answer = client.send(goal, x, y)
    if answer is not None and answer.accepted:
        result = client.result(goal, timeout=args.deadline)
        status = STATUS.get(result.status) if result else None
        seen.append({"wall": [x, y], "status": status,
                     "error_code": result and int(result.result.error_code),
                     "error_msg": result and result.result.error_msg})
        if status != "ABORTED" or not result.result.error_code or not result.result.error_msg:
            client.problems.append(f"goal in a wall: {status}, {result and result.result}")
    else:
        seen.append({"wall": [x, y], "status": "rejected"})


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--namespace", required=True, help="the robot's ROS namespace, /r1")
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--goals", required=True)
    parser.add_argument("--cancel", required=True)
    parser.add_argument("--wall", required=True)
    parser.add_argument("--deadline", type=float, default=240.0)
    parser.add_argument("--summary", required=True)
    args = parser.parse_args()
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("client"))
    config.insert_json5("connect/endpoints", json.dumps([args.connect]))
    config.insert_json5("scouting/multicast/enabled", "false")
    seen = []
    with zenoh.open(config) as session:
        client = Client(session, args.domain, f"{args.namespace}/navigate_to_pose")
        # Wait for the server: its send_goal queryable answers (a bad request gets no answer:
        # probe with the liveliness token instead).
        until = time.time() + args.deadline
        served = f"{args.namespace}/navigate_to_pose/_action/send_goal".replace("/", "%")
        token = f"@ros2_lv/{args.domain}/*/*/*/SS/*/*/*/{served}/**"
        while time.time() < until:
            if any(True for _ in session.liveliness().get(token, timeout=2.0)):
                break
            time.sleep(0.5)
        run(client, args, seen)
        problems = client.problems
    with open(args.summary, "w") as f:
        json.dump({"problems": problems, "seen": seen}, f, indent=1)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
