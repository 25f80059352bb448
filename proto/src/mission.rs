//! The messages of missions at run time: goals for one robot (`fleet/<ns>/robots/<id>/goal`,
//! `.../cancel`, `.../goal/status`) and tasks for the fleet (`fleet/<ns>/tasks`,
//! `.../tasks/cancel`, `.../tasks/list`, `.../tasks/<id>`). Their JSON shapes are a public
//! contract (`docs/missions.md`); errors are [`PlanError`]s with their stable codes, as the
//! planner's are.
//!
//! Like every message, each checks its values when decoded ([`Message::check`]): places and
//! headings must be finite, ids short. How many places one request may carry is bounded
//! ([`MAX_WAYPOINTS`], [`MAX_TASK_PLACES`]); a receiver refuses a longer one `too_large`
//! ([`GoalRequest::exceeds`], [`TaskRequest::exceeds`]) before it checks anything else.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use map::Point;

#[cfg(doc)]
use crate::msg::PlanError;
use crate::msg::{Message, RobotMode, current_version, message};
use crate::validate::{self, Invalid};

/// The most waypoints one goal may carry (besides the goal itself).
pub const MAX_WAYPOINTS: usize = 64;

/// The most places one task may carry.
pub const MAX_TASK_PLACES: usize = 64;

/// The most robots one task may name.
pub const MAX_TASK_ROBOTS: usize = 1024;

/// The longest id a client may give a goal or a task (bytes).
pub const MAX_CLIENT_ID: usize = 128;

/// A goal for one robot (`fleet/<ns>/robots/<id>/goal`, a query): the robot visits the
/// `waypoints` in order, then goes to `goal`. It replaces the robot's current goal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GoalRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// Where the robot ends, `[x, y]`.
    pub goal: Point,
    /// The heading it should end with (radians); informative: the robot arrives facing the
    /// way it came.
    #[serde(default)]
    pub heading: Option<f64>,
    /// Places visited in order before `goal`.
    #[serde(default)]
    pub waypoints: Vec<Point>,
    /// The client's id for the goal; the agent makes one (`<robot>-g<n>`) when absent.
    #[serde(default)]
    pub id: Option<String>,
}
message!(GoalRequest, "GoalRequest", GoalRequest::check_values);

impl GoalRequest {
    /// A goal `goal` after `waypoints`, with no id of the client's.
    pub fn to(goal: Point, waypoints: Vec<Point>) -> GoalRequest {
        GoalRequest {
            version: crate::msg::PROTOCOL_VERSION,
            goal,
            heading: None,
            waypoints,
            id: None,
        }
    }

    /// Why it is larger than a receiver takes (`too_large`), if it is.
    pub fn exceeds(&self) -> Option<String> {
        (self.waypoints.len() > MAX_WAYPOINTS).then(|| {
            format!(
                "waypoints: {} waypoints, at most {MAX_WAYPOINTS}",
                self.waypoints.len()
            )
        })
    }

    /// Every place in the order it is visited: the waypoints, then the goal.
    pub fn places(&self) -> Vec<Point> {
        let mut all = self.waypoints.clone();
        all.push(self.goal);
        all
    }

    fn check_values(&self) -> Result<(), Invalid> {
        validate::finite("goal", &self.goal)?;
        if let Some(h) = self.heading {
            validate::all_finite([("heading", h)])?;
        }
        validate::each("waypoints", &self.waypoints, |p| validate::finite("", p))?;
        check_client_id("id", self.id.as_deref())
    }
}

fn check_client_id(field: &str, id: Option<&str>) -> Result<(), Invalid> {
    match id {
        Some(id) => validate::ensure(!id.is_empty() && id.len() <= MAX_CLIENT_ID, field, || {
            format!("must be 1 to {MAX_CLIENT_ID} bytes, got {}", id.len())
        }),
        None => Ok(()),
    }
}

/// The answer to an accepted [`GoalRequest`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GoalAccepted {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// The goal's id: the client's, or the one the agent made.
    pub id: String,
    /// The fleet time it was accepted at: every status of the robot stamped later is about
    /// this goal or a later one.
    pub stamp: f64,
}
message!(GoalAccepted, "GoalAccepted");

