//! The planner a user calls: the faithful optimizer, made dependable.
//!
//! The paper's method alone misses paths: local optima on the wrong side of an obstacle, narrow
//! gaps between two key points, and maps whose shortest path first moves away from the goal
//! (outside the monotone representation of eq. 1). [`plan`] therefore
//!
//! 1. finds the exact shortest path of the visibility graph ([`crate::visibility`]), which exists
//!    whenever any collision-free path does (up to the graph's corner margin);
//! 2. runs `restarts` independent optimizer runs spread over the cores, half of them with the
//!    graph's path (encoded as key points, when it is representable) in the harmony memory;
//! 3. tightens every collision-free candidate (shortcuts, then corner cutting) and returns the
//!    shortest, saying which stage produced it ([`Method`]).
//!
//! [`PlanMode::Raw`] is the faithful optimizer alone, one run, as the paper's tables use it.

use std::time::Instant;

use parry2d_f64::math::Vector;
use proto::{Algorithm, PlannerSettings};
use rayon::prelude::*;
use serde::Serialize;

use crate::Error;
use crate::optim::{self, CurvePoint, Params, RunOptions, RunResult};
use crate::path::PathModel;
use crate::visibility::{self, GraphOptions};
use crate::world::CollisionWorld;

pub use proto::msg::Method;

/// Whether to run the complete planner or the faithful optimizer alone.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlanMode {
    /// Visibility graph, seeded restarts and tightening.
    Complete,
    /// One run of the optimizer, as in the paper.
    Raw,
}

/// What to plan and how.
#[derive(Clone, Debug)]
pub struct PlanRequest {
    /// Start of the robot's centre.
    pub start: Vector,
    /// Goal of the robot's centre.
    pub goal: Vector,
    /// Algorithm, D, T, HMS, range, weights and restarts (the seed is `seed` below).
    pub settings: PlannerSettings,
    /// The run's seed.
    pub seed: u64,
    /// Complete or raw.
    pub mode: PlanMode,
    /// Record a convergence curve with this stride in evaluations (0: none).
    pub curve_stride: usize,
}

/// A planned path.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    /// The optimizer used.
    pub algorithm: Algorithm,
    /// Which stage produced `waypoints`.
    pub method: Method,
    /// The seed of the run.
    pub seed: u64,
    /// From start to goal.
    pub waypoints: Vec<[f64; 2]>,
    /// Length of `waypoints`.
    pub length: f64,
    /// Length of the optimizer's own best key-point path.
    pub length_raw: f64,
    /// f (eq. 6) of the optimizer's best.
    pub cost: f64,
    /// Whether `waypoints` is collision-free. Never true when any segment collides.
    pub feasible: bool,
    /// Iterations (harmony family) or generations (PSO, DE) per optimizer run.
    pub iterations: usize,
    /// Wall time of the plan.
    pub elapsed_ms: f64,
    /// The best run's convergence curve, when asked for.
    #[serde(skip)]
    pub curve: Vec<CurvePoint>,
}

