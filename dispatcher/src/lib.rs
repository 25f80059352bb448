//! The dispatcher of tasks: clients submit tasks to the fleet (`fleet/<ns>/tasks`), the
//! dispatcher keeps them in an embedded database, gives each to the free robot with the
//! shortest way there, sends that robot the task's places as a goal, follows the goal's
//! status to the end, and gives the task to another robot when its goal aborts or its agent
//! is gone for good. Nothing accepted is lost: a task is written before it is acknowledged,
//! and a dispatcher started again (after SIGKILL, by the launcher) goes on from the file.
//!
//! # Layout
//! - [`ways`]: the way a robot drives to a place, on a grid of the map (Dijkstra). No I/O.
//! - [`queue`]: the tasks, their states and the assignment (Kuhn–Munkres). No I/O.
//! - [`store`]: the queue on disk (`redb`).
//! - [`service`]: the process on the bus: the queryables, the robots' goal statuses, the
//!   goals it sends, the task statuses it publishes.

pub mod queue;
pub mod service;
pub mod store;
pub mod ways;

pub use service::{DispatchConfig, DispatchStats, run};

use std::path::PathBuf;

use transport::TransportError;

/// Errors of the dispatcher.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// The bus failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The task database failed.
    #[error("task store {}: {message}", file.display())]
    Store {
        /// Its file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
}
