//! `fleet run` as a test drives it: start it, wait for it, read its report, check that it
//! left nothing behind.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::{Child, binary, workspace_root};

/// Far more than a run takes on 2 cores; only a hung run gets near it.
pub const DEADLINE: Duration = Duration::from_secs(900);

/// The `fleet run` command of `scenario` (from the workspace root) into `out`, in namespace
/// `ns`, quiet, with `extra` arguments.
pub fn fleet(scenario: &str, out: &Path, ns: &str, extra: &[&str]) -> Command {
    let bin = binary("fleet", "fleet");
    let mut cmd = Command::new(&bin);
    cmd.current_dir(workspace_root())
        .args(["run", scenario, "--quiet", "--namespace", ns, "--out"])
        .arg(out)
        .args(extra)
        .stdin(Stdio::null());
    cmd
}

/// The endpoint of the launcher of namespace `ns` on this host: its unix socket, which the
/// tools of this host (`fleet goal`, `fleet status`) and any zenoh client connect to.
pub fn socket_endpoint(ns: &str) -> String {
    format!(
        "unixsock-stream/{}",
        std::env::temp_dir()
            .join(format!("fleet-{ns}.sock"))
            .display()
    )
}

/// Starts `fleet run` in the background.
pub fn start(scenario: &str, out: &Path, ns: &str, extra: &[&str]) -> Child {
    Child(
        fleet(scenario, out, ns, extra)
            .stdout(Stdio::null())
            .spawn()
            .expect("fleet starts"),
    )
}

/// Runs `fleet run` to its end; asserts it succeeded and returns the report.
pub fn run_ok(scenario: &str, out: &Path, ns: &str, extra: &[&str]) -> Value {
    let mut child = start(scenario, out, ns, extra);
    let status = wait(&mut child, DEADLINE);
    let r = report(out);
    assert!(status.success(), "fleet run failed ({status}): {r:#}");
    r
}

/// Waits for `child` to exit, at most `deadline`.
pub fn wait(child: &mut Child, deadline: Duration) -> ExitStatus {
    let until = Instant::now() + deadline;
    loop {
        if let Ok(Some(status)) = child.0.try_wait() {
            return status;
        }
        assert!(
            Instant::now() < until,
            "the run did not end within {deadline:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run's `report.json`.
pub fn report(out: &Path) -> Value {
    let text = std::fs::read_to_string(out.join("report.json")).expect("report.json written");
    serde_json::from_str(&text).expect("report.json is JSON")
}

/// A JSON number.
pub fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// The children the launcher started, from `logs/pids.txt`.
pub fn child_pids(out: &Path) -> Vec<(String, i64)> {
    std::fs::read_to_string(out.join("logs/pids.txt"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| {
            let (name, pid) = l.split_once(' ')?;
            Some((name.to_owned(), pid.trim().parse().ok()?))
        })
        .collect()
}

/// Waits until every child is up (the simulator is the last) and the robots are on their way
/// (a few lines of trajectory).
pub fn wait_until_driving(child: &mut Child, out: &Path) {
    let until = Instant::now() + Duration::from_secs(300);
    let csv: PathBuf = out.join("trajectory.csv");
    loop {
        let lines = std::fs::read_to_string(&csv)
            .map(|t| t.lines().count())
            .unwrap_or(0);
        if lines > 3 && child_pids(out).iter().any(|(n, _)| n == "simulator") {
            return;
        }
        assert!(
            child.0.try_wait().ok().flatten().is_none(),
            "fleet ended early"
        );
        assert!(Instant::now() < until, "the run did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Whether process `pid` runs (a zombie does not).
pub fn alive(pid: i64) -> bool {
    // A zombie is gone for our purposes; /proc/<pid>/stat says "Z".
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|s| {
            s.rsplit_once(')')
                .is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z'))
        })
        .unwrap_or(false)
}

/// Asserts that no child of the run in `out` runs and none left iceoryx2 resources.
pub fn assert_nothing_left(out: &Path) {
    let pids = child_pids(out);
    assert!(pids.len() >= 3, "children recorded: {pids:?}");
    for (name, pid) in &pids {
        assert!(!alive(*pid), "{name} (pid {pid}) is still running");
    }
    let dead = transport::shm::dead_nodes();
    for (name, pid) in &pids {
        assert!(
            !dead.contains(pid),
            "{name} (pid {pid}) left iceoryx2 resources behind"
        );
    }
}

/// A client of the fleet in namespace `ns` on this host, through its launcher's socket
/// ([`socket_endpoint`]), retried until the launcher listens (within `deadline`).
///
/// # Panics
/// When the socket does not take a client within `deadline`.
pub async fn client_bus(ns: &str, deadline: Duration) -> transport::Bus {
    let mut config = transport::TransportConfig::new(ns);
    config.connect = vec![socket_endpoint(ns)];
    config.mode = Some(transport::ZenohMode::Client);
    config.shm = false;
    let until = Instant::now() + deadline;
    loop {
        match transport::Bus::open(config.clone(), proto::keys::Role::Client).await {
            Ok(bus) => return bus,
            Err(e) => assert!(Instant::now() < until, "the fleet's socket: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Waits until the launcher listens on its unix socket `socket` (a socket endpoint without
/// its `unixsock-stream/` prefix), for the processes that connect to it.
///
/// # Panics
/// When it does not within [`DEADLINE`].
pub fn wait_for_socket(socket: &Path) {
    let until = Instant::now() + DEADLINE;
    while !socket.exists() {
        assert!(Instant::now() < until, "the launcher never listened");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The URL the live view of `child` (a `fleet run --foxglove 127.0.0.1:0` with its stderr
/// piped) bound, from its log; the rest of its log goes on to the test's, prefixed `fleet: `.
///
/// # Panics
/// When the log names no URL within [`DEADLINE`].
pub fn live_view_url(child: &mut Child) -> String {
    use std::io::{BufRead, BufReader};
    let stderr = child.0.stderr.take().expect("stderr piped");
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            eprintln!("fleet: {line}");
            if let Some(i) = line.find("ws://") {
                let url: String = line[i..]
                    .chars()
                    .take_while(|c| !c.is_whitespace())
                    .collect();
                let _ = tx.send(url);
            }
        }
    });
    rx.recv_timeout(DEADLINE).expect("the live view's address")
}
