//! The fleet's obstacle tracker: detections in, tracks out.
//!
//! Detections come from any source on `fleet/<ns>/detections/**` — the simulator, a live
//! sensor, a live tracker that already assigns ids — in either encoding. The tracker turns
//! them into [`proto::msg::TrackBatch`]es (position, velocity, radius, covariance) on
//! `fleet/<ns>/tracks`, which is all the robot agents ever see of moving obstacles. Replacing
//! the simulator by live sources therefore touches nothing downstream.
//!
//! # Layout
//! - [`tracker`]: the multi-object tracker (constant-velocity Kalman filters, gating, birth
//!   and death).
//! - [`assign`]: global nearest-neighbour association (Hungarian method on gated clusters).
//! - [`service`]: the process on the bus, which counts, logs and drops bad input.

pub mod assign;
pub mod service;
pub mod tracker;

pub use service::{ServiceStats, TrackerService, run};
pub use tracker::{Rejection, Tracker, TrackerConfig, UpdateSummary};
