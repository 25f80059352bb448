//! The two encodings on the wire, told apart by the encoding (a MIME type) each sample, query
//! and reply carries: bincode (the default, for Rust peers) and JSON (for any zenoh client).
//!
//! Decoding checks the protocol version before anything else, so a message of another version
//! gets [`CodecError::UnsupportedVersion`] rather than a confusing parse error, and ends with
//! the message's own value checks ([`Message::check`]), so a decoded message is a valid one.

use std::str::FromStr;

use serde::Deserialize;

use crate::msg::{Message, PROTOCOL_VERSION};
use crate::validate::Invalid;

/// The MIME type of bincode payloads.
pub const BINCODE_ENCODING: &str = "application/x-bincode";

/// The MIME type of JSON payloads.
pub const JSON_ENCODING: &str = "application/json";

/// The largest payload a receiver decodes; larger ones are rejected as malformed.
pub const MAX_MESSAGE_BYTES: usize = 8 << 20;

/// A payload encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum WireEncoding {
    /// bincode 2 (standard configuration) of the serde types.
    #[default]
    Bincode,
    /// JSON, the public contract.
    Json,
}

impl WireEncoding {
    /// The MIME type that marks it on the wire.
    pub fn mime(self) -> &'static str {
        match self {
            WireEncoding::Bincode => BINCODE_ENCODING,
            WireEncoding::Json => JSON_ENCODING,
        }
    }

    /// The encoding a MIME type marks, if it is one of ours (`application/json` and
    /// `text/json` are JSON).
    pub fn from_mime(mime: &str) -> Option<WireEncoding> {
        match mime {
            JSON_ENCODING | "text/json" => Some(WireEncoding::Json),
            BINCODE_ENCODING => Some(WireEncoding::Bincode),
            _ => None,
        }
    }
}

impl std::fmt::Display for WireEncoding {
    /// The name `FromStr` reads: `bincode` or `json`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            WireEncoding::Bincode => "bincode",
            WireEncoding::Json => "json",
        })
    }
}

/// The error of parsing an encoding name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown encoding `{0}` (expected json or bincode)")]
pub struct UnknownEncoding(pub String);

impl FromStr for WireEncoding {
    type Err = UnknownEncoding;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "bincode" => Ok(WireEncoding::Bincode),
            "json" => Ok(WireEncoding::Json),
            _ => Err(UnknownEncoding(s.to_owned())),
        }
    }
}

/// Why a payload could not be encoded or decoded.
#[derive(Debug, thiserror::Error)]
pub enum CodecError {
    /// The encoding is neither JSON nor bincode.
    #[error("unsupported encoding `{0}` (expected {JSON_ENCODING} or {BINCODE_ENCODING})")]
    UnsupportedEncoding(String),
    /// The payload carries another protocol version.
    #[error(
        "{message}: protocol version {got} is not supported (this build speaks {PROTOCOL_VERSION})"
    )]
    UnsupportedVersion {
        /// The message type.
        message: &'static str,
        /// The version found.
        got: u32,
    },
    /// The payload is not a valid message.
    #[error("{message}: malformed payload: {reason}")]
    Malformed {
        /// The message type.
        message: &'static str,
        /// What the decoder said.
        reason: String,
    },
    /// The payload decoded, but a value is not acceptable (NaN, a negative radius, ...).
    #[error("{message}: {invalid}")]
    Invalid {
        /// The message type.
        message: &'static str,
        /// The field and the reason.
        invalid: Invalid,
    },
    /// The message could not be encoded.
    #[error("{message}: cannot encode: {reason}")]
    Encode {
        /// The message type.
        message: &'static str,
        /// What the encoder said.
        reason: String,
    },
}

fn bincode_config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes `message` in `encoding`.
///
/// # Errors
/// [`CodecError::Encode`] when serde refuses the value.
pub fn encode<M: Message>(message: &M, encoding: WireEncoding) -> Result<Vec<u8>, CodecError> {
    let err = |reason: String| CodecError::Encode {
        message: M::NAME,
        reason,
    };
    match encoding {
        WireEncoding::Bincode => {
            bincode::serde::encode_to_vec(message, bincode_config()).map_err(|e| err(e.to_string()))
        }
        WireEncoding::Json => serde_json::to_vec(message).map_err(|e| err(e.to_string())),
    }
}

#[derive(Deserialize)]
struct VersionOnly {
    #[serde(default = "current")]
    version: u32,
}

