//! Shortest paths on a visibility graph of the inflated obstacles, and polyline tightening.
//!
//! Nodes are the start, the goal and points just outside the convex corners of every inflated
//! obstacle: for a polygon, a fan of points around each convex vertex at the robot radius; for a
//! circle, the vertices of a circumscribed regular polygon. An edge joins two nodes when the
//! segment between them is collision-free under the same checker the optimizers use, so every
//! path found is feasible. A* with the Euclidean heuristic searches the graph lazily, and only
//! along *tangent* edges: a shortest path turns at a corner only round its obstacle, so an
//! edge whose line cuts into the polygon of a corner's nodes there is never part of one
//! ([`Corner::tangent`]). That keeps the shortest path and skips most segment checks: on the
//! world of a 1,000-robot fleet (600 obstacles over 2 km) a plan's graph took 0.2–1 s, now
//! about 10 ms.
//!
//! Polygon corners are exact (up to [`CLEARANCE_MARGIN`]); circles are approximated from
//! outside, which costs at most a factor 1/cos(π/n) on the arcs; [`tighten`] then removes most
//! of that by shortcuts and corner cutting.

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;

use map::ObstacleShape;
use parry2d_f64::math::Vector;

use crate::path::PathModel;
use map::CollisionWorld;

/// How far outside the inflated boundary corner nodes sit, relative to the world's diagonal.
pub const CLEARANCE_MARGIN: f64 = 1e-6;

/// Settings of the graph.
#[derive(Clone, Copy, Debug)]
pub struct GraphOptions {
    /// Sides of the polygon circumscribing each circle.
    pub circle_sides: usize,
    /// When to give up the search (a service's deadline per request); `None`: never.
    pub deadline: Option<std::time::Instant>,
}

impl Default for GraphOptions {
    fn default() -> Self {
        GraphOptions {
            circle_sides: 48,
            deadline: None,
        }
    }
}

/// The corner nodes of the world's inflated obstacles that the robot may occupy.
pub fn corner_nodes(world: &CollisionWorld, options: GraphOptions) -> Vec<Vector> {
    corners(world, options).into_iter().map(|c| c.at).collect()
}

/// A corner node, and the directions from it to its neighbours on the polygon the nodes of its
/// obstacle make (the circumscribed polygon of an inflated circle, or of the rounded corner of
/// an inflated polygon, whose first and last sides run along the corner's edges).
#[derive(Clone, Copy, Debug)]
struct Corner {
    at: Vector,
    back: Vector,
    ahead: Vector,
}

impl Corner {
    /// Whether a shortest path may reach or leave this corner along `d`: the line along `d`
    /// through it only touches the polygon of its nodes there (both neighbours on one side).
    /// A line that cuts into the polygon at a corner is no edge of a shortest path, which
    /// turns at a corner only round the obstacle (the *tangent* visibility graph; it keeps the
    /// shortest path and drops most edges, so most segment checks).
    fn tangent(&self, d: Vector) -> bool {
        let (s1, s2) = (d.perp_dot(self.back), d.perp_dot(self.ahead));
        s1 * s2 >= -1e-9 * d.length_squared() * self.back.length() * self.ahead.length()
    }
}

/// The corners of every obstacle, each with its neighbours ([`Corner`]), those the robot may
/// occupy.
fn corners(world: &CollisionWorld, options: GraphOptions) -> Vec<Corner> {
    let (lo, hi) = world.free_bounds();
    let eps = CLEARANCE_MARGIN * (hi - lo).length().max(1.0);
    let r = world.radius() + eps;
    let sides = options.circle_sides.max(3);
    let mut nodes = Vec::new();
    for o in world.obstacles() {
        match o {
            ObstacleShape::Circle { center, radius, .. } => {
                let step = 2.0 * PI / sides as f64;
                let rho = (radius + r) / (step / 2.0).cos();
                let at = |j: usize| *center + Vector::from_angle(j as f64 * step) * rho;
                nodes.extend((0..sides).map(|j| Corner {
                    at: at(j),
                    back: at(j + sides - 1) - at(j),
                    ahead: at(j + 1) - at(j),
                }));
            }
            ObstacleShape::Polygon { outline, .. } => {
                // The fan of a vertex: a coarse one for a point robot, where all its nodes would
                // sit within `eps` of the vertex anyway.
                let max_step = if world.radius() > 0.0 {
                    2.0 * PI / sides as f64
                } else {
                    PI / 4.0
                };
                vertex_fans(outline, r, max_step, &mut nodes);
            }
        }
    }
    nodes.retain(|c| world.point_free(c.at));
    nodes
}

