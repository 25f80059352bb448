//! The `fleet` command line: a malformed scenario or a missing binary is a clear error before
//! anything starts. (Being an integration test of this package, it also makes
//! `cargo test --workspace` build the binary that the system tests start.)

use std::process::Command;

fn temp(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("fleet-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write");
    path
}

#[test]
fn a_malformed_scenario_is_refused_before_anything_starts() {
    let bad = temp(
        "bad.toml",
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[run]\ntime_limit = -1.0\n",
    );
    let dir = bad.parent().expect("dir").to_owned();
    let out = Command::new(env!("CARGO_BIN_EXE_fleet"))
        .arg("run")
        .arg(&bad)
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("run.time_limit"),
        "{err}"
    );
    assert!(!dir.join("run").exists(), "nothing was started");
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn missing_binaries_are_named_with_the_command_that_builds_them() {
    let scenario = temp(
        "ok.toml",
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\ngoal = [9.0, 9.0]\n",
    );
    let dir = scenario.parent().expect("dir").to_owned();
    let out = Command::new(env!("CARGO_BIN_EXE_fleet"))
        .arg("run")
        .arg(&scenario)
        .arg("--out")
        .arg(dir.join("run"))
        .args(["--bin-dir", "/nonexistent", "--quiet"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("/nonexistent") && err.contains("cargo build --release --bins"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(dir);
}
