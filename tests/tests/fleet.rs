//! The whole fleet through the launcher, in lockstep: the paper's dynamic scenario (Table 5's
//! finding), eight robots swapping places through moving obstacles, and Ctrl-C leaving
//! nothing behind.

use std::process::Command;
use std::time::{Duration, Instant};

use tests::launcher::{
    DEADLINE, alive, assert_nothing_left, child_pids, num, report, run_ok, start, wait,
    wait_until_driving,
};
use tests::{Child, TempDir, unique_namespace, workspace_root};

#[test]
fn the_paper_scenario_avoids_both_obstacles_that_the_initial_path_hits() {
    let dir = TempDir::new("fleet-paper");
    let out = dir.0.join("run");
    let ns = unique_namespace("paper");
    let r = run_ok("scenarios/paper-dynamic.toml", &out, &ns, &[]);
    assert_eq!(r["ending"], "completed");
    let robot = &r["robots"][0];
    assert_eq!(robot["id"], "r1");
    assert_eq!(robot["arrived"], true);
    assert_eq!(robot["collisions"], 0);
    let d_c = 5.0;
    for id in ["A", "B"] {
        let initial = num(&r["initial"]["min_distance"][id]);
        let driven = num(&robot["min_distance"][id]);
        assert!(
            initial < d_c,
            "the initial path passes {id} at {initial}, not within d_c"
        );
        assert!(
            driven >= d_c,
            "the driven path came within {driven} of {id}"
        );
    }
    assert!(num(&robot["length"]) > num(&robot["planned_length"]) * 0.99);
    assert!(out.join("trajectory.csv").is_file());
    let svg = std::fs::read_to_string(out.join("run.svg")).expect("run.svg");
    assert!(svg.contains("<svg"));
    assert_nothing_left(&out);
}

#[test]
fn eight_robots_swap_places_through_moving_obstacles_without_a_contact() {
    let dir = TempDir::new("fleet-eight");
    let out = dir.0.join("run");
    let ns = unique_namespace("eight");
    // Two robots per agent process: 4 agents, which also exercises --robots.
    let r = run_ok(
        "scenarios/crossing-8.toml",
        &out,
        &ns,
        &["--robots-per-agent", "2"],
    );
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 8);
    for robot in robots {
        assert_eq!(robot["arrived"], true, "{robot:#}");
        assert_eq!(robot["collisions"], 0, "{robot:#}");
    }
    assert!(r["contacts"].as_array().is_some_and(Vec::is_empty));
    let closest = num(&r["min_robot_distance"]);
    assert!(closest > 0.0, "robots touched: {closest}");
    assert_nothing_left(&out);
}

#[test]
fn ctrl_c_stops_every_child_and_still_writes_the_report() {
    let dir = TempDir::new("fleet-sigint");
    let out = dir.0.join("run");
    let ns = unique_namespace("sigint");
    let mut child = start("scenarios/paper-dynamic.toml", &out, &ns, &[]);
    wait_until_driving(&mut child, &out);
    let status = child
        .interrupt(Duration::from_secs(60))
        .expect("fleet stops after SIGINT");
    assert_eq!(status.code(), Some(130), "exit status {status}");
    let r = report(&out);
    assert_eq!(r["ending"], "interrupted");
    assert_eq!(r["success"], false);
    assert_nothing_left(&out);
}

/// The inodes of the sockets listening on TCP, or bound on UDP, on any interface.
fn listening_inodes() -> Vec<u64> {
    let mut inodes = Vec::new();
    for (table, listening) in [
        ("/proc/net/tcp", "0A"),
        ("/proc/net/tcp6", "0A"),
        ("/proc/net/udp", "07"),
        ("/proc/net/udp6", "07"),
    ] {
        let text = std::fs::read_to_string(table).unwrap_or_default();
        for line in text.lines().skip(1) {
            let fields: Vec<&str> = line.split_whitespace().collect();
            if fields.get(3) == Some(&listening)
                && let Some(inode) = fields.get(9).and_then(|i| i.parse().ok())
            {
                inodes.push(inode);
            }
        }
    }
    inodes
}

