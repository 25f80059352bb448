//! Scenario generators: seeded random episodes, the antipodal circle and the doorway swap,
//! as scenario TOML (`fleet scenario …`, and the episodes of `fleet bench nav`).
//!
//! **Random episodes** ([`RandomParams`], defaults in brackets): a square world [200 × 200];
//! [3–7] static obstacles, each a circle of radius [6–14] or a convex polygon (a random
//! triangle to hexagon inscribed in such a circle); [2–6] moving obstacles of radius [1–3],
//! each going back and forth between two points at [0.4–0.8] of the slowest robot's speed;
//! [1–4] robots of radius [0–1.5] and speed [1.5–2.5], with start and goal at least [60]
//! apart. Sensors have noise (σ = 0.1) and a 10 Hz rate; the clock is lockstep at 0.1 s.
//!
//! Placement rules, so that an episode can be done: a start or a goal keeps the robot's
//! radius plus its clearance plus 1 from every static obstacle and the bounds, and radius
//! plus 2 from every other robot's start and goal; a mover's path keeps its radius plus 1
//! from every static obstacle and its radius plus the collision distance d_c from every
//! start and goal (a robot that has arrived stands still; a mover driving over a goal would
//! hit it whatever the robot does). A draw that breaks a rule is drawn again; the seed fixes
//! every draw.
//!
//! **The circle** ([`circle`]): N robots evenly on a circle of radius max(80, 1.8·N), each
//! going to the opposite point, speed 2, radius 0.5, no obstacles: the standard symmetric
//! benchmark of multi-robot avoidance.
//!
//! **The doorway swap** ([`doorway`]): a wall across the middle of a 160 × 120 world with one
//! gap 6 wide; N robots on each side, in two columns, each going to the mirror place on the
//! other side.

use std::fmt::Write as _;

use map::shape::point_segment_distance;
use map::world::Placement;
use map::{CollisionWorld, ObstacleShape, Vector};
use rand::{Rng, RngExt, SeedableRng};

/// The ranges of a random episode.
#[derive(Clone, Debug, PartialEq)]
pub struct RandomParams {
    /// The side of the square world.
    pub size: f64,
    /// Static obstacles, inclusive range.
    pub obstacles: (usize, usize),
    /// A static obstacle's (circumscribed) radius.
    pub obstacle_radius: (f64, f64),
    /// Moving obstacles, inclusive range.
    pub movers: (usize, usize),
    /// A mover's radius.
    pub mover_radius: (f64, f64),
    /// A mover's speed as a fraction of the slowest robot's.
    pub mover_speed: (f64, f64),
    /// Robots, inclusive range.
    pub robots: (usize, usize),
    /// A robot's radius.
    pub robot_radius: (f64, f64),
    /// A robot's speed.
    pub robot_speed: (f64, f64),
    /// The least distance from a robot's start to its goal.
    pub min_trip: f64,
    /// What a mover's path keeps from every start and goal beyond both radii: d_c by
    /// default; 0 lets movers drive over them (robots that have arrived must step aside).
    pub mover_gap: f64,
}

impl Default for RandomParams {
    fn default() -> Self {
        RandomParams {
            size: 200.0,
            obstacles: (3, 7),
            obstacle_radius: (6.0, 14.0),
            movers: (2, 6),
            mover_radius: (1.0, 3.0),
            mover_speed: (0.4, 0.8),
            robots: (1, 4),
            robot_radius: (0.0, 1.5),
            robot_speed: (1.5, 2.5),
            min_trip: 60.0,
            mover_gap: D_C,
        }
    }
}

impl RandomParams {
    /// A fleet of `n` robots of radius 0.5 in a square of side 64·√n, with 0.6·n static
    /// obstacles of radius 3–8 and n/10 movers: the scale episodes of `fleet bench nav
    /// --scale`.
    pub fn scale(n: usize) -> RandomParams {
        let n = n.max(1);
        let statics = (0.6 * n as f64).round() as usize;
        RandomParams {
            size: 64.0 * (n as f64).sqrt().max(3.2),
            obstacles: (statics, statics),
            obstacle_radius: (3.0, 8.0),
            movers: (n / 10, n / 10),
            mover_radius: (1.0, 2.0),
            robots: (n, n),
            robot_radius: (0.5, 0.5),
            min_trip: 60.0,
            ..RandomParams::default()
        }
    }
}