/// Stops a robot's goal (`fleet/<ns>/robots/<id>/cancel`, a query): the robot holds where it
/// is and keeps avoiding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct CancelRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// Cancel only this goal; any current goal when absent.
    #[serde(default)]
    pub id: Option<String>,
}
message!(CancelRequest, "CancelRequest", CancelRequest::check_values);

impl Default for CancelRequest {
    /// Cancels whatever goal is open.
    fn default() -> Self {
        CancelRequest {
            version: current_version(),
            id: None,
        }
    }
}

impl CancelRequest {
    fn check_values(&self) -> Result<(), Invalid> {
        check_client_id("id", self.id.as_deref())
    }
}

/// Where a goal is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum GoalState {
    /// No goal was ever given (a robot that waits at its start).
    Idle,
    /// Accepted, its path planned; the robot starts on it at the next tick.
    Accepted,
    /// The robot is on its way.
    Executing,
    /// The robot reached the goal, after every waypoint.
    Succeeded,
    /// Cancelled, or replaced by a newer goal (`reason` says which).
    Canceled,
    /// Given up: `reason` says why (no path from where the robot got to, …).
    Aborted,
}

impl GoalState {
    /// Whether the goal is over (succeeded, canceled, aborted) or there is none.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            GoalState::Idle | GoalState::Succeeded | GoalState::Canceled | GoalState::Aborted
        )
    }

    /// The snake_case name used on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            GoalState::Idle => "idle",
            GoalState::Accepted => "accepted",
            GoalState::Executing => "executing",
            GoalState::Succeeded => "succeeded",
            GoalState::Canceled => "canceled",
            GoalState::Aborted => "aborted",
        }
    }
}

/// A robot's goal and how it goes (`fleet/<ns>/robots/<id>/goal/status`), published by its
/// agent on every change and once a second, and the answer to a query on that key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GoalStatus {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// Fleet time of this status.
    pub stamp: f64,
    /// The goal's id; `null` when no goal was ever given.
    pub id: Option<String>,
    /// Where the goal is.
    pub state: GoalState,
    /// Why it was canceled or aborted.
    pub reason: Option<String>,
    /// The goal `[x, y]`, if any.
    pub goal: Option<Point>,
    /// The waypoints not yet visited.
    pub waypoints: Vec<Point>,
    /// The way left along the path, through the waypoints left, to the goal.
    pub distance_remaining: f64,
    /// Seconds left at the robot's cruise speed.
    pub time_remaining: f64,
    /// The estimated fleet time of arrival: `stamp + time_remaining`.
    pub eta: f64,
    /// Where the robot is.
    pub position: Point,
    /// What it is doing.
    pub mode: RobotMode,
}
message!(GoalStatus, "GoalStatus", GoalStatus::check_values);

impl GoalStatus {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.robot.is_empty(), "robot", || {
            "must not be empty".into()
        })?;
        validate::all_finite([
            ("stamp", self.stamp),
            ("distance_remaining", self.distance_remaining),
            ("time_remaining", self.time_remaining),
            ("eta", self.eta),
        ])?;
        validate::finite("position", &self.position)?;
        if let Some(g) = &self.goal {
            validate::finite("goal", g)?;
        }
        validate::each("waypoints", &self.waypoints, |p| validate::finite("", p))
    }
}

/// Asks for robots' goal statuses (a query on `fleet/<ns>/robots/<id>/goal/status`, or on
/// `robots/*/goal/status` for all; an empty payload is `{}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct StatusRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
}
message!(StatusRequest, "StatusRequest");

impl Default for StatusRequest {
    fn default() -> Self {
        StatusRequest {
            version: current_version(),
        }
    }
}

/// A task for the fleet (`fleet/<ns>/tasks`, a query): a robot goes to the `places` in
/// order. The dispatcher gives it to the free robot with the shortest way to its first place.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The places, in order (at least one).
    pub places: Vec<Point>,
    /// Higher first; 0 when absent.
    #[serde(default)]
    pub priority: i32,
    /// The robots allowed to do it; any robot when empty.
    #[serde(default)]
    pub robots: Vec<String>,
    /// The client's id for it (kept in its status); the task's own id is the dispatcher's.
    #[serde(default)]
    pub id: Option<String>,
}
message!(TaskRequest, "TaskRequest", TaskRequest::check_values);

