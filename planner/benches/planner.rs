//! Planner speed: one evaluation of f (eq. 6), one raw ISAHS plan with the paper's setting
//! (D = 20, T = 9000, HMS = 60) on env2, and one complete plan (graph, restarts, tightening).
//!
//! `cargo bench -p planner`; the ISAHS plan runs on one core (one optimizer run).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use planner::optim::{self, Objective, Params, RunSetup};
use planner::path::PathModel;
use planner::plan::{self, PlanOptions};
use proto::{Algorithm, Scenario};

fn env2() -> Scenario {
    Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/env2.toml"
    ))
    .expect("env2 loads")
}

fn benches(c: &mut Criterion) {
    let s = env2();
    let world = s.collision_world(0.0);
    let r = &s.robots[0];
    let (start, goal) = (map::to_vector(r.start), map::to_vector(r.goal()));
    let settings = s.planner.clone();
    let model = PathModel::new(&world, start, goal, 20, (-100.0, 100.0), (0.9, 0.1));
    let y: Vec<f64> = (0..20).map(|k| 25.0 * ((k as f64) * 0.7).sin()).collect();
    c.bench_function("evaluate f (D = 20, env2)", |b| {
        b.iter(|| model.evaluate(black_box(&y)))
    });

    let mut group = c.benchmark_group("plan");
    group.sample_size(20);
    let params = Params::paper(Algorithm::Isahs);
    let mut seed = 0;
    group.bench_function("isahs raw (D = 20, T = 9000, HMS = 60, env2)", |b| {
        b.iter(|| {
            seed += 1;
            let opts = RunSetup {
                iterations: 9000,
                population: 60,
                seed,
                curve_stride: 0,
                initial: &[],
                deadline: None,
            };
            optim::run(&params, &model, &opts).best_f
        })
    });
    group.bench_function("complete plan (4 restarts, env2)", |b| {
        b.iter(|| {
            seed += 1;
            let options = PlanOptions::new(settings.clone(), seed);
            plan::plan(&world, start, goal, &options)
                .expect("plan")
                .plan
                .length
        })
    });
    group.finish();
}

criterion_group!(planner_benches, benches);
criterion_main!(planner_benches);
