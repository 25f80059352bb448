//! The fleet launcher: `fleet run scenario.toml` starts the planner, simulator, tracker and agents
//! as processes and supervises them.
//!
//! Not built yet: this crate reserves its place in the workspace.
