//! The harmony search family: HS (Algorithm 1), NGHS (Zou et al.) and ISAHS (section III.A).
//!
//! All three share [`run`]: initialise the harmony memory (eq. 7), then T times improvise a new
//! vector and let the variant decide whether it replaces the worst one. They differ only in
//! [`Improviser`].

use rand::RngExt;

use super::{
    CurveRecorder, Objective, Population, RunResult, RunSetup, SeededRng, clamp, eval, new_rng,
    uniform,
};

/// One variant of harmony search: how a new vector is improvised and whether it is kept.
pub trait Improviser {
    /// Called once per iteration `k` (0-based) before improvising, with the memory as it is
    /// and the index of its best vector.
    fn begin_iteration(&mut self, _memory: &Population, _best: usize, _k: usize) {}

    /// Writes a new vector into `out`; `best` and `worst` index the memory.
    fn improvise(
        &mut self,
        memory: &Population,
        best: usize,
        worst: usize,
        bounds: (f64, f64),
        rng: &mut SeededRng,
        out: &mut [f64],
    );

    /// Whether the new vector of value `f_new` replaces the worst, of value `f_worst`.
    ///
    /// It may depend on `f_new` only through `f_new < f_worst`: the loop then decides a vector
    /// known to be at least `f_worst` without evaluating it in full.
    fn accept(&mut self, f_new: f64, f_worst: f64, _rng: &mut SeededRng) -> bool {
        f_new < f_worst
    }
}

/// The shared harmony search loop.
pub fn run<I: Improviser, O: Objective + ?Sized>(
    variant: &mut I,
    objective: &O,
    opts: &RunSetup<'_>,
) -> RunResult {
    let mut rng = new_rng(opts.seed);
    let bounds = objective.bounds();
    let mut memory = Population::new(objective, opts.population, opts.initial, &mut rng);
    let mut evaluations = memory.len();
    let mut best = memory.best();
    let mut worst = memory.worst();
    let mut best_f = memory.value(best);
    let mut best_x = memory.vector(best).to_vec();
    let mut curve = CurveRecorder::new(opts.curve_stride);
    curve.record(evaluations, best_f);
    let mut new = vec![0.0; objective.dim()];
    let mut done = opts.iterations;
    for k in 0..opts.iterations {
        // The clock is read once every 64 improvisations: a few ns each.
        if k % 64 == 0 && opts.expired() {
            done = k;
            break;
        }
        variant.begin_iteration(&memory, best, k);
        variant.improvise(&memory, best, worst, bounds, &mut rng, &mut new);
        evaluations += 1;
        let f_worst = memory.value(worst);
        let f = match objective.evaluate_below(&new, f_worst) {
            Ok(f) if variant.accept(f, f_worst, &mut rng) => f,
            // f ≥ bound ≥ f_worst: `accept` decides the same with the bound as with f.
            Err(bound) if variant.accept(bound, f_worst, &mut rng) => eval(objective, &new),
            _ => {
                curve.record(evaluations, best_f);
                continue;
            }
        };
        {
            let replaced_best = best == worst;
            memory.replace(worst, &new, f);
            if replaced_best {
                best = memory.best();
            } else if f < memory.value(best) {
                best = worst;
            }
            worst = memory.worst();
            if f < best_f {
                best_f = f;
                best_x.copy_from_slice(&new);
            }
        }
        curve.record(evaluations, best_f);
    }
    RunResult {
        best: best_x,
        best_f,
        iterations: done,
        evaluations,
        curve: curve.finish(evaluations, best_f),
    }
}

/// Parameters of classic harmony search (section IV.A: HMCR 0.9, PAR 0.3, BW 0.01).
#[derive(Clone, Debug, PartialEq)]
pub struct HsParams {
    /// Harmony memory considering rate.
    pub hmcr: f64,
    /// Pitch adjustment rate.
    pub par: f64,
    /// Pitch adjusting bandwidth.
    pub bw: f64,
}

impl Default for HsParams {
    fn default() -> Self {
        HsParams {
            hmcr: 0.9,
            par: 0.3,
            bw: 0.01,
        }
    }
}

/// Classic harmony search, Algorithm 1.
pub struct Hs(pub HsParams);

impl Improviser for Hs {
    fn improvise(
        &mut self,
        memory: &Population,
        _best: usize,
        _worst: usize,
        (lo, hi): (f64, f64),
        rng: &mut SeededRng,
        out: &mut [f64],
    ) {
        let p = &self.0;
        for (i, y) in out.iter_mut().enumerate() {
            *y = if rng.random::<f64>() < p.hmcr {
                let a = rng.random_range(0..memory.len());
                let mut v = memory.vector(a)[i];
                if rng.random::<f64>() < p.par {
                    // y_a ± rand·BW
                    let step = rng.random::<f64>() * p.bw;
                    v += if rng.random::<bool>() { step } else { -step };
                }
                clamp(v, lo, hi)
            } else {
                uniform(rng, lo, hi)
            };
        }
    }
}

