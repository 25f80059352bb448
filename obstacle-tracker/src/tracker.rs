//! Multi-object tracking: a constant-velocity Kalman filter per track, Mahalanobis gating,
//! global nearest-neighbour association ([`crate::assign`]), birth after M hits in the first N
//! frames, death after consecutive misses or a coasting time.
//!
//! The state of a track is `x = [px, py, vx, vy]`. Between two stamps `dt` apart,
//! `x ← F x`, `P ← F P Fᵀ + Q` with `F = [[I, dt·I], [0, I]]` and the white-noise-acceleration
//! `Q = q · [[dt³/3·I, dt²/2·I], [dt²/2·I, dt·I]]`. A detection measures the position,
//! `z = H x + w`, `H = [I 0]`, `w ~ N(0, σ² I)`. A detection is a candidate for a track when
//! its squared Mahalanobis distance `yᵀ S⁻¹ y` (`y = z − H x`, `S = H P Hᵀ + R`) is inside the
//! gate; the candidates are then assigned one-to-one at the least total distance.
//!
//! Detections that carry an id (a source that already tracks) skip all that: the id is the
//! association, and a new id is a confirmed track at once.

use std::collections::HashMap;

use nalgebra::{Matrix2, Matrix2x4, Matrix4, Matrix4x2, Vector2, Vector4};
use proto::msg::{DetectionBatch, Track, TrackBatch};

use crate::assign::{self, Gated};

/// Tuning of the tracker.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Standard deviation of a detection's position noise (σ).
    pub measurement_std: f64,
    /// Spectral density of the acceleration noise (q), units²/s³.
    pub process_noise: f64,
    /// Standard deviation of the velocity of a newborn track.
    pub initial_speed_std: f64,
    /// The gate on the squared Mahalanobis distance (chi-square, 2 degrees of freedom:
    /// 13.8 keeps 99.9 % of true detections).
    pub gate: f64,
    /// Birth: a track is confirmed after `birth_hits` hits ...
    pub birth_hits: u32,
    /// ... within its first `birth_window` frames, or dropped.
    pub birth_window: u32,
    /// Death: consecutive frames of its source without a detection.
    pub max_misses: u32,
    /// Death: seconds without a detection, whatever the source does.
    pub max_coast: f64,
    /// The largest batch accepted; a larger one is refused whole.
    pub max_detections: usize,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            measurement_std: 0.5,
            process_noise: 0.05,
            initial_speed_std: 5.0,
            gate: 13.8,
            birth_hits: 3,
            birth_window: 5,
            max_misses: 5,
            max_coast: 0.6,
            max_detections: 4096,
        }
    }
}

/// Why a batch was refused. Nothing of a refused batch reaches the tracks.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum Rejection {
    /// The source's stamps went backwards.
    #[error("stamp {stamp} of source `{source_name}` is before its previous one, {last}")]
    Backwards {
        /// The source.
        source_name: String,
        /// The batch's stamp.
        stamp: f64,
        /// The source's previous stamp.
        last: f64,
    },
    /// More detections than [`TrackerConfig::max_detections`].
    #[error("{count} detections in one batch (at most {max})")]
    TooMany {
        /// Detections in the batch.
        count: usize,
        /// The limit.
        max: usize,
    },
}

#[derive(Clone, Debug)]
struct TrackState {
    id: u64,
    x: Vector4<f64>,
    p: Matrix4<f64>,
    t: f64,
    radius: f64,
    source: String,
    external: Option<String>,
    hits: u32,
    frames: u32,
    misses: u32,
    last_hit: f64,
    confirmed: bool,
}

/// What an update did, for logs and tests.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct UpdateSummary {
    /// Detections associated with a track.
    pub associated: usize,
    /// Tracks born (tentative).
    pub born: usize,
    /// Tracks deleted.
    pub died: usize,
}

/// The tracker: every track, fed batch by batch.
#[derive(Clone, Debug)]
pub struct Tracker {
    config: TrackerConfig,
    tracks: Vec<TrackState>,
    next_id: u64,
    last_stamp: HashMap<String, f64>,
}

fn transition(dt: f64) -> Matrix4<f64> {
    let mut f = Matrix4::identity();
    f[(0, 2)] = dt;
    f[(1, 3)] = dt;
    f
}

fn process_noise(q: f64, dt: f64) -> Matrix4<f64> {
    let dt = dt.abs();
    let (a, b, c) = (dt.powi(3) / 3.0 * q, dt.powi(2) / 2.0 * q, dt * q);
    Matrix4::new(
        a, 0.0, b, 0.0, //
        0.0, a, 0.0, b, //
        b, 0.0, c, 0.0, //
        0.0, b, 0.0, c,
    )
}