/// The socket inodes process `pid` holds.
fn socket_inodes(pid: i64) -> Vec<u64> {
    let Ok(fds) = std::fs::read_dir(format!("/proc/{pid}/fd")) else {
        return Vec::new();
    };
    fds.filter_map(|fd| {
        let target = std::fs::read_link(fd.ok()?.path()).ok()?;
        let t = target.to_str()?;
        t.strip_prefix("socket:[")?.strip_suffix(']')?.parse().ok()
    })
    .collect()
}

#[test]
fn a_default_run_listens_on_no_network_port() {
    let dir = TempDir::new("fleet-ports");
    let out = dir.0.join("run");
    let ns = unique_namespace("ports");
    let mut child = start("scenarios/crossing-8.toml", &out, &ns, &[]);
    let launcher = i64::from(child.0.id());
    wait_until_driving(&mut child, &out);
    let listening = listening_inodes();
    let mut processes = child_pids(&out);
    processes.push(("launcher".into(), launcher));
    assert!(processes.len() >= 5, "{processes:?}");
    for (name, pid) in &processes {
        let sockets = socket_inodes(*pid);
        assert!(
            !sockets.is_empty(),
            "{name} (pid {pid}) has no socket: is /proc readable?"
        );
        let open: Vec<&u64> = sockets.iter().filter(|i| listening.contains(i)).collect();
        assert!(
            open.is_empty(),
            "{name} (pid {pid}) listens on a network port (socket inodes {open:?})"
        );
    }
    let status = child
        .interrupt(Duration::from_secs(60))
        .expect("fleet stops after SIGINT");
    assert_eq!(status.code(), Some(130), "exit status {status}");
    assert_nothing_left(&out);
}

#[test]
fn the_same_scenario_twice_drives_the_same_trajectory() {
    let dir = TempDir::new("fleet-twice");
    let mut trajectories = Vec::new();
    for k in 0..2 {
        let out = dir.0.join(format!("run{k}"));
        let ns = unique_namespace("twice");
        run_ok("scenarios/paper-dynamic.toml", &out, &ns, &["--no-shm"]);
        // Up to the arrival: the launcher may see a few more ticks on one run than the other.
        let text = std::fs::read_to_string(out.join("trajectory.csv")).expect("trajectory");
        let rows: Vec<String> = text
            .lines()
            .take_while(|l| !l.ends_with(",arrived"))
            .map(str::to_owned)
            .collect();
        assert!(rows.len() > 100);
        trajectories.push(rows);
    }
    assert_eq!(trajectories[0], trajectories[1], "lockstep runs differ");
}

/// A live scenario: one robot, real time, with `time_limit`.
fn live_scenario(dir: &TempDir, time_limit: f64) -> std::path::PathBuf {
    let scenario = dir.0.join("live.toml");
    std::fs::write(
        &scenario,
        format!(
            r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[[robots]]
id = "r1"
start = [20.0, 100.0]
goal = [44.0, 100.0]
speed = 6.0
max_yaw_rate = 3.0
[clock]
mode = "realtime"
step = 0.1
[run]
time_limit = {time_limit}
"#
        ),
    )
    .expect("scenario");
    scenario
}

#[test]
fn without_the_simulator_the_fleet_drives_a_live_base_on_live_tracks_in_real_time() {
    let dir = TempDir::new("fleet-live");
    let ns = unique_namespace("live");
    // The shipped scenario of docs/live-robots.md.
    let scenario = tests::workspace_root().join("scenarios/live-robot.toml");
    // A live source (the circle example, JSON, UNIX-time stamps) and a live base (the unicycle
    // example: JSON odometry, the robot's limits and a watchdog) on a listener of their own
    // network, which the launcher joins with --connect.
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    let endpoint = dir.endpoint("site");
    let _site = rt.block_on(tests::listening_bus(&ns, &endpoint, false));
    let mut source =
        std::process::Command::new(tests::example("obstacle-tracker", "circle_obstacle"));
    source
        .args(tests::hub_args(&ns, &endpoint))
        .args(["--center", "150,150", "--radius", "10", "--source", "lidar"]);
    let _source = Child::spawn(source);
    let mut base = std::process::Command::new(tests::example("simulator", "unicycle_base"));
    base.args(tests::hub_args(&ns, &endpoint))
        .args(["--robot", "r1", "--scenario"])
        .arg(&scenario);
    let _base = Child::spawn(base);
    let out = dir.0.join("run");
    let r = run_ok(
        scenario.to_str().expect("utf-8 path"),
        &out,
        &ns,
        &["--no-sim", "--connect", &endpoint],
    );
    assert_eq!(r["ending"], "completed");
    let robot = &r["robots"][0];
    assert_eq!(robot["arrived"], true);
    // Real time: about 4 s of driving, on UNIX-time stamps relative to the first tick.
    let t = num(&robot["time"]);
    assert!(t > 3.0 && t < 120.0, "arrival time {t}");
    // Every pose came from the base's odometry, within the robot's limits.
    let driven = &robot["driven"];
    assert!(num(&driven["samples"]) > 20.0, "{driven}");
    assert_eq!(driven["limits_kept"], true, "{driven}");
    assert!(num(&driven["top_speed"]) > 1.0, "{driven}");
    assert!(num(&robot["length"]) > 20.0, "{robot}");
    assert_nothing_left(&out);
}

