//! Restarts in the middle of a run: what the launcher keeps so that a restarted child goes on
//! where the fleet is. What each restart leaves in the report is
//! [`crate::record::report::Restart`].
//!
//! [`Latest`] follows the events of the run (the latest tick, every robot's latest state and
//! path) and the tracks; at a restart it becomes a [`Snapshot`] file that the simulator or an
//! agent or the tracker resumes from (`--resume-from`). The planner keeps nothing a run needs:
//! it starts afresh, and the agents ask again.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use proto::mission::GoalStatus;
use proto::msg::{
    Clock, Odometry, PROTOCOL_VERSION, Plan, RobotState, TrackBatch, VelocityCommand,
};
use proto::snapshot::Snapshot;

use crate::FleetError;
use crate::record::sink::Event;

/// What the fleet looks like now, as far as the launcher heard.
#[derive(Debug, Default)]
pub struct Latest {
    tick: Option<Clock>,
    states: BTreeMap<String, RobotState>,
    paths: BTreeMap<String, Plan>,
    tracks: Option<TrackBatch>,
    odometry: BTreeMap<String, Odometry>,
    commands: BTreeMap<String, VelocityCommand>,
    goals: BTreeMap<String, GoalStatus>,
}

impl Latest {
    /// Takes a velocity command, when newer than the one held for its robot.
    pub fn command(&mut self, cmd: VelocityCommand) {
        if self
            .commands
            .get(&cmd.robot)
            .is_none_or(|c| cmd.stamp >= c.stamp)
        {
            self.commands.insert(cmd.robot.clone(), cmd);
        }
    }

    /// Takes a goal status, when newer than the one held for its robot.
    pub fn goal(&mut self, status: GoalStatus) {
        if self
            .goals
            .get(&status.robot)
            .is_none_or(|g| status.stamp >= g.stamp)
        {
            self.goals.insert(status.robot.clone(), status);
        }
    }

    /// Takes an accepted event of the run.
    pub fn take(&mut self, event: &Event) {
        match event {
            Event::Tick(c) => {
                if self.tick.as_ref().is_none_or(|t| c.tick > t.tick) {
                    self.tick = Some(c.clone());
                }
            }
            Event::State(s) => {
                self.states.insert(s.robot.clone(), s.clone());
            }
            Event::Path(p) => {
                self.paths.insert(p.robot.clone(), p.clone());
            }
            Event::Odometry(o) => {
                if self
                    .odometry
                    .get(&o.robot)
                    .is_none_or(|l| o.stamp >= l.stamp)
                {
                    self.odometry.insert(o.robot.clone(), o.clone());
                }
            }
            Event::Truth(_) => {}
        }
    }

    /// Takes a track batch, when newer than the one held.
    pub fn tracks(&mut self, batch: TrackBatch) {
        if self.tracks.as_ref().is_none_or(|t| batch.stamp >= t.stamp) {
            self.tracks = Some(batch);
        }
    }

    /// The snapshot of now.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            version: PROTOCOL_VERSION,
            tick: self.tick.as_ref().map(|c| c.tick),
            stamp: self.tick.as_ref().map_or(0.0, |c| c.stamp),
            states: self.states.values().cloned().collect(),
            paths: self.paths.values().cloned().collect(),
            tracks: self.tracks.clone(),
            odometry: self.odometry.values().cloned().collect(),
            commands: self.commands.values().cloned().collect(),
            goals: self.goals.values().cloned().collect(),
        }
    }

    /// Writes the snapshot of now for restart `attempt` of `child` into `dir`
    /// (`<dir>/<child>-<attempt>.json`); returns its path.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write(&self, dir: &Path, child: &str, attempt: u32) -> Result<PathBuf, FleetError> {
        std::fs::create_dir_all(dir).map_err(|e| FleetError::io(dir, e))?;
        let file = dir.join(format!("{child}-{attempt}.json"));
        self.snapshot().save(&file).map_err(|e| match e {
            proto::snapshot::SnapshotError::Io { file, source } => FleetError::io(&file, source),
            other => FleetError::io(&file, std::io::Error::other(other.to_string())),
        })?;
        Ok(file)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(robot: &str, stamp: f64) -> RobotState {
        RobotState::at(robot, stamp, [stamp, 1.0])
    }

    fn tick(tick: u64) -> Event {
        Event::Tick(Clock {
            version: PROTOCOL_VERSION,
            tick,
            stamp: tick as f64 * 0.1,
        })
    }

    #[test]
    fn the_snapshot_holds_the_latest_of_everything() {
        let mut latest = Latest::default();
        assert_eq!(latest.snapshot().next_tick(0.1), (0, 0.0));
        for e in [tick(4), tick(5), tick(3)] {
            latest.take(&e);
        }
        latest.take(&Event::State(state("r2", 0.5)));
        latest.take(&Event::State(state("r1", 0.4)));
        latest.take(&Event::State(state("r1", 0.6)));
        latest.tracks(TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: 0.5,
            tracks: Vec::new(),
        });
        let s = latest.snapshot();
        assert_eq!(s.tick, Some(5), "a late, older tick does not win");
        assert_eq!(s.states.len(), 2);
        assert_eq!(s.state("r1").map(|s| s.stamp), Some(0.6));
        assert_eq!(s.tracks.as_ref().map(|t| t.stamp), Some(0.5));
        let dir = std::env::temp_dir().join(format!("fleet-latest-{}", std::process::id()));
        let file = latest.write(&dir, "simulator", 1).expect("written");
        assert_eq!(Snapshot::load(&file).expect("readable"), s);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
