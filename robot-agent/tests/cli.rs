//! The `robot-agent` command line: bad scenarios and robot lists are clear errors. (Being an
//! integration test of this package, it also makes `cargo test --workspace` build the binary
//! that the system tests start.)

use std::process::Command;

const TWO: &str = "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n\
[[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\ngoal = [9.0, 9.0]\n\
[[robots]]\nid = \"r2\"\nstart = [1.0, 9.0]\ngoal = [9.0, 1.0]\n";

fn agent(scenario: &str, args: &[&str]) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("agent-cli-{}-{}", std::process::id(), args.len()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("s.toml");
    std::fs::write(&path, scenario).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_robot-agent"))
        .arg("--scenario")
        .arg(&path)
        .args(args)
        .output()
        .expect("runs");
    let _ = std::fs::remove_dir_all(&dir);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn several_robots_need_a_robot_list() {
    let (ok, err) = agent(TWO, &[]);
    assert!(!ok);
    assert!(
        err.contains("2 robots") && err.contains("--robots"),
        "{err}"
    );
}

#[test]
fn an_unknown_robot_or_a_bad_setting_is_refused() {
    let (ok, err) = agent(TWO, &["--robots", "r1,r9", "--no-shm"]);
    assert!(!ok);
    assert!(err.contains("r9"), "{err}");
    let (ok, err) = agent(TWO, &["--robots", "r1", "--stale-after", "NaN"]);
    assert!(!ok);
    assert!(err.contains("--stale-after"), "{err}");
}

#[test]
fn without_a_planner_the_agent_gives_up_after_its_patience() {
    let dir = std::env::temp_dir().join(format!("agent-cli-{}-alone", std::process::id()));
    let (ok, err) = agent(
        TWO,
        &[
            "--robots",
            "r1",
            "--plan-patience",
            "1",
            "--no-shm",
            "--listen",
            &format!("unixsock-stream/{}.sock", dir.display()),
        ],
    );
    assert!(!ok);
    assert!(err.contains("no path for robot `r1`"), "{err}");
}
