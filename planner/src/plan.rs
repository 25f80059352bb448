//! The planner a user calls: the faithful optimizer, made dependable.
//!
//! The paper's method alone misses paths: local optima on the wrong side of an obstacle, narrow
//! gaps between two key points, and maps whose shortest path first moves away from the goal
//! (outside the monotone representation of eq. 1). [`plan`] therefore
//!
//! 1. finds the exact shortest path of the visibility graph ([`crate::visibility`]), which exists
//!    whenever any collision-free path does (up to the graph's corner margin);
//! 2. runs `restarts` independent optimizer runs spread over the cores, half of them with the
//!    graph's path (encoded as key points, when it is representable) in the harmony memory,
//!    each on a thirty-sixth of the budget T when the graph found a path (they polish it: measured,
//!    the whole T bought no shorter plan) and on all of it when it did not;
//! 3. tightens every collision-free candidate (shortcuts, then corner cutting) and returns the
//!    shortest, saying which stage produced it ([`Method`]).
//!
//! [`PlanMode::Raw`] is the faithful optimizer alone, one run, as the paper's tables use it.
//!
//! [`plan_with_clearance`] keeps a margin from the static obstacles beyond the robot's radius:
//! it plans on the obstacles inflated by radius + clearance, and where start and goal are not
//! connected at that margin (a narrow gap, a start close to a wall), on the largest smaller one
//! that connects them ([`widest_margin`]: the passage's middle, as a costmap's inflation
//! would steer through it, not a taut line against its corner), down to the radius alone.
//! The plan's `min_clearance` says which.

use std::time::Instant;

use map::world::Placement;
use map::{CollisionWorld, Vector, to_point};
use proto::msg::{Method, PROTOCOL_VERSION, Plan};
use proto::{Invalid, PlannerSettings};
use rayon::prelude::*;

use crate::Error;
use crate::grid;
use crate::optim::{self, CurvePoint, Params, RunResult, RunSetup};
use crate::path::PathModel;
use crate::visibility::{self, GraphOptions};

/// Whether to run the complete planner or the faithful optimizer alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanMode {
    /// Visibility graph, seeded restarts and tightening.
    Complete,
    /// One run of the optimizer, as in the paper.
    Raw,
}

/// How to plan: the settings, the seed and the mode. Where from and where to are arguments
/// of [`plan`]; the request on the wire is [`proto::msg::PlanRequest`], which the service
/// resolves into these.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// Algorithm, D, T, HMS, range, weights and restarts (the seed is `seed` below).
    pub settings: PlannerSettings,
    /// The run's seed.
    pub seed: u64,
    /// Complete or raw.
    pub mode: PlanMode,
    /// Record a convergence curve with this stride in evaluations (0: none).
    pub curve_stride: usize,
    /// Give up, with [`Error::DeadlineExceeded`], past this instant; `None`: never.
    pub deadline: Option<Instant>,
}

impl PlanOptions {
    /// The complete planner with `settings` and `seed`, no curve.
    pub fn new(settings: PlannerSettings, seed: u64) -> PlanOptions {
        PlanOptions {
            settings,
            seed,
            mode: PlanMode::Complete,
            curve_stride: 0,
            deadline: None,
        }
    }
}

/// What [`plan`] found: the plan (the wire's [`Plan`], also a line of `planner plan`, with
/// an empty `robot` for the caller to fill) and the best run's convergence curve, when asked
/// for.
#[derive(Clone, Debug)]
pub struct Planned {
    /// The plan.
    pub plan: Plan,
    /// The best run's convergence curve (empty unless `curve_stride` > 0).
    pub curve: Vec<CurvePoint>,
}

impl Planned {
    /// The plan, for `robot`.
    pub fn for_robot(self, robot: &str) -> Plan {
        Plan {
            robot: robot.to_owned(),
            ..self.plan
        }
    }
}

/// SplitMix64: seeds of independent restarts derived from one seed.
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Plans a path from `start` to `goal` in `world`.
///
/// # Errors
/// [`Error::StartBlocked`] / [`Error::GoalBlocked`] when an end point is inside an inflated
/// obstacle or outside the bounds, [`Error::InvalidSettings`] for settings out of range,
/// [`Error::DeadlineExceeded`] when `request.deadline` passed before the plan was done (the
/// graph search and the optimizer runs stop soon after it). A map with no collision-free path
/// is not an error: the plan has `feasible: false`.
pub fn plan(
    world: &CollisionWorld,
    start: Vector,
    goal: Vector,
    request: &PlanOptions,
) -> Result<Planned, Error> {
    plan_on(world, start, goal, request, None)
}

