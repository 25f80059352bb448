//! Supervision: any one process of a multi-robot run killed with SIGKILL at a seeded random
//! time is restarted where the fleet is, and the run completes (every robot arrived, no
//! contact, the restart in the report); a child that keeps dying uses up its restarts; Ctrl-C
//! during a restart leaves nothing behind.
//!
//! The moment of a kill is a number of trajectory lines written, drawn from a seeded
//! generator (`FLEET_TEST_SEED` replaces the seed): an event of the run, not a wall delay.

use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand::{RngExt, SeedableRng};
use tests::launcher::{DEADLINE, assert_nothing_left, child_pids, num, report, start, wait};
use tests::{Child, TempDir, binary, unique_namespace};

/// 8 robots, 2 per agent process: 4 agents, each driving two robots.
const SCENARIO: &str = "scenarios/crossing-8.toml";
const PER_AGENT: &str = "2";

/// The trajectory lines written before the kill: a seeded draw in `range` (8 lines a tick;
/// the run writes about 9000, and the robots meet in the middle from about 2,400 on).
fn kill_after_lines(victim: &str, range: std::ops::Range<usize>) -> usize {
    let seed = std::env::var("FLEET_TEST_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(7);
    let salt: u64 = victim.bytes().map(u64::from).sum();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ salt);
    let lines = rng.random_range(range);
    eprintln!("{victim}: killed after {lines} trajectory lines (seed {seed})");
    lines
}

fn lines(csv: &Path) -> usize {
    let mut text = String::new();
    let _ = std::fs::File::open(csv).and_then(|mut f| f.read_to_string(&mut text));
    text.lines().count()
}

/// Runs the scenario, kills the child whose name starts with `victim` once the trajectory
/// has its seeded length, and checks that the run completes as if nothing happened.
fn survives_the_death_of(victim: &str) {
    survives_the_death_between(victim, 80..4000);
}

/// [`survives_the_death_of`], the kill drawn in `range` of trajectory lines.
fn survives_the_death_between(victim: &str, range: std::ops::Range<usize>) {
    let dir = TempDir::new(&format!("sup-{victim}"));
    let out = dir.0.join("run");
    let ns = unique_namespace("sup");
    let mut fleet = start(SCENARIO, &out, &ns, &["--robots-per-agent", PER_AGENT]);
    let after = kill_after_lines(victim, range);
    let until = Instant::now() + Duration::from_secs(300);
    let csv = out.join("trajectory.csv");
    while lines(&csv) < after {
        assert!(
            fleet.0.try_wait().ok().flatten().is_none(),
            "the run ended before the kill"
        );
        assert!(Instant::now() < until, "the run did not get that far");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (name, pid) = child_pids(&out)
        .into_iter()
        .find(|(n, _)| n.starts_with(victim))
        .expect("the victim runs");
    let _ = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status();
    let status = wait(&mut fleet, DEADLINE);
    let r = report(&out);
    assert!(status.success(), "{name} killed: {status}: {r:#}");
    assert_eq!(r["ending"], "completed");
    for robot in r["robots"].as_array().expect("robots") {
        assert_eq!(robot["arrived"], true, "{robot}");
    }
    assert_eq!(r["contacts"].as_array().map(Vec::len), Some(0), "{r:#}");
    let restarts = r["restarts"].as_array().expect("restarts");
    assert_eq!(restarts.len(), 1, "{restarts:?}");
    assert_eq!(restarts[0]["child"], name.as_str());
    assert!(
        restarts[0]["reason"]
            .as_str()
            .is_some_and(|s| s.contains("SIGKILL")),
        "{restarts:?}"
    );
    let pids = child_pids(&out);
    assert_eq!(
        pids.iter().filter(|(n, _)| *n == name).count(),
        2,
        "started twice: {pids:?}"
    );
    assert_nothing_left(&out);
}

#[test]
fn the_run_survives_the_planner_killed() {
    survives_the_death_of("planner");
}

#[test]
fn the_run_survives_the_tracker_killed() {
    survives_the_death_of("tracker");
}

#[test]
fn the_run_survives_the_simulator_killed() {
    survives_the_death_of("simulator");
}

#[test]
fn the_run_survives_an_agent_of_two_robots_killed() {
    survives_the_death_of("agent-r3");
}

/// Killed where its robots are among the others: the robots near them wait for the restarted
/// agent rather than drive on in their own time, and no robot falls a tick behind its agent.
#[test]
fn the_run_survives_an_agent_killed_where_the_robots_meet() {
    survives_the_death_between("agent-r5", 2400..3200);
}

/// Killed where the robots meet the movers: no robot steps while the tracker is restarted.
#[test]
fn the_run_survives_the_tracker_killed_among_the_movers() {
    survives_the_death_between("tracker", 1200..1600);
}

/// A folder of the fleet's binaries in which `broken` is a script that fails at once.
fn bin_dir_with_broken(dir: &Path, broken: &str) -> std::path::PathBuf {
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).expect("bin dir");
    for name in [
        "fleet",
        "planner",
        "obstacle-tracker",
        "robot-agent",
        "simulator",
    ] {
        let target = bins.join(name);
        if name == broken {
            std::fs::write(&target, "#!/bin/sh\necho 'refusing to start' >&2\nexit 3\n")
                .expect("script");
            let mut perm = std::fs::metadata(&target).expect("meta").permissions();
            std::os::unix::fs::PermissionsExt::set_mode(&mut perm, 0o755);
            std::fs::set_permissions(&target, perm).expect("chmod");
        } else {
            std::os::unix::fs::symlink(binary(name, name), &target).expect("link");
        }
    }
    bins
}

