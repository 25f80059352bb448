//! The obstacle tracker: detections from the simulator or from live sensors become tracks
//! (position, velocity, size) through Kalman filtering and association.
//!
//! Not built yet: this crate reserves its place in the workspace.
