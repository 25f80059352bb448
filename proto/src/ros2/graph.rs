//! Where ROS 2 data goes on zenoh and how the ROS 2 graph sees who sends it: rmw_zenoh's data
//! keys, its per-sample attachment and its liveliness tokens (rmw_zenoh `docs/design.md`,
//! `liveliness_utils.cpp`, `attachment_helpers.cpp`).

use crate::codec::CodecError;
use crate::ros2::TypeInfo;

/// The liveliness admin space.
pub const ADMIN_SPACE: &str = "@ros2_lv";
/// The enclave of a node without security enclaves.
pub const DEFAULT_ENCLAVE: &str = "/";

/// The data key of `topic` (`/robot1/cmd_vel`, absolute) of type `info` in `domain`:
/// `0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_…`.
pub fn topic_key(domain: u32, topic: &str, info: &TypeInfo) -> String {
    format!(
        "{domain}/{}/{}/{}",
        topic.trim_matches('/'),
        info.dds,
        info.hash
    )
}

/// The keys every type of `topic` in `domain` is published on: `0/robot1/odom/**`, to hear
/// samples of a wrong type or hash too (and count them).
pub fn topic_any_type(domain: u32, topic: &str) -> String {
    format!("{domain}/{}/**", topic.trim_matches('/'))
}

/// A name in a token: every `/` written `%` (so `/` is `%`, `/robot1` is `%robot1`).
pub fn mangle(name: &str) -> String {
    name.replace('/', "%")
}

/// The QoS of a publisher or subscription, as far as a token says it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Qos {
    /// Reliable (else best effort).
    pub reliable: bool,
    /// Transient local (else volatile).
    pub transient_local: bool,
    /// Keep-last depth.
    pub depth: u32,
}

impl Qos {
    /// Reliable, volatile, keep last 10: ROS 2's default profile (`cmd_vel`, `odom`, `plan`,
    /// markers).
    pub const DEFAULT: Qos = Qos {
        reliable: true,
        transient_local: false,
        depth: 10,
    };
    /// Reliable, transient local, keep last 1: an action's `_action/status` (rcl_action's
    /// status QoS).
    pub const ACTION_STATUS: Qos = Qos {
        reliable: true,
        transient_local: true,
        depth: 1,
    };
    /// Best effort, keep last 1: rclcpp's clock QoS.
    pub const CLOCK: Qos = Qos {
        reliable: false,
        transient_local: false,
        depth: 1,
    };

    /// The token field: `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:
    /// <lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`, each left empty where it is
    /// rmw_zenoh's default (reliable, volatile, keep last 42, infinite durations, automatic).
    pub fn token_field(&self) -> String {
        let reliability = if self.reliable { "" } else { "2" };
        let durability = if self.transient_local { "1" } else { "" };
        let depth = if self.depth == 42 {
            String::new()
        } else {
            self.depth.to_string()
        };
        format!("{reliability}:{durability}:,{depth}:,:,:,,")
    }
}

/// A ROS 2 node the fleet runs: one per ROS 2 robot's agent, one for the launcher.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Node {
    /// The ROS domain.
    pub domain: u32,
    /// The zenoh session's id, as zenoh writes it (hex).
    pub zid: String,
    /// Its id within the session.
    pub nid: u32,
    /// Its namespace, `/` or `/robot1`.
    pub namespace: String,
    /// Its name.
    pub name: String,
}

impl Node {
    /// Its liveliness token: `@ros2_lv/<domain>/<zid>/<nid>/<nid>/NN/<enclave>/<ns>/<name>`.
    pub fn token(&self) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{}/NN/{}/{}/{}",
            self.domain,
            self.zid,
            self.nid,
            self.nid,
            mangle(DEFAULT_ENCLAVE),
            mangle(&self.namespace),
            mangle(&self.name)
        )
    }
}

/// A publisher, a subscription, or a service's server or client.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EntityKind {
    /// `MP`.
    Publisher,
    /// `MS`.
    Subscription,
    /// `SS`: a service's server (a queryable on the service's key).
    ServiceServer,
    /// `SC`: a service's client.
    ServiceClient,
}

