//! The paper's experiments: Table 1 (benchmark functions) and Tables 2–3 (static path
//! planning), plus the complete planner's quality against the exact shortest path.
//!
//! Runs are independent and seeded (`seed + run`), so they are spread over the cores with rayon
//! and the tables do not depend on the number of threads.

use std::time::Instant;

use map::{CollisionWorld, Vector};
use proto::{Algorithm, PlannerSettings, Scenario};
use rayon::prelude::*;
use serde::Serialize;

use crate::Error;
use crate::functions::Function;
use crate::optim::{self, CurvePoint, IsahsParams, Params, RunSetup};
use crate::path::PathModel;
use crate::plan::{self, PlanOptions};

/// Best, mean and standard deviation of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Stats {
    /// Smallest value.
    pub best: f64,
    /// Arithmetic mean.
    pub mean: f64,
    /// Population standard deviation.
    pub std: f64,
}

impl Stats {
    /// The statistics of `values` (NaN for an empty sample).
    pub fn of(values: &[f64]) -> Stats {
        let n = values.len() as f64;
        let best = values.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        if values.is_empty() {
            Stats {
                best: f64::NAN,
                mean: f64::NAN,
                std: f64::NAN,
            }
        } else {
            Stats {
                best,
                mean,
                std: var.sqrt(),
            }
        }
    }
}

/// The `q` quantile (0..=1) of `sorted` by the nearest rank; NaN when it is empty.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted
        .get(((sorted.len() as f64 - 1.0) * q).round() as usize)
        .copied()
        .unwrap_or(f64::NAN)
}

/// The optimizer parameters of an experiment: the paper's, with a choice of ISAHS's eq. (12).
pub fn params_for(algorithm: Algorithm, isahs: &IsahsParams) -> Params {
    match algorithm {
        Algorithm::Isahs => Params::Isahs(isahs.clone()),
        other => Params::paper(other),
    }
}

/// Settings of the Table 1 reproduction.
#[derive(Clone, Debug)]
pub struct FunctionBench {
    /// D (10).
    pub dim: usize,
    /// Independent runs (30).
    pub runs: usize,
    /// T of the harmony family (90 000); PSO and DE get T / population generations.
    pub iterations: usize,
    /// Population / HMS (60).
    pub population: usize,
    /// Seed of run 0.
    pub seed: u64,
    /// ISAHS's parameters (the eq. 12 reading).
    pub isahs: IsahsParams,
}

impl Default for FunctionBench {
    fn default() -> Self {
        FunctionBench {
            dim: 10,
            runs: 30,
            iterations: 90_000,
            population: 60,
            seed: 1,
            isahs: IsahsParams::default(),
        }
    }
}

/// One row of Table 1.
#[derive(Clone, Debug, Serialize)]
pub struct FunctionRow {
    /// `f1`…`f10`.
    pub function: String,
    /// The function's name.
    pub name: &'static str,
    /// The optimizer.
    pub algorithm: Algorithm,
    /// Runs.
    pub runs: usize,
    /// Best final value.
    pub best: f64,
    /// Mean final value.
    pub mean: f64,
    /// Standard deviation of the final values.
    pub std: f64,
}

/// Runs Table 1 for `functions` × `algorithms`.
pub fn bench_functions(
    cfg: &FunctionBench,
    functions: &[Function],
    algorithms: &[Algorithm],
) -> Vec<FunctionRow> {
    let jobs: Vec<(Function, Algorithm, usize)> = functions
        .iter()
        .flat_map(|f| {
            algorithms
                .iter()
                .flat_map(move |a| (0..cfg.runs).map(move |r| (*f, *a, r)))
        })
        .collect();
    let finals: Vec<f64> = jobs
        .par_iter()
        .map(|(f, a, r)| {
            let objective = f.objective(cfg.dim);
            let opts = RunSetup {
                iterations: cfg.iterations,
                population: cfg.population,
                seed: cfg.seed + *r as u64,
                curve_stride: 0,
                initial: &[],
                deadline: None,
            };
            optim::run(&params_for(*a, &cfg.isahs), &objective, &opts).best_f
        })
        .collect();
    finals
        .chunks(cfg.runs.max(1))
        .zip(jobs.chunks(cfg.runs.max(1)))
        .map(|(values, job)| {
            let (f, a, _) = job[0];
            let s = Stats::of(values);
            FunctionRow {
                function: f.code(),
                name: f.name(),
                algorithm: a,
                runs: values.len(),
                best: s.best,
                mean: s.mean,
                std: s.std,
            }
        })
        .collect()
}

/// Settings of the Tables 2–3 reproduction.
#[derive(Clone, Debug)]
pub struct PathBench {
    /// Independent runs per environment and algorithm (30).
    pub runs: usize,
    /// D, T, HMS, range and weights (the paper's: 20, 9000, 60, [−100, 100], (0.9, 0.1)).
    pub settings: PlannerSettings,
    /// Seed of run 0.
    pub seed: u64,
    /// ISAHS's parameters.
    pub isahs: IsahsParams,
    /// Also run the complete planner and compare it with the exact shortest path.
    pub complete: bool,
}

