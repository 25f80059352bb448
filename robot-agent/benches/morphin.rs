//! One Morphin decision with 100 tracks in the rolling window (target ≤ 50 µs).
//!
//! `cargo bench -p robot-agent`. The map is env2; the robot is in open space with 100 movers
//! scattered within 12 units of it, so that every arc is checked against all of them. The
//! straight fan is the paper's linearised one (a holonomic base's); the turning fan is a
//! differential-drive base's, its arcs checked in chords.

use criterion::{Criterion, criterion_group, criterion_main};
use parry2d_f64::math::Vector;
use proto::Scenario;
use proto::settings::MorphinSettings;
use robot_agent::morphin::{Morphin, Motion, Mover};

/// A deterministic scatter of `n` movers in the ring `r0..r1` around (70, 105). `outward`:
/// all flee radially at 4 units/s, so that no arc collides and every one is checked against
/// every mover at every sample (the worst case); otherwise they move in all directions.
fn movers(n: usize, r0: f64, r1: f64, outward: bool) -> Vec<Mover> {
    (0..n)
        .map(|i| {
            let a = i as f64 * 2.399_963; // golden angle
            let r = r0 + (r1 - r0) * ((i * 37) % 100) as f64 / 100.0;
            let dir = if outward { a } else { a * 3.0 };
            Mover {
                position: Vector::new(70.0 + r * a.cos(), 105.0 + r * a.sin()),
                velocity: Vector::new(dir.cos(), dir.sin()) * if outward { 4.0 } else { 1.1 },
                radius: 0.5,
            }
        })
        .collect()
}

fn decide(c: &mut Criterion) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario = Scenario::load(root.join("scenarios/env2.toml")).expect("env2");
    let map = scenario.collision_world(0.0);
    let morphin = Morphin::new(MorphinSettings::default());
    let goal = Vector::new(160.0, 100.0);
    let robot = Motion {
        position: Vector::new(70.0, 105.0),
        heading: 0.0,
        speed: 2.0,
    };
    for (name, movers) in [
        ("crowded", movers(100, 6.0, 12.0, false)),
        ("every_arc_free", movers(100, 11.0, 12.0, true)),
    ] {
        let best = morphin.decide(&robot, goal, &movers, &map);
        eprintln!("{name}: best arc {best:?}");
        c.bench_function(&format!("morphin_decision_100_tracks_{name}"), |b| {
            b.iter(|| morphin.decide(&robot, goal, &movers, &map))
        });
        // Under way at half speed, turning a little: ±1 rad/s reachable within the tick.
        let fan = morphin.turning_fan(&robot, (-0.8, 1.2), 1.0, 2.0, 4.0);
        let turning = || {
            morphin.decide_among(
                &robot,
                fan.iter().copied(),
                goal,
                &movers,
                &map,
                0.0,
                |_| true,
            )
        };
        eprintln!("{name}: best turning arc {:?}", turning());
        c.bench_function(
            &format!("morphin_turning_decision_100_tracks_{name}"),
            |b| b.iter(turning),
        );
    }
}

criterion_group!(benches, decide);
criterion_main!(benches);