fn observation() -> Matrix2x4<f64> {
    Matrix2x4::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0)
}

impl TrackState {
    /// The state predicted to `t` (not stored).
    fn predicted(&self, t: f64, q: f64) -> (Vector4<f64>, Matrix4<f64>) {
        let dt = t - self.t;
        let f = transition(dt);
        (
            f * self.x,
            f * self.p * f.transpose() + process_noise(q, dt),
        )
    }

    fn to_track(&self, t: f64, q: f64) -> Track {
        let (x, p) = self.predicted(t, q);
        Track {
            id: self.id,
            position: [x[0], x[1]],
            velocity: [x[2], x[3]],
            radius: self.radius,
            covariance: Some([p[(0, 0)], p[(0, 1)], p[(1, 0)], p[(1, 1)]]),
        }
    }
}

impl Tracker {
    /// A tracker with no track.
    pub fn new(config: TrackerConfig) -> Tracker {
        Tracker {
            config,
            tracks: Vec::new(),
            next_id: 1,
            last_stamp: HashMap::new(),
        }
    }

    /// A tracker that goes on from the confirmed tracks it published last (`batch`), as a
    /// tracker restarted in the middle of a run does: same ids, positions and velocities, so
    /// that the robots see the obstacles they saw, with no birth delay. The resumed tracks
    /// are associated with the next detections as any track is, and coast out
    /// ([`TrackerConfig::max_coast`]) if nothing matches them.
    pub fn resumed(config: TrackerConfig, batch: &TrackBatch) -> Tracker {
        let mut tracker = Tracker::new(config);
        let sp = tracker.config.measurement_std.powi(2);
        // The velocity of a confirmed track is known to about a tenth of a newborn's.
        let sv = (tracker.config.initial_speed_std * 0.1).powi(2);
        for t in &batch.tracks {
            let (pxx, pxy, pyx, pyy) = t
                .covariance
                .map_or((sp, 0.0, 0.0, sp), |c| (c[0], c[1], c[2], c[3]));
            let mut p = Matrix4::from_diagonal(&Vector4::new(pxx, pyy, sv, sv));
            p[(0, 1)] = pxy;
            p[(1, 0)] = pyx;
            tracker.tracks.push(TrackState {
                id: t.id,
                x: Vector4::new(t.position[0], t.position[1], t.velocity[0], t.velocity[1]),
                p,
                t: batch.stamp,
                radius: t.radius,
                // Unknown: misses are not counted against it, coasting still ends it.
                source: String::new(),
                external: None,
                hits: tracker.config.birth_hits,
                frames: 0,
                misses: 0,
                last_hit: batch.stamp,
                confirmed: true,
            });
            tracker.next_id = tracker.next_id.max(t.id + 1);
        }
        tracker
    }

    /// The configuration.
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    /// Checks what only the tracker knows about a batch (its source's last stamp, the batch
    /// limit) before it touches anything. Its values were checked when it was decoded
    /// ([`proto::msg::Message::check`]); a batch built in code should pass that check too.
    fn check(&self, batch: &DetectionBatch) -> Result<(), Rejection> {
        if let Some(&last) = self.last_stamp.get(&batch.source)
            && batch.stamp < last
        {
            return Err(Rejection::Backwards {
                source_name: batch.source.clone(),
                stamp: batch.stamp,
                last,
            });
        }
        if batch.detections.len() > self.config.max_detections {
            return Err(Rejection::TooMany {
                count: batch.detections.len(),
                max: self.config.max_detections,
            });
        }
        Ok(())
    }

