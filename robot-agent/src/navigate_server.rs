//! Nav2's `navigate_to_pose` action on every robot the agent drives (with `[ros2]` in the
//! scenario), in rmw_zenoh's format: `<robot ns>/navigate_to_pose/_action/{send_goal,
//! cancel_goal, get_result}` served, `_action/feedback` and `_action/status` published, under
//! the node `<robot ns>/fleet_navigator`. Whatever the robot's base, an action goal is a goal
//! of the fleet's own: the server calls the robot's `goal` and `cancel` queryables and
//! follows its `goal/status`, as any client of the fleet would ([`crate::navigate`] keeps
//! the books).
//!
//! The same node subscribes to `<robot ns>/goal_pose` (`geometry_msgs/msg/PoseStamped`,
//! frame `map`: what RViz's "2D Goal Pose" publishes in the robot's namespace): a pose there
//! is a goal of the fleet's own, which preempts an action goal as Nav2's navigator does.
//! Samples that are not such a pose (another type, no attachment, NaN, another frame) are
//! dropped and counted like bad requests.
//!
//! A request without a readable rmw_zenoh attachment, or whose body is not the service's
//! CDR, gets no answer (as from rmw_zenoh); it is counted in [`NavStats::dropped`] and the
//! first of each robot is logged.

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use proto::Robot;
use proto::mission::{CancelRequest, GoalAccepted, GoalRequest, GoalStatus};
use proto::msg::{Plan, RobotState};
use proto::ros2::action::{
    self, ActionNames, CancelGoalRequest, FeedbackMessage, GetResultRequest, GetResultResponse,
    GoalStatusArray, SendGoalRequest, SendGoalResponse, ServiceBody, ServiceInfo, Uuid,
};
use proto::ros2::convert::goal_of_pose;
use proto::ros2::msgs::{PoseStamped, Time};
use proto::ros2::{Attachment, Entity, EntityKind, Qos, RosType, graph};
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tracing::{debug, info, warn};
use transport::{
    Bus, CallError, Incoming, Ros2Inbox, Ros2Publisher, Ros2Request, Ros2Sample, Ros2Server,
    TransportError,
};

use crate::navigate::{Navigate, fleet_goal};

/// The server's node name, in each robot's namespace.
pub const NODE_NAME: &str = "fleet_navigator";

/// How long a call to the robot's own goal or cancel queryable may take.
const CALL_TIMEOUT: Duration = Duration::from_secs(5);

/// Feedback on the goal under way goes out at least this often (Nav2's navigator sends it
/// at its loop's rate; clients expect 1 Hz or more).
const FEEDBACK_EVERY: Duration = Duration::from_millis(500);

/// `get_result` requests waiting for their goal to end, at most (the oldest is answered
/// UNKNOWN past that).
const MAX_WAITING: usize = 64;

/// What the action servers of an agent counted.
#[derive(Debug, Default)]
pub struct NavStats {
    /// Goals sent (accepted, refused or rejected).
    pub goals: AtomicU64,
    /// Requests dropped unanswered: no or a bad attachment, not the service's CDR; and
    /// `goal_pose` samples that are no pose to go to.
    pub dropped: AtomicU64,
    /// Poses taken from `goal_pose` and sent as goals (accepted or refused by the fleet).
    pub goal_poses: AtomicU64,
}

/// Starts the action server of each of `robots` on `bus`, in ROS domain `domain`; node and
/// entity ids come from `ids` (shared with the agent's other ROS 2 entities). Each runs
/// until `stop`.
///
/// # Errors
/// A declaration on the bus fails.
pub async fn start(
    bus: &Arc<Bus>,
    domain: u32,
    robots: &[&Robot],
    ids: &AtomicU32,
    stop: &CancellationToken,
    stats: &Arc<NavStats>,
) -> Result<Vec<JoinHandle<()>>, TransportError> {
    let mut handles = Vec::new();
    for robot in robots {
        let server = Server::open(bus, domain, robot, ids).await?;
        handles.push(tokio::spawn(server.run(stop.clone(), stats.clone())));
    }
    if !robots.is_empty() {
        info!(robots = robots.len(), "navigate_to_pose served");
    }
    Ok(handles)
}

/// The three services of one robot's action, with their keys.
struct Services {
    send_goal: (Ros2Server, String),
    cancel_goal: (Ros2Server, String),
    get_result: (Ros2Server, String),
}

