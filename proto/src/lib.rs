//! The fleet's vocabulary: what every process of the fleet reads, writes and sends, with no
//! I/O of its own.
//!
//! Every process (planner, simulator, obstacle tracker, robot agents, launcher) reads the same
//! scenario file and speaks the same messages, so their schemas, their validation, their key
//! expressions and their encodings live here, once. The transport that carries them is the
//! `transport` crate; the geometry they describe is the `map` crate.
//!
//! # Layout
//! - [`scenario`]: the TOML scenario schema (serde), loading and validation with errors that
//!   name the file, the field and the reason; the static map of a robot.
//! - [`moving`]: moving obstacles (`[[moving]]`) and where they are at any time.
//! - [`settings`]: the settings tables (`[planner]` and its algorithms, `[sensors]`, `[clock]`,
//!   `[morphin]`, `[run]`).
//! - [`security`]: `[security]`, the remote peers by certificate name and what each role
//!   may publish, declare, read and query.
//! - [`validate`]: [`validate::Invalid`] and the helpers every check uses.
//! - [`msg`]: the messages (plan requests and plans, detections, tracks, robot states, clock,
//!   ground truth); each checks itself when decoded.
//! - [`mission`]: goals for one robot and tasks for the fleet, sent at run time, and their
//!   statuses.
//! - [`keys`]: every key expression, under `fleet/<ns>/`.
//! - [`codec`]: bincode and JSON, with version and value checks on decoding.
//! - [`topic`]: each topic's messages as JSON and their JSON schemas, for recordings.
//! - [`snapshot`]: where the fleet is, for a process restarted in the middle of a run.
//! - [`ros2`]: ROS 2 as rmw_zenoh speaks it (CDR messages, keys, attachments, liveliness
//!   tokens) and the fleet's messages in it.
//!
//! The whole workspace uses `f64`; points are `[x, y]` arrays ([`Point`]) in the schema and
//! the messages.

pub mod codec;
pub mod keys;
pub mod mission;
pub mod moving;
pub mod msg;
pub mod ros2;
pub mod scenario;
pub mod security;
pub mod settings;
pub mod snapshot;
pub mod topic;
pub mod validate;

pub use map::{Obstacle, Point};
pub use moving::MovingObstacle;
pub use scenario::{BaseModel, Robot, Scenario, ScenarioError, World};
pub use settings::{Algorithm, PlannerSettings};
pub use validate::Invalid;
