//! The collision world: static obstacles as parry2d shapes, inflated by the robot's radius,
//! behind a bounding-volume hierarchy (the broad phase), and the world bounds.
//!
//! A segment collides with an obstacle when its distance to the obstacle's solid is at most the
//! robot radius (touching counts). A segment collides with the world bounds when it leaves the
//! bounds shrunk by the radius; the bounds are convex, so that is decided by its end points.

use parry2d_f64::bounding_volume::{Aabb, BoundingVolume};
use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::partitioning::{Bvh, BvhBuildStrategy};
use parry2d_f64::query::PointQuery;
use parry2d_f64::shape::Segment;

use std::ops::Range;
use std::sync::Arc;

use crate::grid::BlockedGrid;
use crate::shape::{ObstacleShape, point_segment_distance, segment_distance};

/// Distances below this count as touching.
pub const TOUCH_TOLERANCE: f64 = 1e-9;

/// Where a point is, for a robot's centre: see [`CollisionWorld::place`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Placement {
    /// The robot may be there.
    Free,
    /// Outside the bounds shrunk by the radius, or not a finite point.
    OutOfBounds,
    /// Inside (or touching) this obstacle inflated by the radius.
    InObstacle(usize),
}

/// Static obstacles and bounds, ready for segment and point queries.
#[derive(Clone, Debug)]
pub struct CollisionWorld {
    min: Vector,
    max: Vector,
    radius: f64,
    obstacles: Vec<ObstacleShape>,
    /// Flattened convex parts: (obstacle index, part index).
    parts: Vec<(u32, u32)>,
    /// The parts' boxes, loosened by the radius.
    boxes: Vec<Aabb>,
    /// The parts' geometry unpacked for the narrow phase, same order as `parts`.
    narrow: Vec<Narrow>,
    bvh: Bvh,
    /// The occupancy grid whose blocked cells are `obstacles[range]`, for grid search.
    grid: Option<(Arc<BlockedGrid>, Range<usize>)>,
}

/// A part's geometry as the narrow phase reads it, without dynamic dispatch.
#[derive(Clone, Debug)]
enum Narrow {
    Ball {
        center: Vector,
        radius: f64,
    },
    Convex {
        points: Vec<Vector>,
        normals: Vec<Vector>,
    },
    /// Any other parry shape, queried through parry's dispatcher.
    Other,
}

/// Below this many parts a linear scan of their boxes beats the BVH.
const LINEAR_SCAN_PARTS: usize = 32;

impl CollisionWorld {
    /// A world with bounds `[min, max]`, `obstacles` and a robot of `radius`.
    pub fn new(
        min: Vector,
        max: Vector,
        obstacles: Vec<ObstacleShape>,
        radius: f64,
    ) -> CollisionWorld {
        let radius = radius.max(0.0);
        let mut parts = Vec::new();
        let mut leaves = Vec::new();
        let mut narrow = Vec::new();
        for (i, o) in obstacles.iter().enumerate() {
            for (j, p) in o.parts().iter().enumerate() {
                parts.push((i as u32, j as u32));
                leaves.push(p.aabb.loosened(radius + TOUCH_TOLERANCE));
                narrow.push(match (p.shape.as_ball(), p.shape.as_convex_polygon()) {
                    (Some(ball), _) => Narrow::Ball {
                        center: p.pose.translation,
                        radius: ball.radius,
                    },
                    (None, Some(poly)) if p.pose == Pose::IDENTITY => Narrow::Convex {
                        points: poly.points().to_vec(),
                        normals: poly.normals().to_vec(),
                    },
                    _ => Narrow::Other,
                });
            }
        }
        let bvh = Bvh::from_leaves(BvhBuildStrategy::default(), &leaves);
        CollisionWorld {
            min: min + Vector::splat(radius),
            max: max - Vector::splat(radius),
            radius,
            obstacles,
            parts,
            boxes: leaves,
            narrow,
            bvh,
            grid: None,
        }
    }

    /// This world, knowing that `obstacles[rects]` are the rectangles of `grid`'s blocked
    /// cells ([`BlockedGrid::rectangles`]): a planner may then search the grid.
    pub fn with_grid(mut self, grid: Arc<BlockedGrid>, rects: Range<usize>) -> CollisionWorld {
        self.grid = Some((grid, rects));
        self
    }