impl Default for PathBench {
    fn default() -> Self {
        PathBench {
            runs: 30,
            settings: PlannerSettings::default(),
            seed: 1,
            isahs: IsahsParams::default(),
            complete: true,
        }
    }
}

/// One row of Tables 2–3, and the complete planner's figures.
#[derive(Clone, Debug, Serialize)]
pub struct PathRow {
    /// Environment name (the scenario file's stem).
    pub environment: String,
    /// The optimizer.
    pub algorithm: Algorithm,
    /// Runs.
    pub runs: usize,
    /// Best f (eq. 6) of the raw optimizer, as in Table 2.
    pub best: f64,
    /// Mean f.
    pub mean: f64,
    /// Standard deviation of f.
    pub std: f64,
    /// Mean wall time of one raw run, milliseconds.
    pub time_ms: f64,
    /// Raw runs whose path is collision-free (Table 2's "Success").
    pub success: usize,
    /// Length of the best collision-free raw path (∞ when none).
    pub best_length: f64,
    /// Length of the reference shortest path of the environment.
    pub shortest: f64,
    /// Complete planner: runs whose path is collision-free.
    pub complete_success: usize,
    /// Complete planner: mean length / shortest.
    pub complete_ratio: f64,
    /// Complete planner: worst length / shortest.
    pub complete_worst_ratio: f64,
    /// Complete planner: mean wall time of one plan, milliseconds.
    pub complete_time_ms: f64,
    /// Convergence curve of the run with the best f.
    #[serde(skip)]
    pub curve: Vec<CurvePoint>,
    /// Waypoints of the run with the best f.
    #[serde(skip)]
    pub best_path: Vec<[f64; 2]>,
}

/// One raw optimizer run of the path benchmark.
struct RawRun {
    cost: f64,
    ms: f64,
    feasible: bool,
    best: Vec<f64>,
    curve: Vec<CurvePoint>,
}

/// The complete planner's runs of Table 3's right half: feasible runs, mean and worst length
/// over `shortest`, mean time (ms).
fn complete_runs(
    cfg: &PathBench,
    settings: &PlannerSettings,
    world: &CollisionWorld,
    (start, goal): (Vector, Vector),
    shortest: f64,
) -> Result<(usize, f64, f64, f64), Error> {
    let plans: Vec<proto::msg::Plan> = (0..cfg.runs)
        .map(|r| {
            let options = PlanOptions::new(settings.clone(), cfg.seed + r as u64);
            plan::plan(world, start, goal, &options).map(|p| p.plan)
        })
        .collect::<Result<_, _>>()?;
    let ratios: Vec<f64> = plans.iter().map(|p| p.length / shortest).collect();
    Ok((
        plans.iter().filter(|p| p.feasible).count(),
        ratios.iter().sum::<f64>() / ratios.len() as f64,
        ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        plans.iter().map(|p| p.elapsed_ms).sum::<f64>() / plans.len() as f64,
    ))
}

/// Runs Tables 2–3 on the first robot of `scenario` for each of `algorithms`.
///
/// # Errors
/// When the scenario has no robot, or its start or goal is blocked.
pub fn bench_paths(
    cfg: &PathBench,
    environment: &str,
    scenario: &Scenario,
    algorithms: &[Algorithm],
) -> Result<Vec<PathRow>, Error> {
    let robot = scenario
        .robots
        .first()
        .ok_or_else(|| Error::UnknownRobot("(first)".into()))?;
    let world = scenario.collision_world(robot.radius);
    let (start, goal) = (map::to_vector(robot.start), map::to_vector(robot.goal()));
    let shortest = plan::reference_shortest(&world, start, goal)
        .map(|p| PathModel::length(&p))
        .unwrap_or(f64::INFINITY);
    let mut rows = Vec::new();
    for &algorithm in algorithms {
        let settings = PlannerSettings {
            algorithm,
            ..cfg.settings.clone()
        };
        let params = params_for(algorithm, &cfg.isahs);
        let model = PathModel::new(
            &world,
            start,
            goal,
            settings.key_points,
            (settings.range[0], settings.range[1]),
            (settings.weights[0], settings.weights[1]),
        );
        let raw: Vec<RawRun> = (0..cfg.runs)
            .into_par_iter()
            .map(|r| {
                let t = Instant::now();
                let opts = RunSetup {
                    iterations: settings.iterations,
                    population: settings.population,
                    seed: cfg.seed + r as u64,
                    curve_stride: settings.population,
                    initial: &[],
                    deadline: None,
                };
                let result = optim::run(&params, &model, &opts);
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let feasible = model.collisions(&model.waypoints(&result.best)) == 0;
                RawRun {
                    cost: result.best_f,
                    ms,
                    feasible,
                    best: result.best,
                    curve: result.curve,
                }
            })
            .collect();
        let costs: Vec<f64> = raw.iter().map(|r| r.cost).collect();
        let s = Stats::of(&costs);
        let best_run = raw
            .iter()
            .min_by(|a, b| a.cost.total_cmp(&b.cost))
            .ok_or_else(|| {
                Error::InvalidSettings(proto::Invalid::new("runs", "must be at least 1"))
            })?;
        let best_path = model.waypoints(&best_run.best);
        let best_length = raw
            .iter()
            .filter(|r| r.feasible)
            .map(|r| PathModel::length(&model.waypoints(&r.best)))
            .fold(f64::INFINITY, f64::min);
        let (complete_success, complete_ratio, complete_worst_ratio, complete_time_ms) =
            if cfg.complete {
                complete_runs(cfg, &settings, &world, (start, goal), shortest)?
            } else {
                (0, f64::NAN, f64::NAN, f64::NAN)
            };
        rows.push(PathRow {
            environment: environment.to_owned(),
            algorithm,
            runs: cfg.runs,
            best: s.best,
            mean: s.mean,
            std: s.std,
            time_ms: raw.iter().map(|r| r.ms).sum::<f64>() / raw.len() as f64,
            success: raw.iter().filter(|r| r.feasible).count(),
            best_length,
            shortest,
            complete_success,
            complete_ratio,
            complete_worst_ratio,
            complete_time_ms,
            curve: best_run.curve.clone(),
            best_path: best_path.iter().copied().map(map::to_point).collect(),
        });
    }
    Ok(rows)
}