fn current() -> u32 {
    PROTOCOL_VERSION
}

/// Decodes a `M` from `bytes` in `encoding`, checking the protocol version first and the
/// values last ([`Message::check`]).
///
/// # Errors
/// [`CodecError::UnsupportedVersion`], [`CodecError::Malformed`] or [`CodecError::Invalid`].
pub fn decode<M: Message>(bytes: &[u8], encoding: WireEncoding) -> Result<M, CodecError> {
    checked(decode_unchecked(bytes, encoding)?)
}

/// [`decode`] without [`Message::check`]: for a receiver that bounds the message's size
/// before the (costlier) check, and then calls [`checked`].
///
/// # Errors
/// [`CodecError::UnsupportedVersion`] or [`CodecError::Malformed`].
pub fn decode_unchecked<M: Message>(bytes: &[u8], encoding: WireEncoding) -> Result<M, CodecError> {
    let malformed = |reason: String| CodecError::Malformed {
        message: M::NAME,
        reason,
    };
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(malformed(format!(
            "{} bytes exceed the limit of {MAX_MESSAGE_BYTES}",
            bytes.len()
        )));
    }
    let version = match encoding {
        WireEncoding::Bincode => {
            bincode::serde::decode_from_slice::<u32, _>(bytes, bincode_config())
                .map_err(|e| malformed(e.to_string()))?
                .0
        }
        WireEncoding::Json => {
            serde_json::from_slice::<VersionOnly>(bytes)
                .map_err(|e| malformed(e.to_string()))?
                .version
        }
    };
    if version != PROTOCOL_VERSION {
        return Err(CodecError::UnsupportedVersion {
            message: M::NAME,
            got: version,
        });
    }
    match encoding {
        WireEncoding::Bincode => {
            let (m, used) = bincode::serde::decode_from_slice::<M, _>(bytes, bincode_config())
                .map_err(|e| malformed(e.to_string()))?;
            if used != bytes.len() {
                return Err(malformed(format!("{} trailing bytes", bytes.len() - used)));
            }
            Ok(m)
        }
        WireEncoding::Json => serde_json::from_slice(bytes).map_err(|e| malformed(e.to_string())),
    }
}

