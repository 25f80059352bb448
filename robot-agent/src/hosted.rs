//! One robot of an agent process ([`Hosted`]): its driver, its publishers (state, path,
//! command, goal status), its mission and where it stands without work; and the process's
//! counters ([`AgentStats`]). The tick loop that drives them is [`crate::service`], the goal
//! queryables [`crate::goals`].

use std::sync::Arc;
use std::sync::atomic::AtomicU64;

use proto::mission::GoalStatus;
use proto::msg::{Plan, RobotState, VelocityCommand};
use transport::{Bus, HotPublisher, MessagePublisher, TransportError};

use crate::AgentError;
use crate::driver::Driver;
use crate::idle::Idle;
use crate::mission::Mission;
use crate::navigate_server::NavStats;
use crate::ros2_base::BridgeStats;

/// Counters of a run, readable while it goes.
#[derive(Debug, Default)]
pub struct AgentStats {
    /// Clock ticks answered.
    pub ticks: AtomicU64,
    /// Plans received (first paths and replans).
    pub plans: AtomicU64,
    /// Replans asked for.
    pub replans: AtomicU64,
    /// Samples refused: undecodable, wrong version, non-finite values.
    pub malformed: AtomicU64,
    /// Robot-ticks driven on stale tracks (the robot stopped).
    pub stale: AtomicU64,
    /// Tick inputs given up after the wait (tracks, another robot's state, odometry).
    pub late_inputs: AtomicU64,
    /// Robot-ticks with stale odometry or none (the robot got a zero command, or none).
    pub no_odometry: AtomicU64,
    /// The ROS 2 robots' bridges.
    pub ros2: Arc<BridgeStats>,
    /// What the `navigate_to_pose` servers counted.
    pub navigate: Arc<NavStats>,
    /// Goals accepted at run time.
    pub goals: AtomicU64,
    /// Goal, cancel and status requests refused (undecodable, bad values, unknown robot,
    /// unreachable, ...).
    pub bad_requests: AtomicU64,
}

/// One robot of this process.
pub(crate) struct Hosted {
    pub(crate) driver: Driver,
    pub(crate) state: HotPublisher<RobotState>,
    pub(crate) path: MessagePublisher<Plan>,
    pub(crate) cmd: MessagePublisher<VelocityCommand>,
    /// Whether the lack of odometry has been logged.
    pub(crate) told_no_odometry: bool,
    /// Its goal at run time, and how it goes.
    pub(crate) mission: Mission,
    /// Where its goal status goes.
    pub(crate) status: MessagePublisher<GoalStatus>,
    /// The fleet time its status was last published.
    pub(crate) status_at: f64,
    /// When, without work, it last looked at where it stands.
    pub(crate) idle: Idle,
}

impl Hosted {
    /// Robot `driver` with its publishers, its mission as `mission`.
    pub(crate) async fn open(
        bus: &Bus,
        driver: Driver,
        mission: Mission,
    ) -> Result<Hosted, AgentError> {
        let id = driver.id().to_owned();
        Ok(Hosted {
            state: hot_state(bus, &id).await?,
            path: path_publisher(bus, &id).await?,
            cmd: cmd_publisher(bus, &id).await?,
            status: status_publisher(bus, &id).await?,
            told_no_odometry: false,
            mission,
            status_at: f64::NEG_INFINITY,
            idle: Idle::default(),
            driver,
        })
    }
}

/// The publisher of robot `id`'s states.
async fn hot_state(bus: &Bus, id: &str) -> Result<HotPublisher<RobotState>, AgentError> {
    Ok(bus.robot_state_publisher(id).await?)
}

/// The publisher of robot `id`'s velocity commands.
async fn cmd_publisher(
    bus: &Bus,
    id: &str,
) -> Result<MessagePublisher<VelocityCommand>, AgentError> {
    let key = bus.keys().robot_cmd(id).map_err(TransportError::from)?;
    Ok(bus.publisher(&key).await?)
}

/// The publisher of robot `id`'s paths.
async fn path_publisher(bus: &Bus, id: &str) -> Result<MessagePublisher<Plan>, AgentError> {
    let key = bus.keys().robot_path(id).map_err(TransportError::from)?;
    Ok(bus.publisher(&key).await?)
}

/// The publisher of robot `id`'s goal status.
async fn status_publisher(bus: &Bus, id: &str) -> Result<MessagePublisher<GoalStatus>, AgentError> {
    let key = bus
        .keys()
        .robot_goal_status(id)
        .map_err(TransportError::from)?;
    // JSON whatever the bus's encoding: any client reads it.
    Ok(bus
        .publisher_in(&key, proto::codec::WireEncoding::Json)
        .await?)
}
