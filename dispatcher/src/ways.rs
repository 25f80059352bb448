//! Ways on the map, as a robot would drive them: the length of the shortest 16-connected way
//! over a grid of the cells a robot of some radius may stand in, from a place to every
//! cell (Dijkstra over the grid's cells, its distances in one array: `pathfinding`'s
//! `dijkstra_all` keeps them in a hash map, and took 59 ms for an 8-connected field on the
//! warehouse map's 250 000 cells against this one's 12; 16-connected, this one takes 26,
//! `cargo bench -p dispatcher`). The dispatcher ranks robots for a task by it (the
//! planned way, not the straight line: on a warehouse map the robot across the rack is far),
//! and the lifelong benchmark measures a task's shortest possible time with it.
//!
//! The grid covers the world bounds with square cells of at least [`MIN_CELL`] and at most
//! [`MAX_CELLS`] cells; a cell is free when its centre is free on the map inflated by the
//! radius ([`map::CollisionWorld::point_free`]). A step goes to one of the 8 neighbours or a
//! knight's move away (a way then overestimates the straight line by 2.8 % at most, against
//! 8 % with 8 neighbours, which would give time ratios under 1), and needs every cell it
//! crosses free, so that no way cuts a corner. A place whose own cell is not free (a goal beside a
//! wall, finer than the grid) starts from the free cells around it, its distance to each
//! added. The grid's connected parts are labelled once, so that whether a task's places
//! can be reached (checked on every submission) costs no field.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use map::{CollisionWorld, Point, Vector};
use proto::Scenario;

/// The smallest cell side.
pub const MIN_CELL: f64 = 0.1;

/// The most cells a grid has.
pub const MAX_CELLS: usize = 250_000;

/// Costs are integers: millimetres.
const SCALE: f64 = 1000.0;

/// The distance of a cell not reached.
const UNREACHED: u32 = u32::MAX;

/// The steps from a cell: its 8 neighbours and the 8 knight's moves.
const STEPS: [(i64, i64); 16] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
    (2, 1),
    (1, 2),
    (-1, 2),
    (-2, 1),
    (-2, -1),
    (-1, -2),
    (1, -2),
    (2, -1),
];

/// The free cells of a map for one robot radius.
#[derive(Clone, Debug)]
pub struct Ways {
    lo: Vector,
    cell: f64,
    w: usize,
    h: usize,
    free: Vec<bool>,
    /// Each cell's connected part (cells joined by steps), [`UNREACHED`] for blocked ones:
    /// whether two places are connected is known without a field.
    parts: Vec<u32>,
}

/// The distances from one place to every cell it reaches.
#[derive(Clone, Debug)]
pub struct Field<'a> {
    ways: &'a Ways,
    /// Millimetres, by cell; [`UNREACHED`] for a cell not reached.
    dist: Vec<u32>,
}

impl Ways {
    /// The grid of `scenario`'s map for a robot of `radius`.
    pub fn new(scenario: &Scenario, radius: f64) -> Ways {
        Ways::on(&scenario.collision_world(radius))
    }

