//! ROS 2 on zenoh, checked against implementations that share no code with the fleet: Python
//! `rosbags` (CDR, type hashes) and `eclipse-zenoh`, driving a stand-in ROS 2 robot
//! (`tests/python/ros2_robot.py`) that speaks only rmw_zenoh's format.
//!
//! They need a Python with both packages: `.ci/run` makes one (a venv with
//! `eclipse-zenoh==1.10.2` and `rosbags`) and runs these with `--ignored`, naming it in
//! `FLEET_PYTHON`. A plain `cargo test` lists them as ignored.

use std::path::{Path, PathBuf};
use std::process::Command;

use proto::msg::{Odometry, RobotState, Track, VelocityCommand};
use proto::ros2::{self, RosType, convert, msgs};
use proto::settings::Ros2Frame;
use serde_json::{Value, json};
use tests::launcher::{DEADLINE, assert_nothing_left, num, report, start, wait};
use tests::{Child, TempDir, python, python_script, unique_namespace, workspace_root};

const NEEDS_PYTHON: &str =
    "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them";

fn sample<T: RosType>(m: &T) -> Value {
    json!({
        "type": T::INFO.name,
        "hash": T::INFO.hash,
        "message": m,
        "cdr": ros2::encode(m).expect("encodes").iter().map(|b| format!("{b:02x}")).collect::<String>(),
    })
}

#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn the_action_s_service_and_message_hashes_are_those_rosbags_computes() {
    // The script first reproduces the published hashes of CancelGoal and Fibonacci's services.
    let out = Command::new(python())
        .arg(python_script("type_hashes.py"))
        .arg("--check")
        .output()
        .expect(NEEDS_PYTHON);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    use ros2::action::{self, FeedbackMessage, GoalStatusArray};
    let ours = [
        action::SEND_GOAL,
        action::GET_RESULT,
        action::CANCEL_GOAL,
        FeedbackMessage::INFO,
        GoalStatusArray::INFO,
        msgs::PoseStamped::INFO,
    ];
    for info in ours {
        let line = format!("{} {}", info.name, info.hash);
        assert!(text.lines().any(|l| l == line), "{line} not in:\n{text}");
    }
}

#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn type_hashes_and_cdr_bytes_are_those_of_rosbags() {
    let cmd = VelocityCommand {
        version: 1,
        robot: "r1".into(),
        stamp: 1_797_000_000.25,
        linear: [0.5, 0.0],
        angular: -0.3,
    };
    let origin = map::motion::Pose {
        x: 20.0,
        y: 100.0,
        heading: 0.4,
    };
    let odometry = Odometry {
        version: 1,
        robot: "r1".into(),
        stamp: 12.75,
        pose: [21.0, 100.5, 0.6],
        linear: [0.8, 0.0],
        angular: 0.2,
        pose_sigma: 0.0,
    };
    let mut odom = convert::odometry_to_ros(&odometry, Ros2Frame::Odom, origin);
    odom.pose.covariance.0[0] = 0.01;
    odom.twist.covariance.0[35] = 0.02;
    let mut states = vec![
        RobotState::at("r1", 3.0, [10.0, 20.0]),
        RobotState::at("r2", 3.0, [30.0, 5.0]),
    ];
    states[1].radius = 0.4;
    let tracks = [Track {
        id: 7,
        position: [50.0, 60.0],
        velocity: [1.0, -1.0],
        radius: 2.0,
        covariance: None,
    }];
    let samples = vec![
        sample(&convert::twist_of(&cmd)),
        sample(&convert::twist_stamped_of(&cmd)),
        sample(&odom),
        sample(&convert::path_of(
            &[[0.0, 0.0], [3.0, 4.0], [3.0, 9.0]],
            5.5,
        )),
        sample(&convert::robot_markers(&states, 3.0)),
        sample(&convert::track_markers(&tracks, 3.0)),
        sample(&convert::clock_of(42.000_000_5)),
        sample(&msgs::PoseStamped {
            header: msgs::Header {
                stamp: msgs::Time { sec: 7, nanosec: 9 },
                frame_id: "map".into(),
            },
            pose: msgs::Pose {
                position: msgs::Vector3 {
                    x: 1.5,
                    y: -2.0,
                    z: 0.0,
                },
                orientation: msgs::Quaternion::from_yaw(1.0),
            },
        }),
    ];
    assert_eq!(
        samples.len(),
        ros2::TYPES.len() + 1,
        "every type, markers twice"
    );
    let dir = TempDir::new("ros2-cdr");
    let file = dir.0.join("samples.json");
    std::fs::write(&file, serde_json::to_string(&samples).expect("json")).expect("write");
    let out = Command::new(python())
        .arg(python_script("ros2_check.py"))
        .arg(&file)
        .output()
        .expect(NEEDS_PYTHON);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        text.matches("hash ok, cdr ok").count(),
        samples.len(),
        "{text}"
    );
    // Ours decodes what we wrote, too.
    let bytes = ros2::encode(&odom).expect("encodes");
    assert_eq!(
        ros2::decode::<msgs::Odometry>(&bytes).expect("decodes"),
        odom
    );
}

