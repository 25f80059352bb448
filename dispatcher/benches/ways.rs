//! The dispatcher's grid ways on Nav2's warehouse map (radius 0.3, the grid at its finest
//! that fits [`dispatcher::ways::MAX_CELLS`]): the grid itself, once per radius, and one
//! field from a place to every cell, the cost of each robot an assignment round ranks.
//!
//! `cargo bench -p dispatcher`.

use criterion::{Criterion, criterion_group, criterion_main};
use dispatcher::ways::Ways;
use proto::Scenario;

fn warehouse() -> Scenario {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/warehouse-missions.toml"
    );
    Scenario::load(file).expect("the shipped warehouse scenario loads")
}

fn ways(c: &mut Criterion) {
    let scenario = warehouse();
    let mut group = c.benchmark_group("ways");
    group.sample_size(10);
    group.bench_function("grid warehouse r0.3", |b| {
        b.iter(|| Ways::new(&scenario, 0.3))
    });
    let ways = Ways::new(&scenario, 0.3);
    let from = scenario.robots[0].start;
    let to = scenario.robots[1].start;
    group.bench_function("field warehouse r0.3", |b| {
        b.iter(|| ways.from(from).and_then(|f| f.to(to)))
    });
    group.finish();
}

criterion_group!(benches, ways);
criterion_main!(benches);