/// How many halvings [`widest_margin`] takes between 0 and the clearance asked: the margin
/// it finds is within 1/32 of the clearance of the widest that connects start and goal.
const MARGIN_HALVINGS: usize = 5;

/// The largest margin in `[0, clearance]` at which `plan_at` finds a plan, with that plan:
/// `clearance` itself when it does there, else the widest found by halving the interval
/// [`MARGIN_HALVINGS`] times (a passage connects start and goal at every margin below its
/// own, so the test is monotone). `None` when none above 0 was found; 0 itself is the
/// caller's to try.
///
/// # Errors
/// The first of `plan_at`'s.
pub fn widest_margin<T>(
    clearance: f64,
    mut plan_at: impl FnMut(f64) -> Result<Option<T>, Error>,
) -> Result<Option<(f64, T)>, Error> {
    let c = if clearance.is_finite() {
        clearance.max(0.0)
    } else {
        0.0
    };
    if c == 0.0 {
        return Ok(None);
    }
    if let Some(found) = plan_at(c)? {
        return Ok(Some((c, found)));
    }
    let (mut lo, mut hi) = (0.0, c);
    let mut best = None;
    for _ in 0..MARGIN_HALVINGS {
        let mid = 0.5 * (lo + hi);
        match plan_at(mid)? {
            Some(found) => {
                best = Some((mid, found));
                lo = mid;
            }
            None => hi = mid,
        }
    }
    Ok(best)
}

/// Plans from `start` to `goal` keeping `clearance` from the static obstacles beyond the
/// robot's radius where the map allows. `world_for(m)` is the map with the obstacles inflated
/// by the radius + `m`. It plans at the widest margin ([`widest_margin`]) at which start and
/// goal are free and the visibility graph connects them. The plan's `min_clearance` is the
/// margin used; at 0 this is [`plan`] on the radius alone.
///
/// # Errors
/// Those of [`plan`], for the map inflated by the radius alone.
pub fn plan_with_clearance(
    world_for: impl Fn(f64) -> CollisionWorld,
    clearance: f64,
    start: Vector,
    goal: Vector,
    request: &PlanOptions,
) -> Result<Planned, Error> {
    let started = Instant::now();
    let base = world_for(0.0);
    if base.grid().is_some() {
        return grid_widest(&world_for, &base, clearance, start, goal, request);
    }
    let widest = widest_margin(clearance, |margin| {
        let world = world_for(margin);
        if world.place(start) != Placement::Free || world.place(goal) != Placement::Free {
            return Ok(None);
        }
        let graph = visibility::shortest_path(
            &world,
            start,
            goal,
            GraphOptions {
                deadline: request.deadline,
                ..GraphOptions::default()
            },
        );
        if optim::passed(request.deadline) {
            return Err(Error::DeadlineExceeded {
                elapsed: started.elapsed(),
            });
        }
        let Some(graph) = graph else { return Ok(None) };
        let planned = plan_on(&world, start, goal, request, Some(graph))?;
        Ok(planned.plan.feasible.then_some(planned))
    })?;
    // The time of the whole plan: the margins tried and their graphs too.
    let elapsed = |p: &mut Planned| p.plan.elapsed_ms = started.elapsed().as_secs_f64() * 1e3;
    if let Some((margin, mut planned)) = widest {
        planned.plan.min_clearance = Some(margin);
        elapsed(&mut planned);
        return Ok(planned);
    }
    let mut planned = plan(&base, start, goal, request)?;
    planned.plan.min_clearance = Some(0.0);
    elapsed(&mut planned);
    Ok(planned)
}