/// A ROS 2 robot beside another: `r1` is a ROS 2 base in namespace `/robot1`, in its odom
/// frame; `r2` a base on the fleet's own keys (the example unicycle base).
fn ros2_scenario(dir: &TempDir, stamped: bool) -> PathBuf {
    let scenario = dir.0.join("ros2.toml");
    let cmd = if stamped { "twist_stamped" } else { "twist" };
    std::fs::write(
        &scenario,
        format!(
            r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[ros2]
domain = 0
[[robots]]
id = "r1"
start = [20.0, 100.0]
goal = [44.0, 100.0]
speed = 6.0
max_yaw_rate = 3.0
base = "ros2"
ros2_namespace = "/robot1"
ros2_cmd = "{cmd}"
[[robots]]
id = "r2"
start = [20.0, 60.0]
goal = [44.0, 60.0]
speed = 6.0
max_yaw_rate = 3.0
[clock]
mode = "realtime"
step = 0.1
[run]
time_limit = 90.0
"#
        ),
    )
    .expect("scenario");
    scenario
}

#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn a_ros2_robot_speaking_only_rmw_zenoh_is_driven_to_its_goal() {
    for stamped in [false, true] {
        let dir = TempDir::new("ros2-robot");
        let ns = unique_namespace("ros2");
        let scenario = ros2_scenario(&dir, stamped);
        let rt = tokio::runtime::Runtime::new().expect("runtime");
        let endpoint = dir.endpoint("site");
        let _site = rt.block_on(tests::listening_bus(&ns, &endpoint, false));
        let mut source = Command::new(tests::example("obstacle-tracker", "circle_obstacle"));
        source
            .args(tests::hub_args(&ns, &endpoint))
            .args(["--center", "150,150", "--radius", "10", "--source", "lidar"]);
        let _source = Child::spawn(source);
        let summary = dir.0.join("robot.json");
        let mut robot = Command::new(python());
        robot
            .arg(python_script("ros2_robot.py"))
            .args(["--connect", &endpoint, "--ns", "/robot1", "--summary"])
            .arg(&summary);
        if stamped {
            robot.arg("--stamped");
        }
        let mut robot = Child::spawn(robot);
        let mut base = Command::new(tests::example("simulator", "unicycle_base"));
        base.args(tests::hub_args(&ns, &endpoint))
            .args(["--robot", "r2", "--scenario"])
            .arg(&scenario);
        let _base = Child::spawn(base);
        let out = dir.0.join("run");
        let mut fleet = start(
            scenario.to_str().expect("utf-8"),
            &out,
            &ns,
            &["--no-sim", "--connect", &endpoint],
        );
        let status = wait(&mut fleet, DEADLINE);
        let r = report(&out);
        assert!(status.success(), "fleet run failed ({status}): {r:#}");
        // Both arrive: the ROS 2 robot, and the other beside it as without ROS 2.
        for robot in r["robots"].as_array().expect("robots") {
            assert_eq!(robot["arrived"], true, "{robot}");
            assert_eq!(robot["driven"]["limits_kept"], true, "{robot}");
        }
        // The robot stops once the commands stop; what it saw:
        assert!(
            wait(&mut robot, DEADLINE).success(),
            "the stand-in robot failed"
        );
        let seen: Value =
            serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary"))
                .expect("json");
        assert!(num(&seen["commands"]) > 20.0, "{seen}");
        assert_eq!(
            seen["bad"],
            json!([]),
            "every sample decodes with a valid attachment"
        );
        assert!(num(&seen["plans"]) >= 1.0, "{seen}");
        assert!(num(&seen["robot_markers"]) >= 1.0, "{seen}");
        assert!(num(&seen["track_markers"]) >= 1.0, "{seen}");
        assert_eq!(seen["token_errors"], json!([]), "{seen}");
        // Where the stand-in ended, in its odom frame: 24 units ahead of its start, within
        // the agent's arrival tolerance (0.5) plus what it covers at 6 m/s between the last
        // command and the stop reaching it on a loaded machine in real time (up to its 0.5 s
        // watchdog, braking included): the check is where it was driven, not how fast a stop
        // travels.
        let (x, y) = (num(&seen["last_pose"][0]), num(&seen["last_pose"][1]));
        assert!((x - 24.0).abs() < 2.0 && y.abs() < 0.5, "{seen}");
        check_tokens(&seen["tokens"], stamped);
        // The agent dropped and counted the four bad samples, and went on.
        let log = std::fs::read_to_string(out.join("logs/agent-r1.log")).expect("agent log");
        assert!(log.contains("4 samples dropped"), "{log}");
        assert_nothing_left(&out);
    }
}