/// The collision distance d_c the generator keeps movers' paths from starts and goals: the
/// `[morphin]` default.
const D_C: f64 = 5.0;
/// The clearance the generator leaves around starts and goals: the `[planner]` default.
const CLEARANCE: f64 = 1.0;
/// Draws of one item before the generator gives up on it (the episode has one fewer).
const TRIES: usize = 500;

fn uniform(rng: &mut impl Rng, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        rng.random_range(lo..hi)
    } else {
        lo
    }
}

fn count(rng: &mut impl Rng, (lo, hi): (usize, usize)) -> usize {
    if hi > lo {
        rng.random_range(lo..=hi)
    } else {
        lo
    }
}

fn point(p: Vector) -> String {
    format!("[{:.3}, {:.3}]", p.x, p.y)
}

/// A random episode of `seed`, as scenario TOML.
pub fn random(seed: u64, params: &RandomParams) -> String {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let size = params.size;
    let mut toml = format!(
        "description = \"random episode, seed {seed}\"\n\n[world]\nbounds = [0.0, 0.0, {size:.1}, {size:.1}]\n"
    );
    let shapes = random_statics(&mut rng, params, &mut toml);
    let robots = random_robots(&mut rng, params, &shapes);
    toml.push_str(&robots.toml);
    random_movers(&mut rng, params, &shapes, &robots, &mut toml);
    // Three times the longest trip at the slowest speed, and at least 8 minutes.
    let limit = (3.0 * size * std::f64::consts::SQRT_2 / params.robot_speed.0).max(480.0);
    let _ = write!(
        toml,
        "\n[sensors]\nrate_hz = 10.0\nnoise_std = 0.1\nseed = {seed}\n\n[clock]\nmode = \"lockstep\"\nstep = 0.1\n\n[run]\ntime_limit = {limit:.1}\n"
    );
    toml
}

/// The static obstacles of a random episode, apart from each other, written to `toml`.
fn random_statics(
    rng: &mut rand_pcg::Pcg64,
    params: &RandomParams,
    toml: &mut String,
) -> Vec<ObstacleShape> {
    let size = params.size;
    let mut shapes: Vec<ObstacleShape> = Vec::new();
    let mut discs: Vec<(Vector, f64)> = Vec::new();
    for _ in 0..count(rng, params.obstacles) {
        for _ in 0..TRIES {
            let r = uniform(rng, params.obstacle_radius);
            let c = Vector::new(
                rng.random_range(r + 10.0..size - r - 10.0),
                rng.random_range(r + 10.0..size - r - 10.0),
            );
            if discs.iter().any(|(o, q)| (*o - c).length() < r + q + 8.0) {
                continue;
            }
            if rng.random_bool(0.5) {
                let _ = write!(
                    toml,
                    "\n[[obstacles]]\nshape = \"circle\"\ncenter = {}\nradius = {r:.3}\n",
                    point(c)
                );
                shapes.push(ObstacleShape::circle(c, r));
            } else {
                let n = rng.random_range(3..=6);
                let turn = rng.random_range(0.0..std::f64::consts::TAU);
                let mut angles: Vec<f64> = (0..n)
                    .map(|k| {
                        turn + std::f64::consts::TAU * (k as f64 + rng.random_range(0.2..0.8))
                            / n as f64
                    })
                    .collect();
                angles.sort_by(f64::total_cmp);
                let pts: Vec<Vector> = angles
                    .iter()
                    .map(|a| c + Vector::new(a.cos(), a.sin()) * r)
                    .collect();
                let Some(shape) = ObstacleShape::polygon(&pts) else {
                    continue;
                };
                let list: Vec<String> = pts.iter().map(|p| point(*p)).collect();
                let _ = write!(
                    toml,
                    "\n[[obstacles]]\nshape = \"polygon\"\npoints = [{}]\n",
                    list.join(", ")
                );
                shapes.push(shape);
            }
            discs.push((c, r));
            break;
        }
    }
    shapes
}