/// `message` if its values pass [`Message::check`].
///
/// # Errors
/// [`CodecError::Invalid`].
pub fn checked<M: Message>(message: M) -> Result<M, CodecError> {
    match message.check() {
        Ok(()) => Ok(message),
        Err(invalid) => Err(CodecError::Invalid {
            message: M::NAME,
            invalid,
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msg::*;
    use map::Obstacle;

    #[test]
    fn a_request_is_measured_against_limits_before_it_is_checked() {
        let limits = PlanLimits {
            max_obstacles: 2,
            max_vertices: 4,
        };
        assert_eq!(request().exceeds(&limits), None);
        let square = Obstacle::Polygon {
            points: vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        };
        let with = |obstacles: Vec<Obstacle>| PlanRequest {
            obstacles: Some(obstacles),
            ..request()
        };
        assert_eq!(with(vec![square.clone()]).exceeds(&limits), None);
        let too_many = with(vec![square.clone(), square.clone(), square.clone()]);
        assert!(
            too_many
                .exceeds(&limits)
                .is_some_and(|m| m.contains("3 inline obstacles"))
        );
        let too_long = with(vec![square.clone(), square]);
        assert!(
            too_long
                .exceeds(&limits)
                .is_some_and(|m| m.contains("8 polygon vertices"))
        );
        // An invalid shape is for the check after: decoding without it keeps the message.
        let bad = with(vec![Obstacle::Circle {
            center: [0.0, 0.0],
            radius: -1.0,
        }]);
        let bytes = encode(&bad, WireEncoding::Bincode).expect("encode");
        let kept: PlanRequest = decode_unchecked(&bytes, WireEncoding::Bincode).expect("kept");
        assert_eq!(kept, bad);
        assert!(matches!(checked(kept), Err(CodecError::Invalid { .. })));
    }

    fn request() -> PlanRequest {
        PlanRequest {
            algorithm: Some("de".into()),
            seed: Some(3),
            obstacles: Some(vec![
                Obstacle::Circle {
                    center: [1.0, 2.0],
                    radius: 3.0,
                },
                Obstacle::Polygon {
                    points: vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]],
                },
            ]),
            ..PlanRequest::new("r1", [0.0, 0.0], [5.0, 5.0])
        }
    }

    #[test]
    fn both_encodings_round_trip() {
        for e in [WireEncoding::Bincode, WireEncoding::Json] {
            let bytes = encode(&request(), e).unwrap();
            assert_eq!(
                decode::<PlanRequest>(&bytes, e).unwrap(),
                request(),
                "{e:?}"
            );
            assert_eq!(WireEncoding::from_mime(e.mime()), Some(e));
        }
    }

    #[test]
    fn json_is_the_documented_shape() {
        let text = r#"{"robot":"r1","start":[0,0],"goal":[5,5],"obstacles":[{"shape":"circle","center":[1,2],"radius":3}]}"#;
        let r: PlanRequest = decode(text.as_bytes(), WireEncoding::Json).unwrap();
        assert_eq!(r.version, PROTOCOL_VERSION, "version may be left out");
        assert_eq!(
            r.obstacles.unwrap()[0],
            Obstacle::Circle {
                center: [1.0, 2.0],
                radius: 3.0
            }
        );
        let json: serde_json::Value = serde_json::from_slice(
            &encode(
                &PlanError::new(ErrorCode::Overloaded, "busy"),
                WireEncoding::Json,
            )
            .unwrap(),
        )
        .unwrap();
        assert_eq!(json["error"], "overloaded");
    }

    #[test]
    fn other_versions_and_garbage_are_rejected() {
        let mut r = request();
        r.version = 7;
        for e in [WireEncoding::Bincode, WireEncoding::Json] {
            let bytes = encode(&r, e).unwrap();
            assert!(matches!(
                decode::<PlanRequest>(&bytes, e),
                Err(CodecError::UnsupportedVersion { got: 7, .. })
            ));
            assert!(matches!(
                decode::<PlanRequest>(b"\xff\xfe garbage", e),
                Err(CodecError::Malformed { .. })
            ));
        }
        let json = br#"{"version":2,"robot":"r1"}"#;
        assert!(matches!(
            decode::<PlanRequest>(json, WireEncoding::Json),
            Err(CodecError::UnsupportedVersion { got: 2, .. })
        ));
        // A bincode length prefix claiming a huge vector fails cleanly.
        let mut huge = encode(
            &PlanRequest::new("r", [0.0; 2], [1.0; 2]),
            WireEncoding::Bincode,
        )
        .unwrap();
        huge.truncate(2);
        huge.extend([0xfd, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x7f]);
        assert!(decode::<PlanRequest>(&huge, WireEncoding::Bincode).is_err());
        assert_eq!(WireEncoding::from_mime("text/plain"), None);
    }

    #[test]
    fn a_decoded_message_is_a_valid_one() {
        let mut r = request();
        r.start = [f64::NAN, 0.0];
        let bytes = encode(&r, WireEncoding::Bincode).unwrap();
        match decode::<PlanRequest>(&bytes, WireEncoding::Bincode) {
            Err(CodecError::Invalid { invalid, .. }) => assert_eq!(invalid.field, "start"),
            other => panic!("{other:?}"),
        }
        let mut s = RobotState {
            version: PROTOCOL_VERSION,
            robot: "r1".into(),
            stamp: 1.0,
            position: [0.0, 0.0],
            velocity: [0.0, f64::INFINITY],
            heading: 0.0,
            mode: RobotMode::Following,
            radius: 0.0,
            arc: None,
            intent: None,
            goal: None,
        };
        let bytes = encode(&s, WireEncoding::Bincode).unwrap();
        assert!(matches!(
            decode::<RobotState>(&bytes, WireEncoding::Bincode),
            Err(CodecError::Invalid { .. })
        ));
        s.velocity = [0.0, 1.0];
        let bytes = encode(&s, WireEncoding::Bincode).unwrap();
        assert_eq!(
            decode::<RobotState>(&bytes, WireEncoding::Bincode).unwrap(),
            s
        );
        let poly = r#"{"robot":"r1","start":[0,0],"goal":[5,5],"obstacles":[{"shape":"polygon","points":[[0,0],[1,1],[1,0],[0,1]]}]}"#;
        match decode::<PlanRequest>(poly.as_bytes(), WireEncoding::Json) {
            Err(CodecError::Invalid { invalid, .. }) => {
                assert_eq!(invalid.field, "obstacles[0].points")
            }
            other => panic!("{other:?}"),
        }
    }
}