/// The page's "Try it" as written but for the endpoint (a unix socket for the port): the
/// shipped `scenarios/ros2-robot.toml`, the launcher as the router listening for the robot
/// and the live source, which connect to it.
#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn the_pages_try_it_drives_the_shipped_ros2_scenario() {
    let dir = TempDir::new("ros2-try");
    let ns = unique_namespace("ros2try");
    let scenario = workspace_root().join("scenarios/ros2-robot.toml");
    let socket = dir.0.join("fleet.sock");
    let endpoint = format!("unixsock-stream/{}", socket.display());
    let out = dir.0.join("run");
    let mut fleet = start(
        scenario.to_str().expect("utf-8"),
        &out,
        &ns,
        &["--no-sim", "--listen", &endpoint],
    );
    // The others connect once the launcher listens.
    tests::launcher::wait_for_socket(&socket);
    let mut source = Command::new(tests::example("obstacle-tracker", "circle_obstacle"));
    source
        .args(["--namespace", &ns, "--connect", &endpoint])
        .args(["--center", "150,150", "--radius", "10", "--source", "lidar"]);
    let _source = Child::spawn(source);
    let summary = dir.0.join("robot.json");
    let mut robot = Command::new(python());
    robot
        .arg(python_script("ros2_robot.py"))
        .args(["--connect", &endpoint, "--summary"])
        .arg(&summary);
    let mut robot = Child::spawn(robot);
    let status = wait(&mut fleet, DEADLINE);
    let r = report(&out);
    assert!(status.success(), "fleet run failed ({status}): {r:#}");
    let r1 = &r["robots"][0];
    assert_eq!(r1["arrived"], true, "{r1}");
    assert_eq!(r1["driven"]["limits_kept"], true, "{r1}");
    assert!(
        wait(&mut robot, DEADLINE).success(),
        "the stand-in robot failed"
    );
    let seen: Value =
        serde_json::from_str(&std::fs::read_to_string(&summary).expect("summary")).expect("json");
    assert!(num(&seen["commands"]) > 20.0, "{seen}");
    assert_eq!(seen["bad"], json!([]), "{seen}");
    assert_nothing_left(&out);
}