/// The robots of a random episode: their TOML, their starts and goals with their radii, the
/// slowest speed.
struct RandomRobots {
    toml: String,
    ends: Vec<(Vector, f64)>,
    slowest: f64,
    placed: usize,
}

/// Robots on free start–goal pairs of a random episode, apart from each other's ends.
fn random_robots(
    rng: &mut rand_pcg::Pcg64,
    params: &RandomParams,
    shapes: &[ObstacleShape],
) -> RandomRobots {
    let size = params.size;
    let (min, max) = (Vector::ZERO, Vector::splat(size));
    let n_robots = count(rng, params.robots).max(1);
    let mut ends: Vec<(Vector, f64)> = Vec::new();
    let mut robots = String::new();
    let mut slowest = f64::INFINITY;
    let mut placed = 0;
    for i in 0..n_robots {
        let radius = uniform(rng, params.robot_radius);
        let speed = uniform(rng, params.robot_speed);
        let world = CollisionWorld::new(min, max, shapes.to_vec(), radius + CLEARANCE + 1.0);
        let free = |rng: &mut rand_pcg::Pcg64, ends: &[(Vector, f64)]| {
            (0..TRIES).find_map(|_| {
                let p = Vector::new(rng.random_range(0.0..size), rng.random_range(0.0..size));
                let apart = ends
                    .iter()
                    .all(|(q, r)| (*q - p).length() >= r + radius + 2.0);
                (world.place(p) == Placement::Free && apart).then_some(p)
            })
        };
        let Some((start, goal)) = (0..TRIES).find_map(|_| {
            let s = free(rng, &ends)?;
            let g = free(rng, &ends)?;
            ((g - s).length() >= params.min_trip).then_some((s, g))
        }) else {
            continue;
        };
        ends.push((start, radius));
        ends.push((goal, radius));
        slowest = slowest.min(speed);
        placed += 1;
        let _ = write!(
            robots,
            "\n[[robots]]\nid = \"r{}\"\nstart = {}\ngoal = {}\nspeed = {speed:.3}\nradius = {radius:.3}\n",
            i + 1,
            point(start),
            point(goal)
        );
    }
    RandomRobots {
        toml: robots,
        ends,
        slowest,
        placed,
    }
}

/// The movers of a random episode, off the statics and away from every start and goal,
/// written to `toml`.
fn random_movers(
    rng: &mut rand_pcg::Pcg64,
    params: &RandomParams,
    shapes: &[ObstacleShape],
    robots: &RandomRobots,
    toml: &mut String,
) {
    let size = params.size;
    let (min, max) = (Vector::ZERO, Vector::splat(size));
    let RandomRobots {
        ends,
        slowest,
        placed,
        ..
    } = robots;
    if *placed > 0 {
        for k in 0..count(rng, params.movers) {
            for _ in 0..TRIES {
                let radius = uniform(rng, params.mover_radius);
                let world = CollisionWorld::new(min, max, shapes.to_vec(), radius + 1.0);
                let a = Vector::new(rng.random_range(0.0..size), rng.random_range(0.0..size));
                let b = Vector::new(rng.random_range(0.0..size), rng.random_range(0.0..size));
                if (b - a).length() < 30.0 || !world.segment_free(a, b) {
                    continue;
                }
                let near_end = ends
                    .iter()
                    .any(|(p, r)| point_segment_distance(*p, a, b) < radius + r + params.mover_gap);
                if near_end {
                    continue;
                }
                let speed = *slowest * uniform(rng, params.mover_speed);
                let _ = write!(
                    toml,
                    "\n[[moving]]\nid = \"M{}\"\nradius = {radius:.3}\npath = [{}, {}]\nspeed = {speed:.3}\n",
                    k + 1,
                    point(a),
                    point(b)
                );
                break;
            }
        }
    }
}

