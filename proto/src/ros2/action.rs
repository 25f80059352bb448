//! ROS 2 actions as rmw_zenoh carries them: Nav2's `navigate_to_pose`, made of three services
//! (`_action/send_goal`, `_action/cancel_goal`, `_action/get_result`) and two topics
//! (`_action/feedback`, `_action/status`), field for field as their Jazzy definitions.
//!
//! A service is a zenoh queryable on `<domain>/<service>/<type>/<hash>` ([`service_key`]),
//! where the type is the service's (`nav2_msgs::action::dds_::NavigateToPose_SendGoal_`: the
//! response type's name without its `Response_`) and the hash is the *service* type's (REP
//! 2011: a description whose fields are the request, the response and the event message).
//! The request's CDR body comes with the client's attachment (sequence number, source time,
//! its GID, as for topics); the reply carries one with the same sequence number and GID.
//!
//! The hashes below were computed from the `.action` and `.srv` texts with rosbags'
//! RIHS01 (which gives the published hashes of `example_interfaces/action/Fibonacci`'s
//! services and of `action_msgs/srv/CancelGoal`), as `tests/python/type_hashes.py` does.

use serde::{Deserialize, Serialize};

use crate::ros2::msgs::{Duration, PoseStamped, Time};
use crate::ros2::{RosType, TypeInfo};

/// `unique_identifier_msgs/msg/UUID`: a goal's id.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Uuid {
    /// Its 16 bytes.
    pub uuid: [u8; 16],
}

impl Uuid {
    /// Its canonical text, `8-4-4-4-12` lowercase hex.
    pub fn to_text(&self) -> String {
        let h: String = self.uuid.iter().map(|b| format!("{b:02x}")).collect();
        format!(
            "{}-{}-{}-{}-{}",
            &h[..8],
            &h[8..12],
            &h[12..16],
            &h[16..20],
            &h[20..]
        )
    }
}

/// `action_msgs/msg/GoalInfo`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalInfo {
    /// The goal.
    pub goal_id: Uuid,
    /// When the server accepted it.
    pub stamp: Time,
}

/// `action_msgs/msg/GoalStatus`'s codes.
pub mod status {
    /// Not known.
    pub const UNKNOWN: i8 = 0;
    /// Accepted, not yet executing.
    pub const ACCEPTED: i8 = 1;
    /// Executing.
    pub const EXECUTING: i8 = 2;
    /// A cancel was asked and is being carried out.
    pub const CANCELING: i8 = 3;
    /// Reached.
    pub const SUCCEEDED: i8 = 4;
    /// Cancelled.
    pub const CANCELED: i8 = 5;
    /// Given up by the server.
    pub const ABORTED: i8 = 6;
}

/// `action_msgs/msg/GoalStatus`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatus {
    /// The goal and when it was accepted.
    pub goal_info: GoalInfo,
    /// One of [`status`].
    pub status: i8,
}

/// `action_msgs/msg/GoalStatusArray`: every goal the server knows, on `_action/status`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GoalStatusArray {
    /// The goals.
    pub status_list: Vec<GoalStatus>,
}

/// `action_msgs/srv/CancelGoal`'s return codes.
pub mod cancel {
    /// Done: the goals are in `goals_canceling`.
    pub const ERROR_NONE: i8 = 0;
    /// Refused.
    pub const ERROR_REJECTED: i8 = 1;
    /// No such goal.
    pub const ERROR_UNKNOWN_GOAL_ID: i8 = 2;
    /// The goal has already ended.
    pub const ERROR_GOAL_TERMINATED: i8 = 3;
}

/// `action_msgs/srv/CancelGoal` request: a zero id and a zero stamp cancel every goal; a zero
/// id and a stamp, every goal accepted at or before it; an id, that goal (and, with a stamp,
/// those accepted at or before it too).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalRequest {
    /// Which.
    pub goal_info: GoalInfo,
}

/// `action_msgs/srv/CancelGoal` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CancelGoalResponse {
    /// One of [`cancel`].
    pub return_code: i8,
    /// The goals now cancelling.
    pub goals_canceling: Vec<GoalInfo>,
}

/// `nav2_msgs/action/NavigateToPose` goal.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseGoal {
    /// Where, in frame `map`.
    pub pose: PoseStamped,
    /// A behaviour tree to use (the fleet has none: ignored).
    pub behavior_tree: String,
}

/// `nav2_msgs/action/NavigateToPose` result.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseResult {
    /// 0 when it succeeded; otherwise one of [`nav_error`].
    pub error_code: u16,
    /// What went wrong.
    pub error_msg: String,
}

/// The fleet's error codes in a `NavigateToPose` result (Nav2's bt_navigator uses 9xx; these
/// are the fleet's, documented in docs/ros2.md).
pub mod nav_error {
    /// Reached.
    pub const NONE: u16 = 0;
    /// The pose is in an obstacle.
    pub const GOAL_IN_OBSTACLE: u16 = 1001;
    /// The pose is out of the map.
    pub const GOAL_OUT_OF_BOUNDS: u16 = 1002;
    /// No path leads there.
    pub const UNREACHABLE: u16 = 1003;
    /// The pose is not a pose (NaN, another frame than `map`).
    pub const INVALID_GOAL: u16 = 1004;
    /// The robot gave it up (blocked for good, its agent gone).
    pub const ABORTED: u16 = 1005;
    /// Another goal replaced it.
    pub const PREEMPTED: u16 = 1006;
    /// Anything else.
    pub const UNKNOWN: u16 = 1999;
}

