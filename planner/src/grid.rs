//! Shortest paths on an occupancy grid, for worlds made from a map ([`map::grid`]): where a
//! visibility graph would join thousands of rectangle corners, an 8-connected A* over a
//! lattice of the cells finds the way, and string pulling against the exact world
//! straightens it.
//!
//! The lattice's nodes are the centres of blocks of k × k cells (k odd, about a sixth of the
//! clearance in cells, at most 8): a robot many cells wide needs no search at every cell. A
//! node may be crossed when its cell's centre is farther than the clearance asked (`need`)
//! from every blocked cell's centre, as a costmap's inflation measures it (the map's distance
//! field), and it is free of the world's other obstacles (a scenario's own shapes, a replan's
//! movers). A segment between neighbouring nodes then keeps `need -` [`slack`] from every
//! blocked cell's box (half a move's diagonal, half a cell's diagonal), so the path is free
//! in a world inflated by that much, where it is pulled and tightened.
//!
//! Start and goal join the nodes around them by exact segments. The heuristic is the octile
//! distance, so the path found is a shortest 8-connected path of the lattice up to the last
//! hop; string pulling ([`pull`]) then keeps only the corners the exact world needs, and the
//! planner's tightening does the rest.

use std::f64::consts::SQRT_2;
use std::time::Instant;

use map::grid::BlockedGrid;
use map::{CollisionWorld, ObstacleShape, Vector};

/// How many nodes around start and goal are tried for the first and last hop, beyond those
/// the clearance rules out.
const HOP_NODES: i64 = 3;

/// The largest block side of the lattice, in cells.
const MAX_BLOCK: usize = 8;

/// The block side, in cells, of the lattice for a clearance `need`: odd (so that a node is a
/// cell's centre), about a sixth of `need`, at most [`MAX_BLOCK`].
fn block(grid: &BlockedGrid, need: f64) -> usize {
    let k = ((need / (6.0 * grid.resolution())).floor() as usize).clamp(1, MAX_BLOCK);
    if k.is_multiple_of(2) { k - 1 } else { k }
}

/// How much closer than a node's own clearance (read from cell centres) the segments of a
/// lattice path for `need` may come to a blocked cell's box: half a move's diagonal and half
/// a cell's diagonal. A path whose nodes keep `need` keeps `need - slack` everywhere.
pub fn slack(grid: &BlockedGrid, need: f64) -> f64 {
    let res = grid.resolution();
    (block(grid, need) as f64 * res + res) * SQRT_2 / 2.0
}

/// The lattice over a grid, and which nodes may be crossed (decided on first look).
struct Lattice<'a> {
    grid: &'a BlockedGrid,
    field: &'a [f32],
    /// Cells per block side.
    k: usize,
    /// Nodes across and up.
    w: usize,
    h: usize,
    /// Metres between neighbouring nodes.
    step: f64,
    /// What the distance field must exceed at a node's cell.
    need: f32,
    others: CollisionWorld,
    known: Vec<u8>,
}

impl map::grid::Lattice for Lattice<'_> {
    fn size(&self) -> (usize, usize) {
        (self.w, self.h)
    }

    fn step(&self) -> f64 {
        self.step
    }

    fn crossable(&mut self, x: usize, y: usize) -> bool {
        self.ok(x, y)
    }
}