/// A publisher, subscription or service of a [`Node`] (for a service, `topic` is the
/// service's name and `info` the service type's).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Entity {
    /// Its node.
    pub node: Node,
    /// Its id within the session (distinct from every node's and entity's).
    pub id: u32,
    /// What it is.
    pub kind: EntityKind,
    /// Its absolute topic name, `/robot1/cmd_vel`.
    pub topic: String,
    /// Its type.
    pub info: TypeInfo,
    /// Its QoS.
    pub qos: Qos,
}

impl Entity {
    /// Its liveliness token: the node's fields, then
    /// `<topic>/<type>/<hash>/<qos>` (`MP` or `MS` for `NN`).
    pub fn token(&self) -> String {
        let kind = match self.kind {
            EntityKind::Publisher => "MP",
            EntityKind::Subscription => "MS",
            EntityKind::ServiceServer => "SS",
            EntityKind::ServiceClient => "SC",
        };
        let n = &self.node;
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{}/{kind}/{}/{}/{}/{}/{}/{}/{}",
            n.domain,
            n.zid,
            n.nid,
            self.id,
            mangle(DEFAULT_ENCLAVE),
            mangle(&n.namespace),
            mangle(&n.name),
            mangle(&self.topic),
            self.info.dds,
            self.info.hash,
            self.qos.token_field()
        )
    }

    /// Its GID, as rmw_zenoh makes it: the XXH3-128 of its token, low half then high half,
    /// little endian.
    pub fn gid(&self) -> [u8; 16] {
        let h = xxhash_rust::xxh3::xxh3_128(self.token().as_bytes());
        let mut gid = [0u8; 16];
        gid[..8].copy_from_slice(&(h as u64).to_le_bytes());
        gid[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
        gid
    }

    /// The data key it publishes or subscribes on.
    pub fn key(&self) -> String {
        topic_key(self.node.domain, &self.topic, &self.info)
    }
}

/// What rmw_zenoh attaches to every sample (and drops a sample without).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// Per publisher, from 1.
    pub sequence: i64,
    /// When it was sent, ns since the UNIX epoch.
    pub source_time_ns: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

/// Its length on the wire: two i64, the length byte of the GID, the GID.
pub const ATTACHMENT_LEN: usize = 8 + 8 + 1 + 16;

impl Attachment {
    /// The 33 bytes: i64 LE sequence, i64 LE source time, `0x10` (the GID's length as
    /// zenoh-ext serializes it), the GID.
    pub fn to_bytes(&self) -> [u8; ATTACHMENT_LEN] {
        let mut b = [0u8; ATTACHMENT_LEN];
        b[..8].copy_from_slice(&self.sequence.to_le_bytes());
        b[8..16].copy_from_slice(&self.source_time_ns.to_le_bytes());
        b[16] = 16;
        b[17..].copy_from_slice(&self.gid);
        b
    }

    /// Reads the 33 bytes.
    ///
    /// # Errors
    /// [`CodecError::Malformed`] for another length or GID length.
    pub fn from_bytes(bytes: &[u8]) -> Result<Attachment, CodecError> {
        let malformed = |reason: String| CodecError::Malformed {
            message: "rmw_zenoh attachment",
            reason,
        };
        if bytes.len() != ATTACHMENT_LEN {
            return Err(malformed(format!(
                "{} bytes, expected {ATTACHMENT_LEN}",
                bytes.len()
            )));
        }
        if bytes[16] != 16 {
            return Err(malformed(format!("GID length {}, expected 16", bytes[16])));
        }
        let i64_at = |i: usize| {
            let mut a = [0u8; 8];
            a.copy_from_slice(&bytes[i..i + 8]);
            i64::from_le_bytes(a)
        };
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Attachment {
            sequence: i64_at(0),
            source_time_ns: i64_at(8),
            gid,
        })
    }
}

