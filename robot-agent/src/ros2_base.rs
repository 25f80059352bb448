//! A ROS 2 robot's base, for its agent (`base = "ros2"`): the agent's commands go out as
//! `<ns>/cmd_vel` (`geometry_msgs/msg/Twist` or `TwistStamped`), the robot's `<ns>/odom`
//! (`nav_msgs/msg/Odometry`, in its `map` or `odom` frame) comes back as the fleet's odometry
//! on `robots/<id>/odom`, and its global path goes out as `<ns>/plan` (`nav_msgs/msg/Path`),
//! all in rmw_zenoh's format ([`proto::ros2`]). The agent's node, `<ns>/fleet_agent`, and its
//! publishers and subscription are in the ROS 2 graph.
//!
//! So the rest of the agent drives a ROS 2 robot as any other: the bridge is the robot's base
//! on the fleet's keys. A sample from the ROS side that is not an odometry of the right type
//! and hash, has no valid attachment, is not CDR or carries NaN is counted and dropped
//! ([`BridgeStats`]); the first of each robot is logged.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use map::motion::{Pose, Twist};
use proto::codec::CodecError;
use proto::msg::{Odometry, Plan, VelocityCommand};
use proto::ros2::{Entity, EntityKind, Node, Qos, RosType, convert, graph, msgs};
use proto::settings::Ros2Cmd;
use proto::{Robot, Scenario};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tracing::{debug, warn};
use transport::{Bus, Incoming, Ros2Publisher, Ros2Sample, TransportError};

/// The agent's node name, in each ROS 2 robot's namespace.
pub const NODE_NAME: &str = "fleet_agent";

/// How often the latest global path is sent again, for ROS tools that come late.
const PLAN_EVERY: Duration = Duration::from_secs(1);

/// What the bridges of an agent counted.
#[derive(Debug, Default)]
pub struct BridgeStats {
    /// Odometry samples taken from ROS 2 robots.
    pub odometry: AtomicU64,
    /// Samples from the ROS side dropped: wrong type or hash, no or bad attachment, bad CDR,
    /// NaN.
    pub dropped: AtomicU64,
    /// Commands sent to ROS 2 robots.
    pub commands: AtomicU64,
}

/// The command publisher of the robot's `ros2_cmd`.
enum CmdOut {
    Twist(Ros2Publisher<msgs::Twist>),
    Stamped(Ros2Publisher<msgs::TwistStamped>),
}

impl CmdOut {
    async fn put(&self, cmd: &VelocityCommand) -> Result<(), TransportError> {
        match self {
            CmdOut::Twist(p) => p.put(&convert::twist_of(cmd)).await,
            CmdOut::Stamped(p) => p.put(&convert::twist_stamped_of(cmd)).await,
        }
    }
}

/// Starts a bridge for each of `robots` (those of `scenario` with `base = "ros2"`) on `bus`,
/// its node and entity ids from `ids` (distinct within the session). Each runs until `stop`,
/// then sends its robot a zero `cmd_vel`.
///
/// # Errors
/// A declaration on the bus fails.
pub async fn start(
    bus: &Arc<Bus>,
    scenario: &Scenario,
    robots: &[&Robot],
    ids: &AtomicU32,
    stop: &CancellationToken,
    stats: &Arc<BridgeStats>,
) -> Result<Vec<JoinHandle<()>>, TransportError> {
    let Some(settings) = &scenario.ros2 else {
        return Ok(Vec::new());
    };
    let mut handles = Vec::new();
    for robot in robots {
        let bridge = Bridge::open(bus, settings.domain, robot, ids).await?;
        let (stop, stats) = (stop.clone(), stats.clone());
        handles.push(tokio::spawn(bridge.run(stop, stats)));
    }
    Ok(handles)
}

/// A node of this agent's session named `name` in namespace `ns`, its id from `ids`.
pub(crate) fn node_of(bus: &Bus, domain: u32, ns: &str, name: &str, ids: &AtomicU32) -> Node {
    Node {
        domain,
        zid: bus.zid(),
        nid: ids.fetch_add(1, Ordering::Relaxed),
        namespace: ns.to_owned(),
        name: name.to_owned(),
    }
}

/// One ROS 2 robot's bridge.
struct Bridge {
    robot: Robot,
    domain: u32,
    odom_topic: String,
    origin: Pose,
    cmd_out: CmdOut,
    plan_out: Ros2Publisher<msgs::Path>,
    odom_in: transport::Ros2Inbox,
    odom_fleet: transport::MessagePublisher<Odometry>,
    cmds: transport::Inbox<VelocityCommand>,
    paths: transport::Inbox<Plan>,
    _tokens: Vec<transport::LivelinessToken>,
}

