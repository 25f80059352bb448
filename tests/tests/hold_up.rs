//! A hung process holds up only its neighbourhood: on the lockstep clock each robot runs on its
//! own time, so a SIGSTOPped agent stops its robot and the robots near it, while robots far
//! away keep driving; a SIGSTOPped planner stops only the robot waiting for a plan (and, while
//! its agent waits, that robot's neighbours).
//!
//! What is waited for are events with deadlines (states of the robots, read on the bus); the
//! wall time a stop lasts is what the far robots take to drive on, bounded well inside
//! zenoh's lease, so the stopped process is never taken for dead.

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;
use std::time::Duration;

use proto::mission::{GoalAccepted, GoalRequest};
use proto::msg::RobotState;
use tests::launcher::{DEADLINE, child_pids, client_bus, start, wait};
use tests::{Child, TempDir};
use tokio::time::Instant;
use transport::{Bus, Inbox, Incoming};

/// Four robots, one agent process each: r1 and r2 side by side 6 m apart (within each
/// other's look), r3 and r4 150 m east of them.
const SCENARIO: &str = r#"
[world]
bounds = [0.0, 0.0, 320.0, 60.0]
[[robots]]
id = "r1"
start = [10.0, 20.0]
goal = [150.0, 20.0]
speed = 1.0
[[robots]]
id = "r2"
start = [10.0, 26.0]
goal = [150.0, 26.0]
speed = 1.0
[[robots]]
id = "r3"
start = [170.0, 20.0]
goal = [310.0, 20.0]
speed = 1.0
[[robots]]
id = "r4"
start = [170.0, 40.0]
goal = [310.0, 40.0]
speed = 1.0
[clock]
mode = "lockstep"
step = 0.1
agent_timeout = 60.0
[run]
time_limit = 600.0
"#;

const ROBOTS: [&str; 4] = ["r1", "r2", "r3", "r4"];

/// Fleet seconds the far robots must drive on while the process is stopped.
const FAR_GOES_ON: f64 = 1.0;

/// The longest the test waits on a stopped process (wall time), twice at most: inside
/// zenoh's lease (10 s).
const LONGEST_STOP: Duration = Duration::from_secs(4);

/// How long a request takes at most to reach an agent (wall time).
const FIRST_LOOK: Duration = Duration::from_secs(2);

/// The newest stamp of each robot's state, in the order of [`ROBOTS`].
struct Stamps {
    states: Inbox<RobotState>,
    newest: [f64; 4],
}

impl Stamps {
    /// Takes the states in until `until` (wall) or until `done` holds.
    async fn until(&mut self, until: Instant, done: impl Fn(&[f64; 4]) -> bool) -> bool {
        loop {
            if done(&self.newest) {
                return true;
            }
            match tokio::time::timeout_at(until, self.states.recv()).await {
                Ok(Some(Incoming::Message { message, .. })) => {
                    if let Some(i) = ROBOTS.iter().position(|r| *r == message.robot) {
                        self.newest[i] = self.newest[i].max(message.stamp);
                    }
                }
                Ok(Some(Incoming::Malformed { .. })) => {}
                Ok(None) | Err(_) => return done(&self.newest),
            }
        }
    }
}

fn signal(pid: i64, signal: &str) {
    let status = Command::new("kill")
        .args([signal, &pid.to_string()])
        .status()
        .expect("kill");
    assert!(status.success(), "kill {signal} {pid}");
}

/// A process held by SIGSTOP until this is dropped (SIGCONT), also when the test fails, so
/// that the fleet can stop it.
struct Stopped(i64);

impl Stopped {
    fn new(pid: i64) -> Stopped {
        signal(pid, "-STOP");
        Stopped(pid)
    }
}

impl Drop for Stopped {
    fn drop(&mut self) {
        let _ = Command::new("kill")
            .args(["-CONT", &self.0.to_string()])
            .status();
    }
}

/// A fleet under way and what the test reads of it.
struct Running {
    fleet: Child,
    _dir: TempDir,
    out: PathBuf,
    bus: Arc<Bus>,
    stamps: Stamps,
}

/// Starts the fleet and waits until every robot is on its way.
async fn driving(name: &str) -> Running {
    let dir = TempDir::new(name);
    let scenario = dir.0.join("s.toml");
    std::fs::write(&scenario, SCENARIO).expect("scenario");
    let out = dir.0.join("run");
    let ns = tests::unique_namespace(name);
    let fleet = start(scenario.to_str().expect("utf-8"), &out, &ns, &[]);
    let bus = client_bus(&ns, DEADLINE).await;
    let states = bus
        .subscribe::<RobotState>(&bus.keys().all_robot_states(), 65_536)
        .await
        .expect("states");
    let mut stamps = Stamps {
        states,
        newest: [f64::NEG_INFINITY; 4],
    };
    let on_way = stamps
        .until(Instant::now() + DEADLINE, |s| s.iter().all(|&t| t >= 2.0))
        .await;
    assert!(on_way, "the robots did not get going: {:?}", stamps.newest);
    Running {
        fleet,
        _dir: dir,
        out,
        bus: Arc::new(bus),
        stamps,
    }
}

