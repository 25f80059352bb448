//! ROS 2 as `rmw_zenoh` speaks it on zenoh: the messages the fleet exchanges with ROS 2 nodes,
//! their CDR encoding, their keys, the attachment every sample carries and the liveliness
//! tokens that make the fleet's nodes visible to `ros2 node list` and `ros2 topic list`.
//!
//! The format is the one rmw_zenoh's `docs/design.md` documents for other implementations,
//! as of rmw_zenoh 0.2–0.6 (Jazzy, Kilted, Rolling; zenoh 1.x); Humble's rmw_zenoh has no
//! type hashes in its keys and does not match:
//! - data key `<domain>/<topic without leading slash>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>`
//!   ([`topic_key`]), the hash the type description hash of REP 2011 ([`RosType::INFO`]);
//! - payload: CDR little endian after the encapsulation header `00 01 00 00` ([`encode`],
//!   [`decode`]);
//! - attachment: sequence number, source time, the publisher's GID ([`Attachment`]);
//! - liveliness tokens `@ros2_lv/...` per node and per publisher or subscription
//!   ([`graph`]).
//!
//! [`action`] is Nav2's `navigate_to_pose` action: its services, topics and messages.
//!
//! [`convert`] turns fleet messages into ROS 2 ones and back (frames, stamps, markers).
//! Nothing here does I/O.

pub mod action;
pub mod convert;
pub mod graph;
pub mod msgs;

pub use graph::{Attachment, Entity, EntityKind, Node, Qos, topic_key};

use byteorder::LittleEndian;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::codec::CodecError;

/// The CDR encapsulation header: plain CDR, little endian, no options.
pub const CDR_LE: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// What names a ROS 2 message type on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TypeInfo {
    /// `geometry_msgs/msg/Twist`.
    pub name: &'static str,
    /// `geometry_msgs::msg::dds_::Twist_`, as in keys and tokens.
    pub dds: &'static str,
    /// `RIHS01_<64 hex>`: the type description hash (REP 2011) of the Jazzy definition.
    pub hash: &'static str,
}

/// A message type with its wire name and hash.
pub trait RosType: Serialize + DeserializeOwned {
    /// Its names and hash.
    const INFO: TypeInfo;
}

macro_rules! ros_type {
    ($t:ty, $name:literal, $dds:literal, $hash:literal) => {
        impl RosType for $t {
            const INFO: TypeInfo = TypeInfo {
                name: $name,
                dds: $dds,
                hash: $hash,
            };
        }
    };
}

ros_type!(
    msgs::Twist,
    "geometry_msgs/msg/Twist",
    "geometry_msgs::msg::dds_::Twist_",
    "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
);
ros_type!(
    msgs::TwistStamped,
    "geometry_msgs/msg/TwistStamped",
    "geometry_msgs::msg::dds_::TwistStamped_",
    "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64"
);
ros_type!(
    msgs::Odometry,
    "nav_msgs/msg/Odometry",
    "nav_msgs::msg::dds_::Odometry_",
    "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
);
ros_type!(
    msgs::Path,
    "nav_msgs/msg/Path",
    "nav_msgs::msg::dds_::Path_",
    "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b"
);
ros_type!(
    msgs::MarkerArray,
    "visualization_msgs/msg/MarkerArray",
    "visualization_msgs::msg::dds_::MarkerArray_",
    "RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf"
);
ros_type!(
    msgs::PoseStamped,
    "geometry_msgs/msg/PoseStamped",
    "geometry_msgs::msg::dds_::PoseStamped_",
    "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8"
);
ros_type!(
    msgs::Clock,
    "rosgraph_msgs/msg/Clock",
    "rosgraph_msgs::msg::dds_::Clock_",
    "RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564"
);

/// Every type the fleet speaks, for tests and docs.
pub const TYPES: [TypeInfo; 7] = [
    <msgs::Twist as RosType>::INFO,
    <msgs::TwistStamped as RosType>::INFO,
    <msgs::Odometry as RosType>::INFO,
    <msgs::Path as RosType>::INFO,
    <msgs::MarkerArray as RosType>::INFO,
    <msgs::Clock as RosType>::INFO,
    <msgs::PoseStamped as RosType>::INFO,
];