impl Plan {
    /// The plan as the wire's [`PlanReply`](proto::msg::PlanReply) for `robot` (also a line of
    /// `planner plan`).
    pub fn into_reply(self, robot: &str) -> proto::msg::PlanReply {
        proto::msg::PlanReply {
            version: proto::msg::PROTOCOL_VERSION,
            robot: robot.to_owned(),
            algorithm: self.algorithm,
            method: self.method,
            seed: self.seed,
            waypoints: self.waypoints,
            length: self.length,
            length_raw: self.length_raw,
            cost: self.cost,
            feasible: self.feasible,
            iterations: self.iterations,
            elapsed_ms: self.elapsed_ms,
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

fn to_points(p: &[Vector]) -> Vec<[f64; 2]> {
    p.iter().map(|v| [v.x, v.y]).collect()
}

/// Plans a path from `request.start` to `request.goal` in `world`.
///
/// # Errors
/// [`Error::StartBlocked`] / [`Error::GoalBlocked`] when an end point is inside an inflated
/// obstacle or outside the bounds, [`Error::InvalidSettings`] for settings out of range. A map
/// with no collision-free path is not an error: the plan has `feasible: false`.
pub fn plan(world: &CollisionWorld, request: &PlanRequest) -> Result<Plan, Error> {
    let started = Instant::now();
    let s = &request.settings;
    s.validate()
        .map_err(|(field, reason)| Error::InvalidSettings { field, reason })?;
    let (start, goal) = (request.start, request.goal);
    if !(start.is_finite() && world.point_free(start)) {
        return Err(Error::StartBlocked {
            point: [start.x, start.y],
        });
    }
    if !(goal.is_finite() && world.point_free(goal)) {
        return Err(Error::GoalBlocked {
            point: [goal.x, goal.y],
        });
    }
    let model = PathModel::new(
        world,
        start,
        goal,
        s.key_points,
        (s.range[0], s.range[1]),
        (s.weights[0], s.weights[1]),
    );
    let params = Params::paper(s.algorithm);
    let run_one = |seed: u64, initial: &[Vec<f64>]| {
        let opts = RunOptions {
            iterations: s.iterations,
            population: s.population,
            seed,
            curve_stride: request.curve_stride,
            initial,
        };
        optim::run(&params, &model, &opts)
    };
    let finish = |best: &RunResult, method: Method, path: Vec<Vector>| {
        let raw = model.waypoints(&best.best);
        let feasible = path.windows(2).all(|w| world.segment_free(w[0], w[1]));
        Plan {
            algorithm: s.algorithm,
            method: if feasible { method } else { Method::Infeasible },
            seed: request.seed,
            length: PathModel::length(&path),
            waypoints: to_points(&path),
            length_raw: PathModel::length(&raw),
            cost: best.best_f,
            feasible,
            iterations: best.iterations,
            elapsed_ms: started.elapsed().as_secs_f64() * 1e3,
            curve: best.curve.clone(),
        }
    };

    if request.mode == PlanMode::Raw {
        let best = run_one(request.seed, &[]);
        let path = model.waypoints(&best.best);
        return Ok(finish(&best, Method::Raw, path));
    }

    let graph = visibility::shortest_path(world, start, goal, GraphOptions::default());
    let seed_vector: Vec<Vec<f64>> = graph
        .as_deref()
        .and_then(|p| model.encode(p))
        .into_iter()
        .collect();
    let runs: Vec<RunResult> = (0..s.restarts as u64)
        .into_par_iter()
        .map(|i| {
            let initial: &[Vec<f64>] = if i % 2 == 0 { &seed_vector } else { &[] };
            run_one(derive_seed(request.seed, i), initial)
        })
        .collect();
    // The best run by f; ties go to the lower index, so the result does not depend on threads.
    let best = runs
        .iter()
        .reduce(|a, b| if b.best_f < a.best_f { b } else { a })
        .ok_or(Error::InvalidSettings {
            field: "restarts",
            reason: "must be at least 1".into(),
        })?;
    let mut candidates: Vec<(Method, Vec<Vector>)> = Vec::new();
    for run in &runs {
        let path = model.waypoints(&run.best);
        if path.windows(2).all(|w| world.segment_free(w[0], w[1])) {
            candidates.push((Method::Optimizer, visibility::tighten(world, &path)));
        }
    }
    if let Some(g) = graph {
        candidates.push((Method::VisibilityGraph, visibility::tighten(world, &g)));
    }
    let chosen = candidates.into_iter().reduce(|a, b| {
        if PathModel::length(&b.1) < PathModel::length(&a.1) {
            b
        } else {
            a
        }
    });
    Ok(match chosen {
        Some((method, path)) => finish(best, method, path),
        None => finish(best, Method::Infeasible, model.waypoints(&best.best)),
    })
}

/// The reference shortest path: the visibility graph with circles circumscribed by 256-gons,
/// tightened. Its length is within 0.01 % of the exact shortest path.
pub fn reference_shortest(
    world: &CollisionWorld,
    start: Vector,
    goal: Vector,
) -> Option<Vec<Vector>> {
    let p = visibility::shortest_path(world, start, goal, GraphOptions { circle_sides: 256 })?;
    Some(visibility::tighten(world, &p))
}
