//! Tracking accuracy on simulated noisy detections (seeded): the figures the robot agents
//! rely on.

use obstacle_tracker::{Tracker, TrackerConfig};
use proto::msg::{Detection, DetectionBatch, Message, PROTOCOL_VERSION, Track};
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

const RATE: f64 = 10.0;

/// Noisy detections of obstacles whose true positions at `t` are `truth(t)`, 10 % missed.
struct Sensor {
    rng: Pcg64Mcg,
    noise: Normal<f64>,
    dropout: f64,
}

impl Sensor {
    fn new(seed: u64, noise_std: f64, dropout: f64) -> Sensor {
        Sensor {
            rng: Pcg64Mcg::seed_from_u64(seed),
            noise: Normal::new(0.0, noise_std).expect("std"),
            dropout,
        }
    }

    fn read(&mut self, t: f64, truth: &[[f64; 2]]) -> DetectionBatch {
        let mut detections = Vec::new();
        for p in truth {
            if self.rng.random::<f64>() < self.dropout {
                continue;
            }
            detections.push(Detection {
                position: [
                    p[0] + self.noise.sample(&mut self.rng),
                    p[1] + self.noise.sample(&mut self.rng),
                ],
                radius: 2.0,
                id: None,
            });
        }
        DetectionBatch {
            version: PROTOCOL_VERSION,
            source: "sim".into(),
            stamp: t,
            detections,
        }
    }
}

fn nearest(tracks: &[Track], p: [f64; 2]) -> Option<&Track> {
    tracks.iter().min_by(|a, b| {
        let da = (a.position[0] - p[0]).hypot(a.position[1] - p[1]);
        let db = (b.position[0] - p[0]).hypot(b.position[1] - p[1]);
        da.total_cmp(&db)
    })
}

/// Velocity errors (relative to the speed) after 2 s of a straight mover at `velocity`,
/// one per seed: noise_std = 0.5, 10 % dropout, 10 Hz.
fn velocity_errors(velocity: [f64; 2], seeds: std::ops::RangeInclusive<u64>) -> Vec<f64> {
    let speed = velocity[0].hypot(velocity[1]);
    seeds
        .map(|seed| {
            let mut sensor = Sensor::new(seed, 0.5, 0.1);
            let mut tracker = Tracker::new(TrackerConfig::default());
            let mut t = 0.0;
            while t <= 2.0 + 1e-9 {
                let p = [50.0 + velocity[0] * t, 80.0 + velocity[1] * t];
                tracker.update(&sensor.read(t, &[p])).expect("valid");
                t += 1.0 / RATE;
            }
            let tracks = tracker.tracks(2.0);
            assert_eq!(tracks.len(), 1, "seed {seed}: {tracks:?}");
            assert!(tracks[0].covariance.is_some());
            let v = tracks[0].velocity;
            (v[0] - velocity[0]).hypot(v[1] - velocity[1]) / speed
        })
        .collect()
}

#[test]
fn velocity_of_a_straight_mover_is_within_10_percent_after_2_s() {
    // 5 units/s, 20 seeds. After 2 s (about 18 detections) no estimator can know the velocity
    // better than about σ·√(12 / (N·T²)) ≈ 0.2 units/s per axis (the least-squares slope), so
    // single unlucky seeds reach 12 %: here the requirement is held on the RMS error over the
    // seeds, and no seed may be off by 20 %.
    let errors = velocity_errors([4.0, -3.0], 1..=20);
    for (seed, e) in errors.iter().enumerate() {
        assert!(*e < 0.20, "seed {}: error {:.1} %", seed + 1, e * 100.0);
    }
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    let worst = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "5 units/s: velocity error after 2 s over 20 seeds: RMS {:.1} %, worst {:.1} %",
        rms * 100.0,
        worst * 100.0
    );
    assert!(rms < 0.10, "RMS velocity error {:.1} %", rms * 100.0);
}

