//! The planner service: answers `fleet/<ns>/planner/plan` queries with plans.
//!
//! Requests are decoded by the encoding they carry and answered in it (JSON for a payload whose
//! encoding is not ours, so any client can read the error). Validation happens on the async
//! side and is cheap; planning runs on a dedicated pool of `workers` threads, never on the
//! reactor. At most `workers + queue` requests are in flight: past that a request gets an
//! `overloaded` error at once instead of timing out silently. Every bad input gets an error
//! reply with a stable code, is counted and logged, and the service keeps serving.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

use parry2d_f64::math::Vector;
use proto::codec::{self, CodecError, WireEncoding};
use proto::keys::Role;
use proto::msg::{ErrorCode, PlanError, PlanRequest};
use proto::scenario::{obstacle_shapes, to_vector};
use proto::transport::{Bus, TransportError};
use proto::{PlannerSettings, Scenario};
use tokio::sync::Semaphore;
use tokio_util::sync::CancellationToken;
use tokio_util::task::TaskTracker;
use tracing::{info, warn};
use zenoh::query::Query;

use crate::plan::{self, PlanMode};
use crate::world::CollisionWorld;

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
    /// This instance's id in its liveliness token.
    pub id: String,
}

impl ServiceConfig {
    /// Defaults for `scenario`: one worker per core, a queue of 4 per worker, budgets up to
    /// 100 000 iterations.
    pub fn new(scenario: Scenario) -> Self {
        let workers = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        ServiceConfig {
            scenario,
            workers,
            queue: 4 * workers,
            max_iterations: 100_000,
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
    /// The queryable could not be declared.
    #[error("cannot declare the queryable on {key}: {reason}")]
    Queryable {
        /// The key.
        key: String,
        /// Why.
        reason: String,
    },
}

/// A validated request, ready for a worker.
struct Job {
    world: Arc<CollisionWorld>,
    request: plan::PlanRequest,
    robot: String,
}

impl Job {
    fn run(self) -> Result<proto::msg::PlanReply, PlanError> {
        match plan::plan(&self.world, &self.request) {
            Ok(p) if p.feasible => Ok(p.into_reply(&self.robot)),
            Ok(p) => Err(PlanError::new(
                ErrorCode::NoFeasiblePath,
                format!(
                    "no collision-free path from {:?} to {:?} (best attempt {:.3} long collides)",
                    p.waypoints.first(),
                    p.waypoints.last(),
                    p.length
                ),
            )),
            Err(e) => Err(PlanError::new(ErrorCode::Internal, e.to_string())),
        }
    }
}

struct Shared {
    scenario: Scenario,
    /// The map for a point robot, built once.
    world0: Arc<CollisionWorld>,
    max_iterations: usize,
}

impl Shared {
    /// Checks a request; the error is the reply to send.
    fn prepare(&self, r: PlanRequest) -> Result<Job, PlanError> {
        let invalid = |m: String| PlanError::new(ErrorCode::InvalidRequest, m);
        let algorithm = r
            .algorithm()
            .map_err(|e| PlanError::new(ErrorCode::UnknownAlgorithm, e.to_string()))?;
        for (name, p) in [("start", r.start), ("goal", r.goal)] {
            if !p.iter().all(|v| v.is_finite()) {
                return Err(invalid(format!("{name} {p:?} is not a finite point")));
            }
        }
        let radius = r.radius.unwrap_or(0.0);
        if !(radius.is_finite() && radius >= 0.0) {
            return Err(invalid(format!(
                "radius {radius} must be a finite number >= 0"
            )));
        }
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
        settings
            .validate()
            .map_err(|(field, reason)| invalid(format!("{field}: {reason}")))?;
        let world = match (&r.obstacles, radius > 0.0) {
            (None, false) => self.world0.clone(),
            (obstacles, _) => {
                let shapes = match obstacles {
                    Some(o) => obstacle_shapes(o)
                        .map_err(|(f, reason)| invalid(format!("{f}: {reason}")))?,
                    None => self.scenario.obstacle_shapes(),
                };
                let w = &self.scenario.world;
                Arc::new(CollisionWorld::new(w.min(), w.max(), shapes, radius))
            }
        };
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
            world,
            request: plan::PlanRequest {
                start,
                goal,
                seed: r.seed.unwrap_or(settings.seed),
                settings,
                mode: if raw {
                    PlanMode::Raw
                } else {
                    PlanMode::Complete
                },
                curve_stride: 0,
            },
            robot: r.robot,
        })
    }
}

