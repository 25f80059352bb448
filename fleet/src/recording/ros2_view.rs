//! The fleet as ROS 2 tools see it (`[ros2]` in the scenario): the launcher's node `/fleet`
//! publishes, in rmw_zenoh's format ([`proto::ros2`]),
//! - `/fleet/robots`: every robot as RViz markers (`visualization_msgs/msg/MarkerArray`,
//!   frame `map`), at most 10 times a second;
//! - `/fleet/tracks`: the tracks, each batch as it comes;
//! - `/clock` (`rosgraph_msgs/msg/Clock`) on every tick of a simulated clock (lockstep or
//!   scaled), so that ROS nodes with `use_sim_time` follow the fleet; a real-time fleet runs
//!   on UNIX time, as ROS does.
//!
//! and subscribes to `/goal_pose` (`geometry_msgs/msg/PoseStamped`, what RViz's "2D Goal
//! Pose" publishes by default): each pose there becomes a task for the fleet
//! ([`crate::launch::goal_pose`]). A sample that is not one (another type or hash, no
//! attachment, not CDR) is dropped, counted and logged once.
//!
//! The robots' own topics (`cmd_vel`, `odom`, `plan`, `goal_pose`) and actions are their
//! agents' ([`robot_agent::ros2_base`], [`robot_agent::navigate_server`]).

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Duration;

use proto::msg::{Clock, RobotState, TrackBatch};
use proto::ros2::{Entity, EntityKind, Node, Qos, RosType, TypeInfo, convert, graph, msgs};
use proto::scenario::Scenario;
use proto::settings::ClockMode;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tracing::{debug, warn};
use transport::{
    Bus, Incoming, LivelinessToken, Ros2Inbox, Ros2Publisher, Ros2Sample, TransportError,
};

use crate::FleetError;
use crate::launch::goal_pose::{FLEET_TOPIC, GoalPose};

/// The robots' markers go out at most this often.
const ROBOTS_EVERY: Duration = Duration::from_millis(100);

/// The view while it runs.
pub struct Ros2View {
    stop: CancellationToken,
    task: JoinHandle<()>,
}

impl Ros2View {
    /// Starts the view of `scenario`'s fleet on `bus`, if the scenario has `[ros2]`.
    ///
    /// # Errors
    /// A declaration on the bus fails.
    pub async fn start(
        bus: &Arc<Bus>,
        scenario: &Scenario,
        poses: mpsc::Sender<GoalPose>,
    ) -> Result<Option<Ros2View>, FleetError> {
        let Some(settings) = &scenario.ros2 else {
            return Ok(None);
        };
        let publishers = Publishers::open(bus, settings.domain, scenario.clock.mode).await?;
        let keys = bus.keys();
        let goal_pose = entity(
            &publishers.node,
            4,
            EntityKind::Subscription,
            FLEET_TOPIC,
            msgs::PoseStamped::INFO,
            Qos::DEFAULT,
        );
        let (goal_poses, token) = bus
            .ros2_subscribe(
                &goal_pose,
                &graph::topic_any_type(settings.domain, FLEET_TOPIC),
                64,
            )
            .await?;
        let inputs = Inputs {
            states: bus.subscribe(&keys.all_robot_states(), 1024).await?,
            tracks: bus.subscribe(&keys.tracks(), 64).await?,
            clock: bus.subscribe(&keys.clock(), 64).await?,
            goal_poses,
            poses,
            domain: settings.domain,
            _token: token,
        };
        let stop = CancellationToken::new();
        let task = tokio::spawn(publishers.run(inputs, stop.clone()));
        Ok(Some(Ros2View { stop, task }))
    }

    /// Stops it.
    pub async fn stop(self) {
        self.stop.cancel();
        let _ = self.task.await;
    }
}

struct Inputs {
    states: transport::Inbox<RobotState>,
    tracks: transport::Inbox<TrackBatch>,
    clock: transport::Inbox<Clock>,
    goal_poses: Ros2Inbox,
    poses: mpsc::Sender<GoalPose>,
    domain: u32,
    _token: LivelinessToken,
}

