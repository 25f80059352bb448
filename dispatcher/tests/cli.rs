//! The `dispatcher` command line: a bad scenario or a file that is no task store is a clear
//! error. (Being an integration test of this package, it also makes `cargo test --workspace`
//! build the binary that the system tests start.)

use std::process::Command;

fn dispatcher(scenario: &str, store: &[u8]) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!(
        "dispatcher-cli-{}-{}",
        std::process::id(),
        store.len()
    ));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("s.toml");
    std::fs::write(&path, scenario).expect("write");
    let file = dir.join("tasks.redb");
    std::fs::write(&file, store).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_dispatcher"))
        .arg("--scenario")
        .arg(&path)
        .arg("--store")
        .arg(&file)
        .args(["--namespace", "dispatcher-cli", "--no-shm"])
        .output()
        .expect("runs");
    let _ = std::fs::remove_dir_all(&dir);
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_bad_scenario_is_refused() {
    let (ok, err) = dispatcher("[world]\nbounds = [0.0, 0.0, 10.0]\n", b"");
    assert!(!ok);
    assert!(err.contains("bounds"), "{err}");
}

#[test]
fn a_file_that_is_no_task_store_is_refused() {
    let scenario =
        "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n[[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\n";
    let (ok, err) = dispatcher(
        scenario,
        b"this is not a database, but it is long enough to look at",
    );
    assert!(!ok);
    assert!(err.contains("task store"), "{err}");
}
