//! The messages of each [`Topic`] as JSON, with their JSON schemas: what a recording of the bus
//! (`fleet run --record`, `fleet record`) writes, so that any MCAP reader decodes it.

use schemars::JsonSchema;
use serde::Serialize;
use serde_json::Value;

use crate::codec::{self, CodecError, WireEncoding};
use crate::keys::Topic;
use crate::msg::{
    Clock, DetectionBatch, GroundTruth, Message, Odometry, Plan, PlanExchange, RobotState,
    TrackBatch, VelocityCommand,
};

/// A message of a topic, decoded, checked and turned into JSON.
#[derive(Clone, Debug, PartialEq)]
pub struct JsonMessage {
    /// The message as JSON text (what the JSON wire encoding sends).
    pub json: Vec<u8>,
    /// Its fleet time, seconds, when it carries one (a path does not).
    pub stamp: Option<f64>,
}

/// Applies `$f` to the message type of topic `$topic`.
macro_rules! by_topic {
    ($topic:expr, $f:ident ( $($arg:expr),* )) => {
        match $topic {
            Topic::Clock => $f::<Clock>($($arg),*),
            Topic::Detections => $f::<DetectionBatch>($($arg),*),
            Topic::Truth => $f::<GroundTruth>($($arg),*),
            Topic::Tracks => $f::<TrackBatch>($($arg),*),
            Topic::RobotState => $f::<RobotState>($($arg),*),
            Topic::RobotPath => $f::<Plan>($($arg),*),
            Topic::PlanExchange => $f::<PlanExchange>($($arg),*),
            Topic::RobotCmd => $f::<VelocityCommand>($($arg),*),
            Topic::RobotOdom => $f::<Odometry>($($arg),*),
        }
    };
}

/// What a message type gives a recording.
trait Recorded: Message + Serialize + JsonSchema {
    fn stamp(&self) -> Option<f64>;
}

/// The message types stamped with fleet time (`stamp`).
macro_rules! stamped {
    ($($t:ty),*) => {
        $(impl Recorded for $t {
            fn stamp(&self) -> Option<f64> {
                Some(self.stamp)
            }
        })*
    };
}
stamped!(
    Clock,
    DetectionBatch,
    GroundTruth,
    TrackBatch,
    RobotState,
    VelocityCommand,
    Odometry
);

/// The messages without a fleet-time stamp.
macro_rules! unstamped {
    ($($t:ty),*) => {
        $(impl Recorded for $t {
            fn stamp(&self) -> Option<f64> {
                None
            }
        })*
    };
}
unstamped!(Plan, PlanExchange);

fn name_of<M: Recorded>() -> &'static str {
    M::NAME
}

fn schema_of<M: Recorded>() -> Value {
    serde_json::to_value(schemars::schema_for!(M)).unwrap_or(Value::Null)
}

fn json_of<M: Recorded>(bytes: &[u8], encoding: WireEncoding) -> Result<JsonMessage, CodecError> {
    let message: M = codec::decode(bytes, encoding)?;
    let json = serde_json::to_vec(&message).map_err(|e| CodecError::Malformed {
        message: M::NAME,
        reason: e.to_string(),
    })?;
    Ok(JsonMessage {
        json,
        stamp: message.stamp(),
    })
}

fn check_json<M: Recorded>(json: &Value) -> Result<(), CodecError> {
    let bytes = serde_json::to_vec(json).map_err(|e| CodecError::Malformed {
        message: M::NAME,
        reason: e.to_string(),
    })?;
    codec::decode::<M>(&bytes, WireEncoding::Json).map(|_| ())
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; 9] = [
        Topic::Clock,
        Topic::Detections,
        Topic::Truth,
        Topic::Tracks,
        Topic::RobotState,
        Topic::RobotPath,
        Topic::PlanExchange,
        Topic::RobotCmd,
        Topic::RobotOdom,
    ];

    /// The name of its message type (`RobotState`, …): the schema's name in a recording.
    pub fn message_name(self) -> &'static str {
        by_topic!(self, name_of())
    }

    /// The JSON schema (draft 2020-12) of its messages.
    pub fn json_schema(self) -> Value {
        by_topic!(self, schema_of())
    }

    /// Decodes and checks a payload of this topic, and turns it into JSON.
    ///
    /// # Errors
    /// As [`codec::decode`]: garbage, another version, a value out of range.
    pub fn to_json(self, bytes: &[u8], encoding: WireEncoding) -> Result<JsonMessage, CodecError> {
        by_topic!(self, json_of(bytes, encoding))
    }

    /// Checks that `json` is a valid message of this topic (what a reader of a recording
    /// does).
    ///
    /// # Errors
    /// As [`codec::decode`] of JSON.
    pub fn check_json(self, json: &Value) -> Result<(), CodecError> {
        by_topic!(self, check_json(json))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::PROTOCOL_VERSION;

    #[test]
    fn a_state_in_bincode_becomes_json_with_its_stamp_and_schema() {
        let state = RobotState::at("r1", 2.5, [1.0, 2.0]);
        let bytes = codec::encode(&state, WireEncoding::Bincode).expect("encode");
        let m = Topic::RobotState
            .to_json(&bytes, WireEncoding::Bincode)
            .expect("json");
        assert_eq!(m.stamp, Some(2.5));
        let json: Value = serde_json::from_slice(&m.json).expect("JSON");
        assert_eq!(json["robot"], "r1");
        assert_eq!(json["version"], PROTOCOL_VERSION);
        Topic::RobotState.check_json(&json).expect("valid");
        assert!(Topic::Clock.check_json(&json).is_err(), "not a clock");
        let schema = Topic::RobotState.json_schema();
        assert_eq!(schema["title"], "RobotState");
        assert!(schema["properties"]["position"].is_object(), "{schema:#}");
        for t in Topic::ALL {
            assert!(t.json_schema().is_object(), "{t:?}");
            assert!(!t.message_name().is_empty());
        }
    }

    #[test]
    fn garbage_is_an_error() {
        assert!(
            Topic::Tracks
                .to_json(b"\x01\x02garbage", WireEncoding::Bincode)
                .is_err()
        );
        let mut state = serde_json::to_value(RobotState::at("r1", 0.0, [0.0, 0.0])).unwrap();
        state["position"] = serde_json::json!(["x", 0.0]);
        assert!(Topic::RobotState.check_json(&state).is_err());
    }
}
