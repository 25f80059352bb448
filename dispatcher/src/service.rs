//! The dispatcher on the bus.
//!
//! - `fleet/<ns>/tasks` (queryable): a [`TaskRequest`], checked (`invalid_request` naming the
//!   field, `too_large`, `unknown_robot`, `goal_out_of_bounds` and `goal_in_obstacle` for a
//!   place no allowed robot may stand on, `unreachable` for places not connected, or that no
//!   allowed robot can reach), stored, then answered with its id ([`TaskAccepted`]);
//! - `fleet/<ns>/tasks/cancel` (queryable): a [`TaskCancel`], answered with the task's status
//!   (`unknown_task` for no such task); a task under way has its robot's goal canceled;
//! - `fleet/<ns>/tasks/list` (queryable): a [`TaskListRequest`], answered with a [`TaskList`];
//! - `fleet/<ns>/tasks/<id>` (publication): a task's [`TaskStatus`] on every change.
//!
//! It follows every robot's goal status (`fleet/<ns>/robots/*/goal/status`), the agents'
//! liveliness and the clock; it gives the queued tasks to the free robots
//! ([`Queue::assignments`]) as soon as a change allows it (and every quarter of a second),
//! storing each change before it sends the goal
//! (`fleet/<ns>/robots/<id>/goal`, id `<task>-a<attempt>`). Goals are sent from tasks of
//! their own, so that a slow planner holds up no request. A robot whose agent has been gone
//! for [`AGENT_GONE`] gives its task back to the queue.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use map::CollisionWorld;
use proto::keys::Role;
use proto::mission::{
    CancelRequest, GoalAccepted, GoalRequest, GoalStatus, StatusRequest, TaskAccepted, TaskCancel,
    TaskList, TaskListRequest, TaskRequest, TaskStatus,
};
use proto::msg::{ErrorCode, PROTOCOL_VERSION, PlanError};
use proto::scenario::PlaceError;
use proto::{Point, Scenario};
use tokio::sync::mpsc;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use transport::{AliveWatch, Bus, Call, CallError, Inbox, Incoming, Liveliness, Service};

use crate::DispatchError;
use crate::queue::{Queue, Robot, Task};
use crate::store::Store;
use crate::ways::Ways;

/// How long a robot's agent may be gone before its task goes back to the queue (wall time:
/// a supervised agent is back well within it, resuming the goal).
pub const AGENT_GONE: Duration = Duration::from_secs(20);

/// How long a robot that did not take a goal is left out of the assignments.
const COOLDOWN: Duration = Duration::from_secs(5);

/// How long after a change the tasks are given out: a burst of submissions or of robots
/// coming free is assigned together (optimally), not one by one.
const BATCH: Duration = Duration::from_millis(20);

/// How long a robot's agent may take to accept a goal (it plans every leg first).
const GOAL_TIMEOUT: Duration = Duration::from_secs(30);

/// What a dispatcher runs.
#[derive(Clone, Debug)]
pub struct DispatchConfig {
    /// The scenario (validated): its robots and its map.
    pub scenario: Scenario,
    /// The task database.
    pub store: PathBuf,
}

/// Counters of a run, readable while it goes.
#[derive(Debug, Default)]
pub struct DispatchStats {
    /// Tasks accepted.
    pub accepted: AtomicU64,
    /// Requests refused (any of the three queryables).
    pub refused: AtomicU64,
    /// Goals sent to robots.
    pub assigned: AtomicU64,
    /// Tasks that succeeded.
    pub succeeded: AtomicU64,
    /// Tasks that failed.
    pub failed: AtomicU64,
    /// Tasks reloaded from the store at start.
    pub reloaded: AtomicU64,
}

/// The outcome of a goal sent for a task.
struct Sent {
    task: String,
    goal: String,
    robot: String,
    result: Result<GoalAccepted, CallError>,
}