impl TaskRequest {
    /// A task to `places`, priority 0, for any robot.
    pub fn to(places: Vec<Point>) -> TaskRequest {
        TaskRequest {
            version: crate::msg::PROTOCOL_VERSION,
            places,
            priority: 0,
            robots: Vec::new(),
            id: None,
        }
    }

    /// Why it is larger than a receiver takes (`too_large`), if it is.
    pub fn exceeds(&self) -> Option<String> {
        if self.places.len() > MAX_TASK_PLACES {
            return Some(format!(
                "places: {} places, at most {MAX_TASK_PLACES}",
                self.places.len()
            ));
        }
        (self.robots.len() > MAX_TASK_ROBOTS).then(|| {
            format!(
                "robots: {} robots, at most {MAX_TASK_ROBOTS}",
                self.robots.len()
            )
        })
    }

    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.places.is_empty(), "places", || {
            "must hold at least one place".into()
        })?;
        validate::each("places", &self.places, |p| validate::finite("", p))?;
        validate::each("robots", &self.robots, |r| {
            crate::keys::check("robot id", r).map_err(|e| Invalid::new("", e.to_string()))
        })?;
        check_client_id("id", self.id.as_deref())
    }
}

/// The answer to an accepted [`TaskRequest`]: the task is stored and will be done.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskAccepted {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The task's id (`t<n>`), the key of its status `fleet/<ns>/tasks/<id>`.
    pub id: String,
}
message!(TaskAccepted, "TaskAccepted");

/// Cancels a task (`fleet/<ns>/tasks/cancel`, a query); answered with its status.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskCancel {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The task's id.
    pub id: String,
}
message!(TaskCancel, "TaskCancel", TaskCancel::check_values);

impl TaskCancel {
    fn check_values(&self) -> Result<(), Invalid> {
        check_client_id("id", Some(&self.id))
    }
}

/// Asks for the tasks (`fleet/<ns>/tasks/list`, a query; an empty payload is `{}`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskListRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// Only this task; every task when absent.
    #[serde(default)]
    pub id: Option<String>,
    /// Only the tasks not yet over (queued, assigned, executing).
    #[serde(default)]
    pub open: bool,
}
message!(TaskListRequest, "TaskListRequest");

impl Default for TaskListRequest {
    /// Every task.
    fn default() -> Self {
        TaskListRequest {
            version: current_version(),
            id: None,
            open: false,
        }
    }
}

/// Where a task is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TaskState {
    /// Waiting for a free robot.
    Queued,
    /// Given to a robot (`robot`); its goal is being sent.
    Assigned,
    /// Its robot is on its way.
    Executing,
    /// Its robot went to every place.
    Succeeded,
    /// Cancelled by a client.
    Canceled,
    /// Given up, with a reason.
    Failed,
}

impl TaskState {
    /// Whether it is over.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            TaskState::Succeeded | TaskState::Canceled | TaskState::Failed
        )
    }

    /// The snake_case name used on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            TaskState::Queued => "queued",
            TaskState::Assigned => "assigned",
            TaskState::Executing => "executing",
            TaskState::Succeeded => "succeeded",
            TaskState::Canceled => "canceled",
            TaskState::Failed => "failed",
        }
    }
}

/// A task and where it is (`fleet/<ns>/tasks/<id>`, published by the dispatcher on every
/// change; the items of a [`TaskList`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskStatus {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The task's id.
    pub id: String,
    /// The client's id for it, if it gave one.
    pub client_id: Option<String>,
    /// Where it is.
    pub state: TaskState,
    /// The robot doing it (assigned, executing, and after).
    pub robot: Option<String>,
    /// Why it failed or was canceled; why it went back to the queue.
    pub reason: Option<String>,
    /// Its places.
    pub places: Vec<Point>,
    /// Its priority.
    pub priority: i32,
    /// The robots allowed to do it (empty: any).
    pub robots: Vec<String>,
    /// The order it was accepted in (1 for the first).
    pub seq: u64,
    /// Fleet time it was accepted at.
    pub submitted: f64,
    /// Fleet time it was last given to a robot.
    pub assigned: Option<f64>,
    /// Fleet time it ended.
    pub finished: Option<f64>,
    /// How many times it was given to a robot.
    pub attempts: u32,
    /// The way its robot had to its first place when it was given it (the dispatcher's
    /// grid distance), and from there through its places.
    pub planned_way: Option<f64>,
}
message!(TaskStatus, "TaskStatus");