/// The `goal_pose` subscription: its samples and topic.
struct GoalPoses {
    inbox: Ros2Inbox,
    topic: String,
    _token: transport::LivelinessToken,
}

/// One robot's action server.
struct Server {
    robot: String,
    bus: Arc<Bus>,
    domain: u32,
    services: Services,
    goal_poses: GoalPoses,
    feedback: Ros2Publisher<FeedbackMessage>,
    status: Ros2Publisher<GoalStatusArray>,
    goal_status: transport::Inbox<GoalStatus>,
    states: transport::Inbox<RobotState>,
    paths: transport::Inbox<Plan>,
    _node: transport::LivelinessToken,
}

/// A `get_result` waiting for its goal to end.
struct Waiting {
    request: Ros2Request,
    attachment: Attachment,
    goal: Uuid,
}

impl Server {
    async fn open(
        bus: &Arc<Bus>,
        domain: u32,
        robot: &Robot,
        ids: &AtomicU32,
    ) -> Result<Server, TransportError> {
        let ns = robot.ros2_namespace();
        let node = crate::ros2_base::node_of(bus, domain, &ns, NODE_NAME, ids);
        let names = ActionNames::of(&format!("{ns}/navigate_to_pose"));
        let entity = |kind, topic: &str, info, qos| Entity {
            node: node.clone(),
            id: ids.fetch_add(1, Ordering::Relaxed),
            kind,
            topic: topic.to_owned(),
            info,
            qos,
        };
        let server = async |name: &str, info: ServiceInfo| {
            let e = entity(EntityKind::ServiceServer, name, info, Qos::DEFAULT);
            Ok::<_, TransportError>((bus.ros2_server(&e, 64).await?, e.key()))
        };
        let services = Services {
            send_goal: server(&names.send_goal, action::SEND_GOAL).await?,
            cancel_goal: server(&names.cancel_goal, action::CANCEL_GOAL).await?,
            get_result: server(&names.get_result, action::GET_RESULT).await?,
        };
        let feedback = entity(
            EntityKind::Publisher,
            &names.feedback,
            FeedbackMessage::INFO,
            Qos::DEFAULT,
        );
        let status = entity(
            EntityKind::Publisher,
            &names.status,
            GoalStatusArray::INFO,
            Qos::ACTION_STATUS,
        );
        let poses = entity(
            EntityKind::Subscription,
            &format!("{ns}/goal_pose"),
            PoseStamped::INFO,
            Qos::DEFAULT,
        );
        let (inbox, token) = bus
            .ros2_subscribe(&poses, &graph::topic_any_type(domain, &poses.topic), 16)
            .await?;
        let keys = bus.keys();
        Ok(Server {
            robot: robot.id.clone(),
            bus: bus.clone(),
            domain,
            services,
            goal_poses: GoalPoses {
                inbox,
                topic: poses.topic,
                _token: token,
            },
            feedback: bus.ros2_publisher(&feedback).await?,
            status: bus.ros2_publisher(&status).await?,
            goal_status: bus
                .subscribe(&keys.robot_goal_status(&robot.id)?, 64)
                .await?,
            states: bus.subscribe(&keys.robot_state(&robot.id)?, 16).await?,
            paths: bus.subscribe(&keys.robot_path(&robot.id)?, 16).await?,
            _node: bus.ros2_node(&node).await?,
        })
    }

    async fn run(mut self, stop: CancellationToken, stats: Arc<NavStats>) {
        let mut books = Books::default();
        let mut every = tokio::time::interval(FEEDBACK_EVERY);
        loop {
            let outcome = tokio::select! {
                _ = stop.cancelled() => break,
                Some(r) = self.services.send_goal.0.recv() => {
                    stats.goals.fetch_add(1, Ordering::Relaxed);
                    self.send_goal(&mut books, r).await
                }
                Some(r) = self.services.cancel_goal.0.recv() => self.cancel_goal(&mut books, r).await,
                Some(r) = self.services.get_result.0.recv() => self.get_result(&mut books, r).await,
                Some(sample) = self.goal_poses.inbox.recv() => self.goal_pose(&sample, &stats).await,
                Some(s) = self.goal_status.recv() => match s {
                    Incoming::Message { message, .. } => self.on_status(&mut books, message).await,
                    Incoming::Malformed { .. } => Ok(()),
                },
                Some(Incoming::Message { message, .. }) = self.states.recv() => {
                    books.now = books.now.max(message.stamp);
                    books.state = Some(message);
                    Ok(())
                }
                Some(Incoming::Message { .. }) = self.paths.recv() => {
                    books.paths += 1;
                    Ok(())
                }
                _ = every.tick() => self.publish(&books, true).await.map_err(Refusal::Bus),
            };
            match outcome {
                Ok(()) => {}
                Err(Refusal::Dropped(why)) => {
                    if stats.dropped.fetch_add(1, Ordering::Relaxed) == 0 {
                        warn!(robot = %self.robot, why, "navigate_to_pose request dropped (first of them)");
                    } else {
                        debug!(robot = %self.robot, why, "navigate_to_pose request dropped");
                    }
                }
                Err(Refusal::Bus(e)) => warn!(robot = %self.robot, error = %e, "navigate_to_pose"),
            }
        }
    }