/// The fleet's tokens as the stand-in parsed them: the agent's node in `/robot1` with its
/// `cmd_vel` publisher, `plan` publisher and `odom` subscription; the launcher's node `/fleet`.
fn check_tokens(tokens: &Value, stamped: bool) {
    let tokens = tokens.as_array().expect("tokens");
    let has = |kind: &str, ns: &str, node: &str, topic: Option<&str>| {
        tokens.iter().any(|t| {
            t["kind"] == kind
                && t["namespace"] == ns
                && t["node"] == node
                && topic.is_none_or(|topic| t["topic"] == topic)
        })
    };
    assert!(has("NN", "/robot1", "fleet_agent", None), "{tokens:?}");
    assert!(
        has("MP", "/robot1", "fleet_agent", Some("/robot1/cmd_vel")),
        "{tokens:?}"
    );
    assert!(
        has("MP", "/robot1", "fleet_agent", Some("/robot1/plan")),
        "{tokens:?}"
    );
    assert!(
        has("MS", "/robot1", "fleet_agent", Some("/robot1/odom")),
        "{tokens:?}"
    );
    assert!(has("NN", "/", "fleet", None), "{tokens:?}");
    assert!(has("MP", "/", "fleet", Some("/fleet/robots")), "{tokens:?}");
    let cmd = if stamped {
        msgs::TwistStamped::INFO
    } else {
        msgs::Twist::INFO
    };
    assert!(
        tokens.iter().any(|t| t["topic"] == "/robot1/cmd_vel"
            && t["type"] == cmd.dds
            && t["hash"] == cmd.hash),
        "{tokens:?}"
    );
}

#[test]
fn on_a_simulated_clock_ros2_tools_get_clock_and_markers() {
    let dir = TempDir::new("ros2-clock");
    let ns = unique_namespace("ros2-clock");
    let text = std::fs::read_to_string(workspace_root().join("scenarios/paper-dynamic.toml"))
        .expect("scenario");
    let scenario = dir.0.join("paper-ros2.toml");
    std::fs::write(&scenario, format!("{text}\n[ros2]\ndomain = 7\n")).expect("write");
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let endpoint = dir.endpoint("site");
    let site = rt.block_on(tests::listening_bus(&ns, &endpoint, false));
    let listener = |topic: &str, info| ros2::Entity {
        node: ros2::Node {
            domain: 7,
            zid: site.zid(),
            nid: 0,
            namespace: "/".into(),
            name: "test".into(),
        },
        id: 1,
        kind: ros2::EntityKind::Subscription,
        topic: topic.into(),
        info,
        qos: ros2::Qos::DEFAULT,
    };
    let (mut clock, _t1) = rt
        .block_on(site.ros2_subscribe(
            &listener("/clock", msgs::Clock::INFO),
            "7/clock/**",
            1 << 16,
        ))
        .expect("subscribe");
    let (mut robots, _t2) = rt
        .block_on(site.ros2_subscribe(
            &listener("/fleet/robots", msgs::MarkerArray::INFO),
            "7/fleet/robots/**",
            1 << 16,
        ))
        .expect("subscribe");
    let out = dir.0.join("run");
    let r = tests::launcher::run_ok(
        scenario.to_str().expect("utf-8"),
        &out,
        &ns,
        &["--connect", &endpoint],
    );
    assert_eq!(r["robots"][0]["arrived"], true);
    let drain = |inbox: &mut transport::Ros2Inbox, topic: &str, info: ros2::TypeInfo| {
        let mut samples = Vec::new();
        while let Some(s) = inbox.try_recv() {
            assert_eq!(
                s.key,
                ros2::topic_key(7, topic, &info),
                "the key of its type and hash"
            );
            let a = ros2::Attachment::from_bytes(s.attachment.as_deref().expect("attachment"))
                .expect("a valid attachment");
            samples.push((a.sequence, s.payload));
        }
        samples
    };
    let ticks = drain(&mut clock, "/clock", msgs::Clock::INFO);
    // One /clock per tick of the lockstep clock (0.1 s), over the 64 s of the run.
    assert!(ticks.len() > 500, "{} clock samples", ticks.len());
    let times: Vec<f64> = ticks
        .iter()
        .map(|(_, p)| {
            ros2::decode::<msgs::Clock>(p)
                .expect("Clock")
                .clock
                .seconds()
        })
        .collect();
    assert!(
        times.windows(2).all(|w| w[1] > w[0]),
        "the clock goes forward"
    );
    assert!(
        ticks.windows(2).all(|w| w[1].0 == w[0].0 + 1),
        "sequence numbers from 1, by 1"
    );
    let markers = drain(&mut robots, "/fleet/robots", msgs::MarkerArray::INFO);
    assert!(!markers.is_empty());
    let last = ros2::decode::<msgs::MarkerArray>(&markers[markers.len() - 1].1).expect("markers");
    assert_eq!(last.markers[0].action, msgs::DELETEALL);
    assert!(
        last.markers
            .iter()
            .any(|m| m.text == "r1" && m.header.frame_id == "map")
    );
    assert_nothing_left(&out);
}

