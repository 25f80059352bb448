//! The robot agent: one per robot, it follows its global path from the planner and avoids moving
//! obstacles, other robots included, with the Morphin algorithm (the paper's section III.B).
//!
//! # Layout
//! - [`morphin`]: the rolling window, the collision prediction and the Morphin arc fan scored
//!   by eq. (8). Pure functions of the robot, its goal point, the movers and the static map.
//!
//! The agent process (path requests, following, the clock, replanning) comes next.

pub mod morphin;
