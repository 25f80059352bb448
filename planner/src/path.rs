//! The path model of section II.A: key points in the start–goal frame and their evaluation.
//!
//! The x axis of the relative frame runs from the start S to the goal G. It is divided into
//! D + 1 equal parts; key point k sits at station x_k = k·|SG|/(D + 1) and the decision
//! variable is its offset y_k (eq. 1). Eq. (2) maps (x_k, y_k) back to the world. A path is
//! scored by f = v1·L + v2·C (eq. 6): its length L (eq. 3) plus its collision risk C, one
//! penalty |SG| per (segment, obstacle) collision (eqs. 4–5). Leaving the world bounds counts as
//! one more collision of that segment.

use parry2d_f64::math::Vector;

use crate::optim::Objective;
use map::CollisionWorld;

/// The path model for one start and goal in one world.
#[derive(Clone, Debug)]
pub struct PathModel<'w> {
    world: &'w CollisionWorld,
    start: Vector,
    goal: Vector,
    /// Unit vector of the x axis (S→G).
    axis: Vector,
    /// Unit vector of the y axis.
    normal: Vector,
    distance: f64,
    key_points: usize,
    range: (f64, f64),
    weights: (f64, f64),
}

impl<'w> PathModel<'w> {
    /// A model with `key_points` (D) offsets in `range`, weighted by `weights` = (v1, v2).
    ///
    /// `start` and `goal` must differ; when they coincide the x axis is taken along world x.
    pub fn new(
        world: &'w CollisionWorld,
        start: Vector,
        goal: Vector,
        key_points: usize,
        range: (f64, f64),
        weights: (f64, f64),
    ) -> Self {
        let d = goal - start;
        let distance = d.length();
        // θ of eq. (2): the angle of S→G against the world x axis.
        let axis = if distance > 0.0 {
            d / distance
        } else {
            Vector::X
        };
        PathModel {
            world,
            start,
            goal,
            axis,
            normal: axis.perp(),
            distance,
            key_points,
            range,
            weights,
        }
    }

    /// The world the model checks against.
    pub fn world(&self) -> &'w CollisionWorld {
        self.world
    }

    /// |SG|.
    pub fn distance(&self) -> f64 {
        self.distance
    }

    /// Eq. (2): the world point of relative coordinates (x, y).
    ///
    /// # Example
    /// ```
    /// use map::{CollisionWorld, Vector};
    /// use planner::path::PathModel;
    ///
    /// let world = CollisionWorld::new(Vector::ZERO, Vector::splat(10.0), vec![], 0.0);
    /// let model = PathModel::new(&world, Vector::new(1.0, 1.0), Vector::new(5.0, 5.0), 3, (-5.0, 5.0), (0.9, 0.1));
    /// let p = model.to_world(2f64.sqrt(), 2f64.sqrt());
    /// assert!((p - Vector::new(1.0, 3.0)).length() < 1e-12);
    /// ```
    pub fn to_world(&self, x: f64, y: f64) -> Vector {
        self.start + self.axis * x + self.normal * y
    }

    /// The inverse of eq. (2).
    pub fn to_relative(&self, p: Vector) -> (f64, f64) {
        let d = p - self.start;
        (d.dot(self.axis), d.dot(self.normal))
    }

    /// Station x_k of key point k (1-based; 0 is S and D + 1 is G).
    pub fn station(&self, k: usize) -> f64 {
        self.distance * k as f64 / (self.key_points + 1) as f64
    }

    /// The waypoints S, key points, G of the offsets `y` (eqs. 1–2).
    pub fn waypoints(&self, y: &[f64]) -> Vec<Vector> {
        let mut points = Vec::with_capacity(y.len() + 2);
        points.push(self.start);
        points.extend(
            y.iter()
                .enumerate()
                .map(|(i, yk)| self.to_world(self.station(i + 1), *yk)),
        );
        points.push(self.goal);
        points
    }

    /// The offsets at the stations of a polyline from S to G, when it is a function of x in the
    /// relative frame (x strictly increasing) and stays within the range; `None` otherwise. Used
    /// to seed the harmony memory with a path found by other means.
    pub fn encode(&self, polyline: &[Vector]) -> Option<Vec<f64>> {
        let rel: Vec<(f64, f64)> = polyline.iter().map(|p| self.to_relative(*p)).collect();
        if rel.len() < 2 || rel.windows(2).any(|w| w[1].0 <= w[0].0) {
            return None;
        }
        let mut seg = 0;
        let mut y = Vec::with_capacity(self.key_points);
        for k in 1..=self.key_points {
            let x = self.station(k);
            while seg + 2 < rel.len() && rel[seg + 1].0 < x {
                seg += 1;
            }
            let ((x0, y0), (x1, y1)) = (rel[seg], rel[seg + 1]);
            let t = ((x - x0) / (x1 - x0)).clamp(0.0, 1.0);
            let yk = y0 + t * (y1 - y0);
            if yk < self.range.0 || yk > self.range.1 {
                return None;
            }
            y.push(yk);
        }
        Some(y)
    }

    /// Eq. (3): the length of the polyline through `points`.
    pub fn length(points: &[Vector]) -> f64 {
        points.windows(2).map(|w| (w[1] - w[0]).length()).sum()
    }

    /// Eqs. (4)–(5): Σ_i Σ_j S(l_i, O_j)·|SG| over the segments of `points`.
    pub fn collision_risk(&self, points: &[Vector]) -> f64 {
        self.collisions(points) as f64 * self.distance
    }

    /// The number of (segment, obstacle) collisions of `points`, bounds included.
    pub fn collisions(&self, points: &[Vector]) -> usize {
        points
            .windows(2)
            .map(|w| self.world.segment_collisions(w[0], w[1]))
            .sum()
    }

    /// Eq. (6): f = v1·L + v2·C of `points`.
    pub fn cost(&self, points: &[Vector]) -> f64 {
        self.weights.0 * Self::length(points) + self.weights.1 * self.collision_risk(points)
    }
}