/// The answer to a [`TaskListRequest`].
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TaskList {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The tasks, in the order they were accepted.
    pub tasks: Vec<TaskStatus>,
}
message!(TaskList, "TaskList");

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{self, CodecError, WireEncoding};

    #[test]
    fn a_json_goal_needs_only_the_goal() {
        let g: GoalRequest = codec::decode(br#"{"goal": [3, 4]}"#, WireEncoding::Json).unwrap();
        assert_eq!(g.places(), vec![[3.0, 4.0]]);
        let g: GoalRequest = codec::decode(
            br#"{"version": 1, "goal": [3, 4], "waypoints": [[1, 1], [2, 2]], "id": "mine"}"#,
            WireEncoding::Json,
        )
        .unwrap();
        assert_eq!(g.places().len(), 3);
        assert_eq!(g.id.as_deref(), Some("mine"));
    }

    #[test]
    fn bad_goals_name_their_field() {
        let nan = f64::NAN;
        let mut heading = GoalRequest::to([1.0, 2.0], vec![]);
        heading.heading = Some(f64::INFINITY);
        let mut id = GoalRequest::to([1.0, 2.0], vec![]);
        id.id = Some(String::new());
        for (goal, field) in [
            (GoalRequest::to([nan, 0.0], vec![]), "goal"),
            (
                GoalRequest::to([1.0, 2.0], vec![[0.0, 0.0], [nan, 1.0]]),
                "waypoints[1]",
            ),
            (heading, "heading"),
            (id, "id"),
        ] {
            let bytes = codec::encode(&goal, WireEncoding::Bincode).unwrap();
            match codec::decode::<GoalRequest>(&bytes, WireEncoding::Bincode) {
                Err(CodecError::Invalid { invalid, .. }) => {
                    assert!(invalid.field.starts_with(field), "{goal:?}: {invalid:?}")
                }
                other => panic!("{goal:?}: {other:?}"),
            }
        }
        // JSON has no NaN: such a number does not parse, and is refused as well.
        assert!(
            codec::decode::<GoalRequest>(br#"{"goal": [1e999, 0]}"#, WireEncoding::Json).is_err()
        );
        assert!(
            codec::decode::<GoalRequest>(br#"{"version": 2, "goal": [1, 2]}"#, WireEncoding::Json)
                .is_err()
        );
        let long = GoalRequest::to([0.0, 0.0], vec![[1.0, 1.0]; MAX_WAYPOINTS + 1]);
        assert!(long.exceeds().is_some());
        assert!(
            GoalRequest::to([0.0, 0.0], vec![[1.0, 1.0]; MAX_WAYPOINTS])
                .exceeds()
                .is_none()
        );
    }

    #[test]
    fn a_task_needs_a_place_and_key_safe_robots() {
        assert!(codec::decode::<TaskRequest>(br#"{"places": []}"#, WireEncoding::Json).is_err());
        assert!(
            codec::decode::<TaskRequest>(
                br#"{"places": [[1, 2]], "robots": ["R 1"]}"#,
                WireEncoding::Json
            )
            .is_err()
        );
        let t: TaskRequest = codec::decode(
            br#"{"places": [[1, 2]], "priority": 3}"#,
            WireEncoding::Json,
        )
        .unwrap();
        assert_eq!(t.priority, 3);
        let bytes = codec::encode(&t, WireEncoding::Bincode).unwrap();
        assert_eq!(
            codec::decode::<TaskRequest>(&bytes, WireEncoding::Bincode).unwrap(),
            t
        );
    }

    #[test]
    fn an_empty_list_request_is_every_task() {
        let l: TaskListRequest = codec::decode(b"{}", WireEncoding::Json).unwrap();
        assert_eq!(l, TaskListRequest::default());
        let bytes = codec::encode(&TaskListRequest::default(), WireEncoding::Bincode).unwrap();
        assert!(codec::decode::<TaskListRequest>(&bytes, WireEncoding::Bincode).is_ok());
        let bytes = codec::encode(&CancelRequest::default(), WireEncoding::Bincode).unwrap();
        assert!(codec::decode::<CancelRequest>(&bytes, WireEncoding::Bincode).is_ok());
        assert_eq!(l.id, None);
        assert!(!l.open);
    }
}