/// The ways from free robots to queued tasks' first places, each robot's kept while it
/// stands within [`KnownWays::MOVED`] of where they were measured: an assignment round
/// then costs a Dijkstra only for a task that is new or a robot that moved.
#[derive(Default)]
struct KnownWays {
    by_robot: HashMap<String, (Point, HashMap<String, Option<f64>>)>,
}

impl KnownWays {
    /// How far a robot may move before its ways are measured again.
    const MOVED: f64 = 0.05;

    /// Forgets the robots that are no longer free or moved, and the tasks no longer queued.
    fn keep(&mut self, free: &[(String, Point)], queue: &Queue) {
        self.by_robot.retain(|id, (at, tasks)| {
            let stands = free
                .iter()
                .any(|(f, p)| f == id && (p[0] - at[0]).hypot(p[1] - at[1]) <= KnownWays::MOVED);
            tasks.retain(|task, _| queue.is_waiting(task));
            stands
        });
    }

    /// The way from robot `id` at `at` to `task`, known or measured by `measure`.
    fn get_or(
        &mut self,
        id: &str,
        at: Point,
        task: &str,
        measure: impl FnOnce() -> Option<f64>,
    ) -> Option<f64> {
        let (_, tasks) = self
            .by_robot
            .entry(id.to_owned())
            .or_insert_with(|| (at, HashMap::new()));
        if let Some(way) = tasks.get(task) {
            return *way;
        }
        let way = measure();
        tasks.insert(task.to_owned(), way);
        way
    }
}

/// The dispatcher's state.
struct Dispatcher {
    bus: Arc<Bus>,
    scenario: Scenario,
    store: Store,
    queue: Queue,
    robots: BTreeMap<String, Robot>,
    ids: Vec<String>,
    /// The free cells for each robot radius (by its bits), made when first needed.
    ways: HashMap<u64, Ways>,
    /// The ways from the free robots to the queued tasks, while they stand.
    known_ways: KnownWays,
    /// The map for each robot radius, for checking places.
    worlds: HashMap<u64, CollisionWorld>,
    /// Robots whose agent went away, since when.
    gone: HashMap<String, Instant>,
    /// Robots left out of the assignments until then.
    cooldown: HashMap<String, Instant>,
    /// The latest fleet time.
    now: f64,
    sent_tx: mpsc::UnboundedSender<Sent>,
    stats: Arc<DispatchStats>,
}

/// What the dispatcher listens to.
struct Inputs {
    submit: Service<TaskRequest>,
    cancel: Service<TaskCancel>,
    list: Service<TaskListRequest>,
    statuses: Inbox<GoalStatus>,
    clock: Inbox<proto::msg::Clock>,
    agents: AliveWatch,
    sent: mpsc::UnboundedReceiver<Sent>,
}

/// Runs the dispatcher until shutdown or the bus closes.
///
/// # Errors
/// [`DispatchError`] when the store cannot be opened or the bus fails.
pub async fn run(
    config: DispatchConfig,
    bus: Arc<Bus>,
    shutdown: CancellationToken,
    stats: Arc<DispatchStats>,
) -> Result<(), DispatchError> {
    let store = Store::open(&config.store)?;
    let (tasks, bad) = store.tasks()?;
    for b in &bad {
        warn!(store = %store.file().display(), problem = %b, "an unreadable task record");
    }
    stats.reloaded.store(tasks.len() as u64, Ordering::Relaxed);
    let keys = bus.keys().clone();
    let robots = config.scenario.robots.iter().map(|r| r.id.as_str());
    let status_keys = keys
        .for_robots(robots, proto::keys::Keys::robot_goal_status)
        .map_err(transport::TransportError::from)?;
    let (sent_tx, sent) = mpsc::unbounded_channel();
    let inputs = Inputs {
        submit: bus.serve(&keys.tasks(), TaskRequest::exceeds).await?,
        cancel: bus.serve(&keys.task_cancel(), |_| None).await?,
        list: bus.serve(&keys.task_list(), |_| None).await?,
        statuses: bus
            .subscribe_among(&keys.all_goal_statuses(), &status_keys, 65_536)
            .await?,
        clock: bus.subscribe(&keys.clock(), 1024).await?,
        agents: bus.watch_alive(Role::Agent).await?,
        sent,
    };
    let ids: Vec<String> = config
        .scenario
        .robots
        .iter()
        .map(|r| r.id.clone())
        .collect();
    let mut d = Dispatcher {
        robots: ids
            .iter()
            .map(|id| {
                (
                    id.clone(),
                    Robot {
                        status: None,
                        alive: false,
                    },
                )
            })
            .collect(),
        ids,
        bus: bus.clone(),
        scenario: config.scenario,
        store,
        queue: Queue::with(tasks),
        ways: HashMap::new(),
        known_ways: KnownWays::default(),
        worlds: HashMap::new(),
        gone: HashMap::new(),
        cooldown: HashMap::new(),
        now: 0.0,
        sent_tx,
        stats,
    };
    d.ask_statuses().await;
    let _token = bus.announce(Role::Dispatcher, "dispatcher").await?;
    info!(tasks = d.queue.all().count(), store = %d.store.file().display(), "dispatcher running");
    d.serve(inputs, shutdown).await?;
    info!("dispatcher stopped");
    Ok(())
}