    /// The grid of `world` (the obstacles inflated by the robot's radius).
    pub fn on(world: &CollisionWorld) -> Ways {
        let (lo, hi) = (world.free_bounds().0, world.free_bounds().1);
        let size = (hi - lo).max(Vector::splat(1e-6));
        let cell = (size.x * size.y / MAX_CELLS as f64).sqrt().max(MIN_CELL);
        let (w, h) = (
            ((size.x / cell).ceil() as usize).max(1),
            ((size.y / cell).ceil() as usize).max(1),
        );
        let mut free = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let c = lo + Vector::new((x as f64 + 0.5) * cell, (y as f64 + 0.5) * cell);
                free[y * w + x] = world.point_free(c);
            }
        }
        let mut ways = Ways {
            lo,
            cell,
            w,
            h,
            parts: vec![UNREACHED; free.len()],
            free,
        };
        ways.label_parts();
        ways
    }

    /// Labels the connected parts of the free cells (a flood fill from each cell not yet
    /// labelled; steps are symmetric, so a part is whatever one fill reaches).
    fn label_parts(&mut self) {
        let mut next = 0;
        let mut stack = Vec::new();
        for seed in 0..self.free.len() {
            if !self.free[seed] || self.parts[seed] != UNREACHED {
                continue;
            }
            self.parts[seed] = next;
            stack.push(seed);
            while let Some(i) = stack.pop() {
                let mut reached = Vec::with_capacity(STEPS.len());
                self.for_each_step(i, |j, _| reached.push(j));
                for j in reached {
                    if self.parts[j] == UNREACHED {
                        self.parts[j] = next;
                        stack.push(j);
                    }
                }
            }
            next += 1;
        }
    }

    /// Whether a free cell is near `p` (a robot may start a way from it).
    pub fn reaches(&self, p: Point) -> bool {
        !self.entries(p).is_empty()
    }

    /// Whether a way connects `a` and `b` (without measuring it).
    pub fn connected(&self, a: Point, b: Point) -> bool {
        let of_b: Vec<u32> = self
            .entries(b)
            .iter()
            .map(|(i, _)| self.parts[*i])
            .collect();
        self.entries(a)
            .iter()
            .any(|(i, _)| of_b.contains(&self.parts[*i]))
    }

    /// The side of a cell.
    pub fn cell(&self) -> f64 {
        self.cell
    }

    fn cell_of(&self, p: Point) -> Option<(usize, usize)> {
        let (x, y) = (
            (p[0] - self.lo.x) / self.cell,
            (p[1] - self.lo.y) / self.cell,
        );
        if !(x.is_finite() && y.is_finite()) || x < 0.0 || y < 0.0 {
            return None;
        }
        let (x, y) = (x as usize, y as usize);
        (x < self.w && y < self.h).then_some((x, y))
    }

    fn centre(&self, i: usize) -> Vector {
        let (x, y) = (i % self.w, i / self.w);
        self.lo + Vector::new((x as f64 + 0.5) * self.cell, (y as f64 + 0.5) * self.cell)
    }

    fn is_free(&self, x: i64, y: i64) -> bool {
        x >= 0
            && y >= 0
            && (x as usize) < self.w
            && (y as usize) < self.h
            && self.free[y as usize * self.w + x as usize]
    }

    /// The free cells within two cells of `p`, each with its distance from `p` (mm).
    fn entries(&self, p: Point) -> Vec<(usize, u32)> {
        let Some((cx, cy)) = self.cell_of(p) else {
            return Vec::new();
        };
        let at = Vector::new(p[0], p[1]);
        let mut out = Vec::new();
        for dy in -2i64..=2 {
            for dx in -2i64..=2 {
                let (x, y) = (cx as i64 + dx, cy as i64 + dy);
                if self.is_free(x, y) {
                    let i = y as usize * self.w + x as usize;
                    let d = (self.centre(i) - at).length();
                    out.push((i, (d * SCALE).round() as u32));
                }
            }
        }
        // Its own cell alone, when free.
        if let Some(own) = out.iter().find(|(i, _)| *i == cy * self.w + cx) {
            return vec![*own];
        }
        out
    }

    /// Calls `f` with each cell one step from free cell `i` and the step's cost (mm): the 8
    /// neighbours and the 8 knight's moves (16-connected: a way is at most 2.8 % longer than
    /// the straight line where nothing is in the way, against 8 % with 8 neighbours), each
    /// only where every cell it crosses is free.
    fn for_each_step(&self, i: usize, mut f: impl FnMut(usize, u32)) {
        let (x, y) = ((i % self.w) as i64, (i / self.w) as i64);
        let cost = |k: f64| (self.cell * k * SCALE).round() as u32;
        let (straight, diagonal, knight) =
            (cost(1.0), cost(std::f64::consts::SQRT_2), cost(5f64.sqrt()));
        for (dx, dy) in STEPS {
            if !self.is_free(x + dx, y + dy) {
                continue;
            }
            // The cells the step crosses on its way.
            let crossed = match (dx.abs(), dy.abs()) {
                (1, 1) => [(dx, 0), (0, dy)],
                (2, 1) => [(dx / 2, 0), (dx / 2, dy)],
                (1, 2) => [(0, dy / 2), (dx, dy / 2)],
                _ => [(0, 0), (0, 0)],
            };
            if !crossed.iter().all(|(cx, cy)| self.is_free(x + cx, y + cy)) {
                continue;
            }
            let step = match dx.abs() + dy.abs() {
                1 => straight,
                2 => diagonal,
                _ => knight,
            };
            f((y + dy) as usize * self.w + (x + dx) as usize, step);
        }
    }

    /// The distances from `place` to every cell it reaches; `None` when no free cell is
    /// near it.
    pub fn from(&self, place: Point) -> Option<Field<'_>> {
        let entries = self.entries(place);
        if entries.is_empty() {
            return None;
        }
        let mut dist = vec![UNREACHED; self.free.len()];
        let mut heap = BinaryHeap::new();
        for (i, d) in entries {
            if d < dist[i] {
                dist[i] = d;
                heap.push(Reverse((d, i)));
            }
        }
        while let Some(Reverse((d, i))) = heap.pop() {
            if d > dist[i] {
                continue;
            }
            self.for_each_step(i, |j, cost| {
                let via = d.saturating_add(cost);
                if via < dist[j] {
                    dist[j] = via;
                    heap.push(Reverse((via, j)));
                }
            });
        }
        Some(Field { ways: self, dist })
    }

    /// The way from `a` to `b`; `None` when none connects them.
    pub fn between(&self, a: Point, b: Point) -> Option<f64> {
        self.from(a)?.to(b)
    }
}

