//! Missions at run time, end to end: `fleet run --serve` with robots that have no goal, and
//! goals and tasks sent to it over the bus as a client would (and by the Python client of
//! `tests/python/missions_client.py`, with JSON only).
//!
//! The scenario: a 40 × 40 world, a wall from y = 0 to 30 at x = 20, robot `a` at (17, 5)
//! left of it and `b` at (34, 22) right of it. A place at (23, 5) is 6 from `a` as the crow
//! flies but 50 and more round the wall's end, 20 from `b`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

use proto::keys::{Keys, Role};
use proto::mission::{
    CancelRequest, GoalAccepted, GoalRequest, GoalState, GoalStatus, TaskAccepted, TaskList,
    TaskListRequest, TaskRequest, TaskState, TaskStatus,
};
use proto::msg::ErrorCode;
use tests::launcher::{DEADLINE, child_pids, report, start, wait};
use tests::{Child, TempDir, unique_namespace};
use transport::{Bus, CallError, Incoming};

/// Far more than any step takes on 2 cores.
const STEP: Duration = Duration::from_secs(240);

const CALL: Duration = Duration::from_secs(60);

/// The serving two-robot world (`scenarios/two-robots-serving.toml`), copied into `dir`.
fn scenario(dir: &TempDir) -> PathBuf {
    let file = dir.0.join("missions.toml");
    let shipped = tests::workspace_root().join("scenarios/two-robots-serving.toml");
    std::fs::copy(shipped, &file).expect("scenario copied");
    file
}

/// A client of the fleet in namespace `ns` on this host, through its launcher's socket.
async fn client(ns: &str) -> Bus {
    tests::launcher::client_bus(ns, STEP).await
}

