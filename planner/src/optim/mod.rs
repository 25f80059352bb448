//! One optimizer framework over one objective trait: HS, NGHS, ISAHS, PSO and DE.
//!
//! [`Objective`] is what is minimised: the path evaluation of eq. (6) and the benchmark functions
//! of section IV.A both implement it. [`run`] dispatches on [`Params`]; the harmony search family
//! shares one loop ([`harmony`]) and differs only in how a new vector is improvised and whether
//! it replaces the worst; PSO and DE are population methods ([`pso`], [`de`]).
//!
//! Budgets follow the paper: the harmony family improvises one vector per iteration, PSO and DE
//! renew the whole population per generation, so `iterations` T of the harmony family equals
//! `T / population` generations of PSO and DE (90 000 vs 1 500, 9 000 vs 150).
//!
//! Every run is reproducible from its seed (a PCG-64 MCG stream, portable across platforms).

pub mod de;
pub mod harmony;
pub mod pso;

use proto::Algorithm;
use rand::{RngExt, SeedableRng};
use serde::Serialize;

pub use de::DeParams;
pub use harmony::{HsParams, IsahsParams, NghsParams, ParSchedule};
pub use pso::PsoParams;

/// The random generator of every run.
pub type SeededRng = rand_pcg::Pcg64Mcg;

/// A function to minimise over the box `[lower, upper]^dim`.
pub trait Objective: Sync {
    /// Number of decision variables.
    fn dim(&self) -> usize;
    /// The range `(lower, upper)` of every variable.
    fn bounds(&self) -> (f64, f64);
    /// The value to minimise. NaN is treated as +∞ by the optimizers.
    fn evaluate(&self, x: &[f64]) -> f64;
    /// `Ok(f)` with `f = evaluate(x)` exactly when `f < threshold`; otherwise `Err(b)` with
    /// `threshold <= b <= f`. An objective may stop early once it knows `f` cannot fall below
    /// the threshold: the optimizers only need to know that a vector cannot beat the worst (or
    /// its target), which changes no result and saves most of the work late in a run.
    fn evaluate_below(&self, x: &[f64], threshold: f64) -> Result<f64, f64> {
        let f = eval(self, x);
        if f < threshold { Ok(f) } else { Err(f) }
    }
}

/// Declares [`Params`] from one table, the optimizer registry: each [`Algorithm`] with its
/// parameter type (whose `Default` is the paper's setting) and how a run of it starts. A new
/// optimizer is one line here, one in `proto`'s `algorithms!` table, and its module.
macro_rules! optimizers {
    ($($(#[$doc:meta])* $variant:ident($params:ty) => |$p:ident, $objective:ident, $opts:ident| $run:expr;)*) => {
        /// The parameters of one optimizer.
        #[derive(Clone, Debug, PartialEq)]
        pub enum Params {
            $($(#[$doc])* $variant($params),)*
        }

        impl Params {
            /// The paper's parameters for `algorithm` (section IV.A).
            pub fn paper(algorithm: Algorithm) -> Params {
                match algorithm {
                    $(Algorithm::$variant => Params::$variant(<$params>::default()),)*
                }
            }

            /// Which algorithm these parameters drive.
            pub fn algorithm(&self) -> Algorithm {
                match self {
                    $(Params::$variant(_) => Algorithm::$variant,)*
                }
            }
        }

        /// Runs the optimizer `params` on `objective`.
        ///
        /// # Example
        /// ```
        /// use planner::functions::Function;
        /// use planner::optim::{run, Params, RunSetup};
        /// use proto::Algorithm;
        ///
        /// let sphere = Function::Sphere.objective(5);
        /// let opts = RunSetup { iterations: 20_000, population: 30, seed: 7, curve_stride: 0, initial: &[], deadline: None };
        /// let result = run(&Params::paper(Algorithm::Isahs), &sphere, &opts);
        /// assert!(result.best_f < 1e-20);
        /// ```
        pub fn run<O: Objective + ?Sized>(
            params: &Params,
            objective: &O,
            opts: &RunSetup<'_>,
        ) -> RunResult {
            match params {
                $(Params::$variant($p) => {
                    let ($objective, $opts) = (objective, opts);
                    $run
                })*
            }
        }
    };
}

optimizers! {
    /// Classic harmony search.
    Hs(HsParams) => |p, objective, opts| harmony::run(&mut harmony::Hs(p.clone()), objective, opts);
    /// Novel global harmony search.
    Nghs(NghsParams) => |p, objective, opts| harmony::run(&mut harmony::Nghs(p.clone()), objective, opts);
    /// Improved self-adaptive harmony search.
    Isahs(IsahsParams) => |p, objective, opts| harmony::run(
        &mut harmony::Isahs::new(p.clone(), opts.iterations),
        objective,
        opts,
    );
    /// Particle swarm optimization.
    Pso(PsoParams) => |p, objective, opts| pso::run(p, objective, opts);
    /// DE/rand/1/bin.
    De(DeParams) => |p, objective, opts| de::run(p, objective, opts);
}

/// The budget and seed of one run.
#[derive(Clone, Debug)]
pub struct RunSetup<'a> {
    /// T: iterations of the harmony family; PSO and DE run `iterations / population`
    /// generations.
    pub iterations: usize,
    /// HMS, or the population of PSO and DE.
    pub population: usize,
    /// The seed of the run's random stream.
    pub seed: u64,
    /// Record the best value every this many evaluations (0: no curve).
    pub curve_stride: usize,
    /// Vectors placed in the initial memory or population before the random ones (seeding).
    pub initial: &'a [Vec<f64>],
    /// When to stop early, with the best found so far (a service's deadline per request);
    /// `None`: run every iteration.
    pub deadline: Option<std::time::Instant>,
}

impl RunSetup<'_> {
    /// Whether the deadline has passed.
    pub fn expired(&self) -> bool {
        passed(self.deadline)
    }
}

/// Whether `deadline` (none: never) has passed: the one check of the planner's stages.
pub fn passed(deadline: Option<std::time::Instant>) -> bool {
    deadline.is_some_and(|d| std::time::Instant::now() >= d)
}

/// One point of a convergence curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CurvePoint {
    /// Evaluations of the objective so far.
    pub evaluations: usize,
    /// The best value found so far.
    pub best: f64,
}

/// The outcome of one run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// The best vector found.
    pub best: Vec<f64>,
    /// Its objective value.
    pub best_f: f64,
    /// Iterations (harmony family) or generations (PSO, DE) performed.
    pub iterations: usize,
    /// Objective evaluations performed, the initial ones included.
    pub evaluations: usize,
    /// Best value against evaluations, when asked for.
    pub curve: Vec<CurvePoint>,
}