/// `n` robots on a circle of radius max(80, 1.8·n), each going to the opposite point.
pub fn circle(n: usize) -> String {
    let radius = (1.8 * n as f64).max(80.0);
    let c = radius + 20.0;
    let mut toml = format!(
        "description = \"{n} robots on a circle of radius {radius:.1}, each to the opposite point\"\n\n[world]\nbounds = [0.0, 0.0, {0:.1}, {0:.1}]\n",
        2.0 * c
    );
    for i in 0..n {
        let a = std::f64::consts::TAU * i as f64 / n.max(1) as f64;
        let s = Vector::new(c + radius * a.cos(), c + radius * a.sin());
        let g = Vector::new(2.0 * c - s.x, 2.0 * c - s.y);
        let _ = write!(
            toml,
            "\n[[robots]]\nid = \"r{:03}\"\nstart = {}\ngoal = {}\nspeed = 2.0\nradius = 0.5\n",
            i + 1,
            point(s),
            point(g)
        );
    }
    // The straight line takes radius s; a crowd gets four times that.
    let _ = write!(
        toml,
        "\n[clock]\nmode = \"lockstep\"\nstep = 0.1\n\n[run]\ntime_limit = {:.1}\n",
        4.0 * radius
    );
    toml
}

/// Two groups of `n` robots swap sides through one gap 6 wide in a wall across the world.
pub fn doorway(n: usize) -> String {
    let rows = n.div_ceil(2).max(1);
    let height = (rows as f64 * 6.0 + 40.0).max(120.0);
    let mid = height / 2.0;
    let mut toml = format!(
        "description = \"{n} robots on each side of a wall swap sides through one gap 6 wide\"\n\n[world]\nbounds = [0.0, 0.0, 160.0, {height:.1}]\n"
    );
    for (lo, hi) in [(0.0, mid - 3.0), (mid + 3.0, height)] {
        let _ = write!(
            toml,
            "\n[[obstacles]]\nshape = \"polygon\"\npoints = [[78.0, {lo:.1}], [82.0, {lo:.1}], [82.0, {hi:.1}], [78.0, {hi:.1}]]\n"
        );
    }
    let mut k = 0;
    for side in [0, 1] {
        for i in 0..n {
            let column = (i % 2) as f64 * 8.0;
            let row = (i / 2) as f64 - (rows as f64 - 1.0) / 2.0;
            let y = mid + row * 6.0;
            let (x, gx) = if side == 0 {
                (30.0 + column, 130.0 - column)
            } else {
                (130.0 - column, 30.0 + column)
            };
            k += 1;
            let _ = write!(
                toml,
                "\n[[robots]]\nid = \"r{k:03}\"\nstart = [{x:.1}, {y:.1}]\ngoal = [{gx:.1}, {y:.1}]\nspeed = 2.0\nradius = 0.5\n"
            );
        }
    }
    let _ = write!(
        toml,
        "\n[clock]\nmode = \"lockstep\"\nstep = 0.1\n\n[run]\ntime_limit = {:.1}\n",
        120.0 + 20.0 * n as f64
    );
    toml
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;

    #[test]
    fn random_episodes_are_valid_seeded_and_keep_their_rules() {
        let p = RandomParams::default();
        assert_eq!(random(7, &p), random(7, &p), "the seed fixes every draw");
        assert_ne!(random(7, &p), random(8, &p));
        for seed in 0..40 {
            let text = random(seed, &p);
            let s = Scenario::from_toml(&text, "random.toml").unwrap_or_else(|e| panic!("{e}"));
            assert!((1..=4).contains(&s.robots.len()), "seed {seed}");
            assert!(s.obstacles.len() <= 7 && s.moving.len() <= 6);
            let slowest = s
                .robots
                .iter()
                .map(|r| r.speed)
                .fold(f64::INFINITY, f64::min);
            for m in &s.moving {
                assert!(m.speed < slowest, "seed {seed}: mover {} too fast", m.id);
            }
            for r in &s.robots {
                let trip = map::to_vector(r.goal()) - map::to_vector(r.start);
                assert!(trip.length() >= p.min_trip);
                let w = s.collision_world(r.radius + CLEARANCE);
                assert_eq!(w.place(map::to_vector(r.start)), Placement::Free);
                assert_eq!(w.place(map::to_vector(r.goal())), Placement::Free);
            }
        }
    }

    #[test]
    fn a_scale_episode_has_its_robots_and_obstacles() {
        let text = random(3, &RandomParams::scale(100));
        let s = Scenario::from_toml(&text, "scale.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.robots.len(), 100);
        assert_eq!(s.obstacles.len(), 60);
        assert_eq!(s.moving.len(), 10);
        assert_eq!(s.world.bounds[2], 640.0);
    }

    #[test]
    fn the_circle_and_the_doorway_are_valid() {
        for n in [8, 16, 100] {
            let s = Scenario::from_toml(&circle(n), "circle.toml").expect("valid");
            assert_eq!(s.robots.len(), n);
            let r0 = &s.robots[0];
            let c = (s.world.bounds[2]) / 2.0;
            assert!(
                (r0.start[0] + r0.goal()[0] - 2.0 * c).abs() < 1e-3,
                "antipodal"
            );
        }
        let s = Scenario::from_toml(&doorway(6), "doorway.toml").expect("valid");
        assert_eq!(s.robots.len(), 12);
        assert_eq!(s.obstacles.len(), 2);
        // Every robot crosses the wall.
        assert!(
            s.robots
                .iter()
                .all(|r| (r.start[0] - 80.0).signum() != (r.goal()[0] - 80.0).signum())
        );
    }
}

/// The robots of a map episode ([`on_map`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MapParams {
    /// Robots.
    pub robots: usize,
    /// Their radius, metres.
    pub radius: f64,
    /// The clearance they keep from the map's blocked cells beyond it.
    pub clearance: f64,
    /// Their speed, metres per second.
    pub speed: f64,
}