#[test]
fn a_live_robot_whose_odometry_never_comes_is_reported_not_driven() {
    let dir = TempDir::new("fleet-no-base");
    let ns = unique_namespace("no-base");
    let scenario = live_scenario(&dir, 3.0);
    let out = dir.0.join("run");
    let mut child = start(
        scenario.to_str().expect("utf-8 path"),
        &out,
        &ns,
        &["--no-sim"],
    );
    let status = wait(&mut child, DEADLINE);
    assert_eq!(status.code(), Some(1), "exit status {status}");
    let r = report(&out);
    assert_eq!(r["ending"], "time_limit");
    let robot = &r["robots"][0];
    assert_eq!(robot["arrived"], false);
    assert!(robot["driven"].is_null(), "{robot}");
    let problems = r["problems"].to_string();
    assert!(problems.contains("no odometry"), "{problems}");
    assert_nothing_left(&out);
}

#[test]
fn without_restarts_a_child_that_dies_ends_the_run_and_the_others_are_stopped() {
    let dir = TempDir::new("fleet-death");
    let out = dir.0.join("run");
    let ns = unique_namespace("death");
    let mut child = start(
        "scenarios/crossing-8.toml",
        &out,
        &ns,
        &["--restart", "never"],
    );
    // Wait for the simulator (the last child), then kill an agent as a crash would.
    let until = Instant::now() + Duration::from_secs(300);
    let agent = loop {
        let pids = child_pids(&out);
        if pids.iter().any(|(n, _)| n == "simulator") {
            break pids
                .into_iter()
                .find(|(n, _)| n == "agent-r3")
                .expect("agent-r3 started");
        }
        assert!(Instant::now() < until, "the run did not start");
        std::thread::sleep(Duration::from_millis(50));
    };
    let _ = Command::new("kill")
        .args(["-KILL", &agent.1.to_string()])
        .status();
    let status = wait(&mut child, DEADLINE);
    assert_eq!(status.code(), Some(1), "exit status {status}");
    let r = report(&out);
    assert_eq!(r["ending"], "child_died");
    let problems = r["problems"].to_string();
    assert!(problems.contains("agent-r3"), "{problems}");
    assert_nothing_left(&out);
}

#[test]
fn a_robot_that_is_not_there_in_time_fails_the_run() {
    let dir = TempDir::new("fleet-late");
    let scenario = dir.0.join("late.toml");
    let text = std::fs::read_to_string(workspace_root().join("scenarios/paper-dynamic.toml"))
        .expect("scenario")
        .replace("time_limit = 200.0", "time_limit = 10.0");
    std::fs::write(&scenario, text).expect("write");
    let out = dir.0.join("run");
    let mut child = start(
        scenario.to_str().expect("utf-8 path"),
        &out,
        &unique_namespace("late"),
        &[],
    );
    let status = wait(&mut child, DEADLINE);
    assert_eq!(status.code(), Some(1), "exit status {status}");
    let r = report(&out);
    assert_eq!(r["ending"], "time_limit");
    assert_eq!(r["success"], false);
    assert_eq!(r["robots"][0]["arrived"], false);
    assert!(num(&r["fleet_time"]) >= 10.0);
    assert_nothing_left(&out);
}

