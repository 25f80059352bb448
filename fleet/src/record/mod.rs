//! The run record and its figures: what a run heard, and what it came to.
//!
//! - [`sink`]: the events of a run and the [`sink::EventSink`]s they go to; `trajectory.csv`.
//! - [`in_order`]: the robots' states and odometry put in stamp order for the record.
//! - [`run_record`]: the run's own record: distances to moving obstacles (Table 5's measure),
//!   contacts, arrivals; it writes `report.json` and `run.svg`.
//! - [`report`]: `report.json`'s data, robot by robot, with the restarts of the run.
//! - [`initial`]: the initial global paths driven without avoiding (Table 5's first row).
//! - [`driven`]: what the bases did, from their odometry, against their limits.
//! - [`figure`]: `run.svg` in the style of the paper's Fig. 10.
//!
//! The modules import downwards only: `run_record` uses `sink`, `in_order`, `initial` and
//! `report`; `report` uses none of them.

pub mod driven;
pub mod figure;
pub mod in_order;
pub mod initial;
pub mod report;
pub mod run_record;
pub mod sink;