/// Parameters of NGHS (section IV.A: p_m = 0.05).
#[derive(Clone, Debug, PartialEq)]
pub struct NghsParams {
    /// Genetic mutation probability.
    pub pm: f64,
}

impl Default for NghsParams {
    fn default() -> Self {
        NghsParams { pm: 0.05 }
    }
}

/// Novel global harmony search (Zou et al., 2010): position updating towards the best harmony
/// and genetic mutation; the new harmony always replaces the worst.
pub struct Nghs(pub NghsParams);

impl Improviser for Nghs {
    fn improvise(
        &mut self,
        memory: &Population,
        best: usize,
        worst: usize,
        (lo, hi): (f64, f64),
        rng: &mut SeededRng,
        out: &mut [f64],
    ) {
        let (best, worst) = (memory.vector(best), memory.vector(worst));
        for (i, y) in out.iter_mut().enumerate() {
            // x_R = 2·x_best − x_worst, kept in range; the new value lies between x_worst and x_R.
            let xr = clamp(2.0 * best[i] - worst[i], lo, hi);
            *y = worst[i] + rng.random::<f64>() * (xr - worst[i]);
            if rng.random::<f64>() < self.0.pm {
                *y = uniform(rng, lo, hi);
            }
        }
    }

    fn accept(&mut self, _f_new: f64, _f_worst: f64, _rng: &mut SeededRng) -> bool {
        true
    }
}

/// How PAR moves through the middle third of the run (eqs. 11–12).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ParSchedule {
    /// PAR falls linearly from PAR_max at k = l to PAR_min at k = u, as the text and Fig. 3(b)
    /// describe: MI(k) = PAR_max − (k − l)/(u − l)·(PAR_max − PAR_min).
    #[default]
    Declining,
    /// Eq. (12) as printed: MI(k) = (k − l)/(u − l)·(PAR_max − PAR_min), rising from 0.
    Printed,
}

/// Parameters of ISAHS (section IV.A).
#[derive(Clone, Debug, PartialEq)]
pub struct IsahsParams {
    /// HMCR_max (0.99).
    pub hmcr_max: f64,
    /// HMCR_min (0.9).
    pub hmcr_min: f64,
    /// PAR_max (1).
    pub par_max: f64,
    /// PAR_min (0.3).
    pub par_min: f64,
    /// c1, the optimal learning factor (1.5).
    pub c1: f64,
    /// c2, the neighbours learning factor (1.8).
    pub c2: f64,
    /// p_max of eq. (13) (1).
    pub p_max: f64,
    /// λ of eq. (13) (0.99).
    pub lambda: f64,
    /// The reading of eq. (12).
    pub par_schedule: ParSchedule,
}

impl Default for IsahsParams {
    fn default() -> Self {
        IsahsParams {
            hmcr_max: 0.99,
            hmcr_min: 0.9,
            par_max: 1.0,
            par_min: 0.3,
            c1: 1.5,
            c2: 1.8,
            p_max: 1.0,
            lambda: 0.99,
            par_schedule: ParSchedule::Declining,
        }
    }
}

impl IsahsParams {
    /// PAR(k) of eq. (11) for iteration `k` of `t`, with l = T/3 and u = 2T/3.
    pub fn par(&self, k: usize, t: usize) -> f64 {
        let (l, u) = (t as f64 / 3.0, 2.0 * t as f64 / 3.0);
        let k = k as f64;
        if k < l {
            self.par_max
        } else if k > u {
            self.par_min
        } else {
            let s = if u > l { (k - l) / (u - l) } else { 1.0 };
            match self.par_schedule {
                // eq. (12), declining reading
                ParSchedule::Declining => self.par_max - s * (self.par_max - self.par_min),
                // eq. (12) as printed
                ParSchedule::Printed => s * (self.par_max - self.par_min),
            }
        }
    }

    /// HMCR(k) of eq. (10) for a harmony memory richness `hr`.
    pub fn hmcr(&self, hr: f64) -> f64 {
        self.hmcr_max - hr * (self.hmcr_max - self.hmcr_min)
    }

    /// p(k) of eq. (13) for a new vector worse than the worst (1-based iteration `k`).
    pub fn acceptance(&self, k: usize) -> f64 {
        self.p_max * self.lambda.powf(k as f64)
    }
}

/// Harmony memory richness hr(k) of eq. (9): the spread of the memory's values, relative to the
/// spread of the first memory, on a log scale, capped at 1.
///
/// # Example
/// ```
/// use planner::optim::harmony::harmony_richness;
/// // The spread has shrunk from e − 1 to 0: hr = 0.
/// assert_eq!(harmony_richness(1.0, 1.0, std::f64::consts::E - 1.0), 0.0);
/// assert!((harmony_richness(2.0, 1.0, std::f64::consts::E - 1.0) - 2f64.ln()).abs() < 1e-12);
/// ```
pub fn harmony_richness(f_avg: f64, f_min: f64, initial_spread: f64) -> f64 {
    let denominator = (1.0 + initial_spread).ln();
    // Also catches a NaN or infinite initial spread.
    if denominator.is_nan() || denominator <= 0.0 {
        return 0.0;
    }
    let hr = (1.0 + (f_avg - f_min)).ln() / denominator;
    if hr.is_nan() { 1.0 } else { hr.clamp(0.0, 1.0) }
}

