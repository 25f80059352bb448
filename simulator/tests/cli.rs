//! The `simulator` command line: a malformed scenario is a clear error, a run to `--until`
//! ends by itself. (Being an integration test of this package, it also makes
//! `cargo test --workspace` build the binary that the system tests start.)

use std::process::Command;

fn temp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("simulator-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn a_malformed_scenario_names_the_file_and_the_field() {
    let bad = temp(
        "bad.toml",
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[[moving]]\nid = \"A\"\npath = [[1.0, 1.0]]\nspeed = 1.0\n",
    );
    let out = Command::new(env!("CARGO_BIN_EXE_simulator"))
        .arg("--scenario")
        .arg(&bad)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("moving[0].radius"),
        "{err}"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_simulator"))
        .args(["--scenario", "/nonexistent/scenario.toml"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/scenario.toml"));
    let _ = std::fs::remove_dir_all(bad.parent().expect("dir"));
}

#[test]
fn a_run_until_a_time_ends_by_itself() {
    let scenario = temp(
        "ok.toml",
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[[moving]]\nid = \"A\"\nradius = 1.0\npath = [[1.0, 1.0], [9.0, 9.0]]\nspeed = 1.0\n",
    );
    let socket = scenario.with_file_name("z.sock");
    let out = Command::new(env!("CARGO_BIN_EXE_simulator"))
        .arg("--scenario")
        .arg(&scenario)
        .args(["--until", "2.0", "--listen"])
        .arg(format!("unixsock-stream/{}", socket.display()))
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let _ = std::fs::remove_dir_all(scenario.parent().expect("dir"));
}
