//! The fleet launcher: `fleet run scenario.toml` starts the planner service, the obstacle
//! tracker, one agent per robot and the simulator as child processes, supervises them, and
//! writes what happened.
//!
//! # Layout
//! - [`mod@run`]: one run from start to finish (start-up order, endpoints, the end of a run).
//! - [`spec`]: each child's command line.
//! - [`supervisor`]: the child processes: logs, exits and what they mean (restart policies),
//!   graceful stop.
//! - [`restart`]: what a restarted child resumes from; the restarts in the report.
//! - [`clock`]: the fleet clock of a live run.
//! - [`sink`]: the events of a run and the [`sink::EventSink`]s they go to; `trajectory.csv`.
//! - [`driven`]: what the bases did, from their odometry, against their limits.
//! - [`record`]: the run's record: distances to moving obstacles (Table 5's measure),
//!   contacts, arrivals; `report.json` and `run.svg`.
//! - [`mcap_record`]: the bus recorded to MCAP (`--record`, `fleet record`).
//! - [`replay`]: a recording back on the bus at its recorded pace (`fleet replay`).
//! - [`initial`]: the initial global paths driven without avoiding (Table 5's first row).
//! - [`figure`]: `run.svg` in the style of the paper's Fig. 10.
//! - [`ros2_view`]: the fleet as ROS 2 tools see it (`[ros2]`): robots and tracks as RViz
//!   markers, `/clock`.
//! - [`bench`]: `fleet bench restarts`, every kind of child killed in an N-robot run.

use std::path::{Path, PathBuf};

pub mod bench;
pub mod certs;
pub mod clock;
pub mod driven;
pub mod figure;
pub mod generate;
pub mod initial;
pub mod live;
pub mod mcap_record;
pub mod record;
pub mod replay;
pub mod restart;
pub mod ros2_view;
pub mod run;
pub mod scene;
pub mod sink;
pub mod spec;
pub mod supervisor;
pub mod tap;

pub use record::{Ending, Report, RobotReport};
pub use run::{LaunchConfig, Outcome, run};
pub use sink::{Event, EventSink};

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