/// The fan of nodes round each convex vertex of a counter-clockwise `outline` at distance
/// `r`, at most `max_step` apart in angle: the vertices of the polygon circumscribing the
/// rounded corner, whose first and last sides run along the vertex's two edges.
fn vertex_fans(outline: &[Vector], r: f64, max_step: f64, nodes: &mut Vec<Corner>) {
    let n = outline.len();
    for i in 0..n {
        let (prev, v, next) = (outline[(i + n - 1) % n], outline[i], outline[(i + 1) % n]);
        let (e1, e2) = (v - prev, next - v);
        // Counter-clockwise outline: a convex vertex turns left.
        if e1.perp_dot(e2) <= 0.0 {
            continue;
        }
        // Outward normals of the two edges, and the exterior angle between them.
        let (n1, n2) = (-e1.perp().normalize(), -e2.perp().normalize());
        let a1 = n1.to_angle();
        let exterior = n1.angle_to(n2).abs();
        let k = (exterior / max_step).ceil().max(1.0) as usize;
        let step = exterior / k as f64;
        let rho = r / (step / 2.0).cos();
        let at = |j: usize| v + Vector::from_angle(a1 + (j as f64 + 0.5) * step) * rho;
        nodes.extend((0..k).map(|j| Corner {
            at: at(j),
            back: if j == 0 { -e1 } else { at(j - 1) - at(j) },
            ahead: if j + 1 == k { e2 } else { at(j + 1) - at(j) },
        }));
    }
}

#[derive(PartialEq)]
struct Open {
    f: f64,
    node: usize,
}

impl Eq for Open {}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Open {
    fn cmp(&self, other: &Self) -> Ordering {
        // A min-heap on f, ties broken by node index for determinism.
        other
            .f
            .total_cmp(&self.f)
            .then_with(|| other.node.cmp(&self.node))
    }
}

/// The shortest collision-free polyline from `start` to `goal` through the graph's nodes, or
/// `None` when the graph has no path (or start or goal is not free).
pub fn shortest_path(
    world: &CollisionWorld,
    start: Vector,
    goal: Vector,
    options: GraphOptions,
) -> Option<Vec<Vector>> {
    if let Some((grid, _)) = world.grid() {
        // A map's thousands of cell rectangles: search the grid instead, keeping the world's
        // radius from every cell's box.
        let need = world.radius() + crate::grid::slack(grid, world.radius());
        return crate::grid::shortest_path(world, need, start, goal, options.deadline);
    }
    if !world.point_free(start) || !world.point_free(goal) {
        return None;
    }
    if world.segment_free(start, goal) {
        return Some(vec![start, goal]);
    }
    let mut nodes = vec![start, goal];
    let mut corner: Vec<Option<Corner>> = vec![None, None];
    for c in corners(world, options) {
        nodes.push(c.at);
        corner.push(Some(c));
    }
    let n = nodes.len();
    let mut g = vec![f64::INFINITY; n];
    let mut parent = vec![usize::MAX; n];
    let mut closed = vec![false; n];
    let mut open = BinaryHeap::new();
    g[0] = 0.0;
    open.push(Open {
        f: (goal - start).length(),
        node: 0,
    });
    while let Some(Open { node: u, .. }) = open.pop() {
        if closed[u] {
            continue;
        }
        // An expansion checks up to n segments: the clock is read once per expansion.
        if crate::optim::passed(options.deadline) {
            return None;
        }
        closed[u] = true;
        if u == 1 {
            let mut path = vec![goal];
            let mut k = 1;
            while parent[k] != usize::MAX {
                k = parent[k];
                path.push(nodes[k]);
            }
            path.reverse();
            return Some(path);
        }
        for v in 0..n {
            if closed[v] {
                continue;
            }
            let way = nodes[v] - nodes[u];
            let d = g[u] + way.length();
            let tangent = |c: &Option<Corner>| c.is_none_or(|c| c.tangent(way));
            if d < g[v]
                && tangent(&corner[u])
                && tangent(&corner[v])
                && world.segment_free(nodes[u], nodes[v])
            {
                g[v] = d;
                parent[v] = u;
                open.push(Open {
                    f: d + (goal - nodes[v]).length(),
                    node: v,
                });
            }
        }
    }
    None
}

