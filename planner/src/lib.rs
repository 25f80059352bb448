//! Global path planning for the fleet: the path model and optimizers of the paper (ISAHS and its
//! baselines) and a complete planner built on them.
//!
//! The static map it searches (obstacles inflated by the robot radius, segment queries) is the
//! `map` crate's [`map::CollisionWorld`], which the robot agents share.
//!
//! # Layout
//! - [`path`]: the path model of section II.A, eqs. (1)–(6).
//! - [`optim`]: one optimizer framework over the [`optim::Objective`] trait: HS, NGHS, ISAHS
//!   (eqs. 9–13), PSO and DE/rand/1/bin.
//! - [`functions`]: the ten benchmark functions of Table 1.
//! - [`grid`]: shortest paths on a map's occupancy grid (8-connected A*, string pulling), for
//!   worlds made from a map, where the visibility graph would be too large.
//! - [`visibility`]: visibility-graph shortest paths and polyline tightening.
//! - [`plan`]: the planner a user calls (graph, seeded restarts, tightening) and the raw mode;
//!   it returns the wire's [`proto::msg::Plan`].
//! - [`experiments`]: the reproductions of Tables 1–3 and the planner's quality benchmark.
//! - [`report`]: SVG pictures of environments, paths and convergence curves (on the map chart
//!   of `map::figure`).
//! - [`service`]: the planner service answering plan queries over zenoh: validation, the
//!   worker pool, overload.
//!
//! Everything but [`service`] is synchronous and free of I/O except [`report`]'s file writing;
//! the `planner` binary and the service call it.

pub mod experiments;
pub mod functions;
pub mod grid;
pub mod optim;
pub mod path;
pub mod plan;
pub mod report;
pub mod service;
pub mod visibility;

/// Errors of the planner library.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The start is inside an inflated obstacle, outside the bounds or not a finite point.
    #[error(
        "start {point:?} is inside an obstacle (inflated by the robot radius) or outside the world bounds"
    )]
    StartBlocked {
        /// The start.
        point: [f64; 2],
    },
    /// The goal is inside an inflated obstacle, outside the bounds or not a finite point.
    #[error(
        "goal {point:?} is inside an obstacle (inflated by the robot radius) or outside the world bounds"
    )]
    GoalBlocked {
        /// The goal.
        point: [f64; 2],
    },
    /// A planner setting is out of range.
    #[error("planner setting {0}")]
    InvalidSettings(proto::Invalid),
    /// Planning passed its deadline.
    #[error("planning passed its deadline after {elapsed:?}")]
    DeadlineExceeded {
        /// How long it had planned.
        elapsed: std::time::Duration,
    },
    /// A scenario has no robot of this id.
    #[error("no robot `{0}` in the scenario")]
    UnknownRobot(String),
    /// A report file could not be written.
    #[error("cannot write {path}: {message}")]
    Report {
        /// The file.
        path: std::path::PathBuf,
        /// Why.
        message: String,
    },
}