impl Field<'_> {
    /// The way to `p` (from the field's place); `None` when it is not reached.
    pub fn to(&self, p: Point) -> Option<f64> {
        self.ways
            .entries(p)
            .into_iter()
            .filter(|(i, _)| self.dist[*i] != UNREACHED)
            .map(|(i, d)| u64::from(self.dist[i]) + u64::from(d))
            .min()
            .map(|mm| mm as f64 / SCALE)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(text: &str) -> Scenario {
        Scenario::from_toml(text, "t.toml").expect("valid")
    }

    #[test]
    fn the_way_goes_round_a_wall_not_through_it() {
        // A wall from y = 0 to 16 at x = 10: from (5, 5) to (15, 5) the way goes over it.
        let s = scenario(
            "[world]\nbounds = [0.0, 0.0, 20.0, 20.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[9.5, 0.0], [10.5, 0.0], [10.5, 16.0], [9.5, 16.0]]\n",
        );
        let ways = Ways::new(&s, 0.5);
        let d = ways.between([5.0, 5.0], [15.0, 5.0]).expect("connected");
        // Straight it is 10; round the wall's end (inflated to 16.5) 2 × hypot(5, 11.5) ≈ 25.1,
        // and on the grid (no corner cut) a little more.
        assert!(d > 24.5 && d < 29.0, "{d}");
        let open = ways.between([5.0, 18.0], [15.0, 18.0]).expect("connected");
        assert!((open - 10.0).abs() < 0.5, "{open}");
    }

    #[test]
    fn an_open_way_is_within_a_few_percent_of_the_straight_line() {
        // With 8 neighbours a way at 22.5° from an axis is 8 % too long; knight's moves keep
        // every heading within 2.8 % (and a little for the cells' rounding).
        let s = scenario("[world]\nbounds = [0.0, 0.0, 40.0, 40.0]\n");
        let ways = Ways::new(&s, 0.5);
        for (dx, dy) in [
            (30.0, 0.0),
            (30.0, 12.4),
            (20.0, 20.0),
            (12.0, 30.0),
            (25.0, 5.0),
        ] {
            let d = ways
                .between([5.0, 5.0], [5.0 + dx, 5.0 + dy])
                .expect("open");
            let straight: f64 = f64::hypot(dx, dy);
            assert!(d >= straight - 2.0 * ways.cell(), "{d} against {straight}");
            assert!(
                d <= straight * 1.03 + 2.0 * ways.cell(),
                "{d} against {straight}"
            );
        }
    }

    #[test]
    fn a_walled_in_place_is_not_reached() {
        let s = scenario(
            "[world]\nbounds = [0.0, 0.0, 20.0, 20.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[9.5, 0.0], [10.5, 0.0], [10.5, 20.0], [9.5, 20.0]]\n",
        );
        let ways = Ways::new(&s, 0.5);
        assert_eq!(ways.between([5.0, 5.0], [15.0, 5.0]), None);
        assert!(!ways.connected([5.0, 5.0], [15.0, 5.0]));
        assert!(ways.connected([5.0, 5.0], [2.0, 18.0]));
        assert!(ways.connected([15.0, 5.0], [18.0, 18.0]));
        assert!(ways.from([10.0, 5.0]).is_none(), "inside the wall");
        assert!(!ways.reaches([10.0, 5.0]));
        assert!(!ways.connected([10.0, 5.0], [5.0, 5.0]));
        assert!(ways.from([f64::NAN, 5.0]).is_none());
        assert!(!ways.reaches([f64::NAN, 5.0]));
    }

    #[test]
    fn parts_agree_with_the_fields() {
        // Three rooms, two of them joined by a door: connected exactly where a field reaches.
        let s = scenario(
            "[world]\nbounds = [0.0, 0.0, 30.0, 10.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[9.5, 0.0], [10.5, 0.0], [10.5, 10.0], [9.5, 10.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[19.5, 0.0], [20.5, 0.0], [20.5, 6.0], [19.5, 6.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[19.5, 8.5], [20.5, 8.5], [20.5, 10.0], [19.5, 10.0]]\n",
        );
        let ways = Ways::new(&s, 0.5);
        let places = [
            [5.0, 5.0],
            [15.0, 2.0],
            [25.0, 2.0],
            [15.0, 9.0],
            [28.0, 9.0],
        ];
        for a in places {
            for b in places {
                let measured = ways.between(a, b).is_some();
                assert_eq!(ways.connected(a, b), measured, "{a:?} {b:?}");
            }
        }
        assert!(ways.connected([15.0, 2.0], [25.0, 2.0]), "through the door");
        // The same both ways (the dispatcher measures from a task to every robot).
        for a in places {
            for b in places {
                assert_eq!(ways.between(a, b), ways.between(b, a), "{a:?} {b:?}");
            }
        }
        assert!(!ways.connected([5.0, 5.0], [25.0, 2.0]));
    }
}
