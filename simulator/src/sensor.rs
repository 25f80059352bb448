//! Simulated detections: the true obstacles seen through the `[sensors]` table.
//!
//! Each moving obstacle is missed with probability `dropout`; otherwise its position gets
//! independent Gaussian noise of standard deviation `noise_std` on each axis. Detections carry
//! the obstacle's id only when `ids = true` (a source that already tracks). All of it comes
//! from one PCG stream seeded by `seed`, so a run is reproducible.

use proto::msg::{Detection, DetectionBatch, PROTOCOL_VERSION, TruthObstacle};
use proto::settings::{ReadingSchedule, Sensors};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

/// The simulated sensor.
#[derive(Debug)]
pub struct Sensor {
    settings: Sensors,
    rng: Pcg64Mcg,
    noise: Option<Normal<f64>>,
    schedule: ReadingSchedule,
}

impl Sensor {
    /// A sensor with these (validated) settings.
    pub fn new(settings: &Sensors) -> Sensor {
        Sensor {
            settings: settings.clone(),
            rng: Pcg64Mcg::seed_from_u64(settings.seed),
            noise: (settings.noise_std > 0.0)
                .then(|| Normal::new(0.0, settings.noise_std).ok())
                .flatten(),
            schedule: ReadingSchedule::new(settings),
        }
    }

    /// Whether a reading is due at fleet time `t`; if so, the next is scheduled.
    pub fn due(&mut self, t: f64) -> bool {
        self.schedule.due(t)
    }

    /// One reading of `truth` at time `stamp`, published as source `source`.
    pub fn read(&mut self, source: &str, stamp: f64, truth: &[TruthObstacle]) -> DetectionBatch {
        let mut detections = Vec::with_capacity(truth.len());
        for t in truth {
            if self.settings.dropout > 0.0 && self.rng.random::<f64>() < self.settings.dropout {
                continue;
            }
            let mut position = t.position;
            if let Some(noise) = &self.noise {
                position[0] += noise.sample(&mut self.rng);
                position[1] += noise.sample(&mut self.rng);
            }
            detections.push(Detection {
                position,
                radius: t.radius,
                id: self.settings.ids.then(|| t.id.clone()),
            });
        }
        DetectionBatch {
            version: PROTOCOL_VERSION,
            source: source.to_owned(),
            stamp,
            detections,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(n: usize) -> Vec<TruthObstacle> {
        (0..n)
            .map(|i| TruthObstacle {
                id: format!("o{i}"),
                position: [10.0 * i as f64, 0.0],
                velocity: [0.0, 0.0],
                radius: 1.0,
            })
            .collect()
    }

    #[test]
    fn noise_and_dropout_have_the_configured_size() {
        let settings = Sensors {
            noise_std: 0.5,
            dropout: 0.1,
            ..Sensors::default()
        };
        let mut sensor = Sensor::new(&settings);
        let truth = truth(100);
        let (mut seen, mut sum2, mut n) = (0usize, 0.0, 0usize);
        for k in 0..100 {
            let batch = sensor.read("sim", k as f64, &truth);
            seen += batch.detections.len();
            for d in &batch.detections {
                assert!(d.id.is_none());
                let i: f64 = (d.position[0] / 10.0).round() * 10.0;
                sum2 += (d.position[0] - i).powi(2) + d.position[1].powi(2);
                n += 2;
            }
        }
        let dropped = 1.0 - seen as f64 / 10_000.0;
        assert!((dropped - 0.1).abs() < 0.01, "dropout {dropped}");
        let std = (sum2 / n as f64).sqrt();
        assert!((std - 0.5).abs() < 0.03, "noise {std}");
    }

    #[test]
    fn the_same_seed_reads_the_same() {
        let settings = Sensors {
            noise_std: 1.0,
            dropout: 0.3,
            ids: true,
            ..Sensors::default()
        };
        let (mut a, mut b) = (Sensor::new(&settings), Sensor::new(&settings));
        let truth = truth(10);
        for k in 0..10 {
            assert_eq!(
                a.read("sim", k as f64, &truth),
                b.read("sim", k as f64, &truth)
            );
        }
        let batch = a.read("sim", 0.0, &truth);
        assert!(!batch.detections.is_empty());
        assert!(
            batch
                .detections
                .iter()
                .all(|d| d.id.as_deref().is_some_and(|id| id.starts_with('o')))
        );
    }

    #[test]
    fn readings_come_at_the_rate() {
        let mut sensor = Sensor::new(&Sensors {
            rate_hz: 5.0,
            ..Sensors::default()
        });
        let due: Vec<u64> = (0..20u64).filter(|&k| sensor.due(k as f64 * 0.1)).collect();
        assert_eq!(due, vec![0, 2, 4, 6, 8, 10, 12, 14, 16, 18]);
    }
}
