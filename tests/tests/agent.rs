//! The robot agent as a real process beside the simulator and the planner: it waits for a
//! planner that comes up late, stops while it has no fresh tracks (no tracker, or a tracker
//! that went away) and drives on when tracks are fresh again.

use std::process::Command;
use std::time::Duration;

use proto::keys::Role;
use proto::msg::{RobotMode, RobotState};
use tests::{Child, ClockGate, TempDir, binary, listening_bus, unique_namespace};
use transport::{HotSubscriber, Liveliness};

const DEADLINE: Duration = Duration::from_secs(120);

/// `gate` is the test's own robot ([`ClockGate`]): fleet time moves only when the test lets
/// it, so r1 cannot run to its goal while the test starts or stops a tracker.
const SCENARIO: &str = r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[[robots]]
id = "r1"
start = [20.0, 20.0]
goal = [180.0, 180.0]
speed = 2.0
[[robots]]
id = "gate"
start = [180.0, 20.0]
goal = [180.0, 30.0]
speed = 1.0
[[moving]]
id = "A"
radius = 2.0
path = [[150.0, 20.0], [150.0, 60.0]]
speed = 1.0
[clock]
mode = "lockstep"
step = 0.1
agent_timeout = 30.0
[run]
time_limit = 1000.0
"#;

/// The scenario's clock step.
const STEP: f64 = 0.1;

/// Fleet seconds the gate lets pass at a time: r1 moves at most a metre or so between looks.
const ALLOWANCE: f64 = 0.5;

fn process(bin: &str, ns: &str, endpoint: &str, args: &[&str]) -> Child {
    let mut cmd = Command::new(binary(bin, bin));
    cmd.args(args).args(tests::hub_args(ns, endpoint));
    Child::spawn(cmd)
}

/// Lets fleet time pass, [`ALLOWANCE`] at a time, until a state of r1 satisfies `want`
/// (within the wall deadline).
async fn until_state(
    gate: &ClockGate,
    states: &mut HotSubscriber<RobotState>,
    what: &str,
    want: impl Fn(&RobotState) -> bool,
) -> RobotState {
    let wall = tokio::time::Instant::now() + DEADLINE;
    let (mut seen, mut last) = (0_u64, None);
    loop {
        let until = gate.allow(ALLOWANCE);
        // r1 answers the last tick allowed with a state stamped past it.
        loop {
            match tokio::time::timeout_at(wall, states.recv()).await {
                Ok(Some(r)) if r.message.stamp > until + 3.0 * STEP => panic!(
                    "fleet time ran past the gate: r1 at {}, allowed until {until}",
                    r.message.stamp
                ),
                Ok(Some(r)) if want(&r.message) => return r.message,
                Ok(Some(r)) => {
                    seen += 1;
                    let done = r.message.stamp >= until;
                    last = Some(r.message);
                    if done {
                        break;
                    }
                }
                Ok(None) | Err(_) => {
                    panic!("no robot state {what} in time; {seen} others, the last {last:?}")
                }
            }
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
    let _agent = process(
        "robot-agent",
        &ns,
        &endpoint,
        &["--scenario", s, "--robots", "r1"],
    );
    let _planner = process("planner", &ns, &endpoint, &["serve", "--scenario", s]);
    bus.wait_for(Role::Agent, DEADLINE)
        .await
        .expect("the agent got its path and announced the robot");
    // The gate says it stands 6 m behind r1, within its interest: r1's agent waits only for
    // the robots that may come near its own, and so for the gate's answers.
    let gate = ClockGate::join(&bus, "gate", [14.0, 20.0]).await;
    // Both robots' agents are up: the first tick waits for them (else the world would run
    // free until it hears of them, and r1 with it).
    let _sim = process(
        "simulator",
        &ns,
        &endpoint,
        &["--scenario", s, "--wait-agents", "60"],
    );

    // No tracker: the robot does not move.
    let stopped = until_state(&gate, &mut states, "stopped without tracks", |m| {
        m.mode == RobotMode::Stopped && m.stamp > 1.0
    })
    .await;
    assert_eq!(stopped.position, [20.0, 20.0]);
    assert_eq!(stopped.velocity, [0.0, 0.0]);

    // A tracker comes: tracks are fresh, the robot drives.
    let mut trackers = bus.watch_alive(Role::Tracker).await.expect("watch");
    let mut tracker = process("obstacle-tracker", &ns, &endpoint, &[]);
    let moving = until_state(&gate, &mut states, "moving with tracks", |m| {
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
    let later = until_state(&gate, &mut states, "moving after garbage", |m| {
        m.stamp > moving.stamp + 1.0
    })
    .await;
    assert_eq!(later.mode, RobotMode::Following);
    assert!(later.position[0] > moving.position[0]);

    // The tracker goes (fleet time stands still meanwhile): within the staleness limit the
    // robot stops again, where it is.
    let gone = later.stamp;
    let status = tracker.interrupt(Duration::from_secs(10));
    assert!(status.is_some(), "the tracker stops on SIGINT");
    let wall = tokio::time::Instant::now() + DEADLINE;
    loop {
        match tokio::time::timeout_at(wall, trackers.recv()).await {
            Ok(Some(Liveliness::Down(_))) => break,
            Ok(Some(Liveliness::Up(_))) => {}
            Ok(None) | Err(_) => panic!("the tracker's liveliness never went"),
        }
    }
    let stopped = until_state(&gate, &mut states, "stopped after the tracker left", |m| {
        m.mode == RobotMode::Stopped && m.stamp > gone
    })
    .await;
    let again = until_state(&gate, &mut states, "still stopped", |m| {
        m.stamp > stopped.stamp + 1.0
    })
    .await;
    // It brakes within its limits (a second is more than enough), then stands still.
    assert_eq!(again.mode, RobotMode::Stopped);
    assert_eq!(again.velocity, [0.0, 0.0]);
    let dx =
        (again.position[0] - stopped.position[0]).hypot(again.position[1] - stopped.position[1]);
    assert!(dx < 1.0, "braked over {dx}");
    let still = until_state(&gate, &mut states, "standing still", |m| {
        m.stamp > again.stamp + 1.0
    })
    .await;
    assert_eq!(still.position, again.position);
}