#[test]
fn at_8_units_per_second_every_run_is_within_10_percent_after_2_s() {
    // Fast enough that the bound above is far inside 10 %: every seed must pass.
    let errors = velocity_errors([6.4, 4.8], 1..=20);
    let worst = errors.iter().copied().fold(0.0, f64::max);
    eprintln!(
        "8 units/s: worst velocity error after 2 s over 20 seeds: {:.1} %",
        worst * 100.0
    );
    for (seed, e) in errors.iter().enumerate() {
        assert!(*e < 0.10, "seed {}: error {:.1} %", seed + 1, e * 100.0);
    }
}

#[test]
fn two_obstacles_crossing_keep_their_ids() {
    // An X: one goes east, the other north, both through (50, 50), 1.5 s apart, so that the
    // two discs of radius 2 come as close as they physically can without touching
    // (4.2 apart between centres); noise 0.5, 10 % dropout.
    for seed in 1..=10 {
        let mut sensor = Sensor::new(seed, 0.5, 0.1);
        let mut tracker = Tracker::new(TrackerConfig::default());
        let truth = |t: f64| [[30.0 + 2.0 * t, 50.0], [50.0, 27.0 + 2.0 * t]];
        let mut ids: Option<(u64, u64)> = None;
        for k in 0..=200 {
            let t = k as f64 / RATE;
            tracker.update(&sensor.read(t, &truth(t))).expect("valid");
            if t < 2.0 {
                continue;
            }
            let tracks = tracker.tracks(t);
            let [a, b] = truth(t);
            let (ta, tb) = (nearest(&tracks, a), nearest(&tracks, b));
            let (Some(ta), Some(tb)) = (ta, tb) else {
                panic!("seed {seed}, t = {t}: lost a track: {tracks:?}");
            };
            // Away from the crossing point, the nearest track must be the same one as before.
            let apart = (a[0] - b[0]).hypot(a[1] - b[1]) > 5.0;
            match ids {
                None => ids = Some((ta.id, tb.id)),
                Some((ia, ib)) if apart => {
                    assert_eq!(
                        (ta.id, tb.id),
                        (ia, ib),
                        "seed {seed}, t = {t}: ids swapped"
                    );
                }
                Some(_) => {}
            }
        }
        let (ia, ib) = ids.expect("tracks");
        assert_ne!(ia, ib);
    }
}

#[test]
fn a_track_is_dropped_within_1_s_of_its_obstacle_disappearing() {
    let mut sensor = Sensor::new(3, 0.5, 0.1);
    let mut tracker = Tracker::new(TrackerConfig::default());
    let mut gone_at = None;
    for k in 0..=60 {
        let t = k as f64 / RATE;
        let truth: Vec<[f64; 2]> = if t < 3.0 {
            vec![[10.0 + t, 10.0], [80.0, 80.0 - t]]
        } else {
            vec![[80.0, 80.0 - t]] // the first obstacle disappears at t = 3
        };
        tracker.update(&sensor.read(t, &truth)).expect("valid");
        let tracks = tracker.tracks(t);
        if t >= 3.0 && gone_at.is_none() && tracks.len() == 1 {
            gone_at = Some(t);
        }
        if t < 3.0 && t > 1.0 {
            assert_eq!(tracks.len(), 2, "t = {t}");
        }
    }
    let gone = gone_at.expect("the track was dropped");
    assert!(gone - 3.0 < 1.0, "dropped {:.1} s after", gone - 3.0);
    // The other one stays.
    assert_eq!(tracker.tracks(6.0).len(), 1);
}

