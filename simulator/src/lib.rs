//! The simulator: a rapier2d world of moving obstacles and robots that publishes detections and
//! owns the fleet clock.
//!
//! Not built yet: this crate reserves its place in the workspace. It will read the same
//! scenario files as the planner ([`proto`](../proto/index.html)'s schema), extended with
//! `[[moving]]`, `[sensors]` and `[clock]` tables.