/// The planner on a map made by a robot (`planner bench map`): random connected pairs, each
/// planned as the service plans, checked against the grid itself.
#[derive(Clone, Debug)]
pub struct MapBench {
    /// Start–goal pairs.
    pub pairs: usize,
    /// The pairs' seed.
    pub seed: u64,
    /// The robot's radius.
    pub radius: f64,
    /// The clearance it keeps beyond it.
    pub clearance: f64,
    /// The shortest pair, in metres.
    pub min_length: f64,
}

/// One pair of [`MapBench`].
#[derive(Clone, Debug, Serialize)]
pub struct MapPair {
    /// Start.
    pub start: [f64; 2],
    /// Goal.
    pub goal: [f64; 2],
    /// Milliseconds to plan.
    pub ms: f64,
    /// A collision-free path came.
    pub feasible: bool,
    /// Its length.
    pub length: f64,
    /// The 8-connected grid path's length on the map inflated by radius + clearance.
    pub grid_length: f64,
    /// The path's robot disc touches a blocked cell somewhere (checked on the grid's cells).
    pub touches: bool,
    /// The clearance the plan kept.
    pub min_clearance: Option<f64>,
}

/// The pairs of `cfg` on `scenario`'s map, planned in turn.
///
/// # Errors
/// [`Error::InvalidSettings`] when the scenario has no map.
pub fn bench_map(cfg: &MapBench, scenario: &Scenario) -> Result<Vec<MapPair>, Error> {
    let (grid, _) = scenario.grid_part().ok_or_else(|| {
        Error::InvalidSettings(proto::Invalid::new("map", "the scenario has no [map]"))
    })?;
    let inflation = cfg.radius + cfg.clearance;
    let apart = 0.0;
    let pairs = grid.random_pairs(cfg.pairs, inflation, cfg.min_length, apart, cfg.seed);
    let mut out = Vec::new();
    for (start, goal) in pairs {
        let cell = |p| grid.cell_of(p).unwrap_or_default();
        let grid_length = grid
            .grid_path_length(cell(start), cell(goal), inflation)
            .unwrap_or(f64::INFINITY);
        let options = PlanOptions::new(scenario.planner.clone(), cfg.seed);
        let began = Instant::now();
        let planned = plan::plan_with_clearance(
            |m| scenario.collision_world(cfg.radius + m),
            cfg.clearance,
            start,
            goal,
            &options,
        );
        let ms = began.elapsed().as_secs_f64() * 1e3;
        let (feasible, length, touches, min_clearance) = match planned {
            Ok(p) => {
                let w: Vec<map::Vector> = p
                    .plan
                    .waypoints
                    .iter()
                    .map(|q| map::to_vector(*q))
                    .collect();
                let touches = w
                    .windows(2)
                    .any(|s| grid.segment_touches(s[0], s[1], cfg.radius));
                (
                    p.plan.feasible,
                    p.plan.length,
                    touches,
                    p.plan.min_clearance,
                )
            }
            Err(_) => (false, f64::INFINITY, false, None),
        };
        out.push(MapPair {
            start: map::to_point(start),
            goal: map::to_point(goal),
            ms,
            feasible,
            length,
            grid_length,
            touches,
            min_clearance,
        });
    }
    Ok(out)
}
