//! The planner service: answers `fleet/<ns>/planner/plan` queries with plans.
//!
//! The queries come from the transport's [`PlanServer`], decoded by the encoding they carry
//! and with their values already checked, and are answered in that encoding. What the service
//! checks is what only it knows (its map, its caps) and is cheap, on the async side; planning
//! runs on a dedicated pool of `workers` threads, never on the reactor. At most `workers + queue` requests are in flight: past that a request gets an
//! `overloaded` error at once instead of timing out silently. Every bad input gets an error
//! reply with a stable code, is counted and logged, and the service keeps serving.
//!
//! The work of one request is bounded: its inline map by [`PlanLimits`] (`too_large`, before
//! any shape is built), its iterations by `max_iterations` (`budget_exceeded`), and its planning
//! time by `deadline`, counted from when a worker takes it up (`deadline_exceeded`: the graph
//! search and the optimizer runs stop, and the worker is free for the next request).

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use map::world::Placement;
use map::{CollisionWorld, ObstacleShape, Vector, to_vector};
use proto::keys::Role;
use proto::msg::{
    ErrorCode, PROTOCOL_VERSION, Plan, PlanError, PlanExchange, PlanLimits, PlanRequest,
};
use proto::{PlannerSettings, Scenario};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{debug, info, warn};
use transport::{Bus, MessagePublisher, PlanCall, PlanServer, TransportError};

use crate::plan::{self, PlanMode, PlanOptions};

/// The default planning time of one request.
pub const DEFAULT_DEADLINE: Duration = Duration::from_secs(10);

/// Settings of the service.
#[derive(Clone, Debug)]
pub struct ServiceConfig {
    /// The map (world bounds and static obstacles) and the planner defaults.
    pub scenario: Scenario,
    /// Planning threads (default: the cores).
    pub workers: usize,
    /// Requests that may wait for a worker before `overloaded` is answered.
    pub queue: usize,
    /// The largest iteration budget a request may ask for.
    pub max_iterations: usize,
    /// The most inline obstacles and polygon vertices a request may carry.
    pub limits: PlanLimits,
    /// The longest a worker plans one request.
    pub deadline: Duration,
    /// This instance's id in its liveliness token.
    pub id: String,
}

/// Requests that may wait for each worker before `overloaded` is answered. A complete plan
/// takes a few milliseconds, so a full queue is a fraction of a second of waiting, far less
/// than the 30 s an agent waits; robots that replan together (a fleet of hundreds) wait in it
/// rather than back off while the workers idle (`planner bench service --clients 200`: 43
/// plans per second with a queue of 4 per worker, all of the service's speed with this one).
pub const QUEUE_PER_WORKER: usize = 64;

impl ServiceConfig {
    /// Defaults for `scenario`: one worker per core, a queue of [`QUEUE_PER_WORKER`] per
    /// worker, budgets up to 100 000 iterations, [`PlanLimits::default`], 10 s of planning
    /// per request (a robot agent waits 30 s for its plan).
    pub fn new(scenario: Scenario) -> Self {
        let workers = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        ServiceConfig {
            scenario,
            workers,
            queue: QUEUE_PER_WORKER * workers,
            max_iterations: 100_000,
            limits: PlanLimits::default(),
            deadline: DEFAULT_DEADLINE,
            id: format!("planner-{}", std::process::id()),
        }
    }
}

/// Counters of the service, readable while it runs.
#[derive(Debug, Default)]
pub struct ServiceStats {
    /// Plans answered.
    pub served: AtomicU64,
    /// Requests answered with an error (overloaded ones included).
    pub rejected: AtomicU64,
    /// Requests answered `overloaded`.
    pub overloaded: AtomicU64,
}

/// Errors that stop the service.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    /// The transport failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The worker pool could not be built.
    #[error("cannot start the worker pool: {0}")]
    Pool(String),
}