/// `nav2_msgs/action/NavigateToPose` feedback.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavigateToPoseFeedback {
    /// Where the robot is.
    pub current_pose: PoseStamped,
    /// Since the goal was accepted.
    pub navigation_time: Duration,
    /// Until it arrives, estimated.
    pub estimated_time_remaining: Duration,
    /// New global paths so far.
    pub number_of_recoveries: i16,
    /// Along its path.
    pub distance_remaining: f32,
}

/// `NavigateToPose_SendGoal` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalRequest {
    /// The client's id for the goal.
    pub goal_id: Uuid,
    /// The goal.
    pub goal: NavigateToPoseGoal,
}

/// `NavigateToPose_SendGoal` response.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SendGoalResponse {
    /// Whether the server took it.
    pub accepted: bool,
    /// When.
    pub stamp: Time,
}

/// `NavigateToPose_GetResult` request.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultRequest {
    /// Which goal.
    pub goal_id: Uuid,
}

/// `NavigateToPose_GetResult` response: answered when the goal has ended.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GetResultResponse {
    /// Its final [`status`] (UNKNOWN for a goal the server does not know).
    pub status: i8,
    /// Its result.
    pub result: NavigateToPoseResult,
}

/// `NavigateToPose_FeedbackMessage`, on `_action/feedback`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FeedbackMessage {
    /// Which goal.
    pub goal_id: Uuid,
    /// How it goes.
    pub feedback: NavigateToPoseFeedback,
}

/// A service type: its name, its name in keys and tokens, and its type hash.
pub type ServiceInfo = TypeInfo;

/// `nav2_msgs/action/NavigateToPose_SendGoal`.
pub const SEND_GOAL: ServiceInfo = TypeInfo {
    name: "nav2_msgs/action/NavigateToPose_SendGoal",
    dds: "nav2_msgs::action::dds_::NavigateToPose_SendGoal_",
    hash: "RIHS01_a4fcb3bee1bf32e21a0e541a943b221aa0826996e2c98f079b47022b256f48b5",
};

/// `nav2_msgs/action/NavigateToPose_GetResult`.
pub const GET_RESULT: ServiceInfo = TypeInfo {
    name: "nav2_msgs/action/NavigateToPose_GetResult",
    dds: "nav2_msgs::action::dds_::NavigateToPose_GetResult_",
    hash: "RIHS01_c407920357d566771e8882b4ef4d1f1a84ee922d609920ccd57faa6d6e391dc5",
};

/// `action_msgs/srv/CancelGoal`.
pub const CANCEL_GOAL: ServiceInfo = TypeInfo {
    name: "action_msgs/srv/CancelGoal",
    dds: "action_msgs::srv::dds_::CancelGoal_",
    hash: "RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a",
};

impl RosType for FeedbackMessage {
    const INFO: TypeInfo = TypeInfo {
        name: "nav2_msgs/action/NavigateToPose_FeedbackMessage",
        dds: "nav2_msgs::action::dds_::NavigateToPose_FeedbackMessage_",
        hash: "RIHS01_9d1f6fa2eb975ce733b419ac2e97b134d8ff92b6478b6559feed9a50bdfd82b3",
    };
}

impl RosType for GoalStatusArray {
    const INFO: TypeInfo = TypeInfo {
        name: "action_msgs/msg/GoalStatusArray",
        dds: "action_msgs::msg::dds_::GoalStatusArray_",
        hash: "RIHS01_6c1684b00f177d37438febe6e709fc4e2b0d4248dca4854946f9ed8b30cda83e",
    };
}

/// A request or response body of a service: CDR like a message, named by its service.
pub trait ServiceBody: Serialize + serde::de::DeserializeOwned {
    /// The service it belongs to.
    const SERVICE: ServiceInfo;
}

macro_rules! service_body {
    ($($t:ty => $s:expr),* $(,)?) => {
        $(impl ServiceBody for $t {
            const SERVICE: ServiceInfo = $s;
        })*
    };
}

service_body!(
    SendGoalRequest => SEND_GOAL,
    SendGoalResponse => SEND_GOAL,
    GetResultRequest => GET_RESULT,
    GetResultResponse => GET_RESULT,
    CancelGoalRequest => CANCEL_GOAL,
    CancelGoalResponse => CANCEL_GOAL,
);

/// The key of service `service` (absolute, `/r1/navigate_to_pose/_action/send_goal`) of
/// type `info` in `domain`.
pub fn service_key(domain: u32, service: &str, info: &ServiceInfo) -> String {
    crate::ros2::topic_key(domain, service, info)
}