/// Waits for the agents of both robots and the dispatcher.
async fn wait_ready(bus: &Bus) {
    bus.wait_for(Role::Dispatcher, STEP)
        .await
        .expect("dispatcher up");
    let until = Instant::now() + STEP;
    while bus.alive(Role::Agent).await.expect("alive").len() < 2 {
        assert!(Instant::now() < until, "the agents did not come up");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The first status of `robot` on `inbox` that `ok` takes, within [`STEP`].
async fn status_until(
    inbox: &mut transport::Inbox<GoalStatus>,
    robot: &str,
    what: &str,
    ok: impl Fn(&GoalStatus) -> bool,
) -> GoalStatus {
    let until = tokio::time::Instant::now() + STEP;
    loop {
        match tokio::time::timeout_at(until, inbox.recv()).await {
            Ok(Some(Incoming::Message { message, .. }))
                if message.robot == robot && ok(&message) =>
            {
                return message;
            }
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => panic!("{robot}: no status where {what} within {STEP:?}"),
        }
    }
}

fn close(p: [f64; 2], q: [f64; 2], within: f64) -> bool {
    (p[0] - q[0]).hypot(p[1] - q[1]) <= within
}

fn refused(e: Result<GoalAccepted, CallError>) -> (ErrorCode, String) {
    match e {
        Err(CallError::Rejected(r)) => (r.error, r.message),
        other => panic!("expected a refusal, got {other:?}"),
    }
}

/// Stops the fleet with Ctrl-C: it ends cleanly, successful, with its report.
fn stop(mut fleet: Child, out: &Path) {
    let status = fleet
        .interrupt(Duration::from_secs(60))
        .expect("the fleet stops on Ctrl-C");
    let r = report(out);
    assert!(
        status.success(),
        "a served run stopped with Ctrl-C succeeds ({status}): {r:#}"
    );
    assert_eq!(r["ending"], "interrupted");
    assert_eq!(r["contacts"].as_array().map(Vec::len), Some(0), "{r:#}");
}

/// Part of [`goals_with_waypoints_preemption_cancel_and_bad_requests`].
async fn bad_goals(bus: &Bus, keys: &Keys) {
    let goal_a = keys.robot_goal("a").expect("key");
    // Bad requests change nothing, each with its code, naming the field.
    let bad = [
        (
            GoalRequest::to([5.0, 5.0], vec![[20.0, 10.0]]),
            ErrorCode::GoalInObstacle,
            "waypoints[0]",
        ),
        (
            GoalRequest::to([50.0, 5.0], vec![]),
            ErrorCode::GoalOutOfBounds,
            "goal",
        ),
        (
            GoalRequest::to([f64::NAN, 5.0], vec![]),
            ErrorCode::InvalidRequest,
            "goal",
        ),
        (
            GoalRequest::to([5.0, 5.0], vec![[1.0, 1.0]; 65]),
            ErrorCode::TooLarge,
            "waypoints",
        ),
    ];
    for (request, code, field) in bad {
        let (got, message) = refused(bus.call(&goal_a, &request, CALL).await);
        assert_eq!(got, code, "{message}");
        assert!(message.contains(field), "{message}");
    }
    let (code, _) = refused(
        bus.call(
            &keys.robot_goal("zz").expect("key"),
            &GoalRequest::to([5.0, 5.0], vec![]),
            CALL,
        )
        .await,
    );
    assert_eq!(code, ErrorCode::UnknownRobot);
}

/// Part of [`goals_with_waypoints_preemption_cancel_and_bad_requests`].
async fn a_goal_through_a_waypoint(
    bus: &Bus,
    keys: &Keys,
    statuses: &mut transport::Inbox<GoalStatus>,
) {
    let goal_a = keys.robot_goal("a").expect("key");
    // A goal through a waypoint: accepted, visited in order, succeeded where it ends.
    let mut request = GoalRequest::to([10.0, 30.0], vec![[10.0, 10.0]]);
    request.id = Some("mine".into());
    let accepted: GoalAccepted = bus.call(&goal_a, &request, CALL).await.expect("accepted");
    assert_eq!(accepted.id, "mine");
    let first = status_until(statuses, "a", "the goal is under way", |s| {
        s.id.as_deref() == Some("mine")
    })
    .await;
    assert_eq!(first.waypoints, vec![[10.0, 10.0]], "{first:?}");
    assert!(first.distance_remaining > 25.0, "{first:?}");
    let past = status_until(statuses, "a", "the waypoint is behind", |s| {
        s.id.as_deref() == Some("mine") && s.waypoints.is_empty()
    })
    .await;
    assert_eq!(past.state, GoalState::Executing);
    let done = status_until(statuses, "a", "the goal succeeded", |s| {
        s.state == GoalState::Succeeded
    })
    .await;
    assert!(close(done.position, [10.0, 30.0], 0.6), "{done:?}");
}

/// Part of [`goals_with_waypoints_preemption_cancel_and_bad_requests`].
async fn a_new_goal_replaces_the_old(
    bus: &Bus,
    keys: &Keys,
    statuses: &mut transport::Inbox<GoalStatus>,
) {
    // A new goal replaces the current one; the robot ends at the second.
    let goal_b = keys.robot_goal("b").expect("key");
    let far: GoalAccepted = bus
        .call(&goal_b, &GoalRequest::to([36.0, 38.0], vec![]), CALL)
        .await
        .expect("accepted");
    let near: GoalAccepted = bus
        .call(&goal_b, &GoalRequest::to([30.0, 10.0], vec![]), CALL)
        .await
        .expect("accepted");
    assert_ne!(far.id, near.id);
    let replaced = status_until(statuses, "b", "the new goal replaced the old", |s| {
        s.id == Some(near.id.clone())
    })
    .await;
    assert!(replaced.reason.is_some_and(|r| r.contains(&far.id)));
    let done = status_until(statuses, "b", "the second goal succeeded", |s| {
        s.id == Some(near.id.clone()) && s.state == GoalState::Succeeded
    })
    .await;
    assert!(close(done.position, [30.0, 10.0], 0.6), "{done:?}");
}

/// Part of [`goals_with_waypoints_preemption_cancel_and_bad_requests`].
async fn a_canceled_goal_holds(
    bus: &Bus,
    keys: &Keys,
    statuses: &mut transport::Inbox<GoalStatus>,
) {
    let goal_a = keys.robot_goal("a").expect("key");
    // Canceled on its way, a robot holds where it is.
    let long: GoalAccepted = bus
        .call(&goal_a, &GoalRequest::to([3.0, 3.0], vec![]), CALL)
        .await
        .expect("accepted");
    status_until(statuses, "a", "it is on its way", |s| {
        s.id == Some(long.id.clone())
            && s.mode != proto::msg::RobotMode::Arrived
            && s.distance_remaining < 20.0
    })
    .await;
    let canceled: GoalStatus = bus
        .call(
            &keys.robot_cancel("a").expect("key"),
            &CancelRequest::default(),
            CALL,
        )
        .await
        .expect("canceled");
    assert_eq!(canceled.state, GoalState::Canceled);
    let held = canceled.position;
    let later = status_until(statuses, "a", "ten seconds have passed", |s| {
        s.stamp > canceled.stamp + 10.0
    })
    .await;
    assert_eq!(later.state, GoalState::Canceled);
    assert!(
        close(later.position, held, 1.5),
        "it held: {held:?} then {later:?}"
    );
    assert!(
        !close(later.position, [3.0, 3.0], 5.0),
        "it did not go on: {later:?}"
    );
}

#[test]
fn goals_with_waypoints_preemption_cancel_and_bad_requests() {
    let dir = TempDir::new("goals");
    let ns = unique_namespace("goals");
    let file = scenario(&dir);
    let out = dir.0.join("run");
    let fleet = start(file.to_str().expect("utf-8"), &out, &ns, &["--serve"]);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let bus = client(&ns).await;
        wait_ready(&bus).await;
        let keys = Keys::new(&ns).expect("keys");
        let mut statuses = bus
            .subscribe::<GoalStatus>(&keys.all_goal_statuses(), 65_536)
            .await
            .expect("sub");
        bad_goals(&bus, &keys).await;
        a_goal_through_a_waypoint(&bus, &keys, &mut statuses).await;
        a_new_goal_replaces_the_old(&bus, &keys, &mut statuses).await;
        a_canceled_goal_holds(&bus, &keys, &mut statuses).await;
        bus.close().await;
    });
    stop(fleet, &out);
}