    /// The occupancy grid and where its rectangles are among the obstacles, if any.
    pub fn grid(&self) -> Option<(&BlockedGrid, Range<usize>)> {
        self.grid.as_ref().map(|(g, r)| (g.as_ref(), r.clone()))
    }

    /// Calls `visit` with every part whose loosened box the segment `ab` (grown by `margin`)
    /// meets, until `visit` returns true; returns whether it did.
    fn any_candidate(
        &self,
        a: Vector,
        b: Vector,
        margin: f64,
        mut visit: impl FnMut(usize, u32) -> bool,
    ) -> bool {
        // A negative margin (the bare obstacles) must not shrink a thin segment's box away.
        let query = segment_aabb(a, b).loosened(margin.max(0.0));
        let d = b - a;
        let inv = Vector::new(1.0 / d.x, 1.0 / d.y);
        let mut check = |leaf: usize| {
            let bx = &self.boxes[leaf];
            if segment_meets_box(
                a,
                d,
                inv,
                bx.mins - Vector::splat(margin),
                bx.maxs + Vector::splat(margin),
            ) {
                visit(leaf, self.parts[leaf].0)
            } else {
                false
            }
        };
        if self.parts.len() <= LINEAR_SCAN_PARTS {
            (0..self.parts.len()).any(|leaf| query.intersects(&self.boxes[leaf]) && check(leaf))
        } else {
            self.bvh
                .intersect_aabb(&query)
                .any(|leaf| check(leaf as usize))
        }
    }

    /// The obstacles.
    pub fn obstacles(&self) -> &[ObstacleShape] {
        &self.obstacles
    }

    /// The robot radius obstacles are inflated by.
    #[inline]
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The region the robot's centre may occupy: the bounds shrunk by the radius.
    #[inline]
    pub fn free_bounds(&self) -> (Vector, Vector) {
        (self.min, self.max)
    }

    /// Whether `p` lies inside the free bounds.
    #[inline]
    pub fn in_bounds(&self, p: Vector) -> bool {
        p.x >= self.min.x && p.x <= self.max.x && p.y >= self.min.y && p.y <= self.max.y
    }

    /// Whether the robot's centre may be at `p`.
    #[inline]
    pub fn point_free(&self, p: Vector) -> bool {
        self.in_bounds(p) && !self.segment_hits_any(p, p, 0.0)
    }

    /// Where the robot's centre at `p` is: free, outside the bounds (shrunk by the radius, or
    /// not a finite point), or inside an inflated obstacle (the first one, by index). The one
    /// check of a start or a goal, for the scenario, the planner and its service.
    ///
    /// # Example
    /// ```
    /// use map::{CollisionWorld, ObstacleShape, Vector};
    /// use map::world::Placement;
    ///
    /// let disc = ObstacleShape::circle(Vector::new(5.0, 0.0), 1.0);
    /// let world = CollisionWorld::new(Vector::new(-10.0, -10.0), Vector::new(10.0, 10.0), vec![disc], 0.5);
    /// assert_eq!(world.place(Vector::new(3.6, 0.0)), Placement::InObstacle(0));
    /// assert_eq!(world.place(Vector::new(3.4, 0.0)), Placement::Free);
    /// assert_eq!(world.place(Vector::new(9.8, 0.0)), Placement::OutOfBounds);
    /// ```
    pub fn place(&self, p: Vector) -> Placement {
        if !(p.is_finite() && self.in_bounds(p)) {
            return Placement::OutOfBounds;
        }
        let segment = Segment::new(p, p);
        let mut first = None;
        self.any_candidate(p, p, 0.0, |leaf, o| {
            let hit = self.part_hit(&segment, leaf, 0.0);
            if hit {
                first = Some(first.map_or(o, |f: u32| f.min(o)));
            }
            false
        });
        match first {
            Some(o) => Placement::InObstacle(o as usize),
            None => Placement::Free,
        }
    }