/// A row-major set of vectors with their objective values: the harmony memory (eq. 7) or a
/// population.
#[derive(Clone, Debug)]
pub struct Population {
    dim: usize,
    x: Vec<f64>,
    f: Vec<f64>,
}

impl Population {
    /// `size` vectors: the `initial` ones (clamped into the bounds), then uniform random ones;
    /// all evaluated.
    pub fn new<O: Objective + ?Sized>(
        objective: &O,
        size: usize,
        initial: &[Vec<f64>],
        rng: &mut SeededRng,
    ) -> Population {
        let dim = objective.dim();
        let (lo, hi) = objective.bounds();
        let mut x = Vec::with_capacity(size * dim);
        for k in 0..size {
            match initial.get(k) {
                Some(v) if v.len() == dim => x.extend(v.iter().map(|y| clamp(*y, lo, hi))),
                _ => x.extend((0..dim).map(|_| uniform(rng, lo, hi))),
            }
        }
        let f = x.chunks_exact(dim).map(|v| eval(objective, v)).collect();
        Population { dim, x, f }
    }

    /// Number of vectors.
    pub fn len(&self) -> usize {
        self.f.len()
    }

    /// Whether there are no vectors.
    pub fn is_empty(&self) -> bool {
        self.f.is_empty()
    }

    /// Vector `k`.
    pub fn vector(&self, k: usize) -> &[f64] {
        &self.x[k * self.dim..(k + 1) * self.dim]
    }

    /// Vector `k`, mutable; call [`Population::set_value`] after changing it.
    pub fn vector_mut(&mut self, k: usize) -> &mut [f64] {
        &mut self.x[k * self.dim..(k + 1) * self.dim]
    }

    /// Objective value of vector `k`.
    pub fn value(&self, k: usize) -> f64 {
        self.f[k]
    }

    /// Sets the objective value of vector `k`.
    pub fn set_value(&mut self, k: usize, f: f64) {
        self.f[k] = f;
    }

    /// All objective values.
    pub fn values(&self) -> &[f64] {
        &self.f
    }

    /// Replaces vector `k` and its value.
    pub fn replace(&mut self, k: usize, v: &[f64], f: f64) {
        self.vector_mut(k).copy_from_slice(v);
        self.f[k] = f;
    }

    /// Index of the smallest value (first on ties).
    pub fn best(&self) -> usize {
        argbest(&self.f, |a, b| a < b)
    }