/// A validated request, ready for a worker.
struct Job {
    /// The static obstacles (the service's, or the request's own).
    shapes: Arc<Vec<ObstacleShape>>,
    /// The service's map grid and where its rectangles are in `shapes`.
    grid: Option<(Arc<map::grid::BlockedGrid>, std::ops::Range<usize>)>,
    bounds: (Vector, Vector),
    radius: f64,
    clearance: f64,
    start: Vector,
    goal: Vector,
    options: PlanOptions,
    robot: String,
    deadline: Duration,
}

impl Job {
    fn run(mut self) -> Result<Plan, PlanError> {
        // A deadline too far to represent is none.
        self.options.deadline = Instant::now().checked_add(self.deadline);
        let world_for = |margin: f64| {
            world_of(
                self.bounds,
                &self.shapes,
                self.grid.as_ref(),
                self.radius + margin,
            )
        };
        let planned = plan::plan_with_clearance(
            world_for,
            self.clearance,
            self.start,
            self.goal,
            &self.options,
        );
        match planned {
            Ok(p) if p.plan.feasible => Ok(p.for_robot(&self.robot)),
            Ok(plan::Planned { plan: p, .. }) => Err(PlanError::new(
                ErrorCode::NoFeasiblePath,
                format!(
                    "no collision-free path from {:?} to {:?} (best attempt {:.3} long collides)",
                    p.waypoints.first(),
                    p.waypoints.last(),
                    p.length
                ),
            )),
            Err(e @ crate::Error::DeadlineExceeded { .. }) => Err(PlanError::new(
                ErrorCode::DeadlineExceeded,
                format!("{e} (this service's deadline is {:?})", self.deadline),
            )),
            Err(e) => Err(PlanError::new(ErrorCode::Internal, e.to_string())),
        }
    }
}

struct Shared {
    scenario: Scenario,
    /// The scenario's obstacles, built once.
    shapes: Arc<Vec<ObstacleShape>>,
    max_iterations: usize,
    deadline: Duration,
}

impl Shared {
    /// Resolves a (decoded, checked) request against the service's map and caps; the error
    /// is the reply to send.
    fn prepare(&self, r: PlanRequest) -> Result<Job, PlanError> {
        let invalid = |m: String| PlanError::new(ErrorCode::InvalidRequest, m);
        let algorithm = r
            .algorithm()
            .map_err(|e| PlanError::new(ErrorCode::UnknownAlgorithm, e.to_string()))?;
        let radius = r.radius.unwrap_or(0.0);
        let clearance = r.clearance.unwrap_or(self.scenario.planner.clearance);
        let mut settings: PlannerSettings = self.scenario.planner.clone();
        if let Some(a) = algorithm {
            settings.algorithm = a;
        }
        if let Some(t) = r.iterations {
            if t > self.max_iterations {
                return Err(PlanError::new(
                    ErrorCode::BudgetExceeded,
                    format!(
                        "{t} iterations exceed this service's cap of {}",
                        self.max_iterations
                    ),
                ));
            }
            settings.iterations = t;
        }
        settings.check().map_err(|e| invalid(e.to_string()))?;
        // Shapes are checked when the request was decoded.
        let (mut shapes, grid) = match &r.obstacles {
            None => (self.shapes.clone(), self.scenario.grid_part()),
            Some(o) => (
                Arc::new(o.iter().filter_map(proto::Obstacle::shape).collect()),
                None,
            ),
        };
        if let Some(extra) = r.extra_obstacles.as_deref().filter(|e| !e.is_empty()) {
            let mut all = shapes.to_vec();
            all.extend(extra.iter().filter_map(proto::Obstacle::shape));
            shapes = Arc::new(all);
        }
        let bounds = (self.scenario.world.min(), self.scenario.world.max());
        // Start and goal must be free for the radius; the clearance is kept where it can be.
        let world = world_of(bounds, &shapes, grid.as_ref(), radius);
        let (start, goal) = (to_vector(r.start), to_vector(r.goal));
        check_end(
            &world,
            "start",
            start,
            ErrorCode::StartOutOfBounds,
            ErrorCode::StartInObstacle,
        )?;
        check_end(
            &world,
            "goal",
            goal,
            ErrorCode::GoalOutOfBounds,
            ErrorCode::GoalInObstacle,
        )?;
        let raw = r.raw.unwrap_or(false);
        Ok(Job {
            shapes,
            grid,
            bounds,
            radius,
            clearance,
            start,
            goal,
            options: PlanOptions {
                seed: r.seed.unwrap_or(settings.seed),
                settings,
                mode: if raw {
                    PlanMode::Raw
                } else {
                    PlanMode::Complete
                },
                curve_stride: 0,
                deadline: None,
            },
            robot: r.robot,
            deadline: self.deadline,
        })
    }
}