    /// Whether the segment `ab` is collision-free: inside the bounds and clear of every
    /// inflated obstacle.
    ///
    /// # Example
    /// ```
    /// use parry2d_f64::math::Vector;
    /// use map::{CollisionWorld, ObstacleShape};
    ///
    /// let disc = ObstacleShape::circle(Vector::new(5.0, 0.0), 1.0);
    /// let world = CollisionWorld::new(Vector::new(-10.0, -10.0), Vector::new(10.0, 10.0), vec![disc], 0.5);
    /// assert!(!world.segment_free(Vector::new(0.0, 1.4), Vector::new(10.0, 1.4)));
    /// assert!(world.segment_free(Vector::new(0.0, 1.6), Vector::new(9.0, 1.6)));
    /// ```
    #[inline]
    pub fn segment_free(&self, a: Vector, b: Vector) -> bool {
        self.segment_clear(a, b, 0.0)
    }

    /// Whether the segment `ab` keeps at least `margin` more than the robot radius from every
    /// obstacle and from the bounds.
    #[inline]
    pub fn segment_clear(&self, a: Vector, b: Vector, margin: f64) -> bool {
        let inside = |p: Vector| {
            p.x >= self.min.x + margin
                && p.x <= self.max.x - margin
                && p.y >= self.min.y + margin
                && p.y <= self.max.y - margin
        };
        inside(a) && inside(b) && !self.segment_hits_any(a, b, margin)
    }

    /// Whether the segment `ab` touches no obstacle itself (not inflated by the robot
    /// radius): whether a robot at `a` sees one at `b` past the walls.
    ///
    /// # Example
    /// ```
    /// use parry2d_f64::math::Vector;
    /// use map::{CollisionWorld, ObstacleShape};
    ///
    /// let disc = ObstacleShape::circle(Vector::new(5.0, 0.0), 1.0);
    /// let world = CollisionWorld::new(Vector::new(-10.0, -10.0), Vector::new(10.0, 10.0), vec![disc], 0.5);
    /// // Within the radius of the disc's side, not through it.
    /// assert!(world.in_sight(Vector::new(0.0, 1.2), Vector::new(10.0, 1.2)));
    /// assert!(!world.segment_free(Vector::new(0.0, 1.2), Vector::new(10.0, 1.2)));
    /// assert!(!world.in_sight(Vector::new(0.0, 0.5), Vector::new(10.0, 0.5)));
    /// ```
    pub fn in_sight(&self, a: Vector, b: Vector) -> bool {
        !self.segment_hits_any(a, b, -self.radius)
    }

    /// The number of collisions of segment `ab` in the sense of eqs. (4)–(5): one per obstacle it
    /// touches, plus one when it leaves the bounds.
    #[inline]
    pub fn segment_collisions(&self, a: Vector, b: Vector) -> usize {
        let out = usize::from(!(self.in_bounds(a) && self.in_bounds(b)));
        let mut hit: [u32; 8] = [u32::MAX; 8];
        let mut extra: Vec<u32> = Vec::new();
        let mut n = 0usize;
        let segment = Segment::new(a, b);
        self.any_candidate(a, b, 0.0, |leaf, o| {
            if hit[..n.min(8)].contains(&o) || extra.contains(&o) {
                return false;
            }
            if self.part_hit(&segment, leaf, 0.0) {
                if n < 8 {
                    hit[n] = o;
                } else {
                    extra.push(o);
                }
                n += 1;
            }
            false
        });
        n + out
    }

    fn segment_hits_any(&self, a: Vector, b: Vector, margin: f64) -> bool {
        let segment = Segment::new(a, b);
        self.any_candidate(a, b, margin, |leaf, _| {
            self.part_hit(&segment, leaf, margin)
        })
    }

    fn part_hit(&self, segment: &Segment, leaf: usize, margin: f64) -> bool {
        let limit = self.radius + margin + TOUCH_TOLERANCE;
        match &self.narrow[leaf] {
            Narrow::Ball { center, radius } => {
                point_segment_distance(*center, segment.a, segment.b) <= radius + limit
            }
            Narrow::Convex { points, normals } => {
                segment_near_convex(segment.a, segment.b, points, normals, limit)
            }
            Narrow::Other => {
                let (o, p) = self.parts[leaf];
                let part = &self.obstacles[o as usize].parts()[p as usize];
                parry2d_f64::query::distance(
                    &Pose::IDENTITY,
                    segment,
                    &part.pose,
                    part.shape.as_ref(),
                )
                .map(|d| d.distance <= limit)
                .unwrap_or(true)
            }
        }
    }