#[test]
fn children_stop_by_themselves_when_the_launcher_is_killed() {
    let dir = TempDir::new("fleet-orphans");
    let out = dir.0.join("run");
    let ns = unique_namespace("orphans");
    let mut child = start("scenarios/crossing-8.toml", &out, &ns, &[]);
    let until = Instant::now() + Duration::from_secs(300);
    while !child_pids(&out).iter().any(|(n, _)| n == "simulator") {
        assert!(Instant::now() < until, "the run did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    child.kill();
    // Each child sees the launcher's liveliness token go and stops gracefully.
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let left: Vec<(String, i64)> = child_pids(&out)
            .into_iter()
            .filter(|(_, pid)| alive(*pid))
            .collect();
        if left.is_empty() {
            break;
        }
        assert!(Instant::now() < until, "still running: {left:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_nothing_left(&out);
    // The launcher had no chance to remove its socket (a next launcher in the namespace
    // would): the test does.
    let socket = std::env::temp_dir().join(format!("fleet-{ns}.sock"));
    let _ = std::fs::remove_file(&socket);
    let _ = std::fs::remove_file(socket.with_extension("sock.lock"));
}

#[test]
fn a_robot_that_cannot_pass_replans_through_the_planner_and_arrives() {
    let dir = TempDir::new("fleet-corridor");
    let out = dir.0.join("run");
    let r = run_ok(
        "scenarios/blocked-corridor.toml",
        &out,
        &unique_namespace("corridor"),
        &[],
    );
    let robot = &r["robots"][0];
    assert_eq!(robot["arrived"], true);
    assert_eq!(robot["collisions"], 0);
    assert!(
        robot["replans"].as_u64().is_some_and(|n| n >= 1),
        "{robot:#}"
    );
    // The initial path runs through the obstacle; the robot never came near it.
    assert!(num(&r["initial"]["min_distance"]["X"]) < 0.0);
    assert!(num(&robot["min_distance"]["X"]) >= 5.0);
    assert_nothing_left(&out);
}

#[test]
fn robots_whose_agents_run_elsewhere_are_waited_for_and_reported() {
    let dir = TempDir::new("fleet-external");
    let out = dir.0.join("run");
    let ns = unique_namespace("external");
    let endpoint = dir.endpoint("hosts");
    let mut child = start(
        "scenarios/crossing-8.toml",
        &out,
        &ns,
        &["--external-agents", "r7,r8", "--listen", &endpoint],
    );
    // A client fails at once when nothing listens yet: wait (with a deadline) for the
    // launcher's extra socket to accept.
    let socket = dir.0.join("hosts.sock");
    let until = Instant::now() + DEADLINE;
    while std::os::unix::net::UnixStream::connect(&socket).is_err() {
        assert!(
            Instant::now() < until,
            "the launcher never listened on {socket:?}"
        );
        assert!(
            child.0.try_wait().ok().flatten().is_none(),
            "fleet run ended early"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // The other host's agent: r7 and r8, a client of the launcher's extra endpoint.
    let mut agent = Command::new(tests::binary("robot-agent", "robot-agent"));
    agent
        .current_dir(workspace_root())
        .args([
            "--scenario",
            "scenarios/crossing-8.toml",
            "--robots",
            "r7,r8",
        ])
        .args(tests::hub_args(&ns, &endpoint));
    let mut agent = Child::spawn(agent);
    let status = wait(&mut child, DEADLINE);
    let r = report(&out);
    assert!(status.success(), "fleet run failed ({status}): {r:#}");
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(
        robots.len(),
        8,
        "every robot reported, wherever its agent ran"
    );
    for robot in robots {
        assert_eq!(robot["arrived"], true, "{robot:#}");
        assert_eq!(robot["collisions"], 0, "{robot:#}");
    }
    let pids = child_pids(&out);
    assert!(
        pids.iter().all(|(name, _)| !name.contains("r7")),
        "the launcher started no agent of r7: {pids:?}"
    );
    // The external agent is its host's to stop: it stops cleanly on SIGINT.
    let stopped = agent.interrupt(Duration::from_secs(60));
    assert!(
        stopped.is_some_and(|s| s.success()),
        "the external agent stops on SIGINT: {stopped:?}"
    );
}