/// The world of `shapes` in `bounds` for a robot of `radius`, with the map's grid when the
/// shapes hold its rectangles.
fn world_of(
    bounds: (Vector, Vector),
    shapes: &[ObstacleShape],
    grid: Option<&(Arc<map::grid::BlockedGrid>, std::ops::Range<usize>)>,
    radius: f64,
) -> CollisionWorld {
    let world = CollisionWorld::new(bounds.0, bounds.1, shapes.to_vec(), radius);
    match grid {
        Some((g, rects)) => world.with_grid(g.clone(), rects.clone()),
        None => world,
    }
}

fn check_end(
    world: &CollisionWorld,
    name: &str,
    p: Vector,
    out: ErrorCode,
    inside: ErrorCode,
) -> Result<(), PlanError> {
    match world.place(p) {
        Placement::Free => Ok(()),
        Placement::OutOfBounds => {
            let (lo, hi) = world.free_bounds();
            Err(PlanError::new(
                out,
                format!(
                    "{name} [{}, {}] is outside the world bounds [{}, {}, {}, {}] (shrunk by the robot radius)",
                    p.x, p.y, lo.x, lo.y, hi.x, hi.y
                ),
            ))
        }
        Placement::InObstacle(j) => Err(PlanError::new(
            inside,
            format!(
                "{name} [{}, {}] is inside obstacle {j} (inflated by the robot radius)",
                p.x, p.y
            ),
        )),
    }
}

/// Publishes a copy of each exchange on `fleet/<ns>/planner/exchanges`: requests are queries,
/// which no subscriber (a recorder, a monitor) sees.
struct Exchanges {
    publisher: MessagePublisher<PlanExchange>,
    planner: String,
}

impl Exchanges {
    async fn publish(&self, request: Option<PlanRequest>, reply: Result<&Plan, &PlanError>) {
        let exchange = PlanExchange {
            version: PROTOCOL_VERSION,
            planner: self.planner.clone(),
            request,
            plan: reply.ok().cloned(),
            error: reply.err().cloned(),
        };
        if let Err(e) = self.publisher.put(&exchange).await {
            warn!(cause = %e, "cannot publish the plan exchange");
        }
    }
}

/// Answers `call` with `error`, counted, logged and published.
async fn reject(
    call: PlanCall,
    error: &PlanError,
    stats: &ServiceStats,
    exchanges: &Exchanges,
    request: Option<PlanRequest>,
) {
    stats.rejected.fetch_add(1, Ordering::Relaxed);
    if error.error == ErrorCode::Overloaded {
        stats.overloaded.fetch_add(1, Ordering::Relaxed);
    }
    if error.error == ErrorCode::Overloaded {
        // Back-pressure, not a fault: many robots replanning at once meet it every second,
        // and the count is in the service's stats.
        debug!(cause = %error.message, "plan request answered overloaded");
    } else {
        warn!(code = %error.error, cause = %error.message, "plan request rejected");
    }
    if let Err(e) = call.reject(error).await {
        warn!(cause = %e, "cannot send an error reply");
    }
    exchanges.publish(request, Err(error)).await;
}