#[test]
fn a_child_that_keeps_dying_uses_up_its_restarts_and_fails_the_run() {
    let dir = TempDir::new("sup-loop");
    let out = dir.0.join("run");
    let bins = bin_dir_with_broken(&dir.0, "obstacle-tracker");
    let mut fleet = start(
        "scenarios/paper-dynamic.toml",
        &out,
        &unique_namespace("loop"),
        &["--bin-dir", bins.to_str().expect("utf-8 path")],
    );
    let status = wait(&mut fleet, DEADLINE);
    assert_eq!(status.code(), Some(1), "{status}");
    let r = report(&out);
    assert_eq!(r["ending"], "child_died");
    let restarts = r["restarts"].as_array().expect("restarts");
    assert_eq!(restarts.len(), 3, "max_restarts = 3: {restarts:?}");
    let problems = r["problems"].to_string();
    assert!(
        problems.contains("tracker exited (exit status: 3) again after 3 restarts"),
        "{problems}"
    );
    let log = std::fs::read_to_string(out.join("logs/tracker.log")).expect("log");
    assert_eq!(log.matches("refusing to start").count(), 4, "{log}");
    assert_eq!(log.matches("--- fleet: restart").count(), 3, "{log}");
    assert_nothing_left(&out);
}

#[test]
fn ctrl_c_during_a_restart_leaves_nothing_behind() {
    let dir = TempDir::new("sup-ctrl-c");
    let out = dir.0.join("run");
    // A long backoff: the launcher is between the death and the restart when Ctrl-C comes.
    let scenario = dir.0.join("slow-restart.toml");
    let text = std::fs::read_to_string(tests::workspace_root().join(SCENARIO))
        .expect("scenario")
        .replace("[run]", "[run]\nrestart_backoff = 30.0");
    std::fs::write(&scenario, text).expect("write");
    let log = dir.0.join("fleet.log");
    let mut fleet = Child(
        tests::launcher::fleet(
            scenario.to_str().expect("utf-8 path"),
            &out,
            &unique_namespace("ctrlc"),
            &["--robots-per-agent", PER_AGENT],
        )
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).expect("log"))
        .spawn()
        .expect("fleet starts"),
    );
    let until = Instant::now() + Duration::from_secs(300);
    while !child_pids(&out).iter().any(|(n, _)| n == "simulator")
        || lines(&out.join("trajectory.csv")) < 80
    {
        assert!(Instant::now() < until, "the run did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (_, pid) = child_pids(&out)
        .into_iter()
        .find(|(n, _)| n.starts_with("agent-r1"))
        .expect("agent");
    let _ = Command::new("kill")
        .args(["-KILL", &pid.to_string()])
        .status();
    while !std::fs::read_to_string(&log)
        .unwrap_or_default()
        .contains("restarting it")
    {
        assert!(Instant::now() < until, "the launcher never saw the death");
        std::thread::sleep(Duration::from_millis(20));
    }
    let status = fleet.interrupt(Duration::from_secs(120));
    assert!(status.is_some(), "the launcher stops on Ctrl-C");
    let r = report(&out);
    assert_eq!(r["ending"], "interrupted");
    assert_eq!(r["restarts"].as_array().map(Vec::len), Some(1));
    assert!(num(&r["fleet_time"]) > 0.0);
    assert_nothing_left(&out);
}
