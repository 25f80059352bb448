//! System tests: they start the real binaries as processes, as a deployment does.
//!
//! The helpers here find the workspace binaries; the tests live in `tests/`.

use std::path::PathBuf;

mod gate;
pub mod launcher;
pub use gate::ClockGate;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."))
}

/// The Python of the interoperability tests: `FLEET_PYTHON` (a path relative to the
/// workspace root, or absolute; `.ci/run` makes a venv with what they need), else `python3`.
pub fn python() -> PathBuf {
    match std::env::var_os("FLEET_PYTHON").map(PathBuf::from) {
        Some(p) if p.components().count() > 1 => workspace_root().join(p),
        Some(p) => p,
        None => "python3".into(),
    }
}

/// The path of the Python script `name` of `tests/python`.
pub fn python_script(name: &str) -> PathBuf {
    workspace_root().join("tests/python").join(name)
}

/// The path of workspace binary `name`, built with the profile the tests run under.
///
/// `cargo test --workspace` builds every binary of the workspace before any test runs (each
/// package with integration tests gets its binaries built), so the binary is there and current.
///
/// # Panics
/// When the binary is missing (e.g. `cargo test -p tests` alone on a fresh checkout): the message
/// says how to build it.
pub fn binary(package: &str, name: &str) -> PathBuf {
    // The test executable sits in target/<profile>/deps; binaries in target/<profile>.
    let exe = std::env::current_exe().expect("test executable path");
    let profile_dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(PathBuf::from)
        .expect("target/<profile> folder");
    let path = profile_dir.join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    assert!(
        path.exists(),
        "{} is missing: run `cargo test --workspace` (or `cargo build -p {package}`) first",
        path.display()
    );
    path
}

/// The path of example `name` of `package`. `cargo test --workspace` builds the examples too.
///
/// # Panics
/// When the example is missing; the message says how to build it.
pub fn example(package: &str, name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let path = exe
        .parent()
        .and_then(|deps| deps.parent())
        .map(|p| {
            p.join("examples")
                .join(format!("{name}{}", std::env::consts::EXE_SUFFIX))
        })
        .expect("target/<profile> folder");
    assert!(
        path.exists(),
        "{} is missing: run `cargo test --workspace` (or `cargo build -p {package} --examples`) first",
        path.display()
    );
    path
}

/// The test process's own bus: a zenoh router listening on `endpoint` for the processes it
/// starts, which join it as clients ([`hub_args`]), as a fleet's processes join the launcher.
/// Every sample goes through the router: no mesh of peers to form first.
pub async fn listening_bus(ns: &str, endpoint: &str, shm: bool) -> transport::Bus {
    let mut config = transport::TransportConfig::new(ns);
    config.listen = vec![endpoint.to_owned()];
    config.mode = Some(transport::ZenohMode::Router);
    config.shm = shm;
    transport::Bus::open(config, proto::keys::Role::Client)
        .await
        .expect("bus")
}

/// The arguments that make a process join a [`listening_bus`] on `endpoint` as a client, in
/// namespace `ns`.
pub fn hub_args<'a>(ns: &'a str, endpoint: &'a str) -> [&'a str; 6] {
    ["--namespace", ns, "--connect", endpoint, "--mode", "client"]
}

/// A loopback port free at this moment (the OS picks it; no fixed port).
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port()
}

/// A namespace no other test uses: `<name>-<pid>-<n>`.
pub fn unique_namespace(name: &str) -> String {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    format!(
        "{name}-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A fresh folder under the system temp directory, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A new empty folder named after `name`.
    pub fn new(name: &str) -> TempDir {
        let dir = std::env::temp_dir().join(unique_namespace(name));
        std::fs::create_dir_all(&dir).expect("temp dir");
        TempDir(dir)
    }

    /// A zenoh unix-socket endpoint inside the folder: no port to collide with.
    pub fn endpoint(&self, name: &str) -> String {
        format!(
            "unixsock-stream/{}",
            self.0.join(format!("{name}.sock")).display()
        )
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A child process that is stopped when dropped, so a failing test leaves no orphan.
pub struct Child(pub std::process::Child);

impl Child {
    /// Starts `cmd` with its output going to the test's stderr.
    pub fn spawn(mut cmd: std::process::Command) -> Child {
        let child = cmd
            .stdin(std::process::Stdio::null())
            .stdout(std::process::Stdio::null())
            .spawn()
            .expect("process starts");
        Child(child)
    }

    /// SIGKILL, as a crash would.
    pub fn kill(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }

    /// SIGINT, as Ctrl-C would, then waits for the exit status (at most `deadline`).
    pub fn interrupt(&mut self, deadline: std::time::Duration) -> Option<std::process::ExitStatus> {
        let _ = std::process::Command::new("kill")
            .args(["-INT", &self.0.id().to_string()])
            .status();
        let until = std::time::Instant::now() + deadline;
        while std::time::Instant::now() < until {
            if let Ok(Some(status)) = self.0.try_wait() {
                return Some(status);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        None
    }
}

impl Drop for Child {
    /// Asks the process to stop (SIGINT) so that it removes its shared memory, and kills it
    /// when it has not gone within two seconds.
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            self.interrupt(std::time::Duration::from_secs(2));
        }
        self.kill();
    }
}
