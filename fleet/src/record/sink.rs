//! What a run hears, and where it goes: [`Event`]s from the bus, handed to every
//! [`EventSink`] of the run.
//!
//! The run's own record ([`crate::record::run_record::RunRecord`], which becomes `report.json` and
//! `run.svg`) is one sink; `trajectory.csv` ([`TrajectoryCsv`]) is another; a recording sink
//! is one more implementation. A sink gets the events the run accepted (a robot state of a
//! robot of the scenario, newer than that robot's last), in the order they came, and is
//! finished once with the report, whatever the ending.

use std::collections::{HashMap, VecDeque};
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
/// mode of its agent's first state stamped at or after the sample: on the lockstep clock the
/// state the agent answered that odometry with, so that two runs write the same file whatever
/// order the two streams reach the launcher in. A line waits for that state (one tick at most
/// while the agent answers); at the end of the run, or past [`MAX_PENDING`] samples of a robot,
/// waiting lines are written with the last mode heard.
pub struct TrajectoryCsv {
    path: PathBuf,
    csv: BufWriter<File>,
    robots: HashMap<String, Lines>,
}

/// The odometry lines of a robot that wait for a state: beyond this many, the oldest is
/// written with the last mode heard (an agent that stopped answering).
pub const MAX_PENDING: usize = 10_000;

/// The states kept per robot to give waiting lines their modes.
const RECENT_STATES: usize = 64;

/// One robot's lines: those that wait for a state, and its recent states' stamps and modes.
#[derive(Default)]
struct Lines {
    /// (stamp, the line without its mode).
    pending: VecDeque<(f64, String)>,
    /// (stamp, mode), oldest first.
    states: VecDeque<(f64, RobotMode)>,
}

impl Lines {
    /// The mode of the first state stamped at or after `stamp`, if one has come.
    fn mode_at(&self, stamp: f64) -> Option<RobotMode> {
        self.states
            .iter()
            .find(|(t, _)| *t >= stamp - 1e-9)
            .map(|(_, m)| *m)
    }

    fn last_mode(&self) -> RobotMode {
        self.states.back().map_or(RobotMode::Idle, |(_, m)| *m)
    }

    /// The waiting lines that can be written now, in order, with their modes.
    fn ready(&mut self, all: bool) -> Vec<(String, RobotMode)> {
        let mut out = Vec::new();
        while let Some((stamp, _)) = self.pending.front() {
            let mode = match self.mode_at(*stamp) {
                Some(m) => m,
                None if all || self.pending.len() > MAX_PENDING => self.last_mode(),
                None => break,
            };
            if let Some((_, line)) = self.pending.pop_front() {
                out.push((line, mode));
            }
        }
        out
    }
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
            robots: HashMap::new(),
        })
    }

    fn write(&mut self, lines: Vec<(String, RobotMode)>) -> Result<(), FleetError> {
        for (line, mode) in lines {
            writeln!(self.csv, "{line},{}", mode.as_str())
                .map_err(|e| FleetError::io(&self.path, e))?;
        }
        Ok(())
    }

    /// Writes every waiting line, with its robot's last mode where no state came for it.
    fn flush_all(&mut self) -> Result<(), FleetError> {
        let mut ids: Vec<String> = self.robots.keys().cloned().collect();
        ids.sort();
        for id in ids {
            let lines = self.robots.get_mut(&id).map(|r| r.ready(true));
            self.write(lines.unwrap_or_default())?;
        }
        self.csv.flush().map_err(|e| FleetError::io(&self.path, e))
    }
}

impl EventSink for TrajectoryCsv {
    fn event(&mut self, event: &Event) -> Result<(), FleetError> {
        let lines = match event {
            Event::State(s) => {
                let robot = self.robots.entry(s.robot.clone()).or_default();
                robot.states.push_back((s.stamp, s.mode));
                if robot.states.len() > RECENT_STATES {
                    robot.states.pop_front();
                }
                robot.ready(false)
            }
            Event::Odometry(o) => {
                let [x, y, heading] = o.pose;
                let twist = Twist {
                    forward: o.linear[0],
                    left: o.linear[1],
                    angular: o.angular,
                };
                let [vx, vy] = twist.world(heading);
                let line = format!("{},{},{x},{y},{vx},{vy},{heading}", o.stamp, o.robot);
                let robot = self.robots.entry(o.robot.clone()).or_default();
                robot.pending.push_back((o.stamp, line));
                robot.ready(false)
            }
            _ => return Ok(()),
        };
        self.write(lines)
    }

    fn finish(&mut self, _report: &Report) -> Result<(), FleetError> {
        self.flush_all()
    }
}

impl Drop for TrajectoryCsv {
    /// A run that ends without `finish` (an error on the way) still writes every line.
    fn drop(&mut self) {
        let _ = self.flush_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::{PROTOCOL_VERSION, RobotMode};

    #[test]
    fn the_csv_has_a_line_per_odometry_sample_with_the_mode_of_the_state_that_answered_it() {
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
            goal: None,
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
             0.4,r1,1,2,0.000000000000000015308084989341915,0.25,1.5707963267948966,early_warning\n\
             0.5,r1,1,2,0.000000000000000015308084989341915,0.25,1.5707963267948966,early_warning\n"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_csv_is_the_same_whichever_stream_comes_first() {
        let dir = std::env::temp_dir().join(format!("fleet-csv-order-{}", std::process::id()));
        let state = |stamp: f64, mode: RobotMode| {
            Event::State(RobotState {
                mode,
                ..RobotState::at("r1", stamp, [0.0, 0.0])
            })
        };
        let odometry = |stamp: f64| {
            Event::Odometry(Odometry::new(
                "r1",
                stamp,
                map::motion::Pose {
                    x: stamp,
                    y: 0.0,
                    heading: 0.0,
                },
                Twist::ZERO,
            ))
        };
        let write = |k: usize, events: &[Event]| {
            let d = dir.join(format!("{k}"));
            std::fs::create_dir_all(&d).expect("dir");
            let mut csv = TrajectoryCsv::create(&d).expect("csv");
            for e in events {
                csv.event(e).expect("taken");
            }
            drop(csv);
            std::fs::read_to_string(d.join("trajectory.csv")).expect("read")
        };
        // The agent answers the odometry of each tick with its state of that tick.
        let odometry_first = write(
            0,
            &[
                odometry(0.1),
                state(0.1, RobotMode::Following),
                odometry(0.2),
                state(0.2, RobotMode::Avoiding),
                odometry(0.3),
            ],
        );
        let state_first = write(
            1,
            &[
                state(0.1, RobotMode::Following),
                odometry(0.1),
                state(0.2, RobotMode::Avoiding),
                odometry(0.2),
                odometry(0.3),
            ],
        );
        assert_eq!(odometry_first, state_first);
        assert_eq!(
            odometry_first,
            "stamp,robot,x,y,vx,vy,heading,mode\n\
             0.1,r1,0.1,0,0,0,0,following\n\
             0.2,r1,0.2,0,0,0,0,avoiding\n\
             0.3,r1,0.3,0,0,0,0,avoiding\n",
            "the last line waits for a state that never comes, and is written at the end"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