impl Running {
    fn pid_of(&self, name: &str) -> i64 {
        child_pids(&self.out)
            .into_iter()
            .find(|(n, _)| n == name)
            .map(|(_, pid)| pid)
            .unwrap_or_else(|| panic!("no child {name} in {:?}", child_pids(&self.out)))
    }

    /// Ends the run with Ctrl-C.
    fn stop(mut self) {
        self.fleet.interrupt(Duration::from_secs(30));
        let _ = wait(&mut self.fleet, DEADLINE);
    }
}

/// While a stopped process holds r1: the far robots drive on, r2 stays within a few ticks of
/// r1. Returns the stamps then. r1's stamp is taken once the far robots have driven half of
/// [`FAR_GOES_ON`]: the states the stopped process had sent before it stopped may still be on
/// their way when it is stopped (on a busy machine, several ticks' worth), not by then.
async fn far_robots_go_on(stamps: &mut Stamps, what: &str) -> [f64; 4] {
    let at_stop = stamps.newest;
    let until = Instant::now() + LONGEST_STOP;
    let far_went = |s: &[f64; 4], by: f64| s[2] >= at_stop[2] + by && s[3] >= at_stop[3] + by;
    let settled = stamps
        .until(until, |s| far_went(s, FAR_GOES_ON / 2.0))
        .await;
    let held = stamps.newest;
    let went_on = settled && stamps.until(until, |s| far_went(s, FAR_GOES_ON)).await;
    let now = stamps.newest;
    assert!(
        went_on,
        "{what}: the far robots stood too: {at_stop:?} -> {held:?} -> {now:?}"
    );
    // r1's own time stands.
    assert!(
        now[0] <= held[0] + 0.15,
        "{what}: r1 went on: {at_stop:?} -> {held:?} -> {now:?}"
    );
    // Its neighbour waits for it: no more than a tick or two ahead of it.
    assert!(
        now[1] <= now[0] + 0.25,
        "{what}: r2 ran ahead of r1: {now:?}"
    );
    now
}

#[tokio::test(flavor = "multi_thread")]
async fn a_stopped_agent_holds_up_only_the_robots_near_its_own() {
    let mut run = driving("holdup-agent").await;
    let agent = run.pid_of("agent-r1");
    let stopped = Stopped::new(agent);
    let held = far_robots_go_on(&mut run.stamps, "agent of r1 stopped").await;
    drop(stopped);
    // Everyone drives on, r1 and r2 too.
    let again = run
        .stamps
        .until(Instant::now() + DEADLINE, |s| {
            s[0] >= held[0] + 1.0 && s[1] >= held[1] + 1.0
        })
        .await;
    assert!(
        again,
        "r1 and r2 did not go on: {held:?} -> {:?}",
        run.stamps.newest
    );
    run.stop();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_stopped_planner_holds_up_only_the_robot_waiting_for_a_plan() {
    let mut run = driving("holdup-planner").await;
    let planner = run.pid_of("planner");
    let stopped = Stopped::new(planner);
    // r1 is sent elsewhere: its agent waits for the planner's answer.
    let key = run.bus.keys().robot_goal("r1").expect("key");
    let request = GoalRequest::to([100.0, 40.0], vec![]);
    let bus = run.bus.clone();
    let answer =
        tokio::spawn(async move { bus.call::<_, GoalAccepted>(&key, &request, DEADLINE).await });
    // Until the agent has the request (the far robots drive a little meanwhile), then as
    // with a stopped agent.
    let at = run.stamps.newest;
    run.stamps
        .until(Instant::now() + FIRST_LOOK, |s| s[2] >= at[2] + FAR_GOES_ON)
        .await;
    let held = far_robots_go_on(&mut run.stamps, "planner stopped").await;
    drop(stopped);
    let accepted = answer.await.expect("the call ran");
    assert!(accepted.is_ok(), "the goal: {accepted:?}");
    let again = run
        .stamps
        .until(Instant::now() + DEADLINE, |s| s[0] >= held[0] + 1.0)
        .await;
    assert!(
        again,
        "r1 did not go on: {held:?} -> {:?}",
        run.stamps.newest
    );
    run.stop();
}
