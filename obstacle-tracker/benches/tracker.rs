//! One tracker update: 256 detections against 256 confirmed tracks (target ≤ 1 ms).
//!
//! `cargo bench -p obstacle-tracker`. Two crowds: obstacles spread over a 200 × 200 world (the
//! paper's size; gating splits the association into small clusters), and a worst case
//! where all 256 sit in a 40 × 40 square, so that the gates overlap heavily.

use criterion::{Criterion, criterion_group, criterion_main};
use obstacle_tracker::{Tracker, TrackerConfig};
use proto::msg::{Detection, DetectionBatch, PROTOCOL_VERSION};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64Mcg;

fn batch(stamp: f64, positions: &[[f64; 2]], rng: &mut Pcg64Mcg) -> DetectionBatch {
    DetectionBatch {
        version: PROTOCOL_VERSION,
        source: "bench".into(),
        stamp,
        detections: positions
            .iter()
            .map(|p| Detection {
                position: [
                    p[0] + 0.1 * stamp + rng.random_range(-0.5..0.5),
                    p[1] + rng.random_range(-0.5..0.5),
                ],
                radius: 1.0,
                id: None,
            })
            .collect(),
    }
}

/// A tracker holding 256 confirmed tracks, and the next batch to feed it.
fn setup(side: f64) -> (Tracker, DetectionBatch) {
    let mut rng = Pcg64Mcg::seed_from_u64(7);
    let positions: Vec<[f64; 2]> = (0..256)
        .map(|_| [rng.random_range(0.0..side), rng.random_range(0.0..side)])
        .collect();
    let mut tracker = Tracker::new(TrackerConfig::default());
    for k in 0..5 {
        tracker
            .update(&batch(k as f64 * 0.1, &positions, &mut rng))
            .expect("valid batch");
    }
    let next = batch(0.5, &positions, &mut rng);
    (tracker, next)
}

fn update(c: &mut Criterion) {
    for (name, side) in [("spread_200", 200.0), ("crowd_40", 40.0)] {
        let (tracker, next) = setup(side);
        eprintln!("{name}: {} confirmed tracks", tracker.tracks(0.5).len());
        c.bench_function(&format!("update_256x256_{name}"), |b| {
            b.iter_batched(
                || tracker.clone(),
                |mut t| t.update(&next).expect("valid"),
                criterion::BatchSize::SmallInput,
            )
        });
    }
}

criterion_group!(benches, update);
criterion_main!(benches);