/// Part of [`tasks_go_to_the_robot_nearest_by_way_and_survive_a_killed_dispatcher`]: the
/// first task's id.
async fn nearest_by_way(
    bus: &Bus,
    keys: &Keys,
    tasks: &mut transport::Inbox<TaskStatus>,
) -> String {
    // Nearest by way, not as the crow flies: b, round the wall's end from a.
    let first: TaskAccepted = bus
        .call(&keys.tasks(), &TaskRequest::to(vec![[23.0, 5.0]]), CALL)
        .await
        .expect("accepted");
    let until = tokio::time::Instant::now() + STEP;
    let assigned = loop {
        match tokio::time::timeout_at(until, tasks.recv()).await {
            Ok(Some(Incoming::Message { message, .. }))
                if message.id == first.id && message.robot.is_some() =>
            {
                break message;
            }
            Ok(Some(_)) => {}
            _ => panic!("the task was not assigned"),
        }
    };
    assert_eq!(assigned.robot.as_deref(), Some("b"), "{assigned:?}");
    assert!(
        assigned.planned_way.is_some_and(|w| w > 15.0 && w < 30.0),
        "{assigned:?}"
    );
    // Bad tasks: each refused with its code.
    for (request, code) in [
        (
            TaskRequest::to(vec![[20.0, 10.0]]),
            ErrorCode::GoalInObstacle,
        ),
        (
            TaskRequest::to(vec![[41.0, 10.0]]),
            ErrorCode::GoalOutOfBounds,
        ),
        (
            TaskRequest {
                robots: vec!["zz".into()],
                ..TaskRequest::to(vec![[5.0, 5.0]])
            },
            ErrorCode::UnknownRobot,
        ),
    ] {
        match bus
            .call::<_, TaskAccepted>(&keys.tasks(), &request, CALL)
            .await
        {
            Err(CallError::Rejected(r)) => assert_eq!(r.error, code, "{r:?}"),
            other => panic!("{request:?}: {other:?}"),
        }
    }
    first.id
}