fn check_end(
    world: &CollisionWorld,
    name: &str,
    p: Vector,
    out: ErrorCode,
    inside: ErrorCode,
) -> Result<(), PlanError> {
    if !world.in_bounds(p) {
        let (lo, hi) = world.free_bounds();
        return Err(PlanError::new(
            out,
            format!(
                "{name} [{}, {}] is outside the world bounds [{}, {}, {}, {}] (shrunk by the robot radius)",
                p.x, p.y, lo.x, lo.y, hi.x, hi.y
            ),
        ));
    }
    if !world.point_free(p) {
        return Err(PlanError::new(
            inside,
            format!(
                "{name} [{}, {}] is inside an obstacle (inflated by the robot radius)",
                p.x, p.y
            ),
        ));
    }
    Ok(())
}

fn code_of(e: &CodecError) -> ErrorCode {
    match e {
        CodecError::UnsupportedEncoding(_) => ErrorCode::UnsupportedEncoding,
        CodecError::UnsupportedVersion { .. } => ErrorCode::UnsupportedVersion,
        CodecError::Malformed { .. } | CodecError::Encode { .. } => ErrorCode::InvalidRequest,
    }
}

async fn reply_error(
    query: &Query,
    encoding: WireEncoding,
    error: &PlanError,
    stats: &ServiceStats,
) {
    stats.rejected.fetch_add(1, Ordering::Relaxed);
    if error.error == ErrorCode::Overloaded {
        stats.overloaded.fetch_add(1, Ordering::Relaxed);
    }
    warn!(code = %error.error, cause = %error.message, "plan request rejected");
    match codec::encode(error, encoding) {
        Ok(bytes) => {
            if let Err(e) = query.reply_err(bytes).encoding(encoding.zenoh()).await {
                warn!(cause = %e, "cannot send an error reply");
            }
        }
        Err(e) => warn!(cause = %e, "cannot encode an error reply"),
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
    let key = bus.keys().plan();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.workers.max(1))
        .thread_name(|i| format!("planner-worker-{i}"))
        .build()
        .map_err(|e| ServiceError::Pool(e.to_string()))?;
    let pool = Arc::new(pool);
    let queryable =
        bus.session()
            .declare_queryable(&key)
            .await
            .map_err(|e| ServiceError::Queryable {
                key: key.clone(),
                reason: e.to_string(),
            })?;
    let token = bus.announce(Role::Planner, &config.id).await?;
    let shared = Arc::new(Shared {
        world0: Arc::new(CollisionWorld::from_scenario(&config.scenario, 0.0)),
        scenario: config.scenario,
        max_iterations: config.max_iterations,
    });
    let permits = Arc::new(Semaphore::new(config.workers.max(1) + config.queue));
    let tracker = TaskTracker::new();
    info!(%key, workers = config.workers, queue = config.queue, "planner service ready");
    loop {
        let query = tokio::select! {
            _ = shutdown.cancelled() => break,
            q = queryable.recv_async() => match q {
                Ok(q) => q,
                Err(_) => break,
            },
        };
        // Decode by the encoding the request carries; answer in it (JSON if it is not ours).
        let marked = query.encoding().cloned().unwrap_or_default();
        let encoding = WireEncoding::from_zenoh(&marked).unwrap_or(WireEncoding::Json);
        let bytes = query
            .payload()
            .map(|p| p.to_bytes().into_owned())
            .unwrap_or_default();
        let job = match codec::decode_marked::<PlanRequest>(&bytes, &marked) {
            Ok((request, _)) => shared.prepare(request),
            Err(e) => Err(PlanError::new(code_of(&e), e.to_string())),
        };
        let job = match job {
            Ok(job) => job,
            Err(error) => {
                reply_error(&query, encoding, &error, &stats).await;
                continue;
            }
        };
        let Ok(permit) = permits.clone().try_acquire_owned() else {
            let error = PlanError::new(
                ErrorCode::Overloaded,
                "the planner's queue is full; retry later",
            );
            reply_error(&query, encoding, &error, &stats).await;
            continue;
        };
        let (pool, stats, key) = (pool.clone(), stats.clone(), key.clone());
        tracker.spawn(async move {
            let (tx, rx) = tokio::sync::oneshot::channel();
            pool.spawn(move || {
                let _ = tx.send(job.run());
            });
            let result = rx
                .await
                .unwrap_or_else(|_| Err(PlanError::new(ErrorCode::Internal, "the worker stopped")));
            drop(permit);
            match result.and_then(|reply| {
                codec::encode(&reply, encoding)
                    .map_err(|e| PlanError::new(ErrorCode::Internal, e.to_string()))
            }) {
                Ok(bytes) => {
                    stats.served.fetch_add(1, Ordering::Relaxed);
                    if let Err(e) = query.reply(key, bytes).encoding(encoding.zenoh()).await {
                        warn!(cause = %e, "cannot send a plan reply");
                    }
                }
                Err(error) => reply_error(&query, encoding, &error, &stats).await,
            }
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
    if let Err(e) = queryable.undeclare().await {
        warn!(cause = %e, "undeclaring the queryable");
    }
    if let Err(e) = token.undeclare().await {
        warn!(cause = %e, "undeclaring the liveliness token");
    }
    Ok(())
}