    /// Distance from `p` to the nearest obstacle's solid (not inflated); ∞ without obstacles.
    /// Best-first over the parts' bounding volumes (a map's thousands of blocked-cell
    /// rectangles are then a few dozen distance queries, not all of them).
    pub fn clearance(&self, p: Vector) -> f64 {
        self.nearest_part(
            f64::INFINITY,
            |b| b.distance_to_local_point(p, true),
            |part| part.shape.distance_to_point(&part.pose, p, true),
        )
    }

    /// The smallest `distance` to a part, below `bound` (∞ when none is below it): every part
    /// of a small world, else best-first through the BVH, where `box_gap` (the distance to a
    /// part's box, loosened by the radius) is a lower bound of `distance`.
    fn nearest_part(
        &self,
        bound: f64,
        box_gap: impl Fn(&Aabb) -> f64,
        distance: impl Fn(&crate::shape::ConvexPart) -> f64,
    ) -> f64 {
        let of_leaf = |leaf: usize| {
            let (o, i) = self.parts[leaf];
            distance(&self.obstacles[o as usize].parts()[i as usize])
        };
        if self.parts.len() <= LINEAR_SCAN_PARTS {
            return (0..self.parts.len())
                .map(of_leaf)
                .filter(|d| *d < bound)
                .fold(f64::INFINITY, f64::min);
        }
        self.bvh
            .find_best(
                bound,
                |node, _| box_gap(&node.aabb()),
                |leaf, _| Some(of_leaf(leaf as usize)),
            )
            .map_or(f64::INFINITY, |(_, d)| d)
    }

    /// The smallest distance from the polyline `points` to any obstacle's solid (not
    /// inflated), exact per segment; ∞ without obstacles. A path's clearance plus its robot's
    /// radius.
    pub fn path_clearance(&self, points: &[Vector]) -> f64 {
        if let [p] = points {
            return self.clearance(*p);
        }
        let mut min = f64::INFINITY;
        for w in points.windows(2) {
            let segment = Segment::new(w[0], w[1]);
            let (lo, hi) = (w[0].min(w[1]), w[0].max(w[1]));
            // The distance between the segment's box and a part's is a lower bound.
            let nearest = self.nearest_part(
                min,
                |b| (b.mins - hi).max(lo - b.maxs).max(Vector::ZERO).length(),
                |part| {
                    parry2d_f64::query::distance(
                        &Pose::IDENTITY,
                        &segment,
                        &part.pose,
                        part.shape.as_ref(),
                    )
                    .map_or(0.0, |d| d.distance)
                },
            );
            min = min.min(nearest);
        }
        min
    }
}

fn segment_aabb(a: Vector, b: Vector) -> Aabb {
    Aabb::new(a.min(b), a.max(b))
}

/// Whether segment `ab` comes within `limit` of the convex polygon (`points` counter-clockwise,
/// `normals[i]` the outward unit normal of edge i). The hot narrow phase of path evaluation: a
/// separating-axis test decides most cases, the exact segment–edge distance the rest. It gives
/// the same answers as parry's GJK `distance` (a test checks that) at a fraction of the cost.
fn segment_near_convex(
    a: Vector,
    b: Vector,
    points: &[Vector],
    normals: &[Vector],
    limit: f64,
) -> bool {
    let mut overlapping = true;
    for (p, n) in points.iter().zip(normals) {
        let sep = n.dot(a).min(n.dot(b)) - n.dot(*p);
        if sep > limit {
            return false;
        }
        overlapping &= sep <= 0.0;
    }
    // Along the segment's own normal.
    let d = b - a;
    if d.length_squared() > 0.0 {
        let m = d.perp().normalize();
        let s0 = m.dot(a);
        let (lo, hi) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), p| {
                let x = m.dot(*p);
                (l.min(x), h.max(x))
            });
        if lo - s0 > limit || s0 - hi > limit {
            return false;
        }
        overlapping &= lo <= s0 && s0 <= hi;
    }
    if overlapping {
        return true;
    }
    let n = points.len();
    (0..n).any(|i| segment_distance(a, b, points[i], points[(i + 1) % n]) <= limit)
}