/// What the part of a data key after the topic says, checked against the type expected:
/// `Ok` when it is `<dds type>/<hash>` of `info`.
///
/// # Errors
/// [`CodecError::Malformed`] naming the type and hash found.
pub fn check_type(key: &str, domain: u32, topic: &str, info: &TypeInfo) -> Result<(), CodecError> {
    let expected = topic_key(domain, topic, info);
    if key == expected {
        return Ok(());
    }
    let prefix = format!("{domain}/{}/", topic.trim_matches('/'));
    let found = key.strip_prefix(&prefix).unwrap_or(key);
    Err(CodecError::Malformed {
        message: info.name,
        reason: format!(
            "published as `{found}`, expected `{}/{}`",
            info.dds, info.hash
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::{RosType, msgs};

    fn node() -> Node {
        Node {
            domain: 0,
            zid: "1f2e3d".into(),
            nid: 3,
            namespace: "/robot1".into(),
            name: "fleet_agent".into(),
        }
    }

    #[test]
    fn keys_and_tokens_are_rmw_zenohs() {
        let twist = <msgs::Twist as RosType>::INFO;
        assert_eq!(
            topic_key(0, "/robot1/cmd_vel", &twist),
            "0/robot1/cmd_vel/geometry_msgs::msg::dds_::Twist_/\
             RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
        );
        assert_eq!(
            node().token(),
            "@ros2_lv/0/1f2e3d/3/3/NN/%/%robot1/fleet_agent"
        );
        let publisher = Entity {
            node: node(),
            id: 4,
            kind: EntityKind::Publisher,
            topic: "/robot1/cmd_vel".into(),
            info: twist,
            qos: Qos::DEFAULT,
        };
        assert_eq!(
            publisher.token(),
            format!(
                "@ros2_lv/0/1f2e3d/3/4/MP/%/%robot1/fleet_agent/%robot1%cmd_vel/\
                 geometry_msgs::msg::dds_::Twist_/{}/::,10:,:,:,,",
                twist.hash
            )
        );
        assert_eq!(Qos::CLOCK.token_field(), "2::,1:,:,:,,");
        assert_eq!(Qos::ACTION_STATUS.token_field(), ":1:,1:,:,:,,");
        let server = Entity {
            kind: EntityKind::ServiceServer,
            topic: "/robot1/navigate_to_pose/_action/send_goal".into(),
            info: crate::ros2::action::SEND_GOAL,
            ..publisher.clone()
        };
        assert!(
            server.token().starts_with(
                "@ros2_lv/0/1f2e3d/3/4/SS/%/%robot1/fleet_agent/%robot1%navigate_to_pose%_action%send_goal/\
                 nav2_msgs::action::dds_::NavigateToPose_SendGoal_/RIHS01_a4fcb3"
            ),
            "{}",
            server.token()
        );
        // The GID is the token's XXH3-128: stable, and another token's differs.
        let other = Entity {
            id: 5,
            ..publisher.clone()
        };
        assert_eq!(publisher.gid(), publisher.gid());
        assert_ne!(publisher.gid(), other.gid());
    }

    #[test]
    fn an_attachment_is_33_bytes_and_others_are_refused() {
        let a = Attachment {
            sequence: 7,
            source_time_ns: 1_700_000_000_123_456_789,
            gid: [9; 16],
        };
        let b = a.to_bytes();
        assert_eq!(b.len(), 33);
        assert_eq!(b[16], 0x10);
        assert_eq!(Attachment::from_bytes(&b).expect("reads"), a);
        assert!(Attachment::from_bytes(&b[..32]).is_err());
        let mut bad = b;
        bad[16] = 8;
        assert!(Attachment::from_bytes(&bad).is_err());
    }

    #[test]
    fn a_sample_of_another_type_or_hash_is_named() {
        let odom = <msgs::Odometry as RosType>::INFO;
        let key = topic_key(0, "/robot1/odom", &odom);
        assert!(check_type(&key, 0, "/robot1/odom", &odom).is_ok());
        let stale = key.replace("RIHS01_3c", "RIHS01_00");
        let e = check_type(&stale, 0, "/robot1/odom", &odom).expect_err("wrong hash");
        assert!(e.to_string().contains("RIHS01_00"), "{e}");
    }
}