impl Default for MapParams {
    /// 8 robots of radius 0.3, clearance 0.2, 1 m/s.
    fn default() -> Self {
        MapParams {
            robots: 8,
            radius: 0.3,
            clearance: 0.2,
            speed: 1.0,
        }
    }
}

/// An episode on a map made by a robot (`map`, a map_server YAML): `params.robots` robots on
/// random connected start–goal pairs of free space (seeded; [`map::grid::BlockedGrid::random_pairs`]
/// at radius + clearance, each at least 5 m long, starts and goals 4 radii apart), unknown
/// cells blocked, no movers. Avoidance is scaled to metres and 1 m/s: a rolling window of
/// 6 m, d_c of 1.5 m, a 2 s horizon.
///
/// # Errors
/// The map cannot be read ([`proto::ScenarioError`]).
pub fn on_map(
    map: &std::path::Path,
    seed: u64,
    params: &MapParams,
) -> Result<String, proto::ScenarioError> {
    let file = std::fs::canonicalize(map).map_err(|source| proto::ScenarioError::Io {
        file: map.to_owned(),
        source,
    })?;
    let settings = proto::scenario::MapSettings {
        image: file.clone(),
        unknown: proto::scenario::UnknownCells::Blocked,
    };
    let loaded = proto::scenario::LoadedMap::read(&settings, std::path::Path::new(""), map)?;
    let Some(grid) = loaded.grid else {
        return Ok(String::new());
    };
    let inflation = params.radius + params.clearance;
    let pairs = grid.random_pairs(params.robots, inflation, 5.0, 4.0 * params.radius, seed);
    let name = map
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut toml = format!(
        "description = \"{} robots on {name}, seed {seed}\"\n\n[map]\nimage = {:?}\n\n[planner]\nclearance = {}\n",
        pairs.len(),
        file.display().to_string(),
        params.clearance
    );
    let mut longest: f64 = 0.0;
    for (i, (s, g)) in pairs.iter().enumerate() {
        let cell = |p| grid.cell_of(p).unwrap_or_default();
        longest = longest.max(
            grid.grid_path_length(cell(*s), cell(*g), inflation)
                .unwrap_or(0.0),
        );
        let _ = write!(
            toml,
            "\n[[robots]]\nid = \"r{}\"\nstart = {}\ngoal = {}\nspeed = {}\nradius = {}\n",
            i + 1,
            point(*s),
            point(*g),
            params.speed,
            params.radius
        );
    }
    let _ = write!(
        toml,
        "\n[morphin]\nwindow_radius = 6.0\ncollision_distance = 1.5\nhorizon = 2.0\n\n[clock]\nmode = \"lockstep\"\nstep = 0.1\n\n[run]\ntime_limit = {:.1}\n",
        4.0 * longest / params.speed + 60.0
    );
    Ok(toml)
}