impl Bridge {
    async fn open(
        bus: &Bus,
        domain: u32,
        robot: &Robot,
        ids: &AtomicU32,
    ) -> Result<Bridge, TransportError> {
        let ns = robot.ros2_namespace();
        let node = node_of(bus, domain, &ns, NODE_NAME, ids);
        let entity = |kind, topic: &str, info| Entity {
            node: node.clone(),
            id: ids.fetch_add(1, Ordering::Relaxed),
            kind,
            topic: format!("{ns}/{topic}"),
            info,
            qos: Qos::DEFAULT,
        };
        let mut tokens = vec![bus.ros2_node(&node).await?];
        let cmd_out = match robot.ros2_cmd {
            Ros2Cmd::Twist => CmdOut::Twist(
                bus.ros2_publisher(&entity(EntityKind::Publisher, "cmd_vel", msgs::Twist::INFO))
                    .await?,
            ),
            Ros2Cmd::TwistStamped => CmdOut::Stamped(
                bus.ros2_publisher(&entity(
                    EntityKind::Publisher,
                    "cmd_vel",
                    msgs::TwistStamped::INFO,
                ))
                .await?,
            ),
        };
        let plan_out = bus
            .ros2_publisher(&entity(EntityKind::Publisher, "plan", msgs::Path::INFO))
            .await?;
        let odom = entity(EntityKind::Subscription, "odom", msgs::Odometry::INFO);
        let (odom_in, token) = bus
            .ros2_subscribe(&odom, &graph::topic_any_type(domain, &odom.topic), 256)
            .await?;
        tokens.push(token);
        let keys = bus.keys();
        Ok(Bridge {
            robot: robot.clone(),
            domain,
            odom_topic: odom.topic,
            origin: Pose {
                x: robot.start[0],
                y: robot.start[1],
                heading: robot.start_heading(),
            },
            cmd_out,
            plan_out,
            odom_in,
            odom_fleet: bus.publisher(&keys.robot_odom(&robot.id)?).await?,
            cmds: bus.subscribe(&keys.robot_cmd(&robot.id)?, 64).await?,
            paths: bus.subscribe(&keys.robot_path(&robot.id)?, 16).await?,
            _tokens: tokens,
        })
    }

    /// The fleet odometry of a sample from the ROS side, or why it is dropped.
    fn odometry(&self, sample: &Ros2Sample) -> Result<Odometry, CodecError> {
        let m: msgs::Odometry = sample.message(self.domain, &self.odom_topic)?;
        convert::odometry_from_ros(&self.robot.id, &m, self.robot.ros2_frame, self.origin)
    }

    async fn run(mut self, stop: CancellationToken, stats: Arc<BridgeStats>) {
        let id = self.robot.id.clone();
        let mut told = false;
        let mut plan: Option<msgs::Path> = None;
        let mut every = tokio::time::interval(PLAN_EVERY);
        let mut last_stamp = 0.0;
        loop {
            let result = tokio::select! {
                _ = stop.cancelled() => break,
                Some(sample) = self.odom_in.recv() => match self.odometry(&sample) {
                    Ok(o) => {
                        stats.odometry.fetch_add(1, Ordering::Relaxed);
                        self.odom_fleet.put(&o).await
                    }
                    Err(e) => {
                        stats.dropped.fetch_add(1, Ordering::Relaxed);
                        if told {
                            debug!(robot = %id, key = %sample.key, error = %e, "ROS 2 sample dropped");
                        } else {
                            told = true;
                            warn!(robot = %id, key = %sample.key, error = %e, "ROS 2 sample dropped (further ones at debug level)");
                        }
                        Ok(())
                    }
                },
                Some(cmd) = self.cmds.recv() => match cmd {
                    Incoming::Message { message, .. } => {
                        last_stamp = message.stamp;
                        stats.commands.fetch_add(1, Ordering::Relaxed);
                        self.cmd_out.put(&message).await
                    }
                    Incoming::Malformed { .. } => Ok(()),
                },
                Some(p) = self.paths.recv() => match p {
                    Incoming::Message { message, .. } => {
                        let path = convert::path_of(&message.waypoints, last_stamp);
                        let r = self.plan_out.put(&path).await;
                        plan = Some(path);
                        r
                    }
                    Incoming::Malformed { .. } => Ok(()),
                },
                _ = every.tick() => match &plan {
                    Some(p) => self.plan_out.put(p).await,
                    None => Ok(()),
                },
            };
            if let Err(e) = result {
                warn!(robot = %id, error = %e, "ROS 2 bridge");
            }
        }
        // A base left with a moving command would go on until its watchdog.
        let zero = VelocityCommand::new(&id, last_stamp, Twist::ZERO);
        if let Err(e) = self.cmd_out.put(&zero).await {
            warn!(robot = %id, error = %e, "could not send the zero cmd_vel");
        }
    }
}
