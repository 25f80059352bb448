//! The fleet launcher: `fleet run scenario.toml` starts the planner service, the obstacle
//! tracker, one agent per robot and the simulator as child processes, supervises them, and
//! writes what happened.
//!
//! # Layout
//! The crate has one room per job; each module's own page says what it holds.
//! - [`launch`]: launching and supervising a run: the run from start to finish, each child's
//!   command line, the supervisor and its restart policies, what a restarted child resumes
//!   from, the fleet clock.
//! - [`record`]: the run record and its figures: the events and where they go
//!   (`trajectory.csv`), distances to moving obstacles (Table 5's measure), contacts,
//!   arrivals, what the bases did against their limits, the initial paths (Table 5's first
//!   row), `report.json` and `run.svg`.
//! - [`recording`]: the bus recorded to MCAP, the Foxglove scene, the live view, replay, and
//!   the fleet as ROS 2 tools see it.
//! - [`bench`]: `fleet bench` (navigation, restarts, recording) and the scenario generators.
//! - [`certs`]: certificates for a multi-host fleet with mutual TLS.

use std::path::{Path, PathBuf};

pub mod bench;
pub mod certs;
pub mod launch;
pub mod record;
pub mod recording;

pub use launch::run::{LaunchConfig, Outcome, run};
pub use record::report::{Ending, Report, RobotReport};
pub use record::sink::{Event, EventSink};

/// Errors of the launcher.
#[derive(Debug, thiserror::Error)]
pub enum FleetError {
    /// The scenario is invalid.
    #[error(transparent)]
    Scenario(#[from] proto::ScenarioError),
    /// The scenario has no robot to run.
    #[error("{}: the scenario has no [[robots]] to run", .0.display())]
    NoRobots(PathBuf),
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] transport::TransportError),
    /// A file or folder of the run could not be written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A binary of the fleet is not where it should be.
    #[error(
        "`{name}` is not in {dir}: build every binary first (`cargo build --release --bins`), or say where they are with --bin-dir"
    )]
    MissingBinary {
        /// The binary.
        name: String,
        /// Where it was looked for.
        dir: PathBuf,
    },
    /// A child did not start.
    #[error("starting {name}: {source}")]
    Spawn {
        /// The child.
        name: String,
        /// Why.
        source: std::io::Error,
    },
    /// `--external-agents` names a robot the scenario does not have.
    #[error("--external-agents: the scenario has no robot `{0}`")]
    UnknownRobot(String),
    /// A certificate or key could not be made or read.
    #[error("{path}: {message}")]
    Certificate {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The MCAP recording could not be written.
    #[error("{path}: {message}")]
    Recording {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// The live view could not start.
    #[error("live view on {addr}: {message}")]
    LiveView {
        /// The address asked for.
        addr: String,
        /// Why.
        message: String,
    },
    /// `run.svg` could not be drawn.
    #[error("{path}: {message}")]
    Figure {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
}

impl FleetError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> FleetError {
        FleetError::Io {
            path: path.to_owned(),
            source,
        }
    }
}
