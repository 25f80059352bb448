//! The robot agent: one per robot, it follows its global path from the planner and avoids moving
//! obstacles, other robots included, with the Morphin algorithm (the paper's section III.B).
//!
//! # Layout
//! - [`morphin`]: the rolling window, the collision prediction and the Morphin arc fan scored
//!   by eq. (8). Pure functions of the robot, its goal point, the movers and the static map.
//! - [`driver`]: one robot tick by tick: rejoining the path, stale input, early warning,
//!   avoidance, slowing and stopping, when to replan. No I/O.
//! - [`service`]: the process: path requests with backoff, the clock, the inputs of a tick,
//!   the robot states it publishes, replanning.

pub mod driver;
pub mod morphin;
pub mod service;

pub use driver::{Driver, DriverSettings, drive_without_avoiding};
pub use service::{AgentConfig, AgentError, AgentStats, run};
