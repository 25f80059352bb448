//! The robot agent: one per robot, it follows its global path from the planner and avoids moving
//! obstacles, other robots included, with the Morphin algorithm (the paper's section III.B).
//!
//! The static map it checks arcs against is the `map` crate's, the same the planner searches;
//! the agent does not depend on the planner.
//!
//! # Layout
//! - [`morphin`]: the rolling window, the collision prediction and the Morphin arc fan scored
//!   by eq. (8). Pure functions of the robot, its goal point, the movers and the static map.
//! - [`driver`]: one robot tick by tick: rejoining the path, stale input, early warning,
//!   avoidance, slowing and stopping, when to replan. No I/O.
//! - [`inputs`]: the inputs of a tick (tracks, the other robots' states) and the lockstep
//!   barrier that waits for them. No I/O.
//! - [`lanes`]: the lane rule: robots that meet head on keep to their right. No I/O.
//! - [`movers`]: every robot and fresh track where it is at a tick. No I/O.
//! - [`near`]: who can come near the agent's robots: the peers' speed bounds, where each
//!   robot looks in a tick, how wide the state board is read. No I/O.
//! - [`mission`]: a robot's goal given at run time: its places, legs and status. No I/O.
//! - [`goals`]: the goal, cancel and status queryables and the status publications.
//! - [`hosted`]: one robot of the process: its driver, its publishers, its mission; the
//!   process's counters.
//! - [`navigate`]: Nav2's `navigate_to_pose` action for one robot as the fleet's goals: its
//!   goals' statuses, results, cancels and feedback. No I/O.
//! - [`navigate_server`]: that action in rmw_zenoh's format, on the fleet's goal keys.
//! - [`plan_client`]: paths from the planner service, with retries and backoff; the obstacles
//!   of a replan.
//! - [`ros2_base`]: a ROS 2 robot's base on the fleet's keys: `cmd_vel` out, `odom` in,
//!   `plan` out, over rmw_zenoh.
//! - [`service`]: the process: subscriptions, the tick loop, the robot states it publishes.

pub mod control;
pub mod driver;
pub(crate) mod goals;
pub(crate) mod hosted;
pub mod idle;
pub mod inputs;
pub mod lanes;
pub mod mission;
pub mod morphin;
pub mod movers;
pub mod navigate;
pub mod navigate_server;
pub mod near;
pub mod orca;
pub mod plan_client;
pub mod ros2_base;
pub mod service;

pub use driver::{Driver, DriverSettings, drive_without_avoiding};
pub use hosted::AgentStats;
pub use service::{AgentConfig, run};

use std::time::Duration;

use proto::msg::ErrorCode;
use transport::TransportError;

/// Errors of the agent.
#[derive(Debug, thiserror::Error)]
pub enum AgentError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// A robot named on the command line is not in the scenario.
    #[error("robot `{0}` is not in the scenario")]
    UnknownRobot(String),
    /// No planner answered in time.
    #[error(
        "no path for robot `{robot}` from the planner within {patience:?} (is `planner serve` running in this namespace?)"
    )]
    NoPath {
        /// The robot.
        robot: String,
        /// How long the agent tried.
        patience: Duration,
    },
    /// The planner refused a robot's mission for good.
    #[error("the planner refused robot `{robot}`: {code}: {message}")]
    Refused {
        /// The robot.
        robot: String,
        /// The planner's code.
        code: ErrorCode,
        /// Its explanation.
        message: String,
    },
}