/// `message` as a ROS 2 payload: the encapsulation header, then CDR little endian.
///
/// # Errors
/// [`CodecError::Encode`] when serde refuses the value (it does not for these types).
pub fn encode<T: RosType>(message: &T) -> Result<Vec<u8>, CodecError> {
    encode_cdr(message, T::INFO.name)
}

/// A ROS 2 payload as a `T`.
///
/// # Errors
/// [`CodecError::Malformed`] for another encapsulation (big endian, XCDR2), truncated or
/// garbage bytes.
pub fn decode<T: RosType>(payload: &[u8]) -> Result<T, CodecError> {
    decode_cdr(payload, T::INFO.name)
}

/// Any serde value as a ROS 2 payload (a message or a service's request or response), named
/// `name` in errors.
///
/// # Errors
/// [`CodecError::Encode`] when serde refuses the value.
pub fn encode_cdr<T: Serialize>(value: &T, name: &'static str) -> Result<Vec<u8>, CodecError> {
    let body = cdr_encoding::to_vec::<T, LittleEndian>(value).map_err(|e| CodecError::Encode {
        message: name,
        reason: e.to_string(),
    })?;
    let mut out = Vec::with_capacity(body.len() + 4);
    out.extend_from_slice(&CDR_LE);
    out.extend_from_slice(&body);
    Ok(out)
}

/// A ROS 2 payload as any serde value, named `name` in errors.
///
/// # Errors
/// [`CodecError::Malformed`] for another encapsulation, truncated or garbage bytes.
pub fn decode_cdr<T: DeserializeOwned>(
    payload: &[u8],
    name: &'static str,
) -> Result<T, CodecError> {
    let malformed = |reason: String| CodecError::Malformed {
        message: name,
        reason,
    };
    let Some((header, body)) = payload.split_at_checked(4) else {
        return Err(malformed(format!("{} bytes, no CDR header", payload.len())));
    };
    if header[..2] != CDR_LE[..2] {
        return Err(malformed(format!(
            "encapsulation {:02x}{:02x} is not CDR little endian (0001)",
            header[0], header[1]
        )));
    }
    cdr_encoding::from_bytes::<T, LittleEndian>(body)
        .map(|(m, _)| m)
        .map_err(|e| malformed(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::msgs::*;
    use super::*;

    #[test]
    fn a_twist_is_its_header_and_six_doubles() {
        let t = Twist {
            linear: Vector3 {
                x: 1.0,
                y: 0.0,
                z: 0.0,
            },
            angular: Vector3 {
                x: 0.0,
                y: 0.0,
                z: -0.5,
            },
        };
        let bytes = encode(&t).expect("encodes");
        assert_eq!(bytes.len(), 4 + 48);
        assert_eq!(bytes[..4], CDR_LE);
        assert_eq!(bytes[4..12], 1.0f64.to_le_bytes());
        assert_eq!(bytes[44..52], (-0.5f64).to_le_bytes());
        assert_eq!(decode::<Twist>(&bytes).expect("decodes"), t);
    }

    #[test]
    fn strings_are_aligned_and_counted_with_their_nul() {
        // Header: stamp (8), frame_id "map": length 4 (with the NUL), "map\0"; then the
        // twist's doubles start 8-aligned after the header: 4 + 4 + 4 = 16, aligned.
        let t = TwistStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "map".into(),
            },
            twist: Twist::default(),
        };
        let bytes = encode(&t).expect("encodes");
        assert_eq!(bytes[4..16], [1, 0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0]);
        assert_eq!(&bytes[16..20], b"map\0");
        assert_eq!(bytes.len(), 4 + 16 + 48);
        assert_eq!(decode::<TwistStamped>(&bytes).expect("decodes"), t);
    }

    #[test]
    fn garbage_and_other_encapsulations_are_refused() {
        assert!(decode::<Odometry>(&[0, 1]).is_err());
        assert!(decode::<Odometry>(&[0, 1, 0, 0, 1, 2, 3]).is_err());
        let mut big_endian = encode(&Clock::default()).expect("encodes");
        big_endian[1] = 0;
        assert!(decode::<Clock>(&big_endian).is_err());
        let odom = Odometry::default();
        let bytes = encode(&odom).expect("encodes");
        assert_eq!(decode::<Odometry>(&bytes).expect("decodes"), odom);
        assert!(decode::<Odometry>(&bytes[..bytes.len() - 9]).is_err());
    }
}