impl Dispatcher {
    /// Answers and follows until shutdown or the bus closes. Tasks are given out
    /// [`BATCH`] after a change that may allow it (a task accepted, a robot free, a goal not
    /// taken), so that a burst is assigned at once and no robot waits for a round; the
    /// quarter-second round catches the rest (cooldowns ending, agents gone).
    async fn serve(
        &mut self,
        mut inputs: Inputs,
        shutdown: CancellationToken,
    ) -> Result<(), DispatchError> {
        let mut round = tokio::time::interval(Duration::from_millis(250));
        round.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let mut soon: Option<tokio::time::Instant> = None;
        loop {
            let wake = soon;
            let mut changed = false;
            tokio::select! {
                _ = shutdown.cancelled() => break,
                c = inputs.submit.next() => match c {
                    Some((call, request)) => {
                        self.submit(call, request).await?;
                        changed = true;
                    }
                    None => break,
                },
                c = inputs.cancel.next() => match c {
                    Some((call, request)) => self.cancel(call, request).await?,
                    None => break,
                },
                c = inputs.list.next() => match c {
                    Some((call, request)) => self.list(call, request).await?,
                    None => break,
                },
                s = inputs.statuses.recv() => match s {
                    Some(Incoming::Message { message, .. }) => changed = self.status(message).await?,
                    Some(Incoming::Malformed { key, error }) => warn!(%key, %error, "refused a goal status"),
                    None => break,
                },
                c = inputs.clock.recv() => match c {
                    Some(Incoming::Message { message, .. }) => self.now = self.now.max(message.stamp),
                    Some(Incoming::Malformed { .. }) => {}
                    None => break,
                },
                a = inputs.agents.recv() => match a {
                    Some(change) => self.agent(change),
                    None => break,
                },
                Some(sent) = inputs.sent.recv() => changed = self.sent(sent).await?,
                _ = tokio::time::sleep_until(wake.unwrap_or_else(tokio::time::Instant::now)), if wake.is_some() => {
                    soon = None;
                    self.assign().await?;
                }
                _ = round.tick() => {
                    self.agents_gone().await?;
                    self.assign().await?;
                }
            }
            if changed && soon.is_none() {
                soon = Some(tokio::time::Instant::now() + BATCH);
            }
        }
        Ok(())
    }

    /// Every robot's goal status now, so that a dispatcher (re)started mid-run knows at once
    /// which robots are free and which hold its tasks.
    async fn ask_statuses(&mut self) {
        let key = self.bus.keys().all_goal_statuses();
        let request = StatusRequest::default();
        if let Ok(replies) = self
            .bus
            .call_all::<_, GoalStatus>(&key, &request, Duration::from_secs(2))
            .await
        {
            for (_, reply) in replies {
                if let Ok(status) = reply
                    && let Some(r) = self.robots.get_mut(&status.robot)
                {
                    r.status = Some(status);
                }
            }
        }
    }

