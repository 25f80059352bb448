//! Nav2's `navigate_to_pose` for one robot, as a goal of the fleet's own ([`proto::mission`]):
//! the bookkeeping of the action server, with no I/O ([`crate::navigate_server`] does that).
//!
//! - `send_goal`: a pose in frame `map` (or no frame), finite, becomes a fleet goal whose id
//!   is the action goal's UUID as text. A pose that is not one (NaN, another frame) is
//!   rejected (`accepted: false`). A goal the fleet refuses (in an obstacle, out of the map,
//!   unreachable) is accepted and aborted at once, with the fleet's code as the result's
//!   `error_code` ([`nav_error`]) and its message as `error_msg`, so that a client learns
//!   why. A new goal preempts the one under way, which is aborted (`PREEMPTED`), as Nav2's
//!   navigator does.
//! - the fleet's goal statuses move the action goal: accepted → ACCEPTED, executing →
//!   EXECUTING, succeeded → SUCCEEDED, canceled → CANCELED, aborted → ABORTED.
//! - `cancel_goal` follows `action_msgs/srv/CancelGoal`: a zero id and stamp cancel every
//!   goal, a zero id and a stamp those accepted at or before it, an id that goal; an unknown
//!   id answers `ERROR_UNKNOWN_GOAL_ID`, an ended one `ERROR_GOAL_TERMINATED`.
//! - `get_result` answers once the goal has ended (UNKNOWN for a goal never seen).
//! - feedback: the robot's pose, the time since the goal was accepted, the time and way
//!   left from the fleet's status, and the new global paths since (recoveries).
//!
//! Stamps are fleet time, as the fleet's `/clock` publishes it.

use std::collections::VecDeque;

use proto::Point;
use proto::mission::{GoalRequest, GoalState, GoalStatus};
use proto::msg::{ErrorCode, PROTOCOL_VERSION};
use proto::ros2::action::{
    CancelGoalRequest, CancelGoalResponse, FeedbackMessage, GetResultResponse, GoalInfo,
    GoalStatus as ActionStatus, GoalStatusArray, NavigateToPoseFeedback, NavigateToPoseResult,
    SendGoalRequest, Uuid, cancel, duration, nav_error, status,
};
use proto::ros2::convert::goal_of_pose;
use proto::ros2::msgs::{Header, Pose, PoseStamped, Quaternion, Time, Vector3};

/// Ended goals kept for `get_result` and the status list.
pub const KEEP_ENDED: usize = 16;

/// One action goal.
#[derive(Clone, Debug, PartialEq)]
struct Goal {
    id: Uuid,
    /// When it was accepted (fleet time).
    accepted: f64,
    status: i8,
    result: NavigateToPoseResult,
    /// The robot's new global paths when it was accepted.
    paths_then: u64,
}

/// The action's goals for one robot, newest last.
#[derive(Clone, Debug, Default)]
pub struct Navigate {
    goals: VecDeque<Goal>,
}

/// Whether `code` is one of a goal that has ended.
fn ended(code: i8) -> bool {
    matches!(code, status::SUCCEEDED | status::CANCELED | status::ABORTED)
}

/// The fleet goal of a `send_goal` request, or why it is no pose to go to.
///
/// # Errors
/// A text naming the field: a frame other than `map`, or a position or orientation that is
/// not finite.
pub fn fleet_goal(request: &SendGoalRequest) -> Result<GoalRequest, String> {
    let (place, heading) = goal_of_pose(&request.goal.pose)?;
    let mut goal = GoalRequest::to(place, Vec::new());
    goal.heading = Some(heading);
    goal.id = Some(request.goal_id.to_text());
    Ok(goal)
}

/// The result code of a fleet refusal.
pub fn refusal_code(code: ErrorCode) -> u16 {
    match code {
        ErrorCode::GoalInObstacle => nav_error::GOAL_IN_OBSTACLE,
        ErrorCode::GoalOutOfBounds => nav_error::GOAL_OUT_OF_BOUNDS,
        ErrorCode::Unreachable | ErrorCode::NoFeasiblePath => nav_error::UNREACHABLE,
        ErrorCode::InvalidRequest | ErrorCode::TooLarge => nav_error::INVALID_GOAL,
        _ => nav_error::UNKNOWN,
    }
}