/// Plans `job` on the pool and answers `call`.
async fn answer(
    call: PlanCall,
    job: Job,
    pool: Arc<rayon::ThreadPool>,
    stats: Arc<ServiceStats>,
    exchanges: Arc<Exchanges>,
    request: Option<PlanRequest>,
) {
    let (tx, rx) = tokio::sync::oneshot::channel();
    pool.spawn(move || {
        let _ = tx.send(job.run());
    });
    let result = rx
        .await
        .unwrap_or_else(|_| Err(PlanError::new(ErrorCode::Internal, "the worker stopped")));
    match result {
        Ok(plan) => {
            match call.reply(&plan).await {
                Ok(()) => {
                    stats.served.fetch_add(1, Ordering::Relaxed);
                }
                Err(e) => warn!(cause = %e, "cannot send a plan reply"),
            }
            exchanges.publish(request, Ok(&plan)).await;
        }
        Err(error) => reject(call, &error, &stats, &exchanges, request).await,
    }
}

/// Serves plan requests until `shutdown` is cancelled.
///
/// # Errors
/// When the queryable, the liveliness token or the worker pool cannot be set up. Bad requests are
/// never errors of the service: they get error replies.
pub async fn run(
    config: ServiceConfig,
    bus: Arc<Bus>,
    shutdown: CancellationToken,
    stats: Arc<ServiceStats>,
) -> Result<(), ServiceError> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.workers.max(1))
        .thread_name(|i| format!("planner-worker-{i}"))
        .build()
        .map_err(|e| ServiceError::Pool(e.to_string()))?;
    let pool = Arc::new(pool);
    let server: PlanServer = bus.serve_plans(config.limits).await?;
    let token = bus.announce(Role::Planner, &config.id).await?;
    let exchanges = Arc::new(Exchanges {
        publisher: bus.publisher(&bus.keys().plan_exchanges()).await?,
        planner: config.id.clone(),
    });
    let shared = Arc::new(Shared {
        shapes: Arc::new(config.scenario.obstacle_shapes()),
        scenario: config.scenario,
        max_iterations: config.max_iterations,
        deadline: config.deadline,
    });
    let permits = Arc::new(Semaphore::new(config.workers.max(1) + config.queue));
    let tracker = TaskTracker::new();
    info!(
        key = %server.key(),
        workers = config.workers,
        queue = config.queue,
        deadline = ?config.deadline,
        max_obstacles = config.limits.max_obstacles,
        max_vertices = config.limits.max_vertices,
        "planner service ready"
    );
    loop {
        let (call, request) = tokio::select! {
            _ = shutdown.cancelled() => break,
            c = server.next() => match c {
                Some(c) => c,
                None => break,
            },
        };
        let logged = request.as_ref().ok().cloned();
        let job = match request.and_then(|r| shared.prepare(r)) {
            Ok(job) => job,
            Err(error) => {
                reject(call, &error, &stats, &exchanges, logged).await;
                continue;
            }
        };
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            let error = PlanError::new(
                ErrorCode::Overloaded,
                "the planner's queue is full; retry later",
            );
            reject(call, &error, &stats, &exchanges, logged).await;
            continue;
        };
        let (pool, stats, exchanges) = (pool.clone(), stats.clone(), exchanges.clone());
        tracker.spawn(async move {
            answer(call, job, pool, stats, exchanges, logged).await;
            drop(permit);
        });
    }
    info!("planner service stopping");
    tracker.close();
    if tokio::time::timeout(Duration::from_secs(5), tracker.wait())
        .await
        .is_err()
    {
        warn!("plans still running after 5 s; leaving them");
    }
    if let Err(e) = server.close().await {
        warn!(cause = %e, "undeclaring the queryable");
    }
    if let Err(e) = token.undeclare().await {
        warn!(cause = %e, "undeclaring the liveliness token");
    }
    Ok(())
}
