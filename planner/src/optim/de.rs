//! Differential evolution, DE/rand/1/bin.

use rand::RngExt;

use super::{CurveRecorder, Objective, Population, RunResult, RunSetup, SeededRng, clamp, new_rng};

/// Parameters of DE (section IV.A: F = 0.5, CR = 0.9).
#[derive(Clone, Debug, PartialEq)]
pub struct DeParams {
    /// Differential weight.
    pub f: f64,
    /// Crossover rate.
    pub cr: f64,
}

impl Default for DeParams {
    fn default() -> Self {
        DeParams { f: 0.5, cr: 0.9 }
    }
}

/// Three distinct indices of `0..n`, all different from `target`.
fn pick3(rng: &mut SeededRng, n: usize, target: usize) -> [usize; 3] {
    let mut r = [target; 3];
    for j in 0..3 {
        loop {
            let c = rng.random_range(0..n);
            if c != target && !r[..j].contains(&c) {
                r[j] = c;
                break;
            }
        }
    }
    r
}

/// Runs DE/rand/1/bin for `iterations / population` generations (population ≥ 4).
pub fn run<O: Objective + ?Sized>(p: &DeParams, objective: &O, opts: &RunSetup<'_>) -> RunResult {
    let mut rng = new_rng(opts.seed);
    let (lo, hi) = objective.bounds();
    let dim = objective.dim();
    let mut pop = Population::new(objective, opts.population.max(4), opts.initial, &mut rng);
    let n = pop.len();
    let mut next = pop.clone();
    let mut trial = vec![0.0; dim];
    let mut evaluations = n;
    let mut curve = CurveRecorder::new(opts.curve_stride);
    curve.record(evaluations, pop.value(pop.best()));
    let generations = opts.iterations / n;
    let mut done = generations;
    for generation in 0..generations {
        if opts.expired() {
            done = generation;
            break;
        }
        for k in 0..n {
            let [a, b, c] = pick3(&mut rng, n, k);
            let jrand = rng.random_range(0..dim);
            let (xa, xb, xc, xk) = (pop.vector(a), pop.vector(b), pop.vector(c), pop.vector(k));
            for i in 0..dim {
                trial[i] = if i == jrand || rng.random::<f64>() < p.cr {
                    clamp(xa[i] + p.f * (xb[i] - xc[i]), lo, hi)
                } else {
                    xk[i]
                };
            }
            // A trial known to be worse than its target loses without a full evaluation.
            let f = objective
                .evaluate_below(&trial, pop.value(k).next_up())
                .unwrap_or(f64::INFINITY);
            if f <= pop.value(k) {
                next.replace(k, &trial, f);
            } else {
                next.replace(k, pop.vector(k), pop.value(k));
            }
        }
        std::mem::swap(&mut pop, &mut next);
        evaluations += n;
        curve.record(evaluations, pop.value(pop.best()));
    }
    let best = pop.best();
    let best_f = pop.value(best);
    RunResult {
        best: pop.vector(best).to_vec(),
        best_f,
        iterations: done,
        evaluations,
        curve: curve.finish(evaluations, best_f),
    }
}
