//! The messages of the fleet. Their JSON shapes are a public contract (`docs/protocol.md`).
//!
//! Every message carries `version`, the protocol version. In JSON it may be left out and then
//! means [`PROTOCOL_VERSION`], so a hand-written client stays simple; a receiver rejects any
//! other value ([`crate::codec::CodecError::UnsupportedVersion`]).
//!
//! Fields are never skipped when serialising: bincode is not self-describing, so both sides must
//! see the same fields in the same order.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use map::motion::{Pose, Twist};
use map::{Obstacle, Point};

use crate::settings::{Algorithm, UnknownAlgorithm};
use crate::validate::{self, Invalid};

/// The protocol version this build speaks.
pub const PROTOCOL_VERSION: u32 = 1;

pub(crate) fn current_version() -> u32 {
    PROTOCOL_VERSION
}

/// A message with a protocol version.
pub trait Message: Serialize + for<'de> Deserialize<'de> {
    /// The message's name, for logs and errors.
    const NAME: &'static str;
    /// The protocol version it carries.
    fn version(&self) -> u32;
    /// Checks what serde cannot: finite numbers, radii >= 0, valid shapes. Decoding calls it
    /// ([`crate::codec::decode`]), so a message a receiver holds is valid and consumers do not
    /// check again.
    ///
    /// # Errors
    /// The first field that is not acceptable.
    fn check(&self) -> Result<(), Invalid> {
        Ok(())
    }
}

macro_rules! message {
    ($t:ty, $name:literal) => {
        impl Message for $t {
            const NAME: &'static str = $name;
            fn version(&self) -> u32 {
                self.version
            }
        }
    };
    ($t:ty, $name:literal, $check:path) => {
        impl Message for $t {
            const NAME: &'static str = $name;
            fn version(&self) -> u32 {
                self.version
            }
            fn check(&self) -> Result<(), Invalid> {
                $check(self)
            }
        }
    };
}
pub(crate) use message;

/// A request for a global path (`fleet/<ns>/planner/plan`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PlanRequest {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot the path is for (echoed in the reply).
    pub robot: String,
    /// Start `[x, y]`.
    pub start: Point,
    /// Goal `[x, y]`.
    pub goal: Point,
    /// The optimizer's name (`isahs`, `nghs`, `hs`, `pso`, `de`); the service's default when
    /// absent. A string on the wire, so that an unknown name gets its own error code.
    #[serde(default)]
    pub algorithm: Option<String>,
    /// The seed; the service's default when absent.
    #[serde(default)]
    pub seed: Option<u64>,
    /// Static obstacles, as in the scenario file; the service's loaded map when absent.
    #[serde(default)]
    pub obstacles: Option<Vec<Obstacle>>,
    /// Obstacles added to the map planned on (the service's, or `obstacles`): a replan's
    /// blocking movers on a map too large to send.
    #[serde(default)]
    pub extra_obstacles: Option<Vec<Obstacle>>,
    /// The robot's radius (obstacles are inflated by it); 0 when absent.
    #[serde(default)]
    pub radius: Option<f64>,
    /// The margin to keep from static obstacles beyond the radius; the service's default
    /// (its scenario's `[planner] clearance`) when absent. The reply's `min_clearance` says
    /// how much the path keeps.
    #[serde(default)]
    pub clearance: Option<f64>,
    /// T, iterations of the harmony family; the service's default when absent, capped by the
    /// service.
    #[serde(default)]
    pub iterations: Option<usize>,
    /// The faithful optimizer alone (no graph, no restarts, no tightening).
    #[serde(default)]
    pub raw: Option<bool>,
}
message!(PlanRequest, "PlanRequest", PlanRequest::check_values);

