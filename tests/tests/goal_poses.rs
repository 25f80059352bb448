//! Goal poses from the tools people point with, end to end on `fleet run --serve`:
//! - ROS 2 (what RViz's "2D Goal Pose" publishes): a `geometry_msgs/msg/PoseStamped` in
//!   rmw_zenoh's format on `/r2/goal_pose` moves r2; one on `/goal_pose` becomes a task that
//!   the nearest free robot does; a pose in another frame, a NaN pose and a sample of another
//!   type are dropped and the fleet goes on;
//! - Foxglove (`tests/python/foxglove_client.py`, a WebSocket client with subprotocol
//!   `foxglove.sdk.v1` that knows only the protocol): it advertises channels, publishes JSON
//!   poses on `/r1/goal_pose` and `/goal_pose`, and r1 goes there, then r2 does the task.
//!
//! The world: 40 × 40, no obstacle; r1 at (5, 5), r2 at (35, 35).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use proto::keys::Role;
use proto::mission::{GoalState, GoalStatus, TaskState, TaskStatus};
use proto::ros2::msgs::{Header, Point, Pose, PoseStamped, Quaternion};
use proto::ros2::{Entity, EntityKind, Node, Qos, RosType, msgs};
use tests::launcher::{DEADLINE, fleet, live_view_url, report, start, wait};
use tests::{Child, TempDir, unique_namespace};
use transport::{Bus, Incoming};

/// Far more than any step takes on 2 cores.
const STEP: Duration = Duration::from_secs(240);

fn scenario(dir: &TempDir) -> PathBuf {
    let file = dir.0.join("goal-poses.toml");
    std::fs::write(
        &file,
        "[world]\nbounds = [0.0, 0.0, 40.0, 40.0]\n\
         [run]\nuntil = \"stopped\"\n\
         [ros2]\n\
         [[robots]]\nid = \"r1\"\nstart = [5.0, 5.0]\nspeed = 2.0\nradius = 0.5\n\
         [[robots]]\nid = \"r2\"\nstart = [35.0, 35.0]\nspeed = 2.0\nradius = 0.5\n",
    )
    .expect("scenario written");
    file
}

/// A client of the fleet in namespace `ns`, once the dispatcher and both agents are up, and
/// its subscriptions to every robot's goal status and every task's status.
async fn client(
    ns: &str,
) -> (
    Bus,
    transport::Inbox<GoalStatus>,
    transport::Inbox<TaskStatus>,
) {
    let bus = tests::launcher::client_bus(ns, STEP).await;
    bus.wait_for(Role::Dispatcher, STEP)
        .await
        .expect("dispatcher up");
    let until = Instant::now() + STEP;
    while bus.alive(Role::Agent).await.expect("alive").len() < 2 {
        assert!(Instant::now() < until, "the agents did not come up");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let keys = bus.keys().clone();
    let statuses = bus
        .subscribe(&keys.all_goal_statuses(), 256)
        .await
        .expect("statuses");
    let tasks = bus
        .subscribe(&keys.all_task_statuses(), 256)
        .await
        .expect("tasks");
    (bus, statuses, tasks)
}

fn pose(x: f64, y: f64, frame: &str) -> PoseStamped {
    PoseStamped {
        header: Header {
            frame_id: frame.into(),
            ..Header::default()
        },
        pose: Pose {
            position: Point { x, y, z: 0.0 },
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            },
        },
    }
}

fn close(p: [f64; 2], q: [f64; 2]) -> bool {
    (p[0] - q[0]).hypot(p[1] - q[1]) <= 0.5
}

/// The first message of `inbox` that `ok` takes, within [`STEP`]; `nudge` runs at once and
/// then every second until then (a sample published before the route to its subscriber was
/// up is lost).
async fn until<T>(
    inbox: &mut transport::Inbox<T>,
    what: &str,
    ok: impl Fn(&T) -> bool,
    mut nudge: impl AsyncFnMut(),
) -> T {
    let until = tokio::time::Instant::now() + STEP;
    let mut every = tokio::time::interval(Duration::from_secs(1));
    loop {
        tokio::select! {
            m = inbox.recv() => match m {
                Some(Incoming::Message { message, .. }) if ok(&message) => return message,
                Some(_) => {}
                None => panic!("{what}: the messages ended"),
            },
            _ = every.tick() => {
                assert!(tokio::time::Instant::now() < until, "{what}: not within {STEP:?}");
                nudge().await;
            }
        }
    }
}

/// Stops the fleet with Ctrl-C; it ends cleanly, without a contact.
fn stop(mut fleet: Child, out: &Path) {
    let status = fleet
        .interrupt(Duration::from_secs(60))
        .expect("the fleet stops on Ctrl-C");
    let r = report(out);
    assert!(status.success(), "{r:#}");
    assert_eq!(r["contacts"].as_array().map(Vec::len), Some(0), "{r:#}");
}