/// [`plan`], with the visibility graph's shortest path when the caller has it already.
fn plan_on(
    world: &CollisionWorld,
    start: Vector,
    goal: Vector,
    request: &PlanOptions,
    known_graph: Option<Vec<Vector>>,
) -> Result<Planned, Error> {
    let started = Instant::now();
    let s = &request.settings;
    s.check().map_err(Error::InvalidSettings)?;
    check_ends(world, start, goal)?;
    let model = PathModel::new(
        world,
        start,
        goal,
        s.key_points,
        (s.range[0], s.range[1]),
        (s.weights[0], s.weights[1]),
    );
    let params = Params::paper(s.algorithm);
    let run_one = |seed: u64, initial: &[Vec<f64>], iterations: usize| {
        let opts = RunSetup {
            iterations,
            population: s.population,
            seed,
            curve_stride: request.curve_stride,
            initial,
            deadline: request.deadline,
        };
        optim::run(&params, &model, &opts)
    };
    let finish = |best: &RunResult, method: Method, path: Vec<Vector>| {
        finished(world, &model, request, started, best, method, &path)
    };

    let expired = || {
        optim::passed(request.deadline).then(|| Error::DeadlineExceeded {
            elapsed: started.elapsed(),
        })
    };
    if request.mode == PlanMode::Raw {
        let best = run_one(request.seed, &[], s.iterations);
        if let Some(e) = expired() {
            return Err(e);
        }
        let path = model.waypoints(&best.best);
        return Ok(finish(&best, Method::Raw, path));
    }

    let graph = known_graph.or_else(|| {
        visibility::shortest_path(
            world,
            start,
            goal,
            GraphOptions {
                deadline: request.deadline,
                ..GraphOptions::default()
            },
        )
    });
    if world.grid().is_some()
        && let Some(g) = &graph
    {
        // A map's aisles are beyond the key-point model's reach (eq. 1 offsets the key points
        // from the start–goal line): the grid search's path, tightened, is the plan.
        return Ok(grid_plan(world, g, request, started));
    }
    let seed_vector: Vec<Vec<f64>> = graph
        .as_deref()
        .and_then(|p| model.encode(p))
        .into_iter()
        .collect();
    let iterations = restart_iterations(s.iterations, s.population, graph.is_some());
    let runs: Vec<RunResult> = (0..s.restarts as u64)
        .into_par_iter()
        .map(|i| {
            let initial: &[Vec<f64>] = if i % 2 == 0 { &seed_vector } else { &[] };
            run_one(derive_seed(request.seed, i), initial, iterations)
        })
        .collect();
    if let Some(e) = expired() {
        return Err(e);
    }
    // The best run by f; ties go to the lower index, so the result does not depend on threads.
    let best = runs
        .iter()
        .reduce(|a, b| if b.best_f < a.best_f { b } else { a })
        .ok_or_else(|| Error::InvalidSettings(Invalid::new("restarts", "must be at least 1")))?;
    Ok(match shortest_candidate(world, &model, &runs, graph) {
        Some((method, path)) => finish(best, method, path),
        None => finish(best, Method::Infeasible, model.waypoints(&best.best)),
    })
}

/// How much of the optimizer's budget T each restart of a complete plan is given when the
/// visibility graph has found a path: the restarts then polish it (half of them start from
/// it) and look for a shorter way round, and the tightening does the rest.
///
/// Measured before this budget was cut (docs/performance.md, `planner plan` on env1–env3,
/// 40 random worlds and a 100-robot scale world, 220 plans): the tightened plan at T/36 was
/// the length of the plan at T in every case (to 10⁻⁵), in a sixth of the time; at T/150 too.
/// Where the graph found nothing the optimizer is all there is: the restarts get the whole T.
const POLISH_SHARE: usize = 36;

/// Iterations of each restart of a complete plan: T, or T / [`POLISH_SHARE`] (at least the
/// population, which the harmony family needs to fill its memory) when the graph found a
/// path.
fn restart_iterations(iterations: usize, population: usize, graph_found: bool) -> usize {
    if graph_found {
        (iterations / POLISH_SHARE).max(population).min(iterations)
    } else {
        iterations
    }
}

/// Whether start and goal are free in `world`.
fn check_ends(world: &CollisionWorld, start: Vector, goal: Vector) -> Result<(), Error> {
    if world.place(start) != Placement::Free {
        return Err(Error::StartBlocked {
            point: to_point(start),
        });
    }
    if world.place(goal) != Placement::Free {
        return Err(Error::GoalBlocked {
            point: to_point(goal),
        });
    }
    Ok(())
}

/// The plan of `path`, found by `method` with `best` the optimizer's best run: infeasible
/// when a segment of it collides.
fn finished(
    world: &CollisionWorld,
    model: &PathModel<'_>,
    request: &PlanOptions,
    started: Instant,
    best: &RunResult,
    method: Method,
    path: &[Vector],
) -> Planned {
    let raw = model.waypoints(&best.best);
    let feasible = path.windows(2).all(|w| world.segment_free(w[0], w[1]));
    Planned {
        plan: Plan {
            version: PROTOCOL_VERSION,
            robot: String::new(),
            algorithm: request.settings.algorithm,
            method: if feasible { method } else { Method::Infeasible },
            seed: request.seed,
            length: PathModel::length(path),
            waypoints: path.iter().copied().map(to_point).collect(),
            length_raw: PathModel::length(&raw),
            cost: best.best_f,
            feasible,
            iterations: best.iterations,
            elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
            min_clearance: None,
        },
        curve: best.curve.clone(),
    }
}