impl PlanRequest {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::finite("start", &self.start)?;
        validate::finite("goal", &self.goal)?;
        if let Some(r) = self.radius {
            validate::non_negative("radius", r)?;
        }
        if let Some(c) = self.clearance {
            validate::non_negative("clearance", c)?;
        }
        for (field, list) in [
            ("obstacles", &self.obstacles),
            ("extra_obstacles", &self.extra_obstacles),
        ] {
            if let Some(obstacles) = list {
                validate::each(field, obstacles, |o| {
                    o.solid().map(drop).map_err(Invalid::from)
                })?;
            }
        }
        Ok(())
    }
}

/// How much map a plan request may carry inline: a service's bounds on the work one request
/// makes before planning starts (the shapes are checked and built from these).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlanLimits {
    /// Inline obstacles, circles and polygons together.
    pub max_obstacles: usize,
    /// Polygon vertices, all inline polygons together.
    pub max_vertices: usize,
}

impl Default for PlanLimits {
    /// 1024 obstacles, 16 384 vertices: a hundred times the largest scenario shipped.
    fn default() -> Self {
        PlanLimits {
            max_obstacles: 1024,
            max_vertices: 16_384,
        }
    }
}

impl PlanRequest {
    /// Why the request is larger than `limits` allow, if it is. Cheap (it counts), so a
    /// receiver calls it before [`Message::check`] builds the shapes.
    pub fn exceeds(&self, limits: &PlanLimits) -> Option<String> {
        let obstacles: Vec<&Obstacle> = self
            .obstacles
            .iter()
            .chain(&self.extra_obstacles)
            .flatten()
            .collect();
        if obstacles.len() > limits.max_obstacles {
            return Some(format!(
                "{} inline obstacles exceed this service's limit of {}",
                obstacles.len(),
                limits.max_obstacles
            ));
        }
        let vertices: usize = obstacles
            .iter()
            .map(|o| match o {
                Obstacle::Circle { .. } => 0,
                Obstacle::Polygon { points } => points.len(),
            })
            .sum();
        (vertices > limits.max_vertices).then(|| {
            format!(
                "{vertices} polygon vertices exceed this service's limit of {}",
                limits.max_vertices
            )
        })
    }

    /// The requested algorithm, if any.
    ///
    /// # Errors
    /// [`UnknownAlgorithm`] for a name that is not one of the five.
    pub fn algorithm(&self) -> Result<Option<Algorithm>, UnknownAlgorithm> {
        self.algorithm.as_deref().map(str::parse).transpose()
    }

    /// A request with only the required fields.
    pub fn new(robot: impl Into<String>, start: Point, goal: Point) -> Self {
        PlanRequest {
            version: PROTOCOL_VERSION,
            robot: robot.into(),
            start,
            goal,
            algorithm: None,
            seed: None,
            obstacles: None,
            extra_obstacles: None,
            radius: None,
            clearance: None,
            iterations: None,
            raw: None,
        }
    }
}

/// Which stage of the planner produced a path.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// The optimizer's best key-point path, untouched (raw mode).
    Raw,
    /// The optimizer's best path after tightening.
    Optimizer,
    /// The visibility graph's shortest path after tightening.
    VisibilityGraph,
    /// On a map's occupancy grid: the grid search's shortest path after tightening.
    GridSearch,
    /// No collision-free path: the optimizer's best attempt, which collides.
    Infeasible,
}

/// A planned path: the reply to a [`PlanRequest`], and a line of `planner plan`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Plan {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// The optimizer used.
    pub algorithm: Algorithm,
    /// Which stage produced `waypoints`.
    pub method: Method,
    /// The seed of the run.
    pub seed: u64,
    /// From start to goal.
    pub waypoints: Vec<Point>,
    /// Length of `waypoints`.
    pub length: f64,
    /// Length of the optimizer's own best key-point path.
    pub length_raw: f64,
    /// f (eq. 6) of the optimizer's best.
    pub cost: f64,
    /// Whether `waypoints` is collision-free.
    pub feasible: bool,
    /// Iterations (harmony family) or generations (PSO, DE) per optimizer run.
    pub iterations: usize,
    /// Planning time, milliseconds.
    pub elapsed_ms: f64,
    /// The margin beyond the radius the path keeps from static obstacles: the clearance
    /// asked for, or less where only a narrower passage connects start and goal (0: the
    /// obstacles inflated by the radius alone). Absent from planners that predate it.
    #[serde(default)]
    pub min_clearance: Option<f64>,
}
message!(Plan, "Plan");