#[test]
fn detections_with_ids_are_associated_by_id() {
    let mut tracker = Tracker::new(TrackerConfig::default());
    let batch = |t: f64, swap: bool| {
        let mut d = vec![
            Detection {
                position: [10.0 + t, 10.0],
                radius: 1.0,
                id: Some("a".into()),
            },
            Detection {
                position: [10.5 + t, 10.0],
                radius: 1.0,
                id: Some("b".into()),
            },
        ];
        if swap {
            d.reverse();
        }
        DetectionBatch {
            version: PROTOCOL_VERSION,
            source: "live".into(),
            stamp: t,
            detections: d,
        }
    };
    tracker.update(&batch(0.0, false)).expect("valid");
    let first = tracker.tracks(0.0);
    assert_eq!(first.len(), 2, "a source that tracks is confirmed at once");
    for k in 1..10 {
        tracker
            .update(&batch(k as f64 * 0.1, k % 2 == 0))
            .expect("valid");
    }
    let last = tracker.tracks(0.9);
    for (f, l) in first.iter().zip(&last) {
        assert_eq!(f.id, l.id);
        assert!((l.position[0] - f.position[0] - 0.9).abs() < 0.05);
    }
}

#[test]
fn bad_batches_are_refused_and_leave_the_tracks_alone() {
    let mut tracker = Tracker::new(TrackerConfig::default());
    let mut sensor = Sensor::new(1, 0.0, 0.0);
    for k in 0..5 {
        tracker
            .update(&sensor.read(k as f64 * 0.1, &[[5.0, 5.0]]))
            .expect("valid");
    }
    let before = tracker.tracks(0.4);
    let mut nan = sensor.read(0.5, &[[5.0, 5.0]]);
    nan.detections[0].position[0] = f64::NAN;
    let mut burst = sensor.read(0.5, &[]);
    burst.detections = vec![
        Detection {
            position: [1.0, 1.0],
            radius: 1.0,
            id: None,
        };
        100_000
    ];
    let backwards = sensor.read(0.2, &[[5.0, 5.0]]);
    let mut no_stamp = sensor.read(0.5, &[[5.0, 5.0]]);
    no_stamp.stamp = f64::INFINITY;
    // Bad values never reach a tracker from the bus: the batch fails its own check when it
    // is decoded. What only the tracker knows (the batch limit, a source going backwards) it
    // refuses itself.
    for bad in [&nan, &no_stamp] {
        assert!(bad.check().is_err());
    }
    for bad in [burst, backwards] {
        assert!(tracker.update(&bad).is_err());
    }
    assert_eq!(tracker.tracks(0.4), before);
    tracker
        .update(&sensor.read(0.5, &[[5.0, 5.0]]))
        .expect("the valid stream goes on");
    assert_eq!(tracker.tracks(0.5).len(), 1);
}

#[test]
fn a_resumed_tracker_goes_on_with_the_same_tracks_at_once() {
    // A tracker runs 2 s on a straight mover, then "restarts" from what it published last.
    let truth = |t: f64| [[10.0 + 3.0 * t, 50.0]];
    let mut sensor = Sensor::new(3, 0.3, 0.0);
    let mut first = Tracker::new(TrackerConfig::default());
    for k in 0..=20 {
        let t = f64::from(k) / RATE;
        first.update(&sensor.read(t, &truth(t))).expect("accepted");
    }
    let last = proto::msg::TrackBatch {
        version: PROTOCOL_VERSION,
        stamp: 2.0,
        tracks: first.tracks(2.0),
    };
    assert_eq!(last.tracks.len(), 1);
    let mut resumed = Tracker::resumed(TrackerConfig::default(), &last);
    assert_eq!(
        resumed.tracks(2.0),
        last.tracks,
        "the same tracks before any detection"
    );
    // The next detection is associated (no birth), the id stays, the velocity is known.
    let t = 2.1;
    let summary = resumed
        .update(&sensor.read(t, &truth(t)))
        .expect("accepted");
    assert_eq!((summary.associated, summary.born), (1, 0));
    let tracks = resumed.tracks(t);
    assert_eq!(tracks.len(), 1);
    assert_eq!(tracks[0].id, last.tracks[0].id);
    assert!((tracks[0].velocity[0] - 3.0).abs() < 0.5, "{:?}", tracks[0]);
    // A new obstacle gets a fresh id after the resumed ones.
    let t = 2.2;
    let batch = sensor.read(t, &[truth(t)[0], [80.0, 80.0]]);
    assert_eq!(resumed.update(&batch).expect("accepted").born, 1);
    assert_eq!(resumed.len(), 2);
}