    /// Stores and publishes `task`.
    async fn save(&self, task: &Task) -> Result<(), DispatchError> {
        self.store.put(task)?;
        self.publish(&task.status).await;
        Ok(())
    }

    async fn publish(&self, status: &TaskStatus) {
        let key = self.bus.keys().task_status(&status.id);
        // JSON whatever the bus's encoding: any client reads it.
        let encoding = proto::codec::WireEncoding::Json;
        match proto::codec::encode(status, encoding) {
            Ok(bytes) => {
                if let Err(e) = self
                    .bus
                    .put_raw(&key, bytes, transport::wire::encoding(encoding))
                    .await
                {
                    warn!(%key, error = %e, "could not publish a task status");
                }
            }
            Err(e) => warn!(%key, error = %e, "could not encode a task status"),
        }
    }

    async fn refuse(&self, call: Call, error: PlanError) -> Result<(), DispatchError> {
        self.stats.refused.fetch_add(1, Ordering::Relaxed);
        warn!(key = %call.key(), code = %error.error, message = %error.message, "refused a request");
        call.reject(&error).await?;
        Ok(())
    }

    /// A new task: checked, stored, answered with its id.
    async fn submit(
        &mut self,
        call: Call,
        request: Result<TaskRequest, PlanError>,
    ) -> Result<(), DispatchError> {
        let request = match request.and_then(|r| self.check(&r).map(|()| r)) {
            Ok(r) => r,
            Err(e) => return self.refuse(call, e).await,
        };
        let task = self.queue.submit(&request, self.now).clone();
        // Written before it is acknowledged: a dispatcher killed now still has it.
        self.store.put(&task)?;
        self.stats.accepted.fetch_add(1, Ordering::Relaxed);
        info!(task = %task.status.id, places = task.status.places.len(), priority = task.status.priority, "task accepted");
        call.reply(&TaskAccepted {
            version: PROTOCOL_VERSION,
            id: task.status.id.clone(),
        })
        .await?;
        self.publish(&task.status).await;
        Ok(())
    }

    /// The robots a task may be done by.
    fn allowed<'a>(&'a self, request: &'a TaskRequest) -> Vec<&'a proto::Robot> {
        self.scenario
            .robots
            .iter()
            .filter(|r| request.robots.is_empty() || request.robots.contains(&r.id))
            .collect()
    }

    fn world(&mut self, radius: f64) -> &CollisionWorld {
        let scenario = &self.scenario;
        self.worlds
            .entry(radius.to_bits())
            .or_insert_with(|| scenario.collision_world(radius))
    }

    fn ways_for(&mut self, radius: f64) -> &Ways {
        let scenario = &self.scenario;
        self.ways
            .entry(radius.to_bits())
            .or_insert_with(|| Ways::new(scenario, radius))
    }

    /// Checks a task's robots and places; the error names the field.
    fn check(&mut self, request: &TaskRequest) -> Result<(), PlanError> {
        for (i, r) in request.robots.iter().enumerate() {
            if self.scenario.robot(r).is_none() {
                return Err(PlanError::new(
                    ErrorCode::UnknownRobot,
                    format!("robots[{i}]: the fleet has no robot `{r}`"),
                ));
            }
        }
        let radii: Vec<(String, f64, Point)> = self
            .allowed(request)
            .iter()
            .map(|r| (r.id.clone(), r.radius, r.start))
            .collect();
        let smallest = radii.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
        let bits = smallest.to_bits();
        self.world(smallest);
        self.ways_for(smallest);
        let (world, ways) = (&self.worlds[&bits], &self.ways[&bits]);
        for (i, p) in request.places.iter().enumerate() {
            if let Err(e) = self.scenario.place_on(world, *p) {
                let code = match e {
                    PlaceError::OutOfBounds(_) => ErrorCode::GoalOutOfBounds,
                    PlaceError::InObstacle(_) => ErrorCode::GoalInObstacle,
                };
                return Err(PlanError::new(code, format!("places[{i}]: {e}")));
            }
        }
        for (i, pair) in request.places.windows(2).enumerate() {
            if !ways.connected(pair[0], pair[1]) {
                return Err(PlanError::new(
                    ErrorCode::Unreachable,
                    format!("places[{}]: no way there from places[{i}]", i + 1),
                ));
            }
        }
        let first = request.places[0];
        if !ways.reaches(first) {
            return Err(PlanError::new(
                ErrorCode::Unreachable,
                "places[0]: no free cell near it".to_owned(),
            ));
        }
        let reached = radii.iter().any(|(id, _, start)| {
            let at = self.position(id).unwrap_or(*start);
            ways.connected(at, first)
        });
        if !reached {
            return Err(PlanError::new(
                ErrorCode::Unreachable,
                "places[0]: no robot allowed to do the task can reach it".to_owned(),
            ));
        }
        Ok(())
    }