    /// Feeds one batch of detections.
    ///
    /// # Errors
    /// [`Rejection`] when the batch is refused; the tracks are then untouched.
    pub fn update(&mut self, batch: &DetectionBatch) -> Result<UpdateSummary, Rejection> {
        self.check(batch)?;
        self.last_stamp.insert(batch.source.clone(), batch.stamp);
        let (t, q) = (batch.stamp, self.config.process_noise);
        let r = Matrix2::identity() * self.config.measurement_std.powi(2);
        let h = observation();
        let mut summary = UpdateSummary::default();

        // Detections with ids: associated by id.
        let mut hit = vec![false; self.tracks.len()];
        let mut plain = Vec::with_capacity(batch.detections.len());
        for d in &batch.detections {
            let Some(ext) = &d.id else {
                plain.push(d);
                continue;
            };
            match self.tracks.iter().position(|tr| {
                tr.external.as_deref() == Some(ext.as_str()) && tr.source == batch.source
            }) {
                Some(k) => {
                    self.correct(k, t, d.position, d.radius, &r);
                    hit[k] = true;
                    summary.associated += 1;
                }
                None => {
                    self.birth(t, d.position, d.radius, &batch.source, Some(ext.clone()));
                    hit.push(true);
                    summary.born += 1;
                }
            }
        }

        // The rest: gating on predicted tracks (not the id-carrying ones), then GNN.
        let candidates: Vec<usize> = (0..self.tracks.len())
            .filter(|&k| self.tracks[k].external.is_none())
            .collect();
        let mut gated: Vec<Gated> = Vec::new();
        for (ci, &k) in candidates.iter().enumerate() {
            let (x, p) = self.tracks[k].predicted(t, q);
            let s = h * p * h.transpose() + r;
            let Some(s_inv) = s.try_inverse() else {
                continue;
            };
            // A cheap bound first: the gate in the widest direction of S.
            let reach2 = self.config.gate * (s[(0, 0)] + s[(1, 1)]);
            for (di, d) in plain.iter().enumerate() {
                let y = Vector2::new(d.position[0] - x[0], d.position[1] - x[1]);
                if y.norm_squared() > reach2 {
                    continue;
                }
                let d2 = (y.transpose() * s_inv * y)[0];
                if d2 <= self.config.gate {
                    gated.push((ci, di, d2));
                }
            }
        }
        let mut used = vec![false; plain.len()];
        for (ci, di) in assign::assign(candidates.len(), plain.len(), &gated) {
            let k = candidates[ci];
            self.correct(k, t, plain[di].position, plain[di].radius, &r);
            hit[k] = true;
            used[di] = true;
            summary.associated += 1;
        }

        // Misses, birth and death.
        for (k, tr) in self.tracks.iter_mut().enumerate() {
            if tr.source != batch.source {
                continue;
            }
            tr.frames = tr.frames.saturating_add(1);
            if !hit.get(k).copied().unwrap_or(false) {
                tr.misses += 1;
            }
        }
        for (di, d) in plain.iter().enumerate() {
            if !used[di] {
                self.birth(t, d.position, d.radius, &batch.source, None);
                summary.born += 1;
            }
        }
        let before = self.tracks.len();
        let c = &self.config;
        self.tracks.retain(|tr| {
            let coasting = t - tr.last_hit > c.max_coast;
            let missed = tr.misses >= c.max_misses;
            let stillborn = !tr.confirmed && tr.frames >= c.birth_window;
            !(coasting || missed || stillborn)
        });
        summary.died = before - self.tracks.len();
        Ok(summary)
    }

    /// The Kalman correction of track `k` with a position measured at `t`.
    fn correct(&mut self, k: usize, t: f64, z: [f64; 2], radius: f64, r: &Matrix2<f64>) {
        let q = self.config.process_noise;
        let (birth_hits, tr) = (self.config.birth_hits, &mut self.tracks[k]);
        let (x, p) = tr.predicted(t, q);
        let h = observation();
        let s = h * p * h.transpose() + r;
        let Some(s_inv) = s.try_inverse() else {
            return;
        };
        let gain: Matrix4x2<f64> = p * h.transpose() * s_inv;
        let y = Vector2::new(z[0], z[1]) - h * x;
        tr.x = x + gain * y;
        // Joseph form: stays symmetric and positive.
        let i_kh = Matrix4::identity() - gain * h;
        tr.p = i_kh * p * i_kh.transpose() + gain * r * gain.transpose();
        tr.t = t;
        tr.radius = 0.7 * tr.radius + 0.3 * radius;
        tr.hits += 1;
        tr.misses = 0;
        tr.last_hit = t;
        if tr.hits >= birth_hits {
            tr.confirmed = true;
        }
    }

    fn birth(&mut self, t: f64, z: [f64; 2], radius: f64, source: &str, external: Option<String>) {
        let (sp, sv) = (
            self.config.measurement_std.powi(2),
            self.config.initial_speed_std.powi(2),
        );
        let confirmed = external.is_some();
        self.tracks.push(TrackState {
            id: self.next_id,
            x: Vector4::new(z[0], z[1], 0.0, 0.0),
            p: Matrix4::from_diagonal(&Vector4::new(sp, sp, sv, sv)),
            t,
            radius,
            source: source.to_owned(),
            external,
            hits: 1,
            frames: 0,
            misses: 0,
            last_hit: t,
            confirmed,
        });
        self.next_id += 1;
    }

    /// The confirmed tracks, predicted to `t`.
    pub fn tracks(&self, t: f64) -> Vec<Track> {
        self.tracks
            .iter()
            .filter(|tr| tr.confirmed)
            .map(|tr| tr.to_track(t, self.config.process_noise))
            .collect()
    }

    /// Tracks of any state (tentative ones too).
    pub fn len(&self) -> usize {
        self.tracks.len()
    }

    /// Whether there is no track at all.
    pub fn is_empty(&self) -> bool {
        self.tracks.is_empty()
    }
}
