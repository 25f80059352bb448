//! The robot agent as a real process beside the simulator and the planner: it waits for a
//! planner that comes up late, stops while it has no fresh tracks (no tracker, or a tracker
//! that went away) and drives on when tracks are fresh again.

use std::process::Command;
use std::time::Duration;

use proto::keys::Role;
use proto::msg::{RobotMode, RobotState};
use tests::{Child, TempDir, binary, listening_bus, unique_namespace};
use transport::HotSubscriber;

const DEADLINE: Duration = Duration::from_secs(120);

const SCENARIO: &str = r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[[robots]]
id = "r1"
start = [20.0, 20.0]
goal = [180.0, 180.0]
speed = 2.0
[[moving]]
id = "A"
radius = 2.0
path = [[150.0, 20.0], [150.0, 60.0]]
speed = 1.0
[clock]
mode = "lockstep"
step = 0.1
[run]
time_limit = 1000.0
"#;

fn process(bin: &str, ns: &str, endpoint: &str, args: &[&str]) -> Child {
    let mut cmd = Command::new(binary(bin, bin));
    cmd.args(args)
        .args(["--namespace", ns, "--connect", endpoint]);
    Child::spawn(cmd)
}

/// The next state of r1 that satisfies `want`, within the deadline.
async fn until_state(
    states: &mut HotSubscriber<RobotState>,
    what: &str,
    want: impl Fn(&RobotState) -> bool,
) -> RobotState {
    let until = tokio::time::Instant::now() + DEADLINE;
    loop {
        match tokio::time::timeout_at(until, states.recv()).await {
            Ok(Some(r)) if want(&r.message) => return r.message,
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => panic!("no robot state {what} in time"),
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn the_robot_stops_without_fresh_tracks_and_drives_on_when_they_return() {
    let dir = TempDir::new("agent-stale");
    let ns = unique_namespace("stale");
    let endpoint = dir.endpoint("z");
    let scenario = dir.0.join("s.toml");
    std::fs::write(&scenario, SCENARIO).expect("scenario");
    let s = scenario.to_str().expect("utf-8 path");
    let bus = listening_bus(&ns, &endpoint, true).await;
    let mut states = bus
        .hot_subscriber::<RobotState>(&bus.keys().robot_state("r1").expect("key"))
        .await
        .expect("states");
    // The agent first, the planner after it: the agent keeps asking until one answers.
    let _agent = process("robot-agent", &ns, &endpoint, &["--scenario", s]);
    let _planner = process("planner", &ns, &endpoint, &["serve", "--scenario", s]);
    bus.wait_for(Role::Agent, DEADLINE)
        .await
        .expect("the agent got its path and announced the robot");
    let _sim = process("simulator", &ns, &endpoint, &["--scenario", s]);

    // No tracker: the robot does not move.
    let stopped = until_state(&mut states, "stopped without tracks", |m| {
        m.mode == RobotMode::Stopped && m.stamp > 1.0
    })
    .await;
    assert_eq!(stopped.position, [20.0, 20.0]);
    assert_eq!(stopped.velocity, [0.0, 0.0]);

    // A tracker comes: tracks are fresh, the robot drives.
    let mut tracker = process("obstacle-tracker", &ns, &endpoint, &[]);
    let moving = until_state(&mut states, "moving with tracks", |m| {
        m.mode == RobotMode::Following && m.position[0] > 21.0
    })
    .await;
    assert!(moving.velocity[0] > 0.0);

    // Garbage on the agent's inputs is refused and it drives on.
    let json = zenoh::bytes::Encoding::APPLICATION_JSON;
    for key in [bus.keys().clock(), bus.keys().tracks()] {
        bus.put_raw(&key, b"{\"not\": \"a message\"}".to_vec(), json.clone())
            .await
            .expect("put");
        bus.put_raw(
            &key,
            b"\x00\x01garbage".to_vec(),
            transport::wire::encoding(proto::codec::WireEncoding::Bincode),
        )
        .await
        .expect("put");
    }
    let later = until_state(&mut states, "moving after garbage", |m| {
        m.stamp > moving.stamp + 1.0
    })
    .await;
    assert_eq!(later.mode, RobotMode::Following);
    assert!(later.position[0] > moving.position[0]);

    // The tracker goes: within the staleness limit the robot stops again, where it is.
    let gone = later.stamp;
    tracker.interrupt(Duration::from_secs(10));
    let stopped = until_state(&mut states, "stopped after the tracker left", |m| {
        m.mode == RobotMode::Stopped && m.stamp > gone
    })
    .await;
    let again = until_state(&mut states, "still stopped", |m| {
        m.stamp > stopped.stamp + 1.0
    })
    .await;
    assert_eq!(again.mode, RobotMode::Stopped);
    assert_eq!(again.position, stopped.position);
}