impl Navigate {
    /// The goal `id` was taken by the fleet at fleet time `stamp`: it is ACCEPTED, and the
    /// goal under way before it is aborted (`PREEMPTED`).
    pub fn accepted(&mut self, id: Uuid, stamp: f64, paths: u64) {
        for g in self.goals.iter_mut().filter(|g| !ended(g.status)) {
            g.status = status::ABORTED;
            g.result = NavigateToPoseResult {
                error_code: nav_error::PREEMPTED,
                error_msg: format!("preempted by goal {}", id.to_text()),
            };
        }
        self.push(Goal {
            id,
            accepted: stamp,
            status: status::ACCEPTED,
            result: NavigateToPoseResult::default(),
            paths_then: paths,
        });
    }

    /// The goal `id` was refused by the fleet (`code`, `message`): accepted and aborted at
    /// once, so that its result says why. The goal under way goes on.
    pub fn refused(&mut self, id: Uuid, stamp: f64, code: ErrorCode, message: &str) {
        self.push(Goal {
            id,
            accepted: stamp,
            status: status::ABORTED,
            result: NavigateToPoseResult {
                error_code: refusal_code(code),
                error_msg: format!("{}: {message}", code.as_str()),
            },
            paths_then: 0,
        });
    }

    fn push(&mut self, goal: Goal) {
        self.goals.retain(|g| g.id != goal.id);
        self.goals.push_back(goal);
        while self.goals.iter().filter(|g| ended(g.status)).count() > KEEP_ENDED {
            if let Some(i) = self.goals.iter().position(|g| ended(g.status)) {
                self.goals.remove(i);
            }
        }
    }

    fn goal_mut(&mut self, id: &str) -> Option<&mut Goal> {
        self.goals.iter_mut().find(|g| g.id.to_text() == id)
    }

    /// A status of the robot's fleet goal: moves the action goal of that id, if it is one and
    /// has not ended. Whether anything changed.
    pub fn on_status(&mut self, s: &GoalStatus) -> bool {
        let Some(goal) = s.id.as_deref().and_then(|id| self.goal_mut(id)) else {
            return false;
        };
        if ended(goal.status) {
            return false;
        }
        let reason = s.reason.clone().unwrap_or_default();
        let (code, result) = match s.state {
            GoalState::Idle | GoalState::Accepted => (status::ACCEPTED, None),
            GoalState::Executing => (status::EXECUTING, None),
            GoalState::Succeeded => (status::SUCCEEDED, Some((nav_error::NONE, String::new()))),
            GoalState::Canceled if reason.contains("replaced") => {
                (status::ABORTED, Some((nav_error::PREEMPTED, reason)))
            }
            GoalState::Canceled => (status::CANCELED, Some((nav_error::NONE, reason))),
            GoalState::Aborted => {
                let code = if reason.contains("path") || reason.contains("reach") {
                    nav_error::UNREACHABLE
                } else {
                    nav_error::ABORTED
                };
                (status::ABORTED, Some((code, reason)))
            }
        };
        // A goal being cancelled stays CANCELING until the fleet says it ended.
        if goal.status == status::CANCELING && result.is_none() {
            return false;
        }
        let changed = goal.status != code;
        goal.status = code;
        if let Some((error_code, error_msg)) = result {
            goal.result = NavigateToPoseResult {
                error_code,
                error_msg,
            };
        }
        changed
    }

    /// Answers a `cancel_goal` request: the goals to cancel become CANCELING and are
    /// returned, for the fleet's cancel.
    pub fn cancel(&mut self, request: &CancelGoalRequest) -> (CancelGoalResponse, Vec<Uuid>) {
        let info = request.goal_info;
        let (zero_id, zero_stamp) = (
            info.goal_id == Uuid::default(),
            info.stamp == Time::default(),
        );
        let before = info.stamp.seconds();
        let picked = |g: &Goal| {
            (zero_id && zero_stamp)
                || (!zero_id && g.id == info.goal_id)
                || (!zero_stamp && g.accepted <= before + 1e-9)
        };
        if !zero_id && !self.goals.iter().any(|g| g.id == info.goal_id) {
            return (refusal(cancel::ERROR_UNKNOWN_GOAL_ID), Vec::new());
        }
        let mut canceling = Vec::new();
        let mut terminated = false;
        for g in self.goals.iter_mut().filter(|g| picked(g)) {
            if ended(g.status) {
                terminated |= g.id == info.goal_id;
                continue;
            }
            g.status = status::CANCELING;
            canceling.push(GoalInfo {
                goal_id: g.id,
                stamp: Time::from_seconds(g.accepted),
            });
        }
        if canceling.is_empty() && terminated {
            return (refusal(cancel::ERROR_GOAL_TERMINATED), Vec::new());
        }
        let ids = canceling.iter().map(|c| c.goal_id).collect();
        let response = CancelGoalResponse {
            return_code: cancel::ERROR_NONE,
            goals_canceling: canceling,
        };
        (response, ids)
    }