impl Objective for PathModel<'_> {
    fn dim(&self) -> usize {
        self.key_points
    }

    fn bounds(&self) -> (f64, f64) {
        self.range
    }

    /// Eq. (6), stopping as soon as v1·L plus the collisions counted so far reach `threshold`.
    fn evaluate_below(&self, y: &[f64], threshold: f64) -> Result<f64, f64> {
        let point = |k: usize| match y.get(k) {
            Some(yk) => self.to_world(self.station(k + 1), *yk),
            None => self.goal,
        };
        let mut previous = self.start;
        let mut length = 0.0;
        for k in 0..=y.len() {
            let p = point(k);
            length += (p - previous).length();
            previous = p;
        }
        let f = |collisions: usize| {
            self.weights.0 * length + self.weights.1 * collisions as f64 * self.distance
        };
        if f(0) >= threshold {
            return Err(f(0));
        }
        let (mut previous, mut collisions) = (self.start, 0usize);
        for k in 0..=y.len() {
            let p = point(k);
            let c = self.world.segment_collisions(previous, p);
            if c > 0 {
                collisions += c;
                if f(collisions) >= threshold {
                    return Err(f(collisions));
                }
            }
            previous = p;
        }
        Ok(f(collisions))
    }

    /// Eq. (6) without building the waypoint list.
    fn evaluate(&self, y: &[f64]) -> f64 {
        match self.evaluate_below(y, f64::INFINITY) {
            Ok(f) | Err(f) => f,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::ObstacleShape;

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    #[test]
    fn transform_puts_key_points_at_equal_stations() {
        let w = CollisionWorld::new(v(0., 0.), v(200., 200.), vec![], 0.0);
        let m = PathModel::new(&w, v(30., 30.), v(160., 160.), 4, (-100., 100.), (0.9, 0.1));
        let pts = m.waypoints(&[0.0; 4]);
        assert_eq!(pts.len(), 6);
        for (k, p) in pts.iter().enumerate() {
            let expect = v(30., 30.) + (v(160., 160.) - v(30., 30.)) * (k as f64 / 5.0);
            assert!((*p - expect).length() < 1e-9, "{k}: {p:?}");
        }
        // A positive offset is to the left of S→G.
        let p = m.waypoints(&[10.0, 0.0, 0.0, 0.0])[1];
        let (x, y) = m.to_relative(p);
        assert!((y - 10.0).abs() < 1e-9 && (x - m.station(1)).abs() < 1e-9);
        assert!(p.y > p.x, "left of the diagonal");
    }

    #[test]
    fn length_and_collision_risk_follow_eqs_3_to_6() {
        let disc = ObstacleShape::circle(v(50., 50.), 5.);
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), vec![disc], 0.0);
        let m = PathModel::new(&w, v(10., 10.), v(90., 90.), 1, (-100., 100.), (0.9, 0.1));
        let straight = m.waypoints(&[0.0]);
        let l = 80.0 * 2f64.sqrt();
        assert!((PathModel::length(&straight) - l).abs() < 1e-9);
        // Both halves touch the disc: two penalties of |SG|.
        assert_eq!(m.collisions(&straight), 2);
        assert!((m.collision_risk(&straight) - 2.0 * l).abs() < 1e-9);
        assert!((m.cost(&straight) - (0.9 * l + 0.1 * 2.0 * l)).abs() < 1e-9);
        assert!((m.evaluate(&[0.0]) - m.cost(&straight)).abs() < 1e-9);
        // Far to the side: free, f = 0.9·L.
        let detour = m.waypoints(&[40.0]);
        assert_eq!(m.collisions(&detour), 0);
        assert!((m.evaluate(&[40.0]) - 0.9 * PathModel::length(&detour)).abs() < 1e-9);
        // Out of the bounds: a collision.
        assert_eq!(m.collisions(&m.waypoints(&[-90.0])), 2);
    }

    #[test]
    fn evaluate_below_is_exact_below_the_threshold_and_a_bound_above() {
        let discs = vec![
            ObstacleShape::circle(v(50., 50.), 8.),
            ObstacleShape::circle(v(30., 60.), 5.),
        ];
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), discs, 0.0);
        let m = PathModel::new(&w, v(10., 10.), v(90., 90.), 3, (-100., 100.), (0.9, 0.1));
        for y in [
            [0.0, 0.0, 0.0],
            [20.0, 30.0, 5.0],
            [-60.0, 10.0, 90.0],
            [15.0, -15.0, 15.0],
        ] {
            let f = m.evaluate(&y);
            for threshold in [f - 50.0, f - 1e-9, f, f + 1e-9, f + 50.0, f64::INFINITY] {
                match m.evaluate_below(&y, threshold) {
                    Ok(g) => assert!(g == f && f < threshold, "{y:?} {threshold}"),
                    Err(b) => assert!(
                        f >= threshold && b >= threshold && b <= f,
                        "{y:?} {threshold}"
                    ),
                }
            }
        }
    }

    #[test]
    fn stopping_early_changes_no_optimizer_result() {
        use crate::optim::{Params, RunSetup, run};
        /// The same model without the early stop.
        struct Full<'a>(PathModel<'a>);
        impl Objective for Full<'_> {
            fn dim(&self) -> usize {
                self.0.dim()
            }
            fn bounds(&self) -> (f64, f64) {
                self.0.bounds()
            }
            fn evaluate(&self, x: &[f64]) -> f64 {
                self.0.evaluate(x)
            }
        }
        let discs = vec![
            ObstacleShape::circle(v(50., 50.), 10.),
            ObstacleShape::circle(v(70., 40.), 6.),
        ];
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), discs, 0.0);
        let m = PathModel::new(&w, v(10., 10.), v(90., 90.), 6, (-50., 50.), (0.9, 0.1));
        for a in proto::Algorithm::ALL {
            let o = RunSetup {
                iterations: 3000,
                population: 30,
                seed: 3,
                curve_stride: 30,
                initial: &[],
                deadline: None,
            };
            let (fast, full) = (
                run(&Params::paper(a), &m, &o),
                run(&Params::paper(a), &Full(m.clone()), &o),
            );
            assert_eq!(fast.best, full.best, "{a}");
            assert_eq!(fast.curve, full.curve, "{a}");
        }
    }

    #[test]
    fn encode_inverts_waypoints() {
        let w = CollisionWorld::new(v(0., 0.), v(200., 200.), vec![], 0.0);
        let m = PathModel::new(&w, v(30., 30.), v(160., 160.), 5, (-100., 100.), (0.9, 0.1));
        let y = [3.0, -7.0, 12.0, 0.5, -1.0];
        let back = m.encode(&m.waypoints(&y)).expect("monotone");
        for (a, b) in y.iter().zip(&back) {
            assert!((a - b).abs() < 1e-9);
        }
        assert!(
            m.encode(&[v(30., 30.), v(10., 10.), v(160., 160.)])
                .is_none(),
            "backwards"
        );
    }
}
