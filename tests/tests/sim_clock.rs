//! The simulator's fleet clock with a stand-in agent (this test process): lockstep waits for
//! the agent, a silent agent is dropped after the timeout and rejoins, a vanished agent frees
//! the clock, and rapier reports the robot's contact with a wall.

use std::process::Command;
use std::time::Duration;

use map::motion::Twist;
use proto::keys::Role;
use proto::msg::{Clock, GroundTruth, VelocityCommand};
use tests::{Child, TempDir, binary, listening_bus, unique_namespace};
use transport::{Inbox, Incoming};

const DEADLINE: Duration = Duration::from_secs(60);

const SCENARIO: &str = r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[obstacles]]
shape = "polygon"
points = [[40.0, 0.0], [60.0, 0.0], [60.0, 10.0], [40.0, 10.0]]
[[robots]]
id = "r1"
start = [50.0, 30.0]
goal = [90.0, 50.0]
radius = 0.5
speed = 50.0
kinematics = "holonomic"
max_accel = 1000.0
max_decel = 1000.0
[[moving]]
id = "A"
radius = 2.0
path = [[10.0, 90.0], [90.0, 90.0]]
speed = 2.0
[clock]
mode = "lockstep"
step = 0.1
agent_timeout = 1.0
"#;

async fn next_tick(clock: &mut Inbox<Clock>, within: Duration) -> Option<Clock> {
    match tokio::time::timeout(within, clock.recv()).await {
        Ok(Some(Incoming::Message { message, .. })) => Some(message),
        Ok(Some(Incoming::Malformed { error, .. })) => panic!("bad clock sample: {error}"),
        Ok(None) | Err(_) => None,
    }
}

/// The command at `stamp` that drives r1 (holonomic, facing its goal) straight down at 50.
fn down(stamp: f64) -> VelocityCommand {
    let heading = 20.0f64.atan2(40.0);
    VelocityCommand::new("r1", stamp, Twist::from_world([0.0, -50.0], heading, 0.0))
}

#[tokio::test(flavor = "multi_thread")]
async fn lockstep_waits_for_agents_and_survives_a_silent_or_dead_one() {
    let dir = TempDir::new("sim-clock");
    let ns = unique_namespace("clock");
    let endpoint = dir.endpoint("z");
    let scenario = dir.0.join("lockstep.toml");
    std::fs::write(&scenario, SCENARIO).expect("scenario");
    let bus = listening_bus(&ns, &endpoint, true).await;
    let mut clock = bus
        .subscribe::<Clock>(&bus.keys().clock(), 100_000)
        .await
        .expect("clock");
    let mut truth = bus
        .subscribe::<GroundTruth>(&bus.keys().truth(), 100_000)
        .await
        .expect("truth");
    let commands = bus
        .publisher::<VelocityCommand>(&bus.keys().robot_cmd("r1").expect("key"))
        .await
        .expect("command publisher");
    let token = bus.announce(Role::Agent, "r1").await.expect("agent token");
    let mut cmd = Command::new(binary("simulator", "simulator"));
    cmd.args(tests::hub_args(&ns, &endpoint))
        .args(["--wait-agents", "30"])
        .arg("--scenario")
        .arg(&scenario);
    let mut sim = Child::spawn(cmd);

    // Ticks 0..=4: the agent answers each with a command; the clock follows, one tick per
    // answer. The robot drives down 5 units a tick from (50, 30) into the wall (y <= 10).
    let position = |k: u64| [50.0, 30.0 - 5.0 * k as f64];
    for k in 0..=4u64 {
        let tick = next_tick(&mut clock, DEADLINE).await.expect("a tick");
        assert_eq!(tick.tick, k, "ticks in order, none skipped");
        assert!((tick.stamp - k as f64 * 0.1).abs() < 1e-9);
        commands.put(&down(tick.stamp)).await.expect("publish");
    }
    // Tick 5 comes; the agent stays silent: no tick 6 before the 1 s agent timeout ...
    assert_eq!(next_tick(&mut clock, DEADLINE).await.expect("tick").tick, 5);
    let waited = std::time::Instant::now();
    assert!(
        next_tick(&mut clock, Duration::from_millis(500))
            .await
            .is_none(),
        "lockstep went on without the agent"
    );
    // ... then the simulator drops it from the barrier and the clock runs free.
    let t6 = next_tick(&mut clock, DEADLINE)
        .await
        .expect("tick after the timeout");
    assert_eq!(t6.tick, 6);
    assert!(waited.elapsed() >= Duration::from_millis(500));
    // The robot entered the wall at tick 4 (y = 10, radius 0.5): rapier saw it.
    let until = tokio::time::Instant::now() + DEADLINE;
    let contact = loop {
        match tokio::time::timeout_at(until, truth.recv()).await {
            Ok(Some(Incoming::Message { message, .. })) => {
                if let Some(c) = message.contacts.into_iter().find(|c| c.robot == "r1") {
                    break c;
                }
            }
            other => panic!("no contact in the ground truth: {other:?}"),
        }
    };
    assert_eq!(contact.other, "obstacle:0");
    assert!((contact.stamp - 0.4).abs() < 1e-9, "{contact:?}");
    assert_eq!(contact.position, position(4));
    // The agent vanishes (its token goes): the clock keeps running, fast.
    drop(token);
    let mut last = t6.tick;
    while last < 200 {
        last = next_tick(&mut clock, DEADLINE).await.expect("ticks").tick;
    }
    let status = sim.interrupt(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "simulator exits cleanly: {status:?}"
    );
    bus.close().await;
}