/// Part of [`tasks_go_to_the_robot_nearest_by_way_and_survive_a_killed_dispatcher`].
async fn a_killed_dispatcher_loses_none(bus: &Bus, keys: &Keys, out: &Path, first: String) {
    // Tasks for a alone, more than it does at once; the dispatcher is killed with them
    // queued, and the one started again does every one.
    let mut ids = vec![first];
    for place in [[5.0, 5.0], [5.0, 25.0], [12.0, 15.0]] {
        let request = TaskRequest {
            robots: vec!["a".into()],
            ..TaskRequest::to(vec![place])
        };
        let accepted: TaskAccepted = bus
            .call(&keys.tasks(), &request, CALL)
            .await
            .expect("accepted");
        ids.push(accepted.id);
    }
    let pid = child_pids(out)
        .into_iter()
        .find(|(n, _)| n == "dispatcher")
        .map(|(_, p)| p)
        .expect("dispatcher pid");
    Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status()
        .expect("kill");
    let until = Instant::now() + STEP * 2;
    loop {
        let list = bus
            .call::<_, TaskList>(
                &keys.task_list(),
                &TaskListRequest::default(),
                Duration::from_secs(5),
            )
            .await;
        if let Ok(list) = list {
            assert_eq!(list.tasks.len(), ids.len(), "no task lost: {list:?}");
            assert!(
                list.tasks.iter().all(|t| t.state != TaskState::Failed),
                "{list:?}"
            );
            if list.tasks.iter().all(|t| t.state == TaskState::Succeeded) {
                break;
            }
        }
        assert!(Instant::now() < until, "the tasks were not all done");
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

#[test]
fn tasks_go_to_the_robot_nearest_by_way_and_survive_a_killed_dispatcher() {
    let dir = TempDir::new("tasks");
    let ns = unique_namespace("tasks");
    let file = scenario(&dir);
    let out = dir.0.join("run");
    let fleet = start(file.to_str().expect("utf-8"), &out, &ns, &["--serve"]);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let bus = client(&ns).await;
        wait_ready(&bus).await;
        let keys = Keys::new(&ns).expect("keys");
        let mut tasks = bus
            .subscribe::<TaskStatus>(&keys.all_task_statuses(), 65_536)
            .await
            .expect("sub");
        let first = nearest_by_way(&bus, &keys, &mut tasks).await;
        a_killed_dispatcher_loses_none(&bus, &keys, &out, first).await;
        bus.close().await;
    });
    stop(fleet, &out);
    // The dispatcher started again took the four tasks from its store.
    let log = std::fs::read_to_string(out.join("logs/dispatcher.log")).unwrap_or_default();
    assert!(log.contains("0 tasks accepted, 4 reloaded"), "{log}");
}

/// The Python client: only documented keys, JSON, no fleet code.
#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh; .ci/run installs it"]
fn a_python_client_sends_goals_and_tasks_in_json() {
    let dir = TempDir::new("py-missions");
    let ns = unique_namespace("pymissions");
    let file = scenario(&dir);
    let out = dir.0.join("run");
    let fleet = start(file.to_str().expect("utf-8"), &out, &ns, &["--serve"]);
    let endpoint = tests::launcher::socket_endpoint(&ns);
    let summary = dir.0.join("client.json");
    let mut client = Command::new(tests::python());
    client
        .arg(tests::python_script("missions_client.py"))
        .args(["--connect", &endpoint, "--namespace", &ns, "--summary"])
        .arg(&summary);
    let mut client = Child::spawn(client);
    let status = wait(&mut client, DEADLINE);
    let seen = std::fs::read_to_string(&summary).unwrap_or_default();
    assert!(status.success(), "the Python client failed: {seen}");
    let seen: serde_json::Value = serde_json::from_str(&seen).expect("json");
    assert_eq!(seen["problems"], serde_json::json!([]), "{seen}");
    stop(fleet, &out);
}

