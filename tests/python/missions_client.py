"""A client of a running fleet that knows only docs/missions.md: eclipse-zenoh and JSON, no
code of the fleet. It

- waits for the dispatcher (`fleet/<ns>/alive/dispatcher/*`);
- sends bad requests (garbage, a wrong version, a wrong type, an unknown robot, a place in a
  wall) and checks each gets an error reply with the documented code;
- sends robot `a` a goal through a waypoint, follows `fleet/<ns>/robots/a/goal/status` until
  it succeeds;
- submits a task on `fleet/<ns>/tasks`, follows `fleet/<ns>/tasks/<id>` until it succeeds,
  and lists the tasks on `fleet/<ns>/tasks/list`.

    python missions_client.py --connect ENDPOINT --namespace NS --summary OUT.json

It writes what went wrong (`problems`, empty when all is well) to OUT.json and exits 0 when
nothing did.
"""

import argparse
import json
import queue
import sys
import time

import zenoh

JSON = zenoh.Encoding.APPLICATION_JSON


def get(session, key, payload, timeout=60.0):
    """The first reply to a query: ("ok", obj) or ("err", obj)."""
    body = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
    replies = session.get(key, payload=body, encoding=JSON, timeout=timeout)
    for reply in replies:
        if reply.ok is not None:
            return "ok", json.loads(reply.ok.payload.to_bytes())
        return "err", json.loads(reply.err.payload.to_bytes())
    return "none", None


def follow(session, key, done, deadline):
    """Subscribes to `key` until `done(message)` holds; the last message, or None."""
    inbox = queue.Queue()
    sub = session.declare_subscriber(key, lambda s: inbox.put(json.loads(s.payload.to_bytes())))
    try:
        until = time.time() + deadline
        while time.time() < until:
            try:
                message = inbox.get(timeout=1.0)
            except queue.Empty:
                continue
            if done(message):
                return message
        return None
    finally:
        sub.undeclare()


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--namespace", required=True)
    parser.add_argument("--summary", required=True)
    args = parser.parse_args()
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    problems = []
    root = f"fleet/{args.namespace}"
    session = None
    until = time.time() + 120
    while session is None:
        try:
            session = zenoh.open(conf)
        except Exception as e:  # the launcher's socket may not be there yet
            if time.time() > until:
                raise
            time.sleep(0.2)
    while time.time() < until:
        alive = [r for r in session.liveliness().get(f"{root}/alive/dispatcher/*", timeout=2.0) if r.ok]
        agents = [r for r in session.liveliness().get(f"{root}/alive/agent/*", timeout=2.0) if r.ok]
        if alive and len(agents) >= 2:
            break
        time.sleep(0.2)
    else:
        problems.append("the dispatcher or the agents never came up")

    goal_a = f"{root}/robots/a/goal"
    for payload, code in [
        (b"\x00garbage{", "invalid_request"),
        ({"version": 2, "goal": [5, 5]}, "unsupported_version"),
        ({"goal": "here"}, "invalid_request"),
        ({"goal": [20, 10]}, "goal_in_obstacle"),
        ({"goal": [5, 5], "waypoints": [[1, 1]] * 65}, "too_large"),
    ]:
        kind, answer = get(session, goal_a, payload)
        if kind != "err" or answer.get("error") != code:
            problems.append(f"goal {payload!r:.60}: expected {code}, got {kind} {answer}")
    kind, answer = get(session, f"{root}/robots/nobody/goal", {"goal": [5, 5]})
    if kind != "err" or answer.get("error") != "unknown_robot":
        problems.append(f"an unknown robot: got {kind} {answer}")
    kind, answer = get(session, f"{root}/tasks", {"places": [[41, 5]]})
    if kind != "err" or answer.get("error") != "goal_out_of_bounds":
        problems.append(f"a task out of bounds: got {kind} {answer}")

    kind, answer = get(session, goal_a, {"goal": [10, 30], "waypoints": [[10, 10]], "id": "py-1"})
    if kind != "ok" or answer.get("id") != "py-1":
        problems.append(f"the goal was not accepted: {kind} {answer}")
    else:
        end = follow(session, f"{root}/robots/a/goal/status",
                     lambda m: m.get("id") == "py-1" and m.get("state") in ("succeeded", "aborted", "canceled"), 240)
        if end is None or end["state"] != "succeeded":
            problems.append(f"the goal did not succeed: {end}")
        elif abs(end["position"][0] - 10) > 0.6 or abs(end["position"][1] - 30) > 0.6:
            problems.append(f"the robot is not at its goal: {end}")

    kind, answer = get(session, f"{root}/tasks", {"places": [[30, 8]], "priority": 1, "id": "py-task"})
    if kind != "ok":
        problems.append(f"the task was not accepted: {kind} {answer}")
    else:
        task = answer["id"]
        end = follow(session, f"{root}/tasks/{task}",
                     lambda m: m.get("state") in ("succeeded", "failed", "canceled"), 240)
        if end is None or end["state"] != "succeeded" or end.get("client_id") != "py-task":
            problems.append(f"the task did not succeed: {end}")
        kind, listed = get(session, f"{root}/tasks/list", b"")
        if kind != "ok" or not any(t["id"] == task for t in listed.get("tasks", [])):
            problems.append(f"the task is not listed: {kind} {listed}")
    session.close()
    with open(args.summary, "w") as f:
        json.dump({"problems": problems}, f)
    sys.exit(1 if problems else 0)


if __name__ == "__main__":
    main()
