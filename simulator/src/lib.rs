//! The fleet's simulated world.
//!
//! A rapier2d world holds the scenario's static obstacles, its moving obstacles (kinematic
//! bodies following their paths) and the robots (kinematic bodies at the poses their agents
//! report). It produces what a real robot would get from its sensors — noisy, incomplete
//! detections of the moving obstacles — plus ground truth for evaluation, and it owns the
//! fleet clock.
//!
//! # Layout
//! - [`world`]: the rapier2d world and its contacts.
//! - [`sensor`]: simulated detections (noise, dropout, optional ids), seeded.
//! - [`realism`]: a base's imperfections (`[realism]`): latency, motor lag, slip, odometry
//!   drift, localisation error. No I/O.
//! - [`barrier`]: the lockstep barrier: who a tick waits for, who went silent. No I/O.
//! - [`service`]: the process on the bus: the tick loop, what a tick publishes and waits for.

pub mod barrier;
pub mod realism;
pub mod sensor;
pub mod service;
pub mod world;

pub use service::{SimConfig, SimError, SimStats, run};
pub use world::SimWorld;