/// Stable codes of [`PlanError`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ErrorCode {
    /// The payload could not be decoded or a field is out of range.
    InvalidRequest,
    /// The sample's encoding is neither JSON nor bincode.
    UnsupportedEncoding,
    /// The message's protocol version is not the receiver's.
    UnsupportedVersion,
    /// The algorithm name is unknown.
    UnknownAlgorithm,
    /// The iteration budget is beyond the service's cap.
    BudgetExceeded,
    /// The start is inside an (inflated) obstacle.
    StartInObstacle,
    /// The start is outside the world bounds.
    StartOutOfBounds,
    /// The goal is inside an (inflated) obstacle.
    GoalInObstacle,
    /// The goal is outside the world bounds.
    GoalOutOfBounds,
    /// No collision-free path exists.
    NoFeasiblePath,
    /// The service's queue is full; try again later.
    Overloaded,
    /// A fault of the service.
    Internal,
    /// The request holds more inline obstacles or vertices than the service takes.
    TooLarge,
    /// Planning took longer than the service's deadline per request.
    DeadlineExceeded,
    /// No robot of the fleet has this id (a goal, a task's `robots`).
    UnknownRobot,
    /// No path leads there from where the robot is (a goal), or no robot allowed to do a
    /// task can reach its places.
    Unreachable,
    /// No task has this id.
    UnknownTask,
}

impl ErrorCode {
    /// The snake_case name used on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            ErrorCode::InvalidRequest => "invalid_request",
            ErrorCode::UnsupportedEncoding => "unsupported_encoding",
            ErrorCode::UnsupportedVersion => "unsupported_version",
            ErrorCode::UnknownAlgorithm => "unknown_algorithm",
            ErrorCode::BudgetExceeded => "budget_exceeded",
            ErrorCode::StartInObstacle => "start_in_obstacle",
            ErrorCode::StartOutOfBounds => "start_out_of_bounds",
            ErrorCode::GoalInObstacle => "goal_in_obstacle",
            ErrorCode::GoalOutOfBounds => "goal_out_of_bounds",
            ErrorCode::NoFeasiblePath => "no_feasible_path",
            ErrorCode::Overloaded => "overloaded",
            ErrorCode::Internal => "internal",
            ErrorCode::TooLarge => "too_large",
            ErrorCode::DeadlineExceeded => "deadline_exceeded",
            ErrorCode::UnknownRobot => "unknown_robot",
            ErrorCode::Unreachable => "unreachable",
            ErrorCode::UnknownTask => "unknown_task",
        }
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// An error reply (a zenoh error reply to a query).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PlanError {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The stable code.
    pub error: ErrorCode,
    /// A human-readable explanation.
    pub message: String,
}
message!(PlanError, "PlanError");

impl PlanError {
    /// An error with this code and message.
    pub fn new(error: ErrorCode, message: impl Into<String>) -> Self {
        PlanError {
            version: PROTOCOL_VERSION,
            error,
            message: message.into(),
        }
    }
}

/// One plan request and what the planner answered (`fleet/<ns>/planner/exchanges`): plan
/// requests are queries, which no subscriber sees, so the planner publishes a copy of each
/// exchange for recordings and monitors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct PlanExchange {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The planner that answered (its id).
    pub planner: String,
    /// The request, as decoded; `null` when it could not be decoded.
    pub request: Option<PlanRequest>,
    /// The plan sent back, if one was.
    pub plan: Option<Plan>,
    /// The error sent back, if one was.
    pub error: Option<PlanError>,
}
message!(PlanExchange, "PlanExchange");