    /// Where robot `id` is, by its latest goal status.
    fn position(&self, id: &str) -> Option<Point> {
        self.robots.get(id)?.status.as_ref().map(|s| s.position)
    }

    /// Cancels a task.
    async fn cancel(
        &mut self,
        call: Call,
        request: Result<TaskCancel, PlanError>,
    ) -> Result<(), DispatchError> {
        let request = match request {
            Ok(r) => r,
            Err(e) => return self.refuse(call, e).await,
        };
        let Some((task, goal)) = self.queue.cancel(&request.id, self.now) else {
            let e = PlanError::new(ErrorCode::UnknownTask, format!("no task `{}`", request.id));
            return self.refuse(call, e).await;
        };
        self.save(&task).await?;
        if let Some((robot, goal)) = goal {
            info!(task = %task.status.id, %robot, "task canceled; canceling its goal");
            let bus = self.bus.clone();
            tokio::spawn(async move {
                let Ok(key) = bus.keys().robot_cancel(&robot) else {
                    return;
                };
                let cancel = CancelRequest {
                    version: PROTOCOL_VERSION,
                    id: Some(goal),
                };
                if let Err(e) = bus.call::<_, GoalStatus>(&key, &cancel, GOAL_TIMEOUT).await {
                    warn!(%robot, error = %e, "could not cancel a task's goal");
                }
            });
        }
        call.reply(&task.status).await?;
        Ok(())
    }

    /// Lists the tasks.
    async fn list(
        &mut self,
        call: Call,
        request: Result<TaskListRequest, PlanError>,
    ) -> Result<(), DispatchError> {
        let request = match request {
            Ok(r) => r,
            Err(e) => return self.refuse(call, e).await,
        };
        let tasks = self
            .queue
            .all()
            .filter(|t| request.id.as_ref().is_none_or(|id| *id == t.status.id))
            .filter(|t| !request.open || !t.status.state.is_final())
            .map(|t| t.status.clone())
            .collect();
        call.reply(&TaskList {
            version: PROTOCOL_VERSION,
            tasks,
        })
        .await?;
        Ok(())
    }

    /// A robot's goal status.
    /// A robot's goal status; whether it may free a robot or a task for the assignments.
    async fn status(&mut self, status: GoalStatus) -> Result<bool, DispatchError> {
        let Some(robot) = self.robots.get_mut(&status.robot) else {
            return Ok(false);
        };
        if robot
            .status
            .as_ref()
            .is_some_and(|s| s.stamp > status.stamp)
        {
            return Ok(false);
        }
        let came_free = status.state.is_final()
            && robot
                .status
                .as_ref()
                .is_none_or(|s| !s.state.is_final() || s.id != status.id);
        robot.status = Some(status.clone());
        let mut changed = came_free;
        if let Some(task) = self
            .queue
            .on_status(&status, &self.ids, self.now.max(status.stamp))
        {
            self.note_end(&task);
            self.save(&task).await?;
            changed = true;
        }
        Ok(changed)
    }

