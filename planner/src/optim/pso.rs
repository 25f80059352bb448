//! Particle swarm optimization (global best, inertia weight, velocity clamp).

use rand::RngExt;

use super::{
    CurveRecorder, Objective, Population, RunResult, RunSetup, clamp, eval, new_rng, uniform,
};

/// Parameters of PSO (section IV.A: c1 = c2 = 2, w = 0.6, v ∈ [−1, 1]).
#[derive(Clone, Debug, PartialEq)]
pub struct PsoParams {
    /// Cognitive factor.
    pub c1: f64,
    /// Social factor.
    pub c2: f64,
    /// Inertia weight.
    pub w: f64,
    /// Velocity bound, per component.
    pub v_max: f64,
    /// Lower velocity bound, per component.
    pub v_min: f64,
}

impl Default for PsoParams {
    fn default() -> Self {
        PsoParams {
            c1: 2.0,
            c2: 2.0,
            w: 0.6,
            v_max: 1.0,
            v_min: -1.0,
        }
    }
}

/// Runs PSO for `iterations / population` generations.
pub fn run<O: Objective + ?Sized>(p: &PsoParams, objective: &O, opts: &RunSetup<'_>) -> RunResult {
    let mut rng = new_rng(opts.seed);
    let (lo, hi) = objective.bounds();
    let dim = objective.dim();
    let mut swarm = Population::new(objective, opts.population, opts.initial, &mut rng);
    let n = swarm.len();
    let mut personal = swarm.clone();
    let mut velocity: Vec<f64> = (0..n * dim)
        .map(|_| uniform(&mut rng, p.v_min, p.v_max))
        .collect();
    let mut g = personal.best();
    let mut evaluations = n;
    let mut curve = CurveRecorder::new(opts.curve_stride);
    curve.record(evaluations, personal.value(g));
    let generations = opts.iterations / n.max(1);
    let mut done = generations;
    for generation in 0..generations {
        if opts.expired() {
            done = generation;
            break;
        }
        for k in 0..n {
            // Swarm and personal bests are separate memories: no copies needed.
            let (gbest, pbest) = (personal.vector(g), personal.vector(k));
            let x = swarm.vector_mut(k);
            let v = &mut velocity[k * dim..(k + 1) * dim];
            for i in 0..dim {
                let r1: f64 = rng.random();
                let r2: f64 = rng.random();
                v[i] = (p.w * v[i] + p.c1 * r1 * (pbest[i] - x[i]) + p.c2 * r2 * (gbest[i] - x[i]))
                    .clamp(p.v_min, p.v_max);
                x[i] = clamp(x[i] + v[i], lo, hi);
            }
            let f = eval(objective, swarm.vector(k));
            swarm.set_value(k, f);
            if f < personal.value(k) {
                personal.replace(k, swarm.vector(k), f);
                if f < personal.value(g) {
                    g = k;
                }
            }
        }
        evaluations += n;
        curve.record(evaluations, personal.value(g));
    }
    let best_f = personal.value(g);
    RunResult {
        best: personal.vector(g).to_vec(),
        best_f,
        iterations: done,
        evaluations,
        curve: curve.finish(evaluations, best_f),
    }
}