/// Slab test: whether the segment from `a` along `d` meets the box `[lo, hi]`; `inv` is 1/d
/// per axis, computed once per segment rather than once per box.
fn segment_meets_box(a: Vector, d: Vector, inv: Vector, lo: Vector, hi: Vector) -> bool {
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, dp, ip, l, h) in [(a.x, d.x, inv.x, lo.x, hi.x), (a.y, d.y, inv.y, lo.y, hi.y)] {
        if dp.abs() < 1e-300 {
            if p < l || p > h {
                return false;
            }
        } else {
            let (mut u, mut v) = ((l - p) * ip, (h - p) * ip);
            if u > v {
                std::mem::swap(&mut u, &mut v);
            }
            t0 = t0.max(u);
            t1 = t1.min(v);
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    fn world(obstacles: Vec<ObstacleShape>, radius: f64) -> CollisionWorld {
        CollisionWorld::new(v(0., 0.), v(100., 100.), obstacles, radius)
    }

    fn square(x0: f64, y0: f64, s: f64) -> ObstacleShape {
        ObstacleShape::polygon(&[v(x0, y0), v(x0 + s, y0), v(x0 + s, y0 + s), v(x0, y0 + s)])
            .expect("square")
    }

    #[test]
    fn clearance_through_the_bvh_is_the_nearest_obstacles() {
        // 100 squares and discs, more than a linear scan takes: every answer is the scan's.
        let obstacles: Vec<ObstacleShape> = (0..100)
            .map(|i| {
                let (x, y) = ((i % 10) as f64 * 10.0 + 2.0, (i / 10) as f64 * 10.0 + 3.0);
                if i % 3 == 0 {
                    ObstacleShape::circle(v(x + 2.0, y + 2.0), 1.5)
                } else {
                    square(x, y, 1.0 + (i % 4) as f64)
                }
            })
            .collect();
        let w = world(obstacles.clone(), 0.4);
        for k in 0..500 {
            let p = v((k * 37 % 1000) as f64 / 10.0, (k * 53 % 1000) as f64 / 10.0);
            let scan = obstacles
                .iter()
                .map(|o| o.distance_to_point(p))
                .fold(f64::INFINITY, f64::min);
            assert!(
                (w.clearance(p) - scan).abs() < 1e-9,
                "{p:?}: {} vs {scan}",
                w.clearance(p)
            );
        }
        assert_eq!(world(Vec::new(), 0.4).clearance(v(1.0, 1.0)), f64::INFINITY);
        // And a path's, segment by segment.
        for k in 0..100 {
            let a = v((k * 37 % 1000) as f64 / 10.0, (k * 53 % 1000) as f64 / 10.0);
            let b = v((k * 71 % 1000) as f64 / 10.0, (k * 29 % 1000) as f64 / 10.0);
            let seg = Segment::new(a, b);
            let scan = obstacles
                .iter()
                .flat_map(|o| o.parts())
                .map(|part| {
                    parry2d_f64::query::distance(
                        &Pose::IDENTITY,
                        &seg,
                        &part.pose,
                        part.shape.as_ref(),
                    )
                    .map_or(0.0, |d| d.distance)
                })
                .fold(f64::INFINITY, f64::min);
            let got = w.path_clearance(&[a, b]);
            assert!((got - scan).abs() < 1e-9, "{a:?}-{b:?}: {got} vs {scan}");
        }
    }

    #[test]
    fn crossing_and_touching_segments_collide() {
        let w = world(vec![square(40., 40., 20.)], 0.0);
        assert!(!w.segment_free(v(10., 50.), v(90., 50.)), "crosses");
        assert!(
            !w.segment_free(v(10., 60.), v(90., 60.)),
            "runs along the top edge"
        );
        assert!(!w.segment_free(v(30., 70.), v(50., 50.)), "ends inside");
        assert!(
            !w.segment_free(v(20., 80.), v(40., 60.)),
            "touches the corner"
        );
        assert!(w.segment_free(v(10., 60.1), v(90., 60.1)), "passes above");
        assert_eq!(w.segment_collisions(v(10., 50.), v(90., 50.)), 1);
    }

    #[test]
    fn a_segment_inside_a_solid_collides() {
        let w = world(vec![square(40., 40., 20.)], 0.0);
        assert!(!w.segment_free(v(45., 45.), v(55., 55.)));
    }

    #[test]
    fn concave_pockets_are_free_space() {
        // U open to the top; the pocket spans x 45..55, y 45..60.
        let u = ObstacleShape::polygon(&[
            v(40., 40.),
            v(60., 40.),
            v(60., 60.),
            v(55., 60.),
            v(55., 45.),
            v(45., 45.),
            v(45., 60.),
            v(40., 60.),
        ])
        .expect("U");
        let w = world(vec![u], 0.0);
        assert!(
            w.segment_free(v(50., 90.), v(50., 46.)),
            "down into the pocket"
        );
        assert!(
            !w.segment_free(v(50., 90.), v(50., 44.)),
            "through the bottom"
        );
        assert!(
            !w.segment_free(v(46., 50.), v(54., 42.)),
            "out through the floor"
        );
        assert!(
            !w.segment_free(v(42., 50.), v(58., 50.)),
            "through both arms"
        );
        assert_eq!(
            w.segment_collisions(v(42., 50.), v(58., 50.)),
            1,
            "one obstacle, counted once"
        );
    }

    #[test]
    fn circles_and_inflation() {
        let disc = ObstacleShape::circle(v(50., 50.), 10.);
        let w0 = world(vec![disc.clone()], 0.0);
        assert!(w0.segment_free(v(0., 60.5), v(100., 60.5)));
        assert!(
            !w0.segment_free(v(0., 60.), v(100., 60.)),
            "tangent touches"
        );
        let w1 = world(vec![disc, square(80., 10., 5.)], 1.0);
        assert!(
            !w1.segment_free(v(0., 60.5), v(100., 60.5)),
            "inflated by the radius"
        );
        assert!(w1.segment_free(v(1.5, 61.5), v(78., 61.5)));
        assert!(
            !w1.segment_free(v(70., 15.), v(79.2, 15.)),
            "inflated square"
        );
        assert!(w1.segment_free(v(70., 15.), v(78.8, 15.)));
        assert_eq!(w1.segment_collisions(v(40., 50.), v(82.5, 12.5)), 2);
    }

    #[test]
    fn leaving_the_bounds_is_a_collision() {
        let w = world(vec![], 2.0);
        assert!(
            !w.segment_free(v(50., 50.), v(50., 99.)),
            "within the radius of the wall"
        );
        assert!(w.segment_free(v(50., 50.), v(50., 98.)));
        assert_eq!(w.segment_collisions(v(50., 50.), v(150., 50.)), 1);
        assert!(!w.point_free(v(1., 50.)));
    }

    #[test]
    fn the_narrow_phase_agrees_with_parry() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(5);
        let poly = ObstacleShape::polygon(&[
            v(40., 40.),
            v(60., 35.),
            v(70., 55.),
            v(55., 68.),
            v(38., 60.),
        ])
        .expect("p");
        let part = &poly.parts()[0];
        let convex = part.shape.as_convex_polygon().expect("convex");
        let mut disagreements = 0;
        for _ in 0..20_000 {
            let a = v(rng.random_range(20.0..90.0), rng.random_range(20.0..90.0));
            let b = v(rng.random_range(20.0..90.0), rng.random_range(20.0..90.0));
            let limit = [0.0, 0.5, 3.0][rng.random_range(0..3)];
            let exact = parry2d_f64::query::distance(
                &Pose::IDENTITY,
                &Segment::new(a, b),
                &part.pose,
                part.shape.as_ref(),
            )
            .expect("supported")
            .distance;
            let ours = segment_near_convex(
                a,
                b,
                convex.points(),
                convex.normals(),
                limit + TOUCH_TOLERANCE,
            );
            // Cases within 1e-7 of the limit may go either way.
            if (exact - limit).abs() > 1e-7 && ours != (exact <= limit) {
                disagreements += 1;
            }
        }
        assert_eq!(disagreements, 0);
    }

    #[test]
    fn many_obstacles_through_the_broad_phase() {
        let discs: Vec<_> = (0..400)
            .map(|i| {
                ObstacleShape::circle(
                    v(2.5 + 5. * (i % 20) as f64, 2.5 + 5. * (i / 20) as f64),
                    1.0,
                )
            })
            .collect();
        let w = world(discs, 0.0);
        assert_eq!(w.segment_collisions(v(0.5, 2.5), v(99.5, 2.5)), 20);
        assert!(w.segment_free(v(0.5, 5.0), v(99.5, 5.0)));
    }
}