    /// Index of the largest value (first on ties).
    pub fn worst(&self) -> usize {
        argbest(&self.f, |a, b| a > b)
    }
}

fn argbest(f: &[f64], better: impl Fn(f64, f64) -> bool) -> usize {
    let mut k = 0;
    for (i, v) in f.iter().enumerate() {
        if better(*v, f[k]) {
            k = i;
        }
    }
    k
}

/// Evaluates with NaN mapped to +∞, so a broken objective cannot win.
pub(crate) fn eval<O: Objective + ?Sized>(objective: &O, x: &[f64]) -> f64 {
    let f = objective.evaluate(x);
    if f.is_nan() { f64::INFINITY } else { f }
}

pub(crate) fn uniform(rng: &mut SeededRng, lo: f64, hi: f64) -> f64 {
    lo + rng.random::<f64>() * (hi - lo)
}

pub(crate) fn clamp(y: f64, lo: f64, hi: f64) -> f64 {
    if y.is_nan() { lo } else { y.clamp(lo, hi) }
}

pub(crate) fn new_rng(seed: u64) -> SeededRng {
    SeededRng::seed_from_u64(seed)
}

/// Records `best` into `curve` every `stride` evaluations.
pub(crate) struct CurveRecorder {
    stride: usize,
    next: usize,
    points: Vec<CurvePoint>,
}

impl CurveRecorder {
    pub(crate) fn new(stride: usize) -> Self {
        CurveRecorder {
            stride,
            next: 0,
            points: Vec::new(),
        }
    }

    pub(crate) fn record(&mut self, evaluations: usize, best: f64) {
        if self.stride > 0 && evaluations >= self.next {
            self.points.push(CurvePoint { evaluations, best });
            self.next = evaluations + self.stride;
        }
    }

    pub(crate) fn finish(mut self, evaluations: usize, best: f64) -> Vec<CurvePoint> {
        if self.stride > 0
            && self
                .points
                .last()
                .is_none_or(|p| p.evaluations != evaluations)
        {
            self.points.push(CurvePoint { evaluations, best });
        }
        self.points
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::functions::Function;

    fn opts(seed: u64) -> RunSetup<'static> {
        RunSetup {
            iterations: 6000,
            population: 30,
            seed,
            curve_stride: 30,
            initial: &[],
            deadline: None,
        }
    }

    #[test]
    fn every_algorithm_is_reproducible_from_its_seed() {
        let f = Function::Rastrigin.objective(6);
        for a in Algorithm::ALL {
            let p = Params::paper(a);
            let (r1, r2, r3) = (
                run(&p, &f, &opts(3)),
                run(&p, &f, &opts(3)),
                run(&p, &f, &opts(4)),
            );
            assert_eq!(r1.best, r2.best, "{a}");
            assert_eq!(r1.curve, r2.curve, "{a}");
            assert_ne!(r1.best, r3.best, "{a}: another seed, another run");
        }
    }

    #[test]
    fn curves_never_rise_and_end_at_the_result() {
        let f = Function::Sphere.objective(5);
        for a in Algorithm::ALL {
            let r = run(&Params::paper(a), &f, &opts(1));
            assert!(r.curve.windows(2).all(|w| w[1].best <= w[0].best), "{a}");
            let last = r.curve.last().expect("curve");
            assert_eq!(last.best, r.best_f, "{a}");
            assert_eq!(last.evaluations, r.evaluations, "{a}");
            assert_eq!(r.best_f, f.evaluate(&r.best), "{a}");
        }
    }

    #[test]
    fn every_optimizer_stops_at_a_passed_deadline() {
        let f = Function::Sphere.objective(4);
        for a in Algorithm::ALL {
            let o = RunSetup {
                iterations: 1_000_000,
                deadline: Some(std::time::Instant::now()),
                ..opts(1)
            };
            let r = run(&Params::paper(a), &f, &o);
            assert_eq!(r.iterations, 0, "{a}");
            assert!(r.best_f.is_finite(), "{a}: the initial memory's best");
        }
    }

    #[test]
    fn initial_vectors_enter_the_memory() {
        let f = Function::Sphere.objective(4);
        let seed = vec![vec![0.0; 4]];
        for a in Algorithm::ALL {
            let o = RunSetup {
                iterations: 60,
                population: 30,
                seed: 1,
                curve_stride: 0,
                initial: &seed,
                deadline: None,
            };
            assert_eq!(run(&Params::paper(a), &f, &o).best_f, 0.0, "{a}");
        }
    }
}