/// The world of the action clients: 40 × 40, a wall at x = 20 from y = 0 to 30, one robot
/// `r1` at (10, 10) without a goal, `[ros2]`; `clock` and `robot` add to the clock and the
/// robot.
fn nav2_scenario(dir: &TempDir, clock: &str, robot: &str) -> PathBuf {
    let scenario = dir.0.join("nav2.toml");
    std::fs::write(
        &scenario,
        format!(
            "[world]\nbounds = [0.0, 0.0, 40.0, 40.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[19.5, 0.0], [20.5, 0.0], [20.5, 30.0], [19.5, 30.0]]\n\
             {clock}[run]\nuntil = \"stopped\"\n\
             [ros2]\n\
             [[robots]]\nid = \"r1\"\nstart = [10.0, 10.0]\nspeed = 2.0\nradius = 0.5\n{robot}"
        ),
    )
    .expect("scenario written");
    scenario
}

/// Nav2's `navigate_to_pose` on a simulated robot, driven by a Python action client that
/// knows only ROS 2's conventions (`tests/python/nav2_client.py`): three goals in turn, a
/// cancel, a goal in a wall.
#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn a_nav2_action_client_sends_a_simulated_robot_its_goals() {
    let dir = TempDir::new("nav2-action");
    let ns = unique_namespace("nav2action");
    let scenario = nav2_scenario(&dir, "", "");
    let out = dir.0.join("run");
    let mut fleet = start(scenario.to_str().expect("utf-8"), &out, &ns, &["--serve"]);
    let summary = dir.0.join("client.json");
    let mut client = Command::new(python());
    client
        .arg(python_script("nav2_client.py"))
        .args(["--connect", &tests::launcher::socket_endpoint(&ns)])
        .args(["--namespace", "/r1", "--goals", "14,10;10,16;6,8"])
        .args(["--cancel", "35,35", "--wall", "20,10", "--summary"])
        .arg(&summary);
    let mut client = Child::spawn(client);
    let status = wait(&mut client, DEADLINE);
    check_action_client(status, &summary);
    let status = fleet
        .interrupt(std::time::Duration::from_secs(60))
        .expect("the fleet stops on Ctrl-C");
    let r = report(&out);
    assert!(status.success(), "{r:#}");
    assert_eq!(r["contacts"].as_array().map(Vec::len), Some(0), "{r:#}");
}