    /// The `get_result` answer for `id` once it has ended; `None` while it runs. A goal never
    /// seen (or long forgotten) answers UNKNOWN at once.
    pub fn result(&self, id: &Uuid) -> Option<GetResultResponse> {
        match self.goals.iter().find(|g| g.id == *id) {
            Some(g) if ended(g.status) => Some(GetResultResponse {
                status: g.status,
                result: g.result.clone(),
            }),
            Some(_) => None,
            None => Some(GetResultResponse {
                status: status::UNKNOWN,
                result: NavigateToPoseResult {
                    error_code: nav_error::UNKNOWN,
                    error_msg: format!("no goal {}", id.to_text()),
                },
            }),
        }
    }

    /// Every goal it knows, for `_action/status`.
    pub fn status_array(&self) -> GoalStatusArray {
        GoalStatusArray {
            status_list: self
                .goals
                .iter()
                .map(|g| ActionStatus {
                    goal_info: GoalInfo {
                        goal_id: g.id,
                        stamp: Time::from_seconds(g.accepted),
                    },
                    status: g.status,
                })
                .collect(),
        }
    }

    /// The feedback of the goal under way, from the fleet's status `s` of it, the robot's
    /// heading and its new global paths so far; `None` when no goal of the action runs.
    pub fn feedback(&self, s: &GoalStatus, heading: f64, paths: u64) -> Option<FeedbackMessage> {
        let id = s.id.as_deref()?;
        let g = self
            .goals
            .iter()
            .find(|g| g.id.to_text() == id && !ended(g.status))?;
        let position: Point = s.position;
        Some(FeedbackMessage {
            goal_id: g.id,
            feedback: NavigateToPoseFeedback {
                current_pose: PoseStamped {
                    header: Header {
                        stamp: Time::from_seconds(s.stamp),
                        frame_id: "map".into(),
                    },
                    pose: Pose {
                        position: Vector3 {
                            x: position[0],
                            y: position[1],
                            z: 0.0,
                        },
                        orientation: Quaternion::from_yaw(heading),
                    },
                },
                navigation_time: duration(s.stamp - g.accepted),
                estimated_time_remaining: duration(s.time_remaining),
                number_of_recoveries: i16::try_from(paths.saturating_sub(g.paths_then))
                    .unwrap_or(i16::MAX),
                distance_remaining: s.distance_remaining as f32,
            },
        })
    }
}

fn refusal(code: i8) -> CancelGoalResponse {
    CancelGoalResponse {
        return_code: code,
        goals_canceling: Vec::new(),
    }
}

