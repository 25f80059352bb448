//! `report.json`: what a run came to, robot by robot ([`Report`]). Plain data: the
//! [`super::run_record::RunRecord`] fills it in.

use std::collections::BTreeMap;

use proto::msg::Contact;
use serde::Serialize;

/// One robot in `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotReport {
    /// The robot's id.
    pub id: String,
    /// Whether it reached its goal.
    pub arrived: bool,
    /// Fleet seconds until it arrived (the last state's stamp when it did not).
    pub time: f64,
    /// The length it drove.
    pub length: f64,
    /// Moving obstacle id → the smallest centre-to-boundary distance seen.
    pub min_distance: BTreeMap<String, f64>,
    /// Other robot id → the smallest boundary-to-boundary distance seen, for the robots that
    /// came within 5 units (`run_record::NEAR_ROBOTS`) of it.
    pub min_robot_distance: BTreeMap<String, f64>,
    /// Contacts with anything, found by the simulator.
    pub collisions: usize,
    /// Replans after the first path.
    pub replans: usize,
    /// The length of its first global path.
    pub planned_length: f64,
    /// The smallest distance from the robot's boundary to a static obstacle along its first
    /// global path (absent without static obstacles or a path).
    pub min_clearance_planned: Option<f64>,
    /// The smallest distance from the robot's boundary to a static obstacle over the states
    /// it reported, or over its true positions when the simulator's ground truth has them
    /// (`[realism]`: the reported poses are estimates); absent without static obstacles.
    pub min_clearance_driven: Option<f64>,
    /// What its base did, from its odometry: top speed, acceleration, braking, turn rate and
    /// whether they kept to its limits (absent when no odometry came).
    pub driven: Option<crate::record::driven::Driven>,
}

/// The initial global path of one robot, driven without avoiding (Table 5's first row).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitialPath {
    /// Its length.
    pub length: f64,
    /// Moving obstacle id → the smallest centre-to-boundary distance.
    pub min_distance: BTreeMap<String, f64>,
}

/// The initial paths: per obstacle the smallest over all robots, and each robot's own.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Initial {
    /// Moving obstacle id → the smallest centre-to-boundary distance of any robot.
    pub min_distance: BTreeMap<String, f64>,
    /// Robot id → its initial path.
    pub robots: BTreeMap<String, InitialPath>,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Every robot arrived.
    Completed,
    /// The fleet clock reached `[run] time_limit` first.
    TimeLimit,
    /// Stopped by Ctrl-C (SIGINT) or SIGTERM.
    Interrupted,
    /// A child process died.
    ChildDied,
}

/// `report.json`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Report {
    /// The scenario file.
    pub scenario: String,
    /// The fleet namespace.
    pub namespace: String,
    /// How the run ended.
    pub ending: Ending,
    /// Whether every robot arrived without a collision within the time limit.
    pub success: bool,
    /// The last fleet time seen.
    pub fleet_time: f64,
    /// Wall seconds of the run.
    pub wall_time: f64,
    /// The smallest boundary-to-boundary distance between any two robots (absent with one,
    /// and when no two came within 5 units (`run_record::NEAR_ROBOTS`)).
    pub min_robot_distance: Option<f64>,
    /// Every robot.
    pub robots: Vec<RobotReport>,
    /// The initial global paths driven without avoiding.
    pub initial: Initial,
    /// Every contact.
    pub contacts: Vec<Contact>,
    /// Anything that went wrong (a child that died, a robot without a path).
    pub problems: Vec<String>,
    /// What was not as it should be without failing the run (a real base's odometry past its
    /// limits on a real-time clock).
    pub warnings: Vec<String>,
    /// The children that died and were started again, in order.
    pub restarts: Vec<Restart>,
    /// What `--record` wrote (`run.mcap`), when asked.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub recording: Option<crate::recording::mcap::RecordStats>,
    /// What access control refused to remote peers (with `[security]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub access: Option<AccessReport>,
}

/// What the launcher's router refused to remote peers ([`transport::access`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct AccessReport {
    /// Messages of named peers beyond their role (each logged by zenoh's text, once).
    pub refused_messages: u64,
    /// Links whose certificate no `[security]` entry names: they got nothing.
    pub peers_shut_out: u64,
}

impl From<transport::access::RefusalCount> for AccessReport {
    fn from(c: transport::access::RefusalCount) -> Self {
        AccessReport {
            refused_messages: c.messages,
            peers_shut_out: c.peers_shut_out,
        }
    }
}

/// A restart, as `report.json` lists it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Restart {
    /// The child.
    pub child: String,
    /// Which restart of it (1 for the first).
    pub attempt: u32,
    /// Fleet time of the run when it died (seconds since the first tick).
    pub stamp: f64,
    /// Wall seconds since the run began.
    pub wall_time: f64,
    /// How it exited.
    pub reason: String,
}
