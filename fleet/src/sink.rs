//! What a run hears, and where it goes: [`Event`]s from the bus, handed to every
//! [`EventSink`] of the run.
//!
//! The run's own record ([`crate::record::RunRecord`], which becomes `report.json` and
//! `run.svg`) is one sink; `trajectory.csv` ([`TrajectoryCsv`]) is another; a recording sink
//! is one more implementation. A sink gets the events the run accepted (a robot state of a
//! robot of the scenario, newer than that robot's last), in the order they came, and is
//! finished once with the report, whatever the ending.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use proto::msg::{Clock, GroundTruth, Odometry, Plan, RobotState};

use crate::FleetError;
use crate::record::Report;

/// One thing the run heard on the bus.
#[derive(Clone, Debug)]
pub enum Event {
    /// A robot's state.
    State(RobotState),
    /// A robot's global path (the first, or after a replan).
    Path(Plan),
    /// The simulator's ground truth, with the contacts of the tick.
    Truth(GroundTruth),
    /// A fleet clock tick.
    Tick(Clock),
    /// A robot's odometry, from the simulator or its base.
    Odometry(Odometry),
}

/// Where the events of a run go.
pub trait EventSink: Send {
    /// Takes one accepted event.
    ///
    /// # Errors
    /// The sink cannot write.
    fn event(&mut self, event: &Event) -> Result<(), FleetError>;

    /// The run is over; writes everything out. Called once, whatever the ending.
    ///
    /// # Errors
    /// The sink cannot write.
    fn finish(&mut self, report: &Report) -> Result<(), FleetError>;
}

/// `trajectory.csv`: `stamp,robot,x,y,vx,vy,heading,mode`, one line per robot state, written
/// as the states come.
pub struct TrajectoryCsv {
    path: PathBuf,
    csv: BufWriter<File>,
}

impl TrajectoryCsv {
    /// Creates `dir/trajectory.csv` with its header.
    ///
    /// # Errors
    /// The file cannot be created.
    pub fn create(dir: &Path) -> Result<TrajectoryCsv, FleetError> {
        let path = dir.join("trajectory.csv");
        let file = File::create(&path).map_err(|e| FleetError::io(&path, e))?;
        let mut csv = BufWriter::new(file);
        writeln!(csv, "stamp,robot,x,y,vx,vy,heading,mode")
            .map_err(|e| FleetError::io(&path, e))?;
        Ok(TrajectoryCsv { path, csv })
    }
}

impl EventSink for TrajectoryCsv {
    fn event(&mut self, event: &Event) -> Result<(), FleetError> {
        if let Event::State(s) = event {
            writeln!(
                self.csv,
                "{},{},{},{},{},{},{},{}",
                s.stamp,
                s.robot,
                s.position[0],
                s.position[1],
                s.velocity[0],
                s.velocity[1],
                s.heading,
                s.mode.as_str()
            )
            .map_err(|e| FleetError::io(&self.path, e))?;
        }
        Ok(())
    }

    fn finish(&mut self, _report: &Report) -> Result<(), FleetError> {
        self.csv.flush().map_err(|e| FleetError::io(&self.path, e))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::{PROTOCOL_VERSION, RobotMode};

    #[test]
    fn the_csv_has_a_line_per_state() {
        let dir = std::env::temp_dir().join(format!("fleet-csv-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let mut csv = TrajectoryCsv::create(&dir).expect("csv");
        let state = RobotState {
            version: PROTOCOL_VERSION,
            robot: "r1".into(),
            stamp: 0.5,
            position: [1.0, 2.0],
            velocity: [0.25, 0.0],
            heading: 0.0,
            mode: RobotMode::EarlyWarning,
            radius: 0.0,
            arc: None,
            intent: None,
        };
        csv.event(&Event::State(state)).expect("line");
        csv.event(&Event::Tick(Clock {
            version: PROTOCOL_VERSION,
            tick: 5,
            stamp: 0.5,
        }))
        .expect("not a line");
        drop(csv);
        let text = std::fs::read_to_string(dir.join("trajectory.csv")).expect("read");
        assert_eq!(
            text,
            "stamp,robot,x,y,vx,vy,heading,mode\n0.5,r1,1,2,0.25,0,0,early_warning\n"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