impl<'a> Lattice<'a> {
    fn new(grid: &'a BlockedGrid, need: f64, others: CollisionWorld) -> Lattice<'a> {
        let k = block(grid, need);
        let (cw, ch) = grid.size();
        let (w, h) = (cw.div_ceil(k), ch.div_ceil(k));
        Lattice {
            grid,
            field: grid.distance_field(),
            k,
            w,
            h,
            step: k as f64 * grid.resolution(),
            need: need as f32,
            others,
            known: vec![0; w * h],
        }
    }

    /// The cell a node's clearance is read at.
    fn cell(&self, x: usize, y: usize) -> (usize, usize) {
        (x * self.k + self.k / 2, y * self.k + self.k / 2)
    }

    fn center(&self, x: usize, y: usize) -> Vector {
        let o = self.grid.center(0, 0) - Vector::splat(self.grid.resolution() / 2.0);
        o + Vector::new((x as f64 + 0.5) * self.step, (y as f64 + 0.5) * self.step)
    }

    fn node_of(&self, p: Vector) -> Option<(usize, usize)> {
        let o = self.grid.center(0, 0) - Vector::splat(self.grid.resolution() / 2.0);
        let f = (p - o) / self.step;
        if !(f.x.is_finite() && f.y.is_finite()) || f.x < 0.0 || f.y < 0.0 {
            return None;
        }
        let (x, y) = (f.x.floor() as usize, f.y.floor() as usize);
        (x < self.w && y < self.h).then_some((x, y))
    }

    fn ok(&mut self, x: usize, y: usize) -> bool {
        let i = y * self.w + x;
        match self.known[i] {
            1 => true,
            2 => false,
            _ => {
                let (cx, cy) = self.cell(x, y);
                let (gw, gh) = self.grid.size();
                let ok = cx < gw
                    && cy < gh
                    && self.field[self.grid.index(cx, cy)] > self.need
                    && (self.others.obstacles().is_empty()
                        || self.others.point_free(self.center(x, y)));
                self.known[i] = if ok { 1 } else { 2 };
                ok
            }
        }
    }
}

/// The nodes within reach of `p` that may be crossed and that `p` sees in the exact world,
/// with the hop's length.
fn hops(world: &CollisionWorld, nodes: &mut Lattice<'_>, p: Vector) -> Vec<(usize, usize, f64)> {
    let reach = ((f64::from(nodes.need) + nodes.step) / nodes.step).ceil() as i64 + HOP_NODES;
    let Some((cx, cy)) = nodes.node_of(p) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for y in (cy as i64 - reach).max(0)..=(cy as i64 + reach).min(nodes.h as i64 - 1) {
        for x in (cx as i64 - reach).max(0)..=(cx as i64 + reach).min(nodes.w as i64 - 1) {
            let (x, y) = (x as usize, y as usize);
            if nodes.ok(x, y) {
                let c = nodes.center(x, y);
                if world.segment_free(p, c) {
                    out.push((x, y, (c - p).length()));
                }
            }
        }
    }
    out
}

/// A shortest path from `start` to `goal` over the grid of `world` ([`CollisionWorld::grid`])
/// whose nodes are farther than `need` from every blocked cell's centre (a costmap's
/// inflation), string-pulled in `world`, which must be inflated by at most `need -`
/// [`slack`]; `None` when the world has no grid, start or goal is not free, no path exists at
/// this clearance, or `deadline` passed.
pub fn shortest_path(
    world: &CollisionWorld,
    need: f64,
    start: Vector,
    goal: Vector,
    deadline: Option<Instant>,
) -> Option<Vec<Vector>> {
    let (grid, rects) = world.grid()?;
    if !world.point_free(start) || !world.point_free(goal) {
        return None;
    }
    if world.segment_free(start, goal) {
        return Some(vec![start, goal]);
    }
    let others: Vec<ObstacleShape> = world
        .obstacles()
        .iter()
        .enumerate()
        .filter(|(i, _)| !rects.contains(i))
        .map(|(_, o)| o.clone())
        .collect();
    let (lo, hi) = world.free_bounds();
    let pad = Vector::splat(world.radius());
    let others = CollisionWorld::new(lo - pad, hi + pad, others, world.radius());
    let mut nodes = Lattice::new(grid, need, others);
    let firsts = hops(world, &mut nodes, start);
    let lasts = hops(world, &mut nodes, goal);
    if firsts.is_empty() || lasts.is_empty() {
        return None;
    }
    let origin = nodes.center(0, 0);
    let target = ((goal - origin) / nodes.step).into();
    let mut pops = 0u32;
    let (found, _) = map::grid::shortest_8(&mut nodes, target, &firsts, &lasts, || {
        pops = pops.wrapping_add(1);
        pops.is_multiple_of(4096) && crate::optim::passed(deadline)
    })?;
    let mut path = vec![start];
    path.extend(found.iter().map(|&(x, y)| nodes.center(x, y)));
    path.push(goal);
    Some(pull(world, &straights(&path)))
}

/// `path` without the points inside straight runs.
fn straights(path: &[Vector]) -> Vec<Vector> {
    let mut out: Vec<Vector> = Vec::with_capacity(path.len());
    for &p in path {
        while out.len() >= 2 {
            let (a, b) = (out[out.len() - 2], out[out.len() - 1]);
            if (b - a).perp_dot(p - b).abs() <= 1e-12 * (b - a).length_squared().max(1e-12)
                && (b - a).dot(p - b) > 0.0
            {
                out.pop();
            } else {
                break;
            }
        }
        out.push(p);
    }
    out
}

/// String pulling: from each kept point, the farthest point ahead it still sees in a row.
/// Each point is checked once against the current anchor, so the work is linear in the path.
pub fn pull(world: &CollisionWorld, path: &[Vector]) -> Vec<Vector> {
    if path.len() <= 2 {
        return path.to_vec();
    }
    let mut out = vec![path[0]];
    let mut anchor = path[0];
    for k in 1..path.len() - 1 {
        if !world.segment_free(anchor, path[k + 1]) {
            anchor = path[k];
            out.push(anchor);
        }
    }
    out.push(path[path.len() - 1]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    /// A 10 m × 10 m map at 0.1 m with a wall across x = 5 from y = 0 to y = 8.
    fn walled() -> CollisionWorld {
        let (w, h) = (100, 100);
        let blocked: Vec<bool> = (0..w * h)
            .map(|i| {
                let (x, y) = (i % w, i / w);
                (49..51).contains(&x) && y < 80
            })
            .collect();
        let grid = BlockedGrid::new(w, h, 0.1, [0.0, 0.0], blocked);
        let shapes: Vec<ObstacleShape> = grid
            .obstacles()
            .iter()
            .filter_map(map::Obstacle::shape)
            .collect();
        let n = shapes.len();
        CollisionWorld::new(Vector::ZERO, Vector::splat(10.0), shapes, 0.3)
            .with_grid(Arc::new(grid), 0..n)
    }

    #[test]
    fn the_path_goes_round_the_wall_and_touches_no_blocked_cell() {
        let world = walled();
        let (start, goal) = (Vector::new(2.0, 2.0), Vector::new(8.0, 2.0));
        let (grid, _) = world.grid().expect("grid");
        let need = 0.3 + slack(grid, 0.3);
        let found = shortest_path(&world, need, start, goal, None).expect("a way round");
        let pulled: f64 = found.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        let path = crate::visibility::tighten(&world, &found);
        for w in path.windows(2) {
            assert!(world.segment_free(w[0], w[1]));
            assert!(!grid.segment_touches(w[0], w[1], 0.3), "{w:?}");
        }
        let length: f64 = path.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        // Round the wall's top corners (4.9, 8) and (5.1, 8) at 0.3: two tangents, two arcs
        // of the 64.2° turn, and the wall's width.
        let d = (2.9f64.powi(2) + 6.0f64.powi(2)).sqrt();
        let turn = 6.0f64.atan2(2.9);
        let ideal = 2.0 * (d * d - 0.09).sqrt() + 2.0 * 0.3 * turn + 0.2;
        assert!(
            length < ideal * 1.005,
            "{length} (pulled {pulled}) vs {ideal}"
        );
        assert!(pulled < ideal * 1.03, "{pulled} vs {ideal}");
        assert!(found.len() <= 5, "{found:?}");
    }

    #[test]
    fn a_closed_wall_has_no_path_and_other_obstacles_are_avoided() {
        let world = walled();
        let blocker = ObstacleShape::circle(Vector::new(5.0, 9.0), 1.2);
        let mut shapes = world.obstacles().to_vec();
        let n = shapes.len();
        shapes.push(blocker);
        let (grid, _) = world.grid().expect("grid");
        let grid = Arc::new(BlockedGrid::new(
            100,
            100,
            0.1,
            [0.0, 0.0],
            (0..100 * 100)
                .map(|i| {
                    let (x, y) = (i % 100, i / 100);
                    grid.is_blocked(x as i64, y as i64)
                })
                .collect(),
        ));
        let closed = CollisionWorld::new(Vector::ZERO, Vector::splat(10.0), shapes, 0.3)
            .with_grid(grid, 0..n);
        let need = 0.3 + 0.1;
        assert!(
            shortest_path(
                &closed,
                need,
                Vector::new(2.0, 2.0),
                Vector::new(8.0, 2.0),
                None
            )
            .is_none()
        );
    }
}
