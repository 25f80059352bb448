//! The `fleet-bus` tool end to end (and, as a package test, the reason cargo builds it before the
//! system tests run).

use std::process::{Command, Stdio};

#[test]
fn a_listener_gets_what_a_publisher_sends() {
    let dir = std::env::temp_dir().join(format!("fleet-bus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let endpoint = format!("unixsock-stream/{}", dir.join("z.sock").display());
    let ns = format!("busck-{}", std::process::id());
    let tool = env!("CARGO_BIN_EXE_fleet-bus");
    let listener = Command::new(tool)
        .args([
            "--namespace",
            &ns,
            "--listen",
            &endpoint,
            "--id",
            "listener",
            "--no-shm",
        ])
        .args(["listen-tracks", "--count", "5", "--timeout", "30"])
        .stdout(Stdio::piped())
        .spawn()
        .expect("listener");
    let status = Command::new(tool)
        .args([
            "--namespace",
            &ns,
            "--connect",
            &endpoint,
            "--id",
            "pub",
            "--no-shm",
        ])
        .args([
            "publish-tracks",
            "--count",
            "5",
            "--interval-ms",
            "10",
            "--tracks",
            "3",
            "--after",
            "listener",
        ])
        .status()
        .expect("publisher");
    assert!(status.success());
    let out = listener.wait_with_output().expect("listener output");
    let _ = std::fs::remove_dir_all(&dir);
    let lines: Vec<serde_json::Value> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("JSON line"))
        .collect();
    assert_eq!(lines.len(), 5, "{lines:?}");
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["stamp"], i as f64);
        assert_eq!(l["tracks"], 3);
        assert_eq!(l["via_shm"], false);
    }
}
