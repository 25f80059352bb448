//! The bus recorded, shown and played back.
//!
//! - [`tap`]: one subscription to a namespace that feeds a recording and the live view.
//! - [`mcap`]: the bus recorded to MCAP (`--record`, `fleet record`).
//! - [`scene`]: the fleet as a 3D scene in Foxglove's schemas, written beside the bus
//!   channels and served live.
//! - [`live`]: the live view over the Foxglove WebSocket protocol (`--foxglove`).
//! - [`replay`]: a recording back on the bus at its recorded pace (`fleet replay`).
//! - [`ros2_view`]: the fleet as ROS 2 tools see it (`[ros2]`): robots and tracks as RViz
//!   markers, `/clock`.

pub mod live;
pub mod mcap;
pub mod replay;
pub mod ros2_view;
pub mod scene;
pub mod tap;
