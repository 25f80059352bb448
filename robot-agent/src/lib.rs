//! The robot agent: one per robot, it follows its global path from the planner and avoids moving
//! obstacles, other robots included, with the Morphin algorithm (the paper's section III.B).
//!
//! Not built yet: this crate reserves its place in the workspace.
