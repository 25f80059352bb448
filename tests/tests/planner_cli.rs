//! The `planner` binary as a user runs it: its JSON Lines contract, exit codes and errors.

use std::process::Command;

use serde_json::Value;
use tests::{binary, workspace_root};

/// One JSON value per line of `stdout`.
fn json_lines(stdout: &[u8]) -> Vec<Value> {
    String::from_utf8_lossy(stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a JSON object per line"))
        .collect()
}

fn planner() -> Command {
    let mut cmd = Command::new(binary("planner", "planner"));
    cmd.current_dir(workspace_root());
    cmd
}

#[test]
fn plan_prints_one_json_object_per_run_with_the_contract_fields() {
    let out = planner()
        .args([
            "plan",
            "--scenario",
            "scenarios/env2.toml",
            "--runs",
            "2",
            "--iterations",
            "2000",
        ])
        .output()
        .expect("planner runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Value> = json_lines(&out.stdout);
    assert_eq!(lines.len(), 2);
    for (i, l) in lines.iter().enumerate() {
        for key in [
            "robot",
            "algorithm",
            "method",
            "seed",
            "waypoints",
            "length",
            "length_raw",
            "cost",
            "feasible",
            "iterations",
            "elapsed_ms",
        ] {
            assert!(l.get(key).is_some(), "missing `{key}` in {l}");
        }
        assert_eq!(l["robot"], "r1");
        assert_eq!(l["algorithm"], "isahs");
        assert_eq!(l["feasible"], true);
        assert_eq!(l["seed"], 1 + i as u64);
        let w = l["waypoints"].as_array().expect("waypoints");
        assert_eq!(w.first(), Some(&serde_json::json!([30.0, 30.0])));
        assert_eq!(w.last(), Some(&serde_json::json!([160.0, 160.0])));
    }
}

#[test]
fn raw_mode_and_other_algorithms_run() {
    let out = planner()
        .args([
            "plan",
            "--scenario",
            "scenarios/env3.toml",
            "--raw",
            "--algorithm",
            "de",
            "--seed",
            "5",
        ])
        .output()
        .expect("planner runs");
    let line: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(line["algorithm"], "de");
    assert_eq!(line["seed"], 5);
    let method = line["method"].as_str().expect("method");
    assert!(method == "raw" || method == "infeasible");
    // The exit code tells whether the path is collision-free.
    assert_eq!(out.status.success(), line["feasible"] == true);
}

#[test]
fn no_collision_free_path_is_a_non_zero_exit_with_the_best_attempt() {
    let dir = std::env::temp_dir().join(format!("planner-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("walled.toml");
    std::fs::write(
        &file,
        r#"
[world]
bounds = [0.0, 0.0, 100.0, 100.0]
[[obstacles]]
shape = "polygon"
points = [[-5.0, 50.0], [105.0, 50.0], [105.0, 55.0], [-5.0, 55.0]]
[[robots]]
id = "r1"
start = [10.0, 10.0]
goal = [90.0, 90.0]
"#,
    )
    .expect("write");
    let out = planner()
        .args(["plan", "--scenario"])
        .arg(&file)
        .args(["--iterations", "600"])
        .output()
        .expect("planner runs");
    assert!(!out.status.success());
    let line: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(line["feasible"], false);
    assert_eq!(line["method"], "infeasible");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_malformed_scenario_is_a_clear_error() {
    let dir = std::env::temp_dir().join(format!("planner-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("bad.toml");
    std::fs::write(
        &file,
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\nbounds_typo = 1\n",
    )
    .expect("write");
    let out = planner()
        .args(["plan", "--scenario"])
        .arg(&file)
        .output()
        .expect("planner runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("bounds_typo"),
        "{err}"
    );
    let out = planner()
        .args(["plan", "--scenario", "no/such/file.toml"])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bench_functions_prints_table_1_rows_as_json() {
    let out = planner()
        .args([
            "bench",
            "functions",
            "--runs",
            "2",
            "--iterations",
            "3000",
            "--json",
        ])
        .output()
        .expect("planner runs");
    assert!(out.status.success());
    let rows: Vec<Value> = json_lines(&out.stdout);
    assert_eq!(rows.len(), 50, "10 functions × 5 algorithms");
    assert_eq!(rows[0]["function"], "f1");
    assert_eq!(rows[0]["algorithm"], "isahs");
    assert_eq!(rows[49]["function"], "f10");
    for r in &rows {
        for key in ["name", "runs", "best", "mean", "std"] {
            assert!(r.get(key).is_some(), "{key}");
        }
    }
}

#[test]
fn bench_paths_writes_pictures() {
    let dir = std::env::temp_dir().join(format!("planner-svg-{}", std::process::id()));
    let out = planner()
        .args([
            "bench",
            "paths",
            "--scenario",
            "scenarios/env3.toml",
            "--runs",
            "2",
            "--iterations",
            "1200",
            "--json",
            "--svg",
        ])
        .arg(&dir)
        .output()
        .expect("planner runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rows: Vec<Value> = json_lines(&out.stdout);
    assert_eq!(rows.len(), 5);
    assert!(rows.iter().all(|r| r["complete_success"] == 2));
    for f in ["env3.svg", "env3-convergence.svg"] {
        let svg = std::fs::read_to_string(dir.join(f)).expect("svg written");
        assert!(svg.contains("<svg") && svg.contains("polyline"), "{f}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