#[test]
fn rviz_s_goal_poses_move_a_robot_and_give_the_fleet_a_task() {
    let dir = TempDir::new("goal-poses");
    let ns = unique_namespace("goalposes");
    let file = scenario(&dir);
    let out = dir.0.join("run");
    let fleet = start(file.to_str().expect("utf-8"), &out, &ns, &["--serve"]);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let (bus, mut statuses, mut tasks) = client(&ns).await;
        // An RViz of its own: a node and two publishers of PoseStamped.
        let node = Node {
            domain: 0,
            zid: bus.zid(),
            nid: 0,
            namespace: "/".into(),
            name: "rviz".into(),
        };
        let _node = bus.ros2_node(&node).await.expect("node");
        let publisher = async |id, topic: &str| {
            let e = Entity {
                node: node.clone(),
                id,
                kind: EntityKind::Publisher,
                topic: topic.into(),
                info: PoseStamped::INFO,
                qos: Qos::DEFAULT,
            };
            bus.ros2_publisher::<PoseStamped>(&e)
                .await
                .expect("publisher")
        };
        let to_r2 = publisher(1, "/r2/goal_pose").await;
        let to_fleet = publisher(2, "/goal_pose").await;
        // Wrong ones first: another frame, NaN, another type on the topic.
        to_r2.put(&pose(30.0, 30.0, "odom")).await.expect("put");
        to_fleet
            .put(&pose(f64::NAN, 5.0, "map"))
            .await
            .expect("put");
        let twist = Entity {
            node: node.clone(),
            id: 3,
            kind: EntityKind::Publisher,
            topic: "/goal_pose".into(),
            info: msgs::Twist::INFO,
            qos: Qos::DEFAULT,
        };
        let twists = bus
            .ros2_publisher::<msgs::Twist>(&twist)
            .await
            .expect("publisher");
        twists.put(&msgs::Twist::default()).await.expect("put");
        // r2 goes to (30, 30), in frame map.
        let place = pose(30.0, 30.0, "map");
        let done = until(
            &mut statuses,
            "r2 at (30, 30)",
            |s| {
                s.robot == "r2"
                    && s.state == GoalState::Succeeded
                    && s.goal.is_some_and(|g| close(g, [30.0, 30.0]))
            },
            async || to_r2.put(&place).await.expect("put"),
        )
        .await;
        assert!(close(done.position, [30.0, 30.0]), "{done:?}");
        // A task near r1, which is free and nearest: it does it.
        let place = pose(9.0, 5.0, "map");
        let task = until(
            &mut tasks,
            "the task to (9, 5) done",
            |t| t.state == TaskState::Succeeded && close(t.places[0], [9.0, 5.0]),
            async || to_fleet.put(&place).await.expect("put"),
        )
        .await;
        assert_eq!(task.robot.as_deref(), Some("r1"), "{task:?}");
        bus.close().await;
    });
    stop(fleet, &out);
    // The pose in frame odom was dropped, named in r2's agent's log.
    let log = std::fs::read_to_string(out.join("logs/agent-r2.log")).expect("agent log");
    assert!(log.contains("odom"), "{log}");
}

/// Foxglove's 3D panel as a Python client of the protocol publishes the poses.
#[test]
#[ignore = "needs FLEET_PYTHON with websockets; .ci/run installs it"]
fn a_foxglove_client_publishes_goal_poses() {
    let dir = TempDir::new("foxglove-poses");
    let ns = unique_namespace("foxposes");
    let file = scenario(&dir);
    let out = dir.0.join("run");
    let mut cmd = fleet(
        file.to_str().expect("utf-8"),
        &out,
        &ns,
        &["--serve", "--foxglove", "127.0.0.1:0"],
    );
    cmd.stdout(Stdio::null()).stderr(Stdio::piped());
    let mut fleet = Child(cmd.spawn().expect("fleet starts"));
    let url = live_view_url(&mut fleet);
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let (bus, mut statuses, mut tasks) = client(&ns).await;
        let summary = dir.0.join("foxglove.json");
        let mut client = Command::new(tests::python());
        client
            .arg(tests::python_script("foxglove_client.py"))
            .args([
                "--url",
                &url,
                "--goal",
                "/r1/goal_pose=12,6",
                "--goal",
                "/goal_pose=28,34",
            ])
            .arg("--summary")
            .arg(&summary);
        let mut client = Child::spawn(client);
        let status = wait(&mut client, DEADLINE);
        let seen = std::fs::read_to_string(&summary).unwrap_or_default();
        assert!(status.success(), "the Foxglove client failed: {seen}");
        let seen: serde_json::Value = serde_json::from_str(&seen).expect("json");
        assert_eq!(seen["problems"], serde_json::json!([]), "{seen:#}");
        let done = until(
            &mut statuses,
            "r1 at (12, 6)",
            |s| {
                s.robot == "r1"
                    && s.state == GoalState::Succeeded
                    && s.goal.is_some_and(|g| close(g, [12.0, 6.0]))
            },
            async || {},
        )
        .await;
        assert!(close(done.position, [12.0, 6.0]), "{done:?}");
        let task = until(
            &mut tasks,
            "the task to (28, 34) done",
            |t| t.state == TaskState::Succeeded && close(t.places[0], [28.0, 34.0]),
            async || {},
        )
        .await;
        assert_eq!(task.robot.as_deref(), Some("r2"), "{task:?}");
        bus.close().await;
    });
    stop(fleet, &out);
}