    async fn send_goal(&self, books: &mut Books, r: Ros2Request) -> Result<(), Refusal> {
        let (request, attachment) = read::<SendGoalRequest>(&r)?;
        let now = books.now;
        let answer = |accepted: bool| SendGoalResponse {
            accepted,
            stamp: Time::from_seconds(now),
        };
        let goal = match fleet_goal(&request) {
            Ok(goal) => goal,
            Err(why) => {
                info!(robot = %self.robot, why, "navigate_to_pose goal rejected");
                return reply(&r, &self.services.send_goal.1, &answer(false), &attachment).await;
            }
        };
        match self.send(&goal).await? {
            Ok(a) => books.nav.accepted(request.goal_id, a.stamp, books.paths),
            Err(CallError::Rejected(e)) => {
                info!(robot = %self.robot, code = e.error.as_str(), message = %e.message, "navigate_to_pose goal aborted");
                books.nav.refused(request.goal_id, now, e.error, &e.message);
            }
            Err(e) => {
                warn!(robot = %self.robot, error = %e, "navigate_to_pose goal not taken");
                return reply(&r, &self.services.send_goal.1, &answer(false), &attachment).await;
            }
        }
        reply(&r, &self.services.send_goal.1, &answer(true), &attachment).await?;
        self.settle(books).await
    }

    /// Sends `goal` to the robot's own goal queryable; its answer.
    async fn send(&self, goal: &GoalRequest) -> Result<Result<GoalAccepted, CallError>, Refusal> {
        let key = self
            .bus
            .keys()
            .robot_goal(&self.robot)
            .map_err(TransportError::from)?;
        Ok(self.bus.call(&key, goal, CALL_TIMEOUT).await)
    }

    /// A pose on `goal_pose`: the robot's goal from now on (the fleet's refusal is logged).
    async fn goal_pose(&self, sample: &Ros2Sample, stats: &NavStats) -> Result<(), Refusal> {
        let dropped = |why: String| Refusal::Dropped(format!("{}: {why}", sample.key));
        let pose: PoseStamped = sample
            .message(self.domain, &self.goal_poses.topic)
            .map_err(|e| dropped(e.to_string()))?;
        let (place, heading) = goal_of_pose(&pose).map_err(dropped)?;
        stats.goal_poses.fetch_add(1, Ordering::Relaxed);
        let mut goal = GoalRequest::to(place, Vec::new());
        goal.heading = Some(heading);
        match self.send(&goal).await? {
            Ok(a) => {
                info!(robot = %self.robot, id = %a.id, x = place[0], y = place[1], "goal_pose: a goal")
            }
            Err(CallError::Rejected(e)) => {
                info!(robot = %self.robot, code = e.error.as_str(), message = %e.message, "goal_pose refused");
            }
            Err(e) => warn!(robot = %self.robot, error = %e, "goal_pose not taken"),
        }
        Ok(())
    }

    async fn cancel_goal(&self, books: &mut Books, r: Ros2Request) -> Result<(), Refusal> {
        let (request, attachment) = read::<CancelGoalRequest>(&r)?;
        let (response, ids) = books.nav.cancel(&request);
        let key = self
            .bus
            .keys()
            .robot_cancel(&self.robot)
            .map_err(TransportError::from)?;
        for id in ids {
            let cancel = CancelRequest {
                id: Some(id.to_text()),
                ..CancelRequest::default()
            };
            if let Err(e) = self
                .bus
                .call::<_, proto::mission::GoalStatus>(&key, &cancel, CALL_TIMEOUT)
                .await
            {
                debug!(robot = %self.robot, error = %e, "cancel of a goal that had ended");
            }
        }
        reply(&r, &self.services.cancel_goal.1, &response, &attachment).await?;
        self.publish(books, false).await.map_err(Refusal::Bus)
    }