/// Shortens a collision-free polyline without making it collide: drops every vertex that a free
/// shortcut skips, then cuts corners (replaces a vertex by two points on its edges, as far in as
/// stays free), and repeats while that gains length.
pub fn tighten(world: &CollisionWorld, polyline: &[Vector]) -> Vec<Vector> {
    let mut path = shortcut(world, polyline);
    let mut length = PathModel::length(&path);
    for _ in 0..8 {
        let cut = cut_corners(world, &path);
        let cut = shortcut(world, &cut);
        let l = PathModel::length(&cut);
        if l >= length - 1e-9 * length.max(1.0) {
            break;
        }
        path = cut;
        length = l;
    }
    path
}

/// Greedy shortcuts: from each kept vertex, jump to the farthest vertex it sees.
pub fn shortcut(world: &CollisionWorld, polyline: &[Vector]) -> Vec<Vector> {
    let n = polyline.len();
    if n <= 2 {
        return polyline.to_vec();
    }
    let mut out = vec![polyline[0]];
    let mut i = 0;
    while i < n - 1 {
        let mut j = n - 1;
        while j > i + 1 && !world.segment_free(polyline[i], polyline[j]) {
            j -= 1;
        }
        out.push(polyline[j]);
        i = j;
    }
    out
}

fn cut_corners(world: &CollisionWorld, path: &[Vector]) -> Vec<Vector> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    // Chamfers keep this much clearance, so that their end points, which lie on free segments,
    // stay clearly free under rounding; and a cut must gain at least `min_gain`.
    let scale = {
        let (lo, hi) = world.free_bounds();
        (hi - lo).length().max(1.0)
    };
    let margin = CLEARANCE_MARGIN * scale;
    let min_gain = 1e-7 * scale;
    let mut out = vec![path[0]];
    for i in 1..path.len() - 1 {
        let a = *out.last().unwrap_or(&path[i - 1]);
        let (b, c) = (path[i], path[i + 1]);
        // The largest t in (0, 1/2] such that the chamfer from b + t(a − b) to b + t(c − b) is
        // free; found by bisection.
        let (mut lo, mut hi) = (0.0, 0.5);
        let chamfer = |t: f64| (b + (a - b) * t, b + (c - b) * t);
        let ok = |t: f64| {
            let (p, q) = chamfer(t);
            world.segment_clear(p, q, margin)
        };
        if ok(hi) {
            lo = hi;
        } else {
            for _ in 0..20 {
                let mid = 0.5 * (lo + hi);
                if ok(mid) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
        }
        let (p, q) = chamfer(lo);
        let gain = (p - b).length() + (q - b).length() - (q - p).length();
        if lo > 0.0 && gain > min_gain {
            out.push(p);
            out.push(q);
        } else {
            out.push(b);
        }
    }
    out.push(path[path.len() - 1]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    fn free_everywhere(world: &CollisionWorld, path: &[Vector]) -> bool {
        path.windows(2).all(|w| world.segment_free(w[0], w[1]))
    }

    #[test]
    fn around_a_square_the_path_is_exact() {
        let sq = ObstacleShape::polygon(&[v(40., 40.), v(60., 40.), v(60., 60.), v(40., 60.)])
            .expect("sq");
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), vec![sq], 0.0);
        let p = shortest_path(&w, v(50., 10.), v(50., 90.), GraphOptions::default()).expect("path");
        assert!(free_everywhere(&w, &p));
        let exact = 2.0 * (10f64.powi(2) + 30f64.powi(2)).sqrt() + 20.0;
        assert!(
            (PathModel::length(&p) - exact).abs() < 1e-3,
            "{}",
            PathModel::length(&p)
        );
    }

    #[test]
    fn around_a_disc_tightening_approaches_the_exact_length() {
        let disc = ObstacleShape::circle(v(50., 50.), 10.);
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), vec![disc], 0.0);
        let (s, g) = (v(50., 20.), v(50., 80.));
        let p = shortest_path(
            &w,
            s,
            g,
            GraphOptions {
                circle_sides: 12,
                ..GraphOptions::default()
            },
        )
        .expect("path");
        // Tangent segments plus the arc between the tangent points.
        let d: f64 = 30.0;
        let tangent = (d * d - 100.0).sqrt();
        let alpha = (10.0 / d).acos();
        let exact = 2.0 * tangent + 10.0 * (PI - 2.0 * alpha);
        let raw = PathModel::length(&p);
        let tight = tighten(&w, &p);
        let l = PathModel::length(&tight);
        assert!(free_everywhere(&w, &tight));
        assert!(raw > exact && l >= exact - 1e-6, "{raw} {l} {exact}");
        assert!(
            l - exact < 0.2 * (raw - exact) + 1e-3,
            "tightening gains: {raw} -> {l} (exact {exact})"
        );
    }

    /// The shortest path over every free edge between the same nodes (Dijkstra, no pruning).
    fn full_graph_length(w: &CollisionWorld, start: Vector, goal: Vector) -> Option<f64> {
        let mut nodes = vec![start, goal];
        nodes.extend(corner_nodes(w, GraphOptions::default()));
        let n = nodes.len();
        let mut dist = vec![f64::INFINITY; n];
        let mut done = vec![false; n];
        dist[0] = 0.0;
        loop {
            let u = (0..n)
                .filter(|&i| !done[i] && dist[i].is_finite())
                .min_by(|&a, &b| dist[a].total_cmp(&dist[b]))?;
            if u == 1 {
                return Some(dist[1]);
            }
            done[u] = true;
            for v in 0..n {
                let d = dist[u] + (nodes[v] - nodes[u]).length();
                if !done[v] && d < dist[v] && w.segment_free(nodes[u], nodes[v]) {
                    dist[v] = d;
                }
            }
        }
    }

    #[test]
    fn the_tangent_graph_keeps_the_shortest_path_of_the_whole_graph() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(33);
        for world in 0..4 {
            let mut obstacles = Vec::new();
            for _ in 0..10 {
                let c = v(rng.random_range(10.0..90.0), rng.random_range(10.0..90.0));
                if world % 2 == 0 {
                    obstacles.push(ObstacleShape::circle(c, rng.random_range(2.0..8.0)));
                } else {
                    // A rotated rectangle, counter-clockwise.
                    let (a, b) = (rng.random_range(2.0..9.0), rng.random_range(1.0..4.0));
                    let t: f64 = rng.random_range(0.0..PI);
                    let (u, n) = (Vector::from_angle(t), Vector::from_angle(t + PI / 2.0));
                    let corners = [-u * a - n * b, u * a - n * b, u * a + n * b, -u * a + n * b];
                    obstacles.push(ObstacleShape::polygon(&corners.map(|k| c + k)).expect("box"));
                }
            }
            let w = CollisionWorld::new(v(0., 0.), v(100., 100.), obstacles, 0.5);
            for _ in 0..5 {
                let start = v(rng.random_range(1.0..99.0), rng.random_range(1.0..99.0));
                let goal = v(rng.random_range(1.0..99.0), rng.random_range(1.0..99.0));
                let full = full_graph_length(&w, start, goal);
                let tangent = shortest_path(&w, start, goal, GraphOptions::default());
                match (full, tangent) {
                    (None, None) => {}
                    (Some(l), Some(p)) => {
                        let length: f64 = p.windows(2).map(|s| (s[1] - s[0]).length()).sum();
                        assert!(free_everywhere(&w, &p));
                        assert!((length - l).abs() <= 1e-9 * l.max(1.0), "{length} != {l}");
                    }
                    other => panic!("world {world}: {start:?} -> {goal:?}: {other:?}"),
                }
            }
        }
    }

    #[test]
    fn a_tangent_touches_a_corner_and_a_cut_does_not() {
        // The corner of a square's node polygon at the origin, the square to the upper right.
        let c = Corner {
            at: v(0.0, 0.0),
            back: v(0.0, 1.0),
            ahead: v(1.0, 0.0),
        };
        assert!(
            c.tangent(v(1.0, -1.0)),
            "along the diagonal outside: touches"
        );
        assert!(c.tangent(v(1.0, 0.0)), "along a side");
        assert!(!c.tangent(v(1.0, 1.0)), "into the square");
        assert!(!c.tangent(v(-1.0, -1.0)), "out of it from inside");
    }

    #[test]
    fn a_detour_away_from_the_goal_is_found() {
        // A cup around the start: the way out leads away from the goal first.
        let cup = ObstacleShape::polygon(&[
            v(20., 20.),
            v(80., 20.),
            v(80., 80.),
            v(20., 80.),
            v(20., 74.),
            v(74., 74.),
            v(74., 26.),
            v(20., 26.),
        ])
        .expect("cup");
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), vec![cup], 0.0);
        let p = shortest_path(&w, v(60., 50.), v(95., 50.), GraphOptions::default()).expect("path");
        assert!(free_everywhere(&w, &p));
        assert!(
            p.iter().any(|q| q.x < 20.0),
            "leaves the cup on the far side: {p:?}"
        );
    }

    #[test]
    fn no_path_when_the_goal_is_walled_in() {
        let ring: Vec<_> = [[v(0., 40.), v(100., 40.), v(100., 42.), v(0., 42.)]]
            .iter()
            .map(|p| ObstacleShape::polygon(p).expect("wall"))
            .collect();
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), ring, 0.0);
        assert!(shortest_path(&w, v(50., 10.), v(50., 90.), GraphOptions::default()).is_none());
    }

    #[test]
    fn a_narrow_gap_is_used() {
        // Two walls leave a gap of 1 unit at x in 49.5..50.5.
        let left =
            ObstacleShape::polygon(&[v(-10., 48.), v(49.5, 48.), v(49.5, 52.), v(-10., 52.)])
                .expect("l");
        let right =
            ObstacleShape::polygon(&[v(50.5, 48.), v(110., 48.), v(110., 52.), v(50.5, 52.)])
                .expect("r");
        let w = CollisionWorld::new(v(0., 0.), v(100., 100.), vec![left, right], 0.0);
        let p = shortest_path(&w, v(10., 10.), v(90., 90.), GraphOptions::default())
            .expect("through the gap");
        assert!(free_everywhere(&w, &p));
        let w2 = CollisionWorld::new(v(0., 0.), v(100., 100.), w.obstacles().to_vec(), 0.6);
        assert!(
            shortest_path(&w2, v(10., 10.), v(90., 90.), GraphOptions::default()).is_none(),
            "too wide a robot"
        );
    }
}