/// ISAHS: neighbours and optimal learning, self-adaptive HMCR and PAR, probability disturbance.
pub struct Isahs {
    params: IsahsParams,
    t: usize,
    k: usize,
    initial_spread: Option<f64>,
    hmcr: f64,
    par: f64,
    /// λ^k, kept as a running product.
    lambda_k: f64,
}

impl Isahs {
    /// ISAHS for a run of `t` iterations.
    pub fn new(params: IsahsParams, t: usize) -> Self {
        Isahs {
            params,
            t,
            k: 0,
            initial_spread: None,
            hmcr: 0.0,
            par: 0.0,
            lambda_k: 1.0,
        }
    }
}

impl Improviser for Isahs {
    fn begin_iteration(&mut self, memory: &Population, best: usize, k: usize) {
        let values = memory.values();
        let spread_now = values.iter().sum::<f64>() / values.len() as f64 - memory.value(best);
        let initial = *self.initial_spread.get_or_insert(spread_now);
        // eq. (9)–(10): hr from f_avg(k) − f_min(k) against the first memory's spread.
        let hr = harmony_richness(spread_now, 0.0, initial);
        self.hmcr = self.params.hmcr(hr);
        // eq. (11)–(12)
        self.par = self.params.par(k, self.t);
        self.k = k + 1;
        self.lambda_k *= self.params.lambda;
    }

    fn improvise(
        &mut self,
        memory: &Population,
        best: usize,
        worst: usize,
        (lo, hi): (f64, f64),
        rng: &mut SeededRng,
        out: &mut [f64],
    ) {
        let (best, worst) = (memory.vector(best), memory.vector(worst));
        let (c1, c2) = (self.params.c1, self.params.c2);
        for (i, y) in out.iter_mut().enumerate() {
            *y = if rng.random::<f64>() < self.hmcr {
                // optimal learning
                let mut v = worst[i] + c1 * rng.random::<f64>() * (best[i] - worst[i]);
                if rng.random::<f64>() < self.par {
                    // neighbours learning
                    let a = memory.vector(rng.random_range(0..memory.len()))[i];
                    v = worst[i] + c2 * rng.random::<f64>() * (a - worst[i]);
                }
                clamp(v, lo, hi)
            } else {
                uniform(rng, lo, hi)
            };
        }
    }

    fn accept(&mut self, f_new: f64, f_worst: f64, rng: &mut SeededRng) -> bool {
        // eq. (13): always when better than the worst, else with probability p_max·λ^k.
        // p_max·λ^k, with λ^k as a running product (`acceptance` is the closed form).
        f_new < f_worst || rng.random::<f64>() < self.params.p_max * self.lambda_k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn par_follows_eq_11_in_both_readings() {
        let p = IsahsParams::default();
        let t = 9000;
        assert_eq!(p.par(0, t), 1.0);
        assert_eq!(p.par(2999, t), 1.0);
        assert!(
            (p.par(3000, t) - 1.0).abs() < 1e-12,
            "MI(l) = PAR_max when declining"
        );
        assert!((p.par(4500, t) - 0.65).abs() < 1e-12);
        assert!((p.par(6000, t) - 0.3).abs() < 1e-12);
        assert_eq!(p.par(6001, t), 0.3);
        assert!(
            (1..t).all(|k| p.par(k, t) <= p.par(k - 1, t) + 1e-12),
            "never rises"
        );
        let printed = IsahsParams {
            par_schedule: ParSchedule::Printed,
            ..p
        };
        assert_eq!(printed.par(3000, t), 0.0, "as printed, MI(l) = 0");
        assert!((printed.par(6000, t) - 0.7).abs() < 1e-12);
        assert_eq!(printed.par(8000, t), 0.3);
    }

    #[test]
    fn hmcr_follows_eq_10() {
        let p = IsahsParams::default();
        assert!((p.hmcr(1.0) - 0.9).abs() < 1e-12, "a rich memory explores");
        assert!(
            (p.hmcr(0.0) - 0.99).abs() < 1e-12,
            "a converged memory exploits"
        );
        assert!((p.hmcr(0.5) - 0.945).abs() < 1e-12);
    }

    #[test]
    fn hr_follows_eq_9() {
        assert_eq!(harmony_richness(10.0, 0.0, 5.0), 1.0, "capped at 1");
        let hr = harmony_richness(3.0, 1.0, 9.0);
        assert!((hr - 3f64.ln() / 10f64.ln()).abs() < 1e-12);
        assert_eq!(harmony_richness(1.0, 1.0, 0.0), 0.0, "no initial spread");
    }

    #[test]
    fn acceptance_follows_eq_13() {
        let p = IsahsParams::default();
        assert!((p.acceptance(1) - 0.99).abs() < 1e-12);
        assert!((p.acceptance(100) - 0.99f64.powi(100)).abs() < 1e-12);
        assert!(p.acceptance(10_000) < 1e-40);
    }
}
