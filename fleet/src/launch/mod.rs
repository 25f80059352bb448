//! Launching and supervising a run.
//!
//! - [`mod@run`]: one run from start to finish (start-up order, endpoints, the end of a run).
//! - [`spec`]: each child's command line.
//! - [`supervisor`]: the child processes: logs, exits and what they mean (restart policies),
//!   graceful stop.
//! - [`restart`]: what a restarted child resumes from.
//! - [`clock`]: the fleet clock of a live run.
//! - [`goal_pose`]: goal poses from RViz and Foxglove, sent as tasks and goals.

pub mod clock;
pub mod goal_pose;
pub mod restart;
pub mod run;
pub mod spec;
pub mod supervisor;
