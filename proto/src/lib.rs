//! The fleet's shared vocabulary: the scenario schema and the geometry it describes.
//!
//! Every process of the fleet (planner, simulator, obstacle tracker, robot agents, launcher)
//! reads the same scenario file, so its schema, its validation and the conversion of its
//! obstacles into parry2d shapes live here, once.
//!
//! # Layout
//! - [`scenario`]: the TOML scenario schema (serde), loading and validation with errors that
//!   name the file, the field and the reason.
//! - [`geometry`]: obstacles as parry2d shapes (circles, convex parts of simple polygons) and the
//!   small polygon predicates validation needs.
//! - [`motion`]: the dynamic tables: moving obstacles and where they are at any time, the
//!   simulated sensors, the fleet clock.
//! - [`msg`]: the messages (plan requests and replies, detections, tracks, robot states, clock).
//! - [`keys`]: every key expression, under `fleet/<ns>/`.
//! - [`codec`]: bincode and JSON on the wire, told apart by the zenoh encoding, with version
//!   checks.
//! - [`transport`]: the [`transport::Bus`] every binary opens: zenoh, and iceoryx2 shared memory
//!   for the hot streams between processes on one host.
//! - [`stream`]: typed zenoh publishers and subscribers for the other streams, and liveliness
//!   watching.
//!
//! The whole workspace uses `f64` (parry2d-f64); points are `[x, y]` arrays in the schema and
//! [`parry2d_f64::math::Vector`] (a glam `DVec2`) in geometry code.

#[cfg(feature = "cli")]
pub mod cli;
pub mod codec;
pub mod geometry;
pub mod keys;
pub mod motion;
pub mod msg;
pub mod scenario;
pub mod shm;
pub mod stream;
pub mod transport;

pub use geometry::{ConvexPart, ObstacleShape};
pub use scenario::{Algorithm, Obstacle, PlannerSettings, Robot, Scenario, ScenarioError, World};

/// A point of the scenario plane, `[x, y]`.
pub type Point = [f64; 2];