/// One detection of a sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Detection {
    /// Position `[x, y]`.
    pub position: Point,
    /// Size (radius).
    pub radius: f64,
    /// An id, when the source already tracks; raw sensors have none.
    #[serde(default)]
    pub id: Option<String>,
}

/// The detections of one source at one time (`fleet/<ns>/detections/<source>`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct DetectionBatch {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The source's name.
    pub source: String,
    /// Seconds on the fleet clock.
    pub stamp: f64,
    /// The detections.
    pub detections: Vec<Detection>,
}
message!(
    DetectionBatch,
    "DetectionBatch",
    DetectionBatch::check_values
);

impl DetectionBatch {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.source.is_empty(), "source", || {
            "the source name is empty".into()
        })?;
        validate::all_finite([("stamp", self.stamp)])?;
        validate::each("detections", &self.detections, |d| {
            validate::finite("position", &d.position)?;
            validate::non_negative("radius", d.radius)
        })
    }
}

/// One tracked obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Track {
    /// Stable id.
    pub id: u64,
    /// Position `[x, y]`.
    pub position: Point,
    /// Velocity `[vx, vy]`.
    pub velocity: Point,
    /// Size (radius).
    pub radius: f64,
    /// Position covariance `[xx, xy, yx, yy]`, when known.
    #[serde(default)]
    pub covariance: Option<[f64; 4]>,
}

/// All tracks at one time (`fleet/<ns>/tracks`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TrackBatch {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// Seconds on the fleet clock.
    pub stamp: f64,
    /// The tracks.
    pub tracks: Vec<Track>,
}
message!(TrackBatch, "TrackBatch", TrackBatch::check_values);

impl TrackBatch {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::all_finite([("stamp", self.stamp)])?;
        validate::each("tracks", &self.tracks, |t| {
            validate::finite("position", &t.position)?;
            validate::finite("velocity", &t.velocity)?;
            validate::non_negative("radius", t.radius)
        })
    }
}

/// What a robot is doing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RobotMode {
    /// Waiting for a path.
    #[default]
    Idle,
    /// Following its global path.
    Following,
    /// A moving obstacle is inside the rolling window.
    EarlyWarning,
    /// Avoiding a predicted collision (Morphin).
    Avoiding,
    /// Stopped (blocked or stale input).
    Stopped,
    /// At its goal.
    Arrived,
    /// Giving way to a robot of higher priority in a crowd that made no progress (the
    /// deadlock breaker).
    Yielding,
}

impl RobotMode {
    /// The snake_case name used on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            RobotMode::Idle => "idle",
            RobotMode::Following => "following",
            RobotMode::EarlyWarning => "early_warning",
            RobotMode::Avoiding => "avoiding",
            RobotMode::Stopped => "stopped",
            RobotMode::Arrived => "arrived",
            RobotMode::Yielding => "yielding",
        }
    }
}

/// A robot's state (`fleet/<ns>/robots/<id>/state`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RobotState {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot's id.
    pub robot: String,
    /// Seconds on the fleet clock.
    pub stamp: f64,
    /// Position `[x, y]`.
    pub position: Point,
    /// Velocity `[vx, vy]`.
    pub velocity: Point,
    /// Heading, radians from the x axis.
    pub heading: f64,
    /// What it is doing.
    pub mode: RobotMode,
    /// Its footprint: the radius of the disc it occupies (0 when the sender does not say).
    #[serde(default)]
    pub radius: f64,
    /// While avoiding: the end `[x, y]` of the arc Morphin chose this tick, one horizon ahead
    /// (section III.B, step 5); `null` otherwise.
    #[serde(default)]
    pub arc: Option<Point>,
    /// The velocity `[vx, vy]` it wants: towards its path's next key point at cruise speed,
    /// or the way it gives way when yielding. `null` when it wants none (idle, arrived,
    /// stopped on stale input) or the sender does not say.
    #[serde(default)]
    pub intent: Option<Point>,
    /// Where it is going now `[x, y]`: its goal, or the next waypoint on the way to it; once
    /// its goal is over, the place it ended at. Robots that are stuck give way to the robot
    /// closer to where it is going (the deadlock breaker's priority). `null` when the sender
    /// does not say (then the scenario's goal stands for it).
    #[serde(default)]
    pub goal: Option<Point>,
}
message!(RobotState, "RobotState", RobotState::check_values);