/// The same action client against the ROS 2 stand-in robot (`tests/python/ros2_robot.py`):
/// the fleet drives it over `cmd_vel` and `odom` while its agent serves its
/// `navigate_to_pose`; the stand-in reads the graph and parses the action's tokens as
/// rmw_zenoh's `Entity::make` does.
#[test]
#[ignore = "needs FLEET_PYTHON with eclipse-zenoh and rosbags; .ci/run installs them"]
fn a_nav2_action_client_sends_a_ros2_stand_in_robot_its_goals() {
    let dir = TempDir::new("nav2-standin");
    let ns = unique_namespace("nav2standin");
    let scenario = nav2_scenario(
        &dir,
        "[clock]\nmode = \"realtime\"\nstep = 0.1\n",
        "max_yaw_rate = 3.0\nbase = \"ros2\"\nros2_namespace = \"/robot1\"\n",
    );
    let out = dir.0.join("run");
    let endpoint = tests::launcher::socket_endpoint(&ns);
    let mut fleet = start(
        scenario.to_str().expect("utf-8"),
        &out,
        &ns,
        &["--serve", "--no-sim"],
    );
    // The stand-in connects once the launcher listens.
    tests::launcher::wait_for_socket(Path::new(endpoint.trim_start_matches("unixsock-stream/")));
    // Without a live source of tracks the robot would hold (stale input): a mover far away.
    let mut source = Command::new(tests::example("obstacle-tracker", "circle_obstacle"));
    source
        .args(["--namespace", &ns, "--connect", &endpoint])
        .args(["--center", "35,35", "--radius", "2", "--source", "lidar"]);
    let _source = Child::spawn(source);
    let (robot_summary, done) = (dir.0.join("robot.json"), dir.0.join("done"));
    let mut robot = Command::new(python());
    robot
        .arg(python_script("ros2_robot.py"))
        .args([
            "--connect",
            &endpoint,
            "--ns",
            "/robot1",
            "--duration",
            "400",
        ])
        .arg("--until-file")
        .arg(&done)
        .arg("--summary")
        .arg(&robot_summary);
    let mut robot = Child::spawn(robot);
    let summary = dir.0.join("client.json");
    let mut client = Command::new(python());
    client
        .arg(python_script("nav2_client.py"))
        .args(["--connect", &endpoint, "--namespace", "/robot1"])
        .args([
            "--goals",
            "14,10;10,16;6,8",
            "--cancel",
            "35,35",
            "--wall",
            "20,10",
        ])
        .arg("--summary")
        .arg(&summary);
    let mut client = Child::spawn(client);
    let status = wait(&mut client, DEADLINE);
    std::fs::write(&done, "").expect("done file");
    check_action_client(status, &summary);
    assert!(wait(&mut robot, DEADLINE).success(), "the stand-in failed");
    let robot: Value =
        serde_json::from_str(&std::fs::read_to_string(&robot_summary).expect("summary"))
            .expect("json");
    assert!(num(&robot["commands"]) > 20.0, "{robot}");
    assert_eq!(robot["token_errors"], json!([]), "{robot}");
    check_action_tokens(&robot["tokens"]);
    let status = fleet
        .interrupt(std::time::Duration::from_secs(60))
        .expect("the fleet stops on Ctrl-C");
    let r = report(&out);
    assert!(status.success(), "{r:#}");
    assert_eq!(r["contacts"].as_array().map(Vec::len), Some(0), "{r:#}");
}

/// What `nav2_client.py` saw (its summary): no problem, three goals reached, a fourth
/// cancelled, one in the wall refused with Nav2's code.
fn check_action_client(status: std::process::ExitStatus, summary: &Path) {
    let seen = std::fs::read_to_string(summary).unwrap_or_default();
    assert!(status.success(), "the action client failed: {seen}");
    let seen: Value = serde_json::from_str(&seen).expect("json");
    eprintln!("the action client saw: {seen:#}");
    assert_eq!(seen["problems"], json!([]), "{seen:#}");
    let what = seen["seen"].as_array().expect("seen");
    let succeeded = what.iter().filter(|s| s["status"] == "SUCCEEDED").count();
    assert_eq!(succeeded, 3, "{seen:#}");
    assert!(what.iter().any(|s| s["status"] == "CANCELED"), "{seen:#}");
    assert!(
        what.iter()
            .any(|s| s["wall"].is_array() && s["error_code"] == 1001),
        "{seen:#}"
    );
}

/// The action's tokens as the stand-in parsed them (rmw_zenoh's `Entity::make`): the node
/// `fleet_navigator` in `/robot1` with its three service servers, feedback and status
/// publishers and its `goal_pose` subscription.
fn check_action_tokens(tokens: &Value) {
    let tokens = tokens.as_array().expect("tokens");
    let has = |kind: &str, topic: &str| {
        tokens.iter().any(|t| {
            t["kind"] == kind
                && t["namespace"] == "/robot1"
                && t["node"] == "fleet_navigator"
                && t["topic"] == topic
        })
    };
    for service in ["send_goal", "cancel_goal", "get_result"] {
        let topic = format!("/robot1/navigate_to_pose/_action/{service}");
        assert!(has("SS", &topic), "{topic}: {tokens:?}");
    }
    for topic in ["feedback", "status"] {
        let topic = format!("/robot1/navigate_to_pose/_action/{topic}");
        assert!(has("MP", &topic), "{topic}: {tokens:?}");
    }
    assert!(has("MS", "/robot1/goal_pose"), "{tokens:?}");
}
