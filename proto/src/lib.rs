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
//!
//! The whole workspace uses `f64` (parry2d-f64); points are `[x, y]` arrays in the schema and
//! [`parry2d_f64::math::Vector`] (a glam `DVec2`) in geometry code.

pub mod geometry;
pub mod scenario;

pub use geometry::{ConvexPart, ObstacleShape};
pub use scenario::{Algorithm, Obstacle, PlannerSettings, Robot, Scenario, ScenarioError, World};

/// A point of the scenario plane, `[x, y]`.
pub type Point = [f64; 2];
