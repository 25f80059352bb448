//! System tests: they start the real binaries as processes, as a deployment does.
//!
//! The helpers here find the workspace binaries; the tests live in `tests/`.

use std::path::PathBuf;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("."))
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