impl RobotState {
    /// Robot `robot` at `position` at fleet time `stamp`, standing still, heading along x,
    /// following its path: a state to start from in code (set the other fields after).
    pub fn at(robot: &str, stamp: f64, position: Point) -> RobotState {
        RobotState {
            version: PROTOCOL_VERSION,
            robot: robot.to_owned(),
            stamp,
            position,
            velocity: [0.0, 0.0],
            heading: 0.0,
            mode: RobotMode::Following,
            radius: 0.0,
            arc: None,
            intent: None,
            goal: None,
        }
    }

    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.robot.is_empty(), "robot", || {
            "must not be empty".into()
        })?;
        validate::all_finite([("stamp", self.stamp), ("heading", self.heading)])?;
        validate::finite("position", &self.position)?;
        validate::finite("velocity", &self.velocity)?;
        validate::non_negative("radius", self.radius)?;
        if let Some(v) = &self.intent {
            validate::finite("intent", v)?;
        }
        if let Some(g) = &self.goal {
            validate::finite("goal", g)?;
        }
        match &self.arc {
            Some(end) => validate::finite("arc", end),
            None => Ok(()),
        }
    }
}

/// A velocity command for one robot's base (`fleet/<ns>/robots/<id>/cmd`), published by its
/// agent every tick: a body-frame twist, as a ROS `geometry_msgs/Twist`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct VelocityCommand {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// Seconds on the fleet clock: the time of the odometry it answers.
    pub stamp: f64,
    /// `[v_forward, v_left]`, units/s in the body frame (a unicycle's `v_left` is 0).
    pub linear: Point,
    /// Turn rate, rad/s counter-clockwise.
    pub angular: f64,
}
message!(
    VelocityCommand,
    "VelocityCommand",
    VelocityCommand::check_values
);

impl VelocityCommand {
    /// The command as a twist.
    pub fn twist(&self) -> Twist {
        Twist {
            forward: self.linear[0],
            left: self.linear[1],
            angular: self.angular,
        }
    }

    /// Robot `robot`'s command `twist` at fleet time `stamp`.
    pub fn new(robot: &str, stamp: f64, twist: Twist) -> VelocityCommand {
        VelocityCommand {
            version: PROTOCOL_VERSION,
            robot: robot.to_owned(),
            stamp,
            linear: [twist.forward, twist.left],
            angular: twist.angular,
        }
    }

    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.robot.is_empty(), "robot", || {
            "must not be empty".into()
        })?;
        validate::all_finite([("stamp", self.stamp), ("angular", self.angular)])?;
        validate::finite("linear", &self.linear)
    }
}

/// Where one robot's base is and how it moves (`fleet/<ns>/robots/<id>/odom`), published by
/// whatever moves it (the simulator, a base driver): a pose in the scenario's map frame and a
/// body-frame twist, as a ROS `nav_msgs/Odometry`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Odometry {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// Seconds on the fleet clock.
    pub stamp: f64,
    /// `[x, y, heading]`: position and heading (radians from the x axis) in the map frame.
    pub pose: [f64; 3],
    /// `[v_forward, v_left]`, units/s in the body frame.
    pub linear: Point,
    /// Turn rate, rad/s counter-clockwise.
    pub angular: f64,
    /// σ (units) of the position's error, as the base's localisation estimates it (a ROS 2
    /// odometry's covariance); 0: exact, or not known.
    #[serde(default)]
    pub pose_sigma: f64,
}
message!(Odometry, "Odometry", Odometry::check_values);