impl Inputs {
    /// Hands a `/goal_pose` sample on as a pose, or says why it is dropped.
    fn goal_pose(&self, sample: &Ros2Sample) -> Result<(), String> {
        let pose: msgs::PoseStamped = sample
            .message(self.domain, FLEET_TOPIC)
            .map_err(|e| e.to_string())?;
        self.poses
            .try_send((FLEET_TOPIC.to_owned(), pose))
            .map_err(|e| format!("not sent: {e}"))
    }
}

struct Publishers {
    node: Node,
    robots: Ros2Publisher<msgs::MarkerArray>,
    tracks: Ros2Publisher<msgs::MarkerArray>,
    clock: Option<Ros2Publisher<msgs::Clock>>,
    _node: LivelinessToken,
}

impl Publishers {
    async fn open(bus: &Bus, domain: u32, mode: ClockMode) -> Result<Publishers, TransportError> {
        let node = Node {
            domain,
            zid: bus.zid(),
            nid: 0,
            namespace: "/".into(),
            name: "fleet".into(),
        };
        let entity =
            |id, topic: &str, info, qos| entity(&node, id, EntityKind::Publisher, topic, info, qos);
        let markers = msgs::MarkerArray::INFO;
        let clock = match mode {
            ClockMode::Realtime => None,
            ClockMode::Lockstep | ClockMode::Scaled => Some(
                bus.ros2_publisher(&entity(3, "/clock", msgs::Clock::INFO, Qos::CLOCK))
                    .await?,
            ),
        };
        Ok(Publishers {
            robots: bus
                .ros2_publisher(&entity(1, "/fleet/robots", markers, Qos::DEFAULT))
                .await?,
            tracks: bus
                .ros2_publisher(&entity(2, "/fleet/tracks", markers, Qos::DEFAULT))
                .await?,
            clock,
            _node: bus.ros2_node(&node).await?,
            node,
        })
    }

    async fn run(self, mut inputs: Inputs, stop: CancellationToken) {
        let mut states: BTreeMap<String, RobotState> = BTreeMap::new();
        let mut changed = false;
        let mut every = tokio::time::interval(ROBOTS_EVERY);
        let mut dropped = 0_u64;
        loop {
            let result = tokio::select! {
                _ = stop.cancelled() => break,
                Some(Incoming::Message { message, .. }) = inputs.states.recv() => {
                    states.insert(message.robot.clone(), message);
                    changed = true;
                    Ok(())
                }
                Some(Incoming::Message { message, .. }) = inputs.tracks.recv() => {
                    self.tracks.put(&convert::track_markers(&message.tracks, message.stamp)).await
                }
                Some(sample) = inputs.goal_poses.recv() => {
                    if let Err(why) = inputs.goal_pose(&sample) {
                        dropped += 1;
                        if dropped == 1 {
                            warn!(key = %sample.key, why, "/goal_pose sample dropped (further ones at debug level)");
                        } else {
                            debug!(key = %sample.key, why, "/goal_pose sample dropped");
                        }
                    }
                    Ok(())
                }
                Some(Incoming::Message { message, .. }) = inputs.clock.recv() => match &self.clock {
                    Some(c) => c.put(&convert::clock_of(message.stamp)).await,
                    None => Ok(()),
                },
                _ = every.tick(), if changed => {
                    changed = false;
                    let all: Vec<RobotState> = states.values().cloned().collect();
                    let stamp = all.iter().map(|s| s.stamp).fold(0.0, f64::max);
                    self.robots.put(&convert::robot_markers(&all, stamp)).await
                }
            };
            if let Err(e) = result {
                warn!(error = %e, "ROS 2 view");
            }
        }
    }
}

/// An entity of the launcher's node.
fn entity(node: &Node, id: u32, kind: EntityKind, topic: &str, info: TypeInfo, qos: Qos) -> Entity {
    Entity {
        node: node.clone(),
        id,
        kind,
        topic: topic.into(),
        info,
        qos,
    }
}