    async fn get_result(&self, books: &mut Books, r: Ros2Request) -> Result<(), Refusal> {
        let (request, attachment) = read::<GetResultRequest>(&r)?;
        if let Some(result) = books.nav.result(&request.goal_id) {
            return reply(&r, &self.services.get_result.1, &result, &attachment).await;
        }
        if books.waiting.len() >= MAX_WAITING {
            let oldest = books.waiting.remove(0);
            let unknown = GetResultResponse::default();
            reply(
                &oldest.request,
                &self.services.get_result.1,
                &unknown,
                &oldest.attachment,
            )
            .await?;
        }
        books.waiting.push(Waiting {
            request: r,
            attachment,
            goal: request.goal_id,
        });
        Ok(())
    }

    async fn on_status(&self, books: &mut Books, s: GoalStatus) -> Result<(), Refusal> {
        books.now = books.now.max(s.stamp);
        let changed = books.nav.on_status(&s);
        if let Some(f) = books.feedback(&s, false) {
            self.feedback.put(&f).await.map_err(Refusal::Bus)?;
        }
        books.last = Some(s);
        if changed {
            self.settle(books).await?;
        }
        Ok(())
    }

    /// Answers the `get_result`s whose goals have ended and publishes the status list.
    async fn settle(&self, books: &mut Books) -> Result<(), Refusal> {
        let mut still = Vec::new();
        for w in std::mem::take(&mut books.waiting) {
            match books.nav.result(&w.goal) {
                Some(result) => {
                    reply(
                        &w.request,
                        &self.services.get_result.1,
                        &result,
                        &w.attachment,
                    )
                    .await?;
                }
                None => still.push(w),
            }
        }
        books.waiting = still;
        self.publish(books, false).await.map_err(Refusal::Bus)
    }

    /// The status list, and (every [`FEEDBACK_EVERY`]) the feedback of the goal under way again.
    async fn publish(&self, books: &Books, again: bool) -> Result<(), TransportError> {
        self.status.put(&books.nav.status_array()).await?;
        if again
            && let Some(s) = &books.last
            && let Some(f) = books.feedback(s, true)
        {
            self.feedback.put(&f).await?;
        }
        Ok(())
    }
}

/// What a robot's server knows between requests.
#[derive(Default)]
struct Books {
    nav: Navigate,
    waiting: Vec<Waiting>,
    last: Option<GoalStatus>,
    /// The robot's newest state.
    state: Option<RobotState>,
    paths: u64,
    /// The newest fleet time seen.
    now: f64,
}

impl Books {
    /// The feedback on the goal of status `s`; `newest`: at the robot's newest state
    /// (10 Hz) rather than at the status (1 Hz, and on changes): its pose and time.
    fn feedback(&self, s: &GoalStatus, newest: bool) -> Option<FeedbackMessage> {
        let mut s = s.clone();
        let state = self.state.as_ref();
        if newest && let Some(state) = state.filter(|st| st.stamp >= s.stamp) {
            s.stamp = state.stamp;
            s.position = state.position;
        }
        self.nav
            .feedback(&s, state.map_or(0.0, |st| st.heading), self.paths)
    }
}

/// Why a request got no answer, or what failed answering it.
enum Refusal {
    Dropped(String),
    Bus(TransportError),
}

impl From<TransportError> for Refusal {
    fn from(e: TransportError) -> Refusal {
        Refusal::Bus(e)
    }
}

/// A request's body and attachment, or why it is dropped.
fn read<T: ServiceBody>(r: &Ros2Request) -> Result<(T, Attachment), Refusal> {
    let attachment = r.attachment().ok_or_else(|| {
        Refusal::Dropped(format!("{}: no readable rmw_zenoh attachment", r.key()))
    })?;
    let body = action::decode_body::<T>(&r.payload())
        .map_err(|e| Refusal::Dropped(format!("{}: {e}", r.key())))?;
    Ok((body, attachment))
}

async fn reply<T: ServiceBody>(
    r: &Ros2Request,
    key: &str,
    body: &T,
    attachment: &Attachment,
) -> Result<(), Refusal> {
    let payload = action::encode_body(body).map_err(TransportError::from)?;
    r.reply(key, payload, attachment)
        .await
        .map_err(Refusal::Bus)
}
