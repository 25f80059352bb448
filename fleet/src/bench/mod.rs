//! Benchmarks of whole runs (`fleet bench`) and the scenario generators they run
//! (`fleet scenario`). Each bench starts real runs of the launcher ([`crate::launch::run`]) and sums
//! up their reports.
//!
//! - [`nav`]: `fleet bench nav`, the navigation benchmark.
//! - [`lifelong`]: `fleet bench lifelong`, hours of tasks that keep the robots busy.
//! - [`fuzz`]: `fleet bench fuzz`, good, odd and broken requests against a serving fleet.
//! - [`restarts`]: `fleet bench restarts`, every kind of child killed in an N-robot run.
//! - [`recording`]: `fleet bench record`, what `--record` costs.
//! - [`generate`]: the seeded scenario generators (random episodes, circle, doorway, scale,
//!   maps made by robots).

pub mod fuzz;
pub mod generate;
pub mod lifelong;
pub mod nav;
pub mod recording;
pub mod restarts;

pub use nav::{NavOptions, NavRun, NavSummary, nav_summary, nav_table, navigation};
pub use recording::{RecordRow, record_table, recording};
pub use restarts::{Row, lanes, restarts, table};