    fn note_end(&self, task: &Task) {
        use proto::mission::TaskState;
        match task.status.state {
            TaskState::Succeeded => {
                self.stats.succeeded.fetch_add(1, Ordering::Relaxed);
                info!(task = %task.status.id, robot = ?task.status.robot, "task succeeded");
            }
            TaskState::Failed => {
                self.stats.failed.fetch_add(1, Ordering::Relaxed);
                warn!(task = %task.status.id, reason = ?task.status.reason, "task failed");
            }
            TaskState::Queued => {
                info!(task = %task.status.id, reason = ?task.status.reason, "task back in the queue");
            }
            _ => {}
        }
    }

    /// An agent came or went.
    fn agent(&mut self, change: Liveliness) {
        match change {
            Liveliness::Up(id) => {
                self.gone.remove(&id);
                if let Some(r) = self.robots.get_mut(&id) {
                    r.alive = true;
                }
            }
            Liveliness::Down(id) => {
                if let Some(r) = self.robots.get_mut(&id) {
                    r.alive = false;
                    self.gone.insert(id, Instant::now());
                }
            }
        }
    }

    /// The tasks of robots whose agents have been gone for [`AGENT_GONE`] go back.
    async fn agents_gone(&mut self) -> Result<(), DispatchError> {
        let long: Vec<String> = self
            .gone
            .iter()
            .filter(|(_, since)| since.elapsed() >= AGENT_GONE)
            .map(|(id, _)| id.clone())
            .collect();
        for id in long {
            self.gone.remove(&id);
            let Some(task) = self.queue.held_by(&id).map(|t| t.status.id.clone()) else {
                continue;
            };
            let why = format!("the agent of its robot {id} is gone");
            if let Some(task) = self
                .queue
                .requeue(&task, why, None, &self.ids, self.now)
                .cloned()
            {
                self.note_end(&task);
                self.save(&task).await?;
            }
        }
        Ok(())
    }

    /// The robots free to take a task, with where they are.
    fn free(&self) -> Vec<(String, Point)> {
        let now = Instant::now();
        self.robots
            .iter()
            .filter(|(id, r)| {
                r.alive
                    && r.status.as_ref().is_some_and(|s| s.state.is_final())
                    && self.queue.held_by(id).is_none()
                    && self.cooldown.get(*id).is_none_or(|until| *until <= now)
            })
            .filter_map(|(id, r)| Some((id.clone(), r.status.as_ref()?.position)))
            .collect()
    }

    /// Gives queued tasks to free robots and sends their goals.
    async fn assign(&mut self) -> Result<(), DispatchError> {
        let free = self.free();
        self.known_ways.keep(&free, &self.queue);
        if free.is_empty() || !self.queue.has_waiting() {
            return Ok(());
        }
        let radii: HashMap<String, f64> = self
            .scenario
            .robots
            .iter()
            .map(|r| (r.id.clone(), r.radius))
            .collect();
        for (id, _) in &free {
            self.ways_for(radii.get(id).copied().unwrap_or(0.0));
        }
        let decided = {
            let (ways, known) = (&self.ways, &mut self.known_ways);
            // A task's field (from its first place, per robot radius) is made when a way to
            // it is first needed and not known: ways on the grid are the same both ways, so
            // one field serves every free robot (many free robots and a new task: one
            // Dijkstra, not one per robot).
            let mut fields: HashMap<(String, u64), Option<crate::ways::Field<'_>>> = HashMap::new();
            self.queue.assignments(&free, |(id, at), task| {
                known.get_or(id, *at, &task.status.id, || {
                    let r = radii.get(id).copied().unwrap_or(0.0).to_bits();
                    fields
                        .entry((task.status.id.clone(), r))
                        .or_insert_with(|| ways.get(&r).and_then(|w| w.from(task.status.places[0])))
                        .as_ref()?
                        .to(*at)
                })
            })
        };
        for a in decided {
            let Some(task) = self
                .queue
                .assign(&a.task, &a.robot, a.way, self.now)
                .cloned()
            else {
                continue;
            };
            // Stored before the goal goes: a dispatcher killed in between finds the task
            // assigned, and the robot's status tells whether the goal got there.
            self.save(&task).await?;
            self.stats.assigned.fetch_add(1, Ordering::Relaxed);
            info!(task = %a.task, robot = %a.robot, way = a.way, attempt = task.status.attempts, "task assigned");
            self.send(&task, &a.robot);
        }
        Ok(())
    }