/// The lifelong benchmark's smoke case: a few minutes of tasks on Nav2's depot map; the long
/// sweeps are `fleet bench lifelong` itself (docs/missions.md).
#[test]
fn a_short_lifelong_run_loses_no_task() {
    let dir = TempDir::new("lifelong");
    let out = dir.0.join("bench");
    let status = Command::new(tests::binary("fleet", "fleet"))
        .current_dir(tests::workspace_root())
        .args([
            "bench",
            "lifelong",
            "--map",
            "maps/depot.yaml",
            "--robots",
            "3",
            "--hours",
            "0.03",
            "--seed",
            "5",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("the bench runs");
    let text = std::fs::read_to_string(out.join("lifelong.json")).expect("lifelong.json");
    let m: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert!(status.success(), "{m:#}");
    assert_eq!(m["lost"], 0, "{m:#}");
    assert_eq!(m["contacts"], 0, "{m:#}");
    assert!(m["completed"].as_u64().is_some_and(|n| n >= 2), "{m:#}");
    assert!(num_of(&m["fleet_time"]) >= 100.0, "{m:#}");
}

fn num_of(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// `fleet` as a person types it: the commands of docs/missions.md against
/// `scenarios/warehouse-missions.toml` served in a namespace of the test's own.
#[test]
fn the_command_line_reaches_a_serving_fleet_by_its_namespace() {
    let dir = TempDir::new("cli-missions");
    let ns = unique_namespace("climissions");
    let out = dir.0.join("run");
    let fleet = start("scenarios/warehouse-missions.toml", &out, &ns, &["--serve"]);
    let tool = |args: &[&str]| {
        let o = Command::new(tests::binary("fleet", "fleet"))
            .args(args)
            .args(["--namespace", &ns])
            .output()
            .expect("fleet runs");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
            String::from_utf8_lossy(&o.stderr).into_owned(),
        )
    };
    // The fleet is up once every robot answers.
    let until = Instant::now() + STEP;
    loop {
        let (code, stdout, _) = tool(&["status"]);
        if code == Some(0) && stdout.lines().filter(|l| l.contains(" idle ")).count() == 8 {
            break;
        }
        assert!(Instant::now() < until, "the fleet did not answer: {stdout}");
        std::thread::sleep(Duration::from_millis(500));
    }
    let (code, stdout, stderr) = tool(&["goal", "r1", "-6.8,-10", "--then", "-12.8,-5.4"]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    assert!(stdout.starts_with("r1: goal r1-g"), "{stdout}");
    let (code, stdout, _) = tool(&["cancel", "r1"]);
    assert_eq!(code, Some(0));
    assert!(stdout.contains("canceled"), "{stdout}");
    let (code, _, stderr) = tool(&["goal", "r1", "100,100"]);
    assert_eq!(code, Some(1), "a refusal exits 1");
    assert!(stderr.contains("refused: goal_out_of_bounds"), "{stderr}");
    let (code, stdout, _) = tool(&["task", "9.4,-18.8", "--priority", "2"]);
    assert_eq!(code, Some(0));
    assert!(stdout.contains("task t1 accepted"), "{stdout}");
    let (code, stdout, _) = tool(&["tasks"]);
    assert_eq!(code, Some(0));
    assert!(stdout.lines().any(|l| l.starts_with("t1 ")), "{stdout}");
    let (code, stdout, _) = tool(&["cancel", "--task", "t1"]);
    assert_eq!(code, Some(0));
    assert!(
        stdout.contains("t1: canceled") || stdout.contains("t1: succeeded"),
        "{stdout}"
    );
    let (code, _, stderr) = tool(&["cancel", "--task", "t99"]);
    assert_eq!(code, Some(1));
    assert!(stderr.contains("unknown_task"), "{stderr}");
    stop(fleet, &out);
}

/// The fuzzing bench's smoke case: 300 seeded requests, good, odd and broken (JSON, bincode,
/// garbage, a foreign encoding), against the serving test fleet (`fleet bench fuzz`; its
/// 2,000-request run is in docs/missions.md): each is answered, accepted or with a coded
/// error, and the fleet then still completes a task per robot and ends cleanly.
#[test]
fn fuzzed_requests_are_each_answered_and_the_fleet_still_works() {
    let dir = TempDir::new("fuzz");
    let file = scenario(&dir);
    let out = dir.0.join("bench");
    let status = Command::new(tests::binary("fleet", "fleet"))
        .current_dir(tests::workspace_root())
        .args([
            "bench",
            "fuzz",
            "--requests",
            "300",
            "--seed",
            "1",
            "--scenario",
        ])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .status()
        .expect("the bench runs");
    let text = std::fs::read_to_string(out.join("fuzz.json")).expect("fuzz.json");
    let m: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert!(status.success(), "{m:#}");
    assert_eq!(m["requests"], 300, "{m:#}");
    assert_eq!(m["unanswered"], 0, "{m:#}");
    assert_eq!(m["unreadable"], 0, "{m:#}");
    assert!(m["accepted"].as_u64().is_some_and(|n| n >= 100), "{m:#}");
    let refused = m["refused"].as_object().expect("refusals by code");
    for code in [
        "invalid_request",
        "goal_in_obstacle",
        "goal_out_of_bounds",
        "unknown_robot",
        "too_large",
        "unsupported_version",
        "unsupported_encoding",
    ] {
        assert!(refused.contains_key(code), "no {code}: {m:#}");
    }
    assert_eq!(m["completed_after"], m["tasks_after"], "{m:#}");
    assert_eq!(m["clean_end"], true, "{m:#}");
}
