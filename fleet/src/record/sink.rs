//! What a run hears, and where it goes: [`Event`]s from the bus, handed to every
//! [`EventSink`] of the run.
//!
//! The run's own record ([`crate::record::run_record::RunRecord`], which becomes `report.json` and
//! `run.svg`) is one sink; `trajectory.csv` ([`TrajectoryCsv`]) is another; a recording sink
//! is one more implementation. A sink gets the events the run accepted (a robot state of a
//! robot of the scenario, newer than that robot's last), in the order they came, and is
//! finished once with the report, whatever the ending.

use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use map::motion::Twist;
use proto::msg::{Clock, GroundTruth, Odometry, Plan, RobotMode, RobotState};

use crate::FleetError;
use crate::record::report::Report;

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

/// `trajectory.csv`: `stamp,robot,x,y,vx,vy,heading,mode`, one line per odometry sample
/// (where the robot is by the simulator or its base, its velocity in the map frame), with the
/// mode its agent last reported; written as the samples come.
pub struct TrajectoryCsv {
    path: PathBuf,
    csv: BufWriter<File>,
    modes: HashMap<String, RobotMode>,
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
        Ok(TrajectoryCsv {
            path,
            csv,
            modes: HashMap::new(),
        })
    }
}

impl EventSink for TrajectoryCsv {
    fn event(&mut self, event: &Event) -> Result<(), FleetError> {
        match event {
            Event::State(s) => {
                self.modes.insert(s.robot.clone(), s.mode);
            }
            Event::Odometry(o) => {
                let [x, y, heading] = o.pose;
                let twist = Twist {
                    forward: o.linear[0],
                    left: o.linear[1],
                    angular: o.angular,
                };
                let [vx, vy] = twist.world(heading);
                let mode = self.modes.get(&o.robot).copied().unwrap_or(RobotMode::Idle);
                writeln!(
                    self.csv,
                    "{},{},{x},{y},{vx},{vy},{heading},{}",
                    o.stamp,
                    o.robot,
                    mode.as_str()
                )
                .map_err(|e| FleetError::io(&self.path, e))?;
            }
            _ => {}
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
    fn the_csv_has_a_line_per_odometry_sample_with_the_agents_mode() {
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
        let odometry = |stamp: f64| {
            Event::Odometry(Odometry::new(
                "r1",
                stamp,
                map::motion::Pose {
                    x: 1.0,
                    y: 2.0,
                    heading: std::f64::consts::FRAC_PI_2,
                },
                Twist {
                    forward: 0.25,
                    left: 0.0,
                    angular: 0.5,
                },
            ))
        };
        csv.event(&odometry(0.4)).expect("line");
        csv.event(&Event::State(state)).expect("not a line");
        csv.event(&odometry(0.5)).expect("line");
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
            "stamp,robot,x,y,vx,vy,heading,mode\n\
             0.4,r1,1,2,0.000000000000000015308084989341915,0.25,1.5707963267948966,idle\n\
             0.5,r1,1,2,0.000000000000000015308084989341915,0.25,1.5707963267948966,early_warning\n"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