/// The five names of action `action` (absolute, `/r1/navigate_to_pose`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ActionNames {
    /// `<action>/_action/send_goal`.
    pub send_goal: String,
    /// `<action>/_action/cancel_goal`.
    pub cancel_goal: String,
    /// `<action>/_action/get_result`.
    pub get_result: String,
    /// `<action>/_action/feedback`.
    pub feedback: String,
    /// `<action>/_action/status`.
    pub status: String,
}

impl ActionNames {
    /// The names of `action`.
    pub fn of(action: &str) -> ActionNames {
        let a = format!("/{}", action.trim_matches('/'));
        ActionNames {
            send_goal: format!("{a}/_action/send_goal"),
            cancel_goal: format!("{a}/_action/cancel_goal"),
            get_result: format!("{a}/_action/get_result"),
            feedback: format!("{a}/_action/feedback"),
            status: format!("{a}/_action/status"),
        }
    }
}

/// Seconds as a `Duration` (0 for what is not one: negative, NaN, too long).
pub fn duration(seconds: f64) -> Duration {
    let t = Time::from_seconds(seconds);
    Duration {
        sec: t.sec,
        nanosec: t.nanosec,
    }
}

/// A service body as its CDR payload.
///
/// # Errors
/// [`crate::codec::CodecError::Encode`] when serde refuses it (it does not for these types).
pub fn encode_body<T: ServiceBody>(body: &T) -> Result<Vec<u8>, crate::codec::CodecError> {
    crate::ros2::encode_cdr(body, T::SERVICE.name)
}

/// A service payload as its body.
///
/// # Errors
/// [`crate::codec::CodecError::Malformed`] for another encapsulation or garbage.
pub fn decode_body<T: ServiceBody>(payload: &[u8]) -> Result<T, crate::codec::CodecError> {
    crate::ros2::decode_cdr(payload, T::SERVICE.name)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msgs::{Header, Pose, Quaternion, Vector3};

    #[test]
    fn keys_are_named_by_the_service_type_and_hash() {
        let names = ActionNames::of("/r1/navigate_to_pose");
        assert_eq!(names.send_goal, "/r1/navigate_to_pose/_action/send_goal");
        assert_eq!(
            service_key(0, &names.send_goal, &SEND_GOAL),
            "0/r1/navigate_to_pose/_action/send_goal/nav2_msgs::action::dds_::NavigateToPose_SendGoal_/\
             RIHS01_a4fcb3bee1bf32e21a0e541a943b221aa0826996e2c98f079b47022b256f48b5"
        );
        assert_eq!(
            service_key(3, &names.cancel_goal, &CANCEL_GOAL),
            "3/r1/navigate_to_pose/_action/cancel_goal/action_msgs::srv::dds_::CancelGoal_/\
             RIHS01_573d8b0a534451d7bc2ac8c5ffde8ac14b8593b7001175d0cd6516dcbeb8689a"
        );
        assert_eq!(
            ActionNames::of("navigate_to_pose").status,
            "/navigate_to_pose/_action/status"
        );
    }

    #[test]
    fn a_send_goal_request_is_its_uuid_then_the_goal() {
        let request = SendGoalRequest {
            goal_id: Uuid { uuid: [7; 16] },
            goal: NavigateToPoseGoal {
                pose: PoseStamped {
                    header: Header {
                        stamp: Time { sec: 1, nanosec: 0 },
                        frame_id: "map".into(),
                    },
                    pose: Pose {
                        position: Vector3 {
                            x: 2.0,
                            y: 3.0,
                            z: 0.0,
                        },
                        orientation: Quaternion::from_yaw(0.5),
                    },
                },
                behavior_tree: String::new(),
            },
        };
        let bytes = encode_body(&request).expect("encodes");
        assert_eq!(bytes[4..20], [7; 16]);
        // Then the header's stamp (8), "map" counted with its NUL (4 + 4): the pose's doubles
        // start at 32 of the body, 8-aligned, 36 of the payload.
        assert_eq!(bytes[36..44], 2.0f64.to_le_bytes());
        let back: SendGoalRequest = decode_body(&bytes).expect("decodes");
        assert_eq!(back, request);
        assert!(decode_body::<SendGoalRequest>(&bytes[..30]).is_err());
        assert_eq!(
            Uuid { uuid: [0xab; 16] }.to_text(),
            "abababab-abab-abab-abab-abababababab"
        );
    }

    #[test]
    fn results_and_cancels_round_trip() {
        let r = GetResultResponse {
            status: status::ABORTED,
            result: NavigateToPoseResult {
                error_code: nav_error::GOAL_IN_OBSTACLE,
                error_msg: "goal_in_obstacle: (5, 5) is inside an obstacle".into(),
            },
        };
        let back: GetResultResponse =
            decode_body(&encode_body(&r).expect("encodes")).expect("decodes");
        assert_eq!(back, r);
        let c = CancelGoalResponse {
            return_code: cancel::ERROR_UNKNOWN_GOAL_ID,
            goals_canceling: Vec::new(),
        };
        let back: CancelGoalResponse =
            decode_body(&encode_body(&c).expect("encodes")).expect("decodes");
        assert_eq!(back, c);
    }
}
