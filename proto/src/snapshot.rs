//! Where the fleet is: the snapshot a supervisor hands to a process it restarts.
//!
//! When a child of a run dies, the launcher writes what it last heard — the latest tick, every
//! robot's latest state and path, the latest track batch — to a JSON file and starts the child
//! again with `--resume-from <file>`. A simulator resumes the world at the tick after the last
//! one (movers where the fleet time puts them, robots where they last reported); an agent
//! resumes each of its robots from its last state, on its last path, with the others' states
//! and the tracks as its first inputs. Nothing restarts from fleet time 0 or from a robot's
//! start.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::mission::GoalStatus;
use crate::msg::{
    Message, Odometry, PROTOCOL_VERSION, Plan, RobotState, TrackBatch, VelocityCommand,
};
use crate::validate::{self, Invalid};

/// Why a snapshot cannot be written or read.
#[derive(Debug, thiserror::Error)]
pub enum SnapshotError {
    /// The file could not be written or read.
    #[error("{file}: {source}")]
    Io {
        /// The snapshot file.
        file: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not a snapshot.
    #[error("{file}: not a fleet snapshot: {message}")]
    Parse {
        /// The snapshot file.
        file: PathBuf,
        /// What serde said.
        message: String,
    },
    /// A value is not acceptable.
    #[error("{file}: {invalid}")]
    Invalid {
        /// The snapshot file.
        file: PathBuf,
        /// The first bad field.
        invalid: Invalid,
    },
}

/// What the fleet looked like at its latest tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    /// Protocol version.
    pub version: u32,
    /// The latest tick published (its number), if any.
    pub tick: Option<u64>,
    /// Its stamp, seconds on the fleet clock.
    pub stamp: f64,
    /// The latest state of each robot that reported, by robot id.
    pub states: Vec<RobotState>,
    /// The latest path of each robot, by robot id.
    pub paths: Vec<Plan>,
    /// The latest track batch.
    pub tracks: Option<TrackBatch>,
    /// The latest odometry of each robot, by robot id.
    #[serde(default)]
    pub odometry: Vec<Odometry>,
    /// The latest velocity command of each robot, by robot id.
    #[serde(default)]
    pub commands: Vec<VelocityCommand>,
    /// The latest goal status of each robot, by robot id: a restarted agent goes on with
    /// the goal its robot had.
    #[serde(default)]
    pub goals: Vec<GoalStatus>,
}

impl Snapshot {
    /// The latest state of robot `id`.
    pub fn state(&self, id: &str) -> Option<&RobotState> {
        self.states.iter().find(|s| s.robot == id)
    }

    /// The latest goal status of robot `id`.
    pub fn goal(&self, id: &str) -> Option<&GoalStatus> {
        self.goals.iter().find(|s| s.robot == id)
    }

    /// The latest odometry of robot `id`.
    pub fn odometry(&self, id: &str) -> Option<&Odometry> {
        self.odometry.iter().find(|o| o.robot == id)
    }

    /// The latest command of robot `id`.
    pub fn command(&self, id: &str) -> Option<&VelocityCommand> {
        self.commands.iter().find(|c| c.robot == id)
    }

    /// The latest path of robot `id`.
    pub fn path(&self, id: &str) -> Option<&Plan> {
        self.paths.iter().find(|p| p.robot == id)
    }

    /// The tick a resumed clock starts at: the one after the latest (0 with none), and its
    /// stamp, `step` seconds after the latest.
    pub fn next_tick(&self, step: f64) -> (u64, f64) {
        match self.tick {
            Some(t) => (t + 1, self.stamp + step),
            None => (0, 0.0),
        }
    }

    /// Checks every value, as decoding a message would.
    ///
    /// # Errors
    /// The first field that is not acceptable.
    pub fn check(&self) -> Result<(), Invalid> {
        validate::ensure(self.version == PROTOCOL_VERSION, "version", || {
            format!(
                "snapshot version {} is not supported (this build speaks {PROTOCOL_VERSION})",
                self.version
            )
        })?;
        validate::non_negative("stamp", self.stamp)?;
        validate::each("states", &self.states, Message::check)?;
        validate::each("paths", &self.paths, Message::check)?;
        validate::each("odometry", &self.odometry, Message::check)?;
        validate::each("commands", &self.commands, Message::check)?;
        validate::each("goals", &self.goals, Message::check)?;
        if let Some(tracks) = &self.tracks {
            tracks.check()?;
        }
        Ok(())
    }

    /// Writes the snapshot to `file` (JSON), whole or not at all: a reader never sees half.
    ///
    /// # Errors
    /// [`SnapshotError::Io`].
    pub fn save(&self, file: &Path) -> Result<(), SnapshotError> {
        let io = |source| SnapshotError::Io {
            file: file.to_owned(),
            source,
        };
        let text = serde_json::to_vec_pretty(self).map_err(|e| io(std::io::Error::other(e)))?;
        let partial = file.with_extension("json.part");
        std::fs::write(&partial, text).map_err(io)?;
        std::fs::rename(&partial, file).map_err(io)
    }

    /// Reads and checks the snapshot in `file`.
    ///
    /// # Errors
    /// [`SnapshotError`] for a file that cannot be read, is not a snapshot, or holds a bad
    /// value.
    pub fn load(file: &Path) -> Result<Snapshot, SnapshotError> {
        let text = std::fs::read(file).map_err(|source| SnapshotError::Io {
            file: file.to_owned(),
            source,
        })?;
        let snapshot: Snapshot =
            serde_json::from_slice(&text).map_err(|e| SnapshotError::Parse {
                file: file.to_owned(),
                message: e.to_string(),
            })?;
        snapshot.check().map_err(|invalid| SnapshotError::Invalid {
            file: file.to_owned(),
            invalid,
        })?;
        Ok(snapshot)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(robot: &str, stamp: f64) -> RobotState {
        RobotState {
            velocity: [0.5, 0.0],
            ..RobotState::at(robot, stamp, [1.0, 2.0])
        }
    }

    #[test]
    fn a_snapshot_round_trips_and_refuses_bad_values() {
        let dir = std::env::temp_dir().join(format!("snapshot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let file = dir.join("s.json");
        let snapshot = Snapshot {
            version: PROTOCOL_VERSION,
            tick: Some(41),
            stamp: 4.1,
            states: vec![state("r1", 4.2), state("r2", 4.1)],
            paths: Vec::new(),
            tracks: None,
            odometry: Vec::new(),
            commands: Vec::new(),
            goals: Vec::new(),
        };
        snapshot.save(&file).expect("save");
        let back = Snapshot::load(&file).expect("load");
        assert_eq!(back, snapshot);
        assert_eq!(back.state("r2").map(|s| s.stamp), Some(4.1));
        let (tick, stamp) = back.next_tick(0.1);
        assert_eq!(tick, 42);
        assert!((stamp - 4.2).abs() < 1e-12);

        let mut bad = snapshot.clone();
        bad.states[1].robot.clear();
        bad.save(&file).expect("save");
        let e = Snapshot::load(&file).expect_err("a state without a robot");
        assert!(matches!(e, SnapshotError::Invalid { .. }), "{e}");
        assert!(e.to_string().contains("states[1]"), "{e}");
        std::fs::write(&file, "{\"tick\": ").expect("write");
        assert!(matches!(
            Snapshot::load(&file),
            Err(SnapshotError::Parse { .. })
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