    /// Sends `task`'s places to `robot` as its goal, from a task of its own.
    fn send(&self, task: &Task, robot: &str) {
        let places = &task.status.places;
        let mut goal = GoalRequest::to(
            places[places.len() - 1],
            places[..places.len() - 1].to_vec(),
        );
        goal.id = Some(task.goal_id());
        let (bus, tx) = (self.bus.clone(), self.sent_tx.clone());
        let (task, robot) = (task.status.id.clone(), robot.to_owned());
        tokio::spawn(async move {
            let result = match bus.keys().robot_goal(&robot) {
                Ok(key) => bus.call(&key, &goal, GOAL_TIMEOUT).await,
                Err(e) => Err(CallError::Transport(e.into())),
            };
            let _ = tx.send(Sent {
                task,
                goal: goal.id.unwrap_or_default(),
                robot,
                result,
            });
        });
    }

    /// What came of a goal sent; whether its task went back to the queue.
    async fn sent(&mut self, sent: Sent) -> Result<bool, DispatchError> {
        let current = self
            .queue
            .get(&sent.task)
            .is_some_and(|t| t.goal_id() == sent.goal && !t.status.state.is_final());
        if !current {
            return Ok(false);
        }
        self.queue.answered(&sent.task);
        let changed = match sent.result {
            Ok(accepted) => self.queue.accepted(&sent.task, accepted.stamp).cloned(),
            Err(e) => {
                self.cooldown
                    .insert(sent.robot.clone(), Instant::now() + COOLDOWN);
                let refused = match &e {
                    CallError::Rejected(r)
                        if matches!(
                            r.error,
                            ErrorCode::Unreachable
                                | ErrorCode::GoalInObstacle
                                | ErrorCode::GoalOutOfBounds
                        ) =>
                    {
                        Some(sent.robot.as_str())
                    }
                    _ => None,
                };
                let why = format!("robot {} did not take its goal: {e}", sent.robot);
                self.queue
                    .requeue(&sent.task, why, refused, &self.ids, self.now)
                    .cloned()
            }
        };
        let requeued = changed
            .as_ref()
            .is_some_and(|t| t.status.state == proto::mission::TaskState::Queued);
        if let Some(task) = changed {
            self.note_end(&task);
            self.save(&task).await?;
        }
        Ok(requeued)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_ways_are_measured_once_and_forgotten_when_the_robot_moves() {
        let mut queue = Queue::default();
        let task = queue
            .submit(&TaskRequest::to(vec![[5.0, 5.0]]), 0.0)
            .status
            .id
            .clone();
        let mut known = KnownWays::default();
        let mut measured = 0;
        for _ in 0..3 {
            let way = known.get_or("r1", [0.0, 0.0], &task, || {
                measured += 1;
                Some(7.0)
            });
            assert_eq!(way, Some(7.0));
        }
        assert_eq!(measured, 1, "measured once while it stands");
        // Standing within the tolerance keeps it; moving forgets it.
        known.keep(&[("r1".to_owned(), [0.01, 0.0])], &queue);
        assert!(known.by_robot["r1"].1.contains_key(&task));
        known.keep(&[("r1".to_owned(), [1.0, 0.0])], &queue);
        assert!(known.by_robot.is_empty());
        // A task given out is forgotten too.
        known.get_or("r1", [1.0, 0.0], &task, || Some(6.0));
        queue.assign(&task, "r1", 6.0, 1.0);
        known.keep(&[("r1".to_owned(), [1.0, 0.0])], &queue);
        assert!(known.by_robot["r1"].1.is_empty());
    }
}