impl Odometry {
    /// Robot `robot` at `pose` with `twist` at fleet time `stamp`.
    pub fn new(robot: &str, stamp: f64, pose: Pose, twist: Twist) -> Odometry {
        Odometry {
            version: PROTOCOL_VERSION,
            robot: robot.to_owned(),
            stamp,
            pose: [pose.x, pose.y, pose.heading],
            linear: [twist.forward, twist.left],
            angular: twist.angular,
            pose_sigma: 0.0,
        }
    }

    /// The same, its position's error of σ `sigma` (units).
    #[must_use]
    pub fn with_sigma(mut self, sigma: f64) -> Odometry {
        self.pose_sigma = sigma;
        self
    }

    /// Its pose.
    pub fn pose(&self) -> Pose {
        Pose {
            x: self.pose[0],
            y: self.pose[1],
            heading: self.pose[2],
        }
    }

    /// Its twist.
    pub fn twist(&self) -> Twist {
        Twist {
            forward: self.linear[0],
            left: self.linear[1],
            angular: self.angular,
        }
    }

    fn check_values(&self) -> Result<(), Invalid> {
        validate::ensure(!self.robot.is_empty(), "robot", || {
            "must not be empty".into()
        })?;
        validate::all_finite([("stamp", self.stamp), ("angular", self.angular)])?;
        validate::finite("pose", &self.pose)?;
        validate::non_negative("pose_sigma", self.pose_sigma)?;
        validate::finite("linear", &self.linear)
    }
}

/// A tick of the fleet clock (`fleet/<ns>/clock`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Clock {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The tick number.
    pub tick: u64,
    /// Seconds on the fleet clock.
    pub stamp: f64,
}
message!(Clock, "Clock", Clock::check_values);

impl Clock {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::all_finite([("stamp", self.stamp)])
    }
}

/// A moving obstacle as it really is (ground truth).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TruthObstacle {
    /// The scenario's id.
    pub id: String,
    /// Reference point `[x, y]`.
    pub position: Point,
    /// Velocity `[vx, vy]`.
    pub velocity: Point,
    /// Bounding radius.
    pub radius: f64,
}

/// A robot where it really is, when that is not where it says it is (ground truth under
/// `[realism]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct TruthRobot {
    /// The robot's id.
    pub id: String,
    /// Its true position `[x, y]`.
    pub position: Point,
}

/// A contact between a robot and another body, found by the physics engine.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Contact {
    /// Seconds on the fleet clock when it began.
    pub stamp: f64,
    /// The robot.
    pub robot: String,
    /// The other body: a moving obstacle's id, `robot:<id>`, or `obstacle:<index>` for a
    /// static obstacle of the scenario.
    pub other: String,
    /// The robot's position then.
    pub position: Point,
}

/// The simulator's ground truth (`fleet/<ns>/truth`), for evaluation and tests only.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GroundTruth {
    /// Protocol version.
    #[serde(default = "current_version")]
    pub version: u32,
    /// The tick.
    pub tick: u64,
    /// Seconds on the fleet clock.
    pub stamp: f64,
    /// Every moving obstacle.
    pub obstacles: Vec<TruthObstacle>,
    /// The contacts that began since the previous ground truth.
    pub contacts: Vec<Contact>,
    /// The robots' true positions, in id order, when `[realism]` makes the poses they report
    /// estimates; empty when they report their true poses.
    #[serde(default)]
    pub robots: Vec<TruthRobot>,
}
message!(GroundTruth, "GroundTruth", GroundTruth::check_values);

impl GroundTruth {
    fn check_values(&self) -> Result<(), Invalid> {
        validate::all_finite([("stamp", self.stamp)])?;
        validate::each("obstacles", &self.obstacles, |o| {
            validate::finite("position", &o.position)?;
            validate::finite("velocity", &o.velocity)
        })?;
        validate::each("contacts", &self.contacts, |c| {
            validate::finite("position", &c.position)
        })?;
        validate::each("robots", &self.robots, |r| {
            validate::finite("position", &r.position)
        })
    }
}