/// The fleet status of robot `robot`'s goal `id` in state `state`, for tests and tools.
pub fn status_of(robot: &str, id: &str, state: GoalState, stamp: f64) -> GoalStatus {
    GoalStatus {
        version: PROTOCOL_VERSION,
        robot: robot.into(),
        stamp,
        id: Some(id.into()),
        state,
        reason: None,
        goal: None,
        waypoints: Vec::new(),
        distance_remaining: 0.0,
        time_remaining: 0.0,
        eta: stamp,
        position: [0.0, 0.0],
        mode: proto::msg::RobotMode::Following,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::ros2::action::NavigateToPoseGoal;

    fn uuid(b: u8) -> Uuid {
        Uuid { uuid: [b; 16] }
    }

    fn request(b: u8, x: f64, frame: &str) -> SendGoalRequest {
        SendGoalRequest {
            goal_id: uuid(b),
            goal: NavigateToPoseGoal {
                pose: PoseStamped {
                    header: Header {
                        stamp: Time::default(),
                        frame_id: frame.into(),
                    },
                    pose: Pose {
                        position: Vector3 { x, y: 2.0, z: 0.0 },
                        orientation: Quaternion::from_yaw(0.5),
                    },
                },
                behavior_tree: String::new(),
            },
        }
    }

    #[test]
    fn a_pose_in_map_becomes_a_fleet_goal_named_by_its_uuid() {
        let g = fleet_goal(&request(1, 3.0, "map")).expect("a pose");
        assert_eq!(g.goal, [3.0, 2.0]);
        assert_eq!(g.id.as_deref(), Some(uuid(1).to_text().as_str()));
        assert!((g.heading.expect("heading") - 0.5).abs() < 1e-12);
        assert!(fleet_goal(&request(1, 3.0, "")).is_ok());
        let e = fleet_goal(&request(1, 3.0, "odom")).expect_err("another frame");
        assert!(e.starts_with("pose.header.frame_id"), "{e}");
        let e = fleet_goal(&request(1, f64::NAN, "map")).expect_err("NaN");
        assert!(e.starts_with("pose.pose.position"), "{e}");
    }

    #[test]
    fn a_goal_goes_from_accepted_to_succeeded_and_a_new_one_preempts_it() {
        let mut n = Navigate::default();
        n.accepted(uuid(1), 10.0, 3);
        let id1 = uuid(1).to_text();
        assert!(n.result(&uuid(1)).is_none(), "running");
        assert!(n.on_status(&status_of("r1", &id1, GoalState::Executing, 11.0)));
        assert!(!n.on_status(&status_of("r1", &id1, GoalState::Executing, 12.0)));
        let mut s = status_of("r1", &id1, GoalState::Executing, 14.0);
        s.distance_remaining = 5.0;
        let f = n.feedback(&s, 0.0, 5).expect("feedback");
        assert_eq!(f.feedback.number_of_recoveries, 2);
        assert_eq!(f.feedback.navigation_time.sec, 4);
        assert_eq!(f.feedback.distance_remaining, 5.0);
        n.accepted(uuid(2), 15.0, 5);
        let r = n.result(&uuid(1)).expect("ended");
        assert_eq!(
            (r.status, r.result.error_code),
            (status::ABORTED, nav_error::PREEMPTED)
        );
        // A late status of the old goal changes nothing.
        assert!(!n.on_status(&status_of("r1", &id1, GoalState::Canceled, 15.1)));
        assert!(n.on_status(&status_of(
            "r1",
            &uuid(2).to_text(),
            GoalState::Succeeded,
            30.0
        )));
        assert_eq!(n.result(&uuid(2)).expect("ended").status, status::SUCCEEDED);
        let list = n.status_array().status_list;
        assert_eq!(list.len(), 2);
        assert_eq!(n.result(&uuid(9)).expect("unknown").status, status::UNKNOWN);
    }

    #[test]
    fn a_refused_goal_is_aborted_with_the_fleet_s_code() {
        let mut n = Navigate::default();
        n.accepted(uuid(1), 1.0, 0);
        n.refused(
            uuid(2),
            2.0,
            ErrorCode::GoalInObstacle,
            "(5, 5) is inside an obstacle",
        );
        let r = n.result(&uuid(2)).expect("ended");
        assert_eq!(r.status, status::ABORTED);
        assert_eq!(r.result.error_code, nav_error::GOAL_IN_OBSTACLE);
        assert!(
            r.result.error_msg.starts_with("goal_in_obstacle"),
            "{}",
            r.result.error_msg
        );
        assert!(n.result(&uuid(1)).is_none(), "the goal under way goes on");
    }

    #[test]
    fn cancelling_follows_action_msgs() {
        let mut n = Navigate::default();
        n.accepted(uuid(1), 1.0, 0);
        let (r, ids) = n.cancel(&CancelGoalRequest {
            goal_info: GoalInfo {
                goal_id: uuid(7),
                stamp: Time::default(),
            },
        });
        assert_eq!(
            (r.return_code, ids.len()),
            (cancel::ERROR_UNKNOWN_GOAL_ID, 0)
        );
        let one = CancelGoalRequest {
            goal_info: GoalInfo {
                goal_id: uuid(1),
                stamp: Time::default(),
            },
        };
        let (r, ids) = n.cancel(&one);
        assert_eq!((r.return_code, ids), (cancel::ERROR_NONE, vec![uuid(1)]));
        assert_eq!(n.status_array().status_list[0].status, status::CANCELING);
        // Still executing in the fleet's eyes: CANCELING holds until the fleet ends it.
        let id1 = uuid(1).to_text();
        assert!(!n.on_status(&status_of("r1", &id1, GoalState::Executing, 2.0)));
        assert!(n.on_status(&status_of("r1", &id1, GoalState::Canceled, 2.5)));
        assert_eq!(n.result(&uuid(1)).expect("ended").status, status::CANCELED);
        let (r, _) = n.cancel(&one);
        assert_eq!(r.return_code, cancel::ERROR_GOAL_TERMINATED);
        // Zero id and stamp: every goal (none runs now).
        n.accepted(uuid(3), 3.0, 0);
        let (r, ids) = n.cancel(&CancelGoalRequest::default());
        assert_eq!((r.return_code, ids), (cancel::ERROR_NONE, vec![uuid(3)]));
    }
}