/// The shortest of the tightened collision-free runs and the tightened graph path; on a tie
/// the first (runs in order, then the graph), so the result does not depend on threads.
fn shortest_candidate(
    world: &CollisionWorld,
    model: &PathModel<'_>,
    runs: &[RunResult],
    graph: Option<Vec<Vector>>,
) -> Option<(Method, Vec<Vector>)> {
    let mut candidates: Vec<(Method, Vec<Vector>)> = Vec::new();
    for run in runs {
        let path = model.waypoints(&run.best);
        if path.windows(2).all(|w| world.segment_free(w[0], w[1])) {
            candidates.push((Method::Optimizer, visibility::tighten(world, &path)));
        }
    }
    if let Some(g) = graph {
        candidates.push((Method::VisibilityGraph, visibility::tighten(world, &g)));
    }
    candidates.into_iter().reduce(|a, b| {
        if PathModel::length(&b.1) < PathModel::length(&a.1) {
            b
        } else {
            a
        }
    })
}

/// [`plan_with_clearance`] on a map's grid. At each margin tried, the lattice's nodes
/// keep radius + margin from the cells' centres, as a costmap inflated by that much would
/// (and at least the grid's [`grid::slack`]), and the path is pulled and tightened in the
/// world inflated by that less the slack, never less than the radius: the plan's
/// `min_clearance` is what it keeps from every blocked cell's box ([`path_keeps`]).
fn grid_widest(
    world_for: &impl Fn(f64) -> CollisionWorld,
    base: &CollisionWorld,
    clearance: f64,
    start: Vector,
    goal: Vector,
    request: &PlanOptions,
) -> Result<Planned, Error> {
    let started = Instant::now();
    let radius = base.radius();
    for (what, p) in [("start", start), ("goal", goal)] {
        if base.place(p) != Placement::Free {
            return Err(if what == "start" {
                Error::StartBlocked { point: to_point(p) }
            } else {
                Error::GoalBlocked { point: to_point(p) }
            });
        }
    }
    let grid = base.grid().map(|(g, _)| g);
    if let Some(grid) = grid {
        let widest = widest_margin(clearance, |margin| {
            let slack = grid::slack(grid, radius + margin);
            let kept = (margin - slack).max(0.0);
            let world = world_for(kept);
            let need = radius + kept + slack;
            let found = grid::shortest_path(&world, need, start, goal, request.deadline);
            if optim::passed(request.deadline) {
                return Err(Error::DeadlineExceeded {
                    elapsed: started.elapsed(),
                });
            }
            Ok(found.map(|found| (kept, grid_plan(&world, &found, request, started))))
        })?;
        if let Some((margin, (kept, mut planned))) = widest {
            planned.plan.min_clearance = Some(path_keeps(base, &planned.plan, kept, margin));
            return Ok(planned);
        }
    }
    let mut planned = grid_plan(base, &[start, goal], request, started);
    planned.plan.min_clearance = Some(0.0);
    Ok(planned)
}

/// What a plan on a grid keeps from every blocked cell's box beyond the radius: at least
/// `kept` (what its tightening was allowed), as much as its path really keeps, at most the
/// `margin` it was searched at.
fn path_keeps(base: &CollisionWorld, plan: &Plan, kept: f64, margin: f64) -> f64 {
    let path: Vec<Vector> = plan.waypoints.iter().copied().map(map::to_vector).collect();
    let along = base.path_clearance(&path) - base.radius();
    if along.is_finite() {
        along.clamp(kept, margin.max(kept))
    } else {
        margin
    }
}

/// The plan on a map's grid: `found` (the grid search's path) tightened, no optimizer run.
fn grid_plan(
    world: &CollisionWorld,
    found: &[Vector],
    request: &PlanOptions,
    started: Instant,
) -> Planned {
    let path = visibility::tighten(world, found);
    let feasible = path.windows(2).all(|w| world.segment_free(w[0], w[1]));
    let length = PathModel::length(&path);
    Planned {
        plan: Plan {
            version: PROTOCOL_VERSION,
            robot: String::new(),
            algorithm: request.settings.algorithm,
            method: if feasible {
                Method::GridSearch
            } else {
                Method::Infeasible
            },
            seed: request.seed,
            length,
            waypoints: path.iter().copied().map(to_point).collect(),
            length_raw: PathModel::length(found),
            // No optimizer ran: the path's length is what it would minimise (eq. 6 without
            // the collision term).
            cost: length,
            feasible,
            iterations: 0,
            elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
            min_clearance: None,
        },
        curve: Vec::new(),
    }
}

/// The reference shortest path: the visibility graph with circles circumscribed by 256-gons,
/// tightened. Its length is within 0.01 % of the exact shortest path.
pub fn reference_shortest(
    world: &CollisionWorld,
    start: Vector,
    goal: Vector,
) -> Option<Vec<Vector>> {
    let options = GraphOptions {
        circle_sides: 256,
        ..GraphOptions::default()
    };
    let p = visibility::shortest_path(world, start, goal, options)?;
    Some(visibility::tighten(world, &p))
}
