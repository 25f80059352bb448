//! The fleet's static map: obstacle shapes and their inflation by a robot's radius, the
//! collision world, segment and arc queries, and the figure helpers that draw a map.
//!
//! It sits below the planner and the robot agents, which both query the same world: the
//! planner to search for a global path, an agent to check Morphin's arcs against the walls.
//! It knows nothing of scenarios, messages or processes.
//!
//! # Layout
//! - [`obstacle`]: [`Obstacle`], the one declarative shape enum (a disc or a simple polygon)
//!   of static and moving obstacles, with its validation ([`ShapeDefect`]) and its outline.
//! - [`shape`]: obstacles as parry2d solids ([`ObstacleShape`], [`ConvexPart`]) and the
//!   polygon predicates that validation needs.
//! - [`world`]: [`CollisionWorld`], the inflated obstacles behind a BVH broad phase and the
//!   world bounds, with segment, polyline and point queries.
//! - [`grid`]: occupancy grids as ROS map_server writes them (YAML + PGM/PNG), the blocked
//!   cells, the rectangles that cover them exactly, exact disc and segment tests.
//! - [`motion`]: how a robot base moves: unicycle or holonomic, its limits, the dynamic
//!   window and one step of motion, shared by the simulator, bases and agents.
//! - `figure` (feature `figure`): an SVG chart of the map, one palette, one legend.
//!
//! The whole workspace uses `f64` (parry2d-f64); points are `[x, y]` arrays ([`Point`]) in
//! schemas and messages and [`Vector`] (a glam `DVec2`) in geometry code; [`to_vector`] and
//! [`to_point`] convert at the boundary.

#[cfg(feature = "figure")]
pub mod figure;
pub mod grid;
pub mod motion;
pub mod obstacle;
pub mod shape;
pub mod world;

pub use obstacle::{Obstacle, ShapeDefect};
pub use parry2d_f64::math::Vector;
pub use shape::{ConvexPart, ObstacleShape};
pub use world::CollisionWorld;

/// A point of the plane, `[x, y]`.
pub type Point = [f64; 2];

/// `[x, y]` as a parry vector.
pub fn to_vector(p: Point) -> Vector {
    Vector::new(p[0], p[1])
}

/// A parry vector as `[x, y]`.
pub fn to_point(v: Vector) -> Point {
    [v.x, v.y]
}
