//! Occupancy grids as robots make them: the ROS map_server format (a YAML file and a PGM or
//! PNG image, as `map_saver` writes after SLAM), read into cells, and the blocked cells as
//! obstacles for everyone else.
//!
//! - [`MapInfo`]: the YAML (`image`, `resolution`, `origin`, `negate`, `occupied_thresh`,
//!   `free_thresh`, `mode`), checked.
//! - [`OccupancyGrid`]: each cell free, occupied or unknown, decided from the image as
//!   map_server decides it (trinary, scale, raw).
//! - [`BlockedGrid`]: the cells a robot may not touch (occupied, and unknown unless told
//!   otherwise), with exact queries (a disc or a segment against the blocked cells), the
//!   rectangles that cover them ([`BlockedGrid::rectangles`]: every blocked cell, nothing
//!   more, specks kept) and a distance field for grid search.
//!
//! Cell `(x, y)` has its lower-left corner at `origin + (x, y) * resolution`; row 0 of the grid
//! is the image's bottom row. Nothing here reads a file: the caller hands over the bytes.

use std::sync::OnceLock;

use serde::Deserialize;

use crate::{Obstacle, Point, Vector};

/// Why a map cannot be read. `field` names the YAML key (or `image`).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct GridError {
    /// The YAML key, or `image` for the image itself.
    pub field: &'static str,
    /// What is wrong.
    pub reason: String,
}

fn bad(field: &'static str, reason: impl Into<String>) -> GridError {
    GridError {
        field,
        reason: reason.into(),
    }
}

/// How pixel shades become cells (map_server's `mode`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Occupied above `occupied_thresh`, free below `free_thresh`, unknown between.
    #[default]
    Trinary,
    /// As trinary, but a pixel not fully opaque is unknown, and shades between the
    /// thresholds are partial occupancy (taken here as unknown).
    Scale,
    /// The shade is the occupancy in percent (0–100); other values are unknown.
    Raw,
}

/// The YAML of a map_server map.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct MapInfo {
    /// The image file, relative to the YAML file.
    pub image: String,
    /// Metres per cell.
    pub resolution: f64,
    /// `[x, y, yaw]` of the lower-left pixel's corner; only yaw 0 is supported.
    pub origin: Vec<f64>,
    /// 1: white is occupied and black free.
    #[serde(default)]
    pub negate: u8,
    /// Occupancy above which a cell is occupied.
    #[serde(default = "default_occupied")]
    pub occupied_thresh: f64,
    /// Occupancy below which a cell is free.
    #[serde(default = "default_free")]
    pub free_thresh: f64,
    /// How shades become cells.
    #[serde(default)]
    pub mode: Mode,
}

fn default_occupied() -> f64 {
    0.65
}

fn default_free() -> f64 {
    0.196
}

impl MapInfo {
    /// Parses and checks the YAML.
    ///
    /// # Errors
    /// [`GridError`] naming the key: unreadable YAML, a missing or ill-typed key, a resolution
    /// that is not positive, an origin that is not three finite numbers or has a yaw,
    /// thresholds outside `0..=1` or not `free < occupied`, a `negate` other than 0 or 1.
    pub fn parse(yaml: &str) -> Result<MapInfo, GridError> {
        let info: MapInfo = serde_saphyr::from_str(yaml).map_err(|e| {
            let text = e.to_string();
            let first = text.lines().next().unwrap_or_default();
            bad(
                field_of(yaml, first),
                first.trim_start_matches("error: ").to_owned(),
            )
        })?;
        info.check()?;
        Ok(info)
    }

    fn check(&self) -> Result<(), GridError> {
        if !(self.resolution.is_finite() && self.resolution > 0.0) {
            return Err(bad(
                "resolution",
                format!("{} is not a positive number of metres", self.resolution),
            ));
        }
        if self.origin.len() != 3 || !self.origin.iter().all(|v| v.is_finite()) {
            return Err(bad(
                "origin",
                format!("expected [x, y, yaw], got {:?}", self.origin),
            ));
        }
        if self.origin[2] != 0.0 {
            return Err(bad(
                "origin",
                format!(
                    "yaw {} is not supported: only maps with yaw 0 are",
                    self.origin[2]
                ),
            ));
        }
        for (field, v) in [
            ("occupied_thresh", self.occupied_thresh),
            ("free_thresh", self.free_thresh),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(bad(field, format!("{v} is not in 0..=1")));
            }
        }
        if self.free_thresh >= self.occupied_thresh {
            return Err(bad(
                "free_thresh",
                format!(
                    "{} is not below occupied_thresh {}",
                    self.free_thresh, self.occupied_thresh
                ),
            ));
        }
        if self.negate > 1 {
            return Err(bad("negate", format!("{} is not 0 or 1", self.negate)));
        }
        Ok(())
    }
}

/// The YAML keys a map has.
const FIELDS: [&str; 7] = [
    "image",
    "resolution",
    "origin",
    "negate",
    "occupied_thresh",
    "free_thresh",
    "mode",
];

/// The key a YAML error is about: the one it says is missing, or the one on the line it
/// points at; `yaml` when neither.
fn field_of(yaml: &str, message: &str) -> &'static str {
    if let Some(f) = FIELDS
        .into_iter()
        .find(|f| message.contains(&format!("missing field `{f}`")))
    {
        return f;
    }
    let line = message
        .split_once("line ")
        .and_then(|(_, rest)| rest.split(' ').next())
        .and_then(|n| n.parse::<usize>().ok());
    let key = line
        .and_then(|n| yaml.lines().nth(n.saturating_sub(1)))
        .and_then(|l| l.split_once(':'))
        .map(|(k, _)| k.trim());
    key.and_then(|k| FIELDS.into_iter().find(|f| *f == k))
        .unwrap_or("yaml")
}

/// What a cell is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Occupancy {
    /// Seen free.
    Free,
    /// Seen occupied.
    Occupied,
    /// Not seen (or partly occupied).
    Unknown,
}

/// A map's cells, as map_server reads them.
#[derive(Clone, Debug)]
pub struct OccupancyGrid {
    /// Cells across.
    pub width: usize,
    /// Cells up.
    pub height: usize,
    /// Metres per cell.
    pub resolution: f64,
    /// The lower-left corner of cell (0, 0).
    pub origin: Point,
    /// Row by row from the bottom: `cells[y * width + x]`.
    pub cells: Vec<Occupancy>,
}

/// The largest map read: 2^26 cells (e.g. 8192 × 8192, 410 m square at 0.05 m).
pub const MAX_CELLS: usize = 1 << 26;

impl OccupancyGrid {
    /// Decodes `image` (PGM or PNG, told apart by content) under `info`.
    ///
    /// # Errors
    /// [`GridError`] on `image`: not a PGM or PNG, truncated, empty, or larger than
    /// [`MAX_CELLS`].
    pub fn decode(info: &MapInfo, image: &[u8]) -> Result<OccupancyGrid, GridError> {
        let format = image::guess_format(image)
            .map_err(|e| bad("image", format!("not a PGM or PNG image: {e}")))?;
        if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Pnm) {
            return Err(bad(
                "image",
                format!("{format:?} images are not read: use PGM or PNG"),
            ));
        }
        // The header's size first, so that a huge image is refused before it is decoded.
        let reader = || image::ImageReader::with_format(std::io::Cursor::new(image), format);
        let (w, h) = reader()
            .into_dimensions()
            .map_err(|e| bad("image", e.to_string()))?;
        let (width, height) = (w as usize, h as usize);
        if width == 0 || height == 0 {
            return Err(bad("image", "the image has no pixels"));
        }
        if width.saturating_mul(height) > MAX_CELLS {
            return Err(bad(
                "image",
                format!("{width} x {height} is more than {MAX_CELLS} cells"),
            ));
        }
        let decoded = reader().decode().map_err(|e| bad("image", e.to_string()))?;
        let has_alpha = decoded.color().has_alpha();
        let pixels = decoded.to_rgba8();
        let mut cells = Vec::with_capacity(width * height);
        for y in 0..height {
            // Row 0 of the grid is the image's bottom row.
            let row = (height - 1 - y) as u32;
            for x in 0..width as u32 {
                let p = pixels.get_pixel(x, row).0;
                cells.push(classify(info, p, has_alpha));
            }
        }
        Ok(OccupancyGrid {
            width,
            height,
            resolution: info.resolution,
            origin: [info.origin[0], info.origin[1]],
            cells,
        })
    }

    /// The cells a robot may not touch: occupied ones, and unknown ones when `unknown_blocked`.
    pub fn blocked(&self, unknown_blocked: bool) -> BlockedGrid {
        BlockedGrid {
            width: self.width,
            height: self.height,
            resolution: self.resolution,
            origin: self.origin,
            blocked: self
                .cells
                .iter()
                .map(|c| *c == Occupancy::Occupied || (unknown_blocked && *c == Occupancy::Unknown))
                .collect(),
            distance: OnceLock::new(),
        }
    }
}

/// One pixel as map_server reads it (nav2_map_server's `loadMapFromFile`).
fn classify(info: &MapInfo, p: [u8; 4], has_alpha: bool) -> Occupancy {
    let (r, g, b, a) = (
        f64::from(p[0]),
        f64::from(p[1]),
        f64::from(p[2]),
        f64::from(p[3]),
    );
    let shade = if info.mode == Mode::Trinary && has_alpha {
        (r + g + b + a) / 4.0 / 255.0
    } else {
        (r + g + b) / 3.0 / 255.0
    };
    let occupancy = if info.negate == 1 { shade } else { 1.0 - shade };
    match info.mode {
        Mode::Trinary | Mode::Scale => {
            if info.mode == Mode::Scale && has_alpha && p[3] != 255 {
                Occupancy::Unknown
            } else if occupancy > info.occupied_thresh {
                Occupancy::Occupied
            } else if occupancy < info.free_thresh {
                Occupancy::Free
            } else {
                Occupancy::Unknown
            }
        }
        Mode::Raw => {
            let percent = (shade * 255.0).round();
            if !(0.0..=100.0).contains(&percent) {
                Occupancy::Unknown
            } else if percent / 100.0 > info.occupied_thresh {
                Occupancy::Occupied
            } else if percent / 100.0 < info.free_thresh {
                Occupancy::Free
            } else {
                Occupancy::Unknown
            }
        }
    }
}

/// The cells a robot may not touch.
pub struct BlockedGrid {
    width: usize,
    height: usize,
    resolution: f64,
    origin: Point,
    blocked: Vec<bool>,
    /// Per cell, metres from its centre to the nearest blocked cell's centre (computed once).
    distance: OnceLock<Vec<f32>>,
}

impl std::fmt::Debug for BlockedGrid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BlockedGrid")
            .field("size", &(self.width, self.height))
            .field("resolution", &self.resolution)
            .field("origin", &self.origin)
            .finish_non_exhaustive()
    }
}

impl BlockedGrid {
    /// A grid of `width` × `height` cells from `blocked` (row by row from the bottom).
    ///
    /// # Panics
    /// When `blocked` does not hold `width * height` cells.
    pub fn new(
        width: usize,
        height: usize,
        resolution: f64,
        origin: Point,
        blocked: Vec<bool>,
    ) -> BlockedGrid {
        assert_eq!(blocked.len(), width * height, "one flag per cell");
        BlockedGrid {
            width,
            height,
            resolution,
            origin,
            blocked,
            distance: OnceLock::new(),
        }
    }

    /// Cells across and up.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Metres per cell.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }

    /// `[xmin, ymin, xmax, ymax]` of the whole grid.
    pub fn extent(&self) -> [f64; 4] {
        let [x, y] = self.origin;
        let r = self.resolution;
        [x, y, x + self.width as f64 * r, y + self.height as f64 * r]
    }

    /// Whether cell `(x, y)` is blocked (cells outside the grid are).
    pub fn is_blocked(&self, x: i64, y: i64) -> bool {
        if x < 0 || y < 0 || x >= self.width as i64 || y >= self.height as i64 {
            return true;
        }
        self.blocked[y as usize * self.width + x as usize]
    }

    /// The index of cell `(x, y)`.
    pub fn index(&self, x: usize, y: usize) -> usize {
        y * self.width + x
    }

    /// The cell holding `p` (outside the grid: `None`).
    pub fn cell_of(&self, p: Vector) -> Option<(usize, usize)> {
        let fx = (p.x - self.origin[0]) / self.resolution;
        let fy = (p.y - self.origin[1]) / self.resolution;
        if !(fx.is_finite() && fy.is_finite()) || fx < 0.0 || fy < 0.0 {
            return None;
        }
        let (x, y) = (fx.floor() as usize, fy.floor() as usize);
        (x < self.width && y < self.height).then_some((x, y))
    }

    /// The centre of cell `(x, y)`.
    pub fn center(&self, x: usize, y: usize) -> Vector {
        Vector::new(
            self.origin[0] + (x as f64 + 0.5) * self.resolution,
            self.origin[1] + (y as f64 + 0.5) * self.resolution,
        )
    }

    fn cell_box(&self, x: i64, y: i64) -> (Vector, Vector) {
        let lo = Vector::new(
            self.origin[0] + x as f64 * self.resolution,
            self.origin[1] + y as f64 * self.resolution,
        );
        (lo, lo + Vector::splat(self.resolution))
    }

    /// The cells whose boxes may come within `reach` of the box `[lo, hi]`, clipped to one
    /// cell beyond the grid on each side.
    fn cells_near(&self, lo: Vector, hi: Vector, reach: f64) -> (i64, i64, i64, i64) {
        let r = self.resolution;
        let c = |v: f64, o: f64, n: usize| (((v - o) / r).floor() as i64).clamp(-1, n as i64);
        (
            c(lo.x - reach, self.origin[0], self.width),
            c(lo.y - reach, self.origin[1], self.height),
            c(hi.x + reach, self.origin[0], self.width),
            c(hi.y + reach, self.origin[1], self.height),
        )
    }

    /// Whether a disc of `radius` at `center` overlaps or touches a blocked cell (or leaves
    /// the grid): the exact test, cell by cell.
    pub fn disc_touches(&self, center: Vector, radius: f64) -> bool {
        self.segment_touches(center, center, radius)
    }

    /// Whether a disc of `radius` swept along `a`–`b` overlaps or touches a blocked cell (or
    /// leaves the grid).
    pub fn segment_touches(&self, a: Vector, b: Vector, radius: f64) -> bool {
        let (x0, y0, x1, y1) = self.cells_near(a.min(b), a.max(b), radius);
        for y in y0..=y1 {
            for x in x0..=x1 {
                if self.is_blocked(x, y) {
                    let (lo, hi) = self.cell_box(x, y);
                    if segment_box_distance(a, b, lo, hi) <= radius {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// Rectangles `[xmin, ymin, xmax, ymax]` covering exactly the blocked cells: runs of a row
    /// merged with the same run of the rows above. Every blocked cell is in one, no free
    /// cell in any; a lone blocked cell is a rectangle of its own.
    pub fn rectangles(&self) -> Vec<[f64; 4]> {
        let mut done = Vec::new();
        // Open rectangles: (x0, x1) of the run → first row.
        let mut open: Vec<(usize, usize, usize)> = Vec::new();
        let mut runs = Vec::new();
        for y in 0..=self.height {
            runs.clear();
            if y < self.height {
                let row = &self.blocked[y * self.width..(y + 1) * self.width];
                let mut x = 0;
                while x < self.width {
                    if row[x] {
                        let start = x;
                        while x < self.width && row[x] {
                            x += 1;
                        }
                        runs.push((start, x));
                    } else {
                        x += 1;
                    }
                }
            }
            let mut next = Vec::with_capacity(runs.len());
            // Both lists are sorted by x0; a run continues the open rectangle of the same span.
            let mut k = 0;
            for &(x0, x1) in &runs {
                while k < open.len() && open[k].0 < x0 {
                    done.push((open[k], y));
                    k += 1;
                }
                if k < open.len() && open[k].0 == x0 && open[k].1 == x1 {
                    next.push(open[k]);
                    k += 1;
                } else {
                    next.push((x0, x1, y));
                }
            }
            done.extend(open[k..].iter().map(|o| (*o, y)));
            open = next;
        }
        let r = self.resolution;
        let [ox, oy] = self.origin;
        done.into_iter()
            .map(|((x0, x1, y0), y1)| {
                [
                    ox + x0 as f64 * r,
                    oy + y0 as f64 * r,
                    ox + x1 as f64 * r,
                    oy + y1 as f64 * r,
                ]
            })
            .collect()
    }

    /// [`BlockedGrid::rectangles`] as polygon obstacles.
    pub fn obstacles(&self) -> Vec<Obstacle> {
        self.rectangles()
            .into_iter()
            .map(|[x0, y0, x1, y1]| Obstacle::Polygon {
                points: vec![[x0, y0], [x1, y0], [x1, y1], [x0, y1]],
            })
            .collect()
    }

    /// Per cell, metres from its centre to the nearest blocked cell's centre (infinite with
    /// none blocked): an exact Euclidean distance transform, made on first use.
    pub fn distance_field(&self) -> &[f32] {
        self.distance.get_or_init(|| {
            distance_transform(self.width, self.height, &self.blocked)
                .into_iter()
                .map(|d2| (d2.sqrt() * self.resolution) as f32)
                .collect()
        })
    }
}

/// An 8-connected lattice of nodes `step` apart, some of which may be crossed.
pub trait Lattice {
    /// Nodes across and up.
    fn size(&self) -> (usize, usize);
    /// Metres between neighbouring nodes.
    fn step(&self) -> f64;
    /// Whether node `(x, y)` may be crossed (asked once per node and search at most as the
    /// search needs it).
    fn crossable(&mut self, x: usize, y: usize) -> bool;
}

/// A* over `lattice` from the nodes of `firsts` to those of `lasts`, each with the length of
/// its hop from the start or to the goal; `goal` is where the goal is, in node units (for the
/// octile heuristic). Returns the nodes of a shortest path, first to last, and its length
/// with the hops; `None` when none connects or `stop` (asked at every expansion) says so.
pub fn shortest_8(
    lattice: &mut impl Lattice,
    goal: Point,
    firsts: &[(usize, usize, f64)],
    lasts: &[(usize, usize, f64)],
    mut stop: impl FnMut() -> bool,
) -> Option<(Vec<(usize, usize)>, f64)> {
    use std::cmp::Reverse;
    use std::collections::{BinaryHeap, HashMap};
    let (w, h) = lattice.size();
    let n = w * h;
    let step = lattice.step() as f32;
    // Per node: the best cost so far (negative once closed) and the node it came from.
    let mut g = vec![f32::INFINITY; n];
    let mut parent = vec![u32::MAX; n];
    let last_hop: HashMap<u32, f32> = lasts
        .iter()
        .map(|&(x, y, d)| ((y * w + x) as u32, d as f32))
        .collect();
    let (gx, gy) = (goal[0] as f32, goal[1] as f32);
    let h_of = |x: usize, y: usize| {
        let (dx, dy) = ((x as f32 - gx).abs(), (y as f32 - gy).abs());
        step * (dx.max(dy) + (std::f32::consts::SQRT_2 - 1.0) * dx.min(dy))
    };
    // (f's bits, node): f ≥ 0, so the bits order as the values; the goal is node `n`.
    let mut open: BinaryHeap<Reverse<(u32, u32)>> = BinaryHeap::new();
    for &(x, y, d) in firsts {
        let i = y * w + x;
        if (d as f32) < g[i] {
            g[i] = d as f32;
            open.push(Reverse(((d as f32 + h_of(x, y)).to_bits(), i as u32)));
        }
    }
    let (mut goal_g, mut goal_parent) = (f32::INFINITY, u32::MAX);
    let diagonal = step * std::f32::consts::SQRT_2;
    while let Some(Reverse((_, i))) = open.pop() {
        let i = i as usize;
        if i == n {
            break;
        }
        if stop() {
            return None;
        }
        let gi = g[i];
        if gi < 0.0 {
            continue;
        }
        g[i] = -gi - 1.0;
        if let Some(hop) = last_hop.get(&(i as u32))
            && gi + hop < goal_g
        {
            (goal_g, goal_parent) = (gi + hop, i as u32);
            open.push(Reverse((goal_g.to_bits(), n as u32)));
        }
        let (x, y) = (i % w, i / w);
        for (dx, dy) in [
            (-1i64, -1i64),
            (0, -1),
            (1, -1),
            (-1, 0),
            (1, 0),
            (-1, 1),
            (0, 1),
            (1, 1),
        ] {
            let (nx, ny) = (x as i64 + dx, y as i64 + dy);
            if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                continue;
            }
            let (nx, ny) = (nx as usize, ny as usize);
            let j = ny * w + nx;
            let gj = gi + if dx != 0 && dy != 0 { diagonal } else { step };
            if gj < g[j] && lattice.crossable(nx, ny) {
                g[j] = gj;
                parent[j] = i as u32;
                open.push(Reverse(((gj + h_of(nx, ny)).to_bits(), j as u32)));
            }
        }
    }
    if goal_parent == u32::MAX {
        return None;
    }
    let mut out = Vec::new();
    let mut k = goal_parent;
    while k != u32::MAX {
        out.push((k as usize % w, k as usize / w));
        k = parent[k as usize];
    }
    out.reverse();
    Some((out, f64::from(goal_g)))
}

/// The cells of a grid whose centres are farther than `inflation` from every blocked cell's
/// centre: a costmap's inflation, as a lattice.
struct Inflated<'a> {
    grid: &'a BlockedGrid,
    field: &'a [f32],
    inflation: f32,
}

impl Lattice for Inflated<'_> {
    fn size(&self) -> (usize, usize) {
        self.grid.size()
    }

    fn step(&self) -> f64 {
        self.grid.resolution
    }

    fn crossable(&mut self, x: usize, y: usize) -> bool {
        self.field[self.grid.index(x, y)] > self.inflation
    }
}

impl BlockedGrid {
    /// The reference a planner is measured against: the length of a shortest 8-connected
    /// path between the centres of cells `from` and `to` over the cells whose centres are
    /// farther than `inflation` (a robot's radius plus clearance) from every blocked cell's
    /// centre; `None` when they are not connected (or an end is not such a cell).
    pub fn grid_path_length(
        &self,
        from: (usize, usize),
        to: (usize, usize),
        inflation: f64,
    ) -> Option<f64> {
        let mut cells = Inflated {
            grid: self,
            field: self.distance_field(),
            inflation: inflation as f32,
        };
        if !cells.crossable(from.0, from.1) || !cells.crossable(to.0, to.1) {
            return None;
        }
        let goal = [to.0 as f64, to.1 as f64];
        shortest_8(
            &mut cells,
            goal,
            &[(from.0, from.1, 0.0)],
            &[(to.0, to.1, 0.0)],
            || false,
        )
        .map(|(_, length)| length)
    }
}

impl BlockedGrid {
    /// `count` random start–goal pairs (seeded): cell centres farther than `inflation` from
    /// every blocked cell and from the map's edges, each pair at least `min_length` apart and connected by
    /// [`BlockedGrid::grid_path_length`] at `inflation`, the starts of different pairs at
    /// least `apart` from each other and so the goals. Fewer when the map has no room (after
    /// `200 × count` tries).
    pub fn random_pairs(
        &self,
        count: usize,
        inflation: f64,
        min_length: f64,
        apart: f64,
        seed: u64,
    ) -> Vec<(Vector, Vector)> {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
        let field = self.distance_field();
        let room: Vec<usize> = (0..field.len())
            .filter(|i| f64::from(field[*i]) > inflation)
            .collect();
        let mut pairs: Vec<(Vector, Vector)> = Vec::new();
        if room.is_empty() {
            return pairs;
        }
        let cell = |i: usize| (i % self.width, i / self.width);
        for _ in 0..200 * count {
            if pairs.len() == count {
                break;
            }
            let (a, b) = (
                cell(room[rng.random_range(0..room.len())]),
                cell(room[rng.random_range(0..room.len())]),
            );
            let (pa, pb) = (self.center(a.0, a.1), self.center(b.0, b.1));
            let inside = |(c, r): (usize, usize)| {
                let edge = (c.min(self.width - 1 - c).min(r).min(self.height - 1 - r) as f64 + 0.5)
                    * self.resolution;
                edge > inflation
            };
            let clear = inside(a)
                && inside(b)
                && pairs.iter().all(|(s, g)| {
                    (*s - pa).length() >= apart
                        && (*g - pb).length() >= apart
                        && (*s - pb).length() >= apart
                        && (*g - pa).length() >= apart
                });
            if (pb - pa).length() >= min_length
                && clear
                && self.grid_path_length(a, b, inflation).is_some()
            {
                pairs.push((pa, pb));
            }
        }
        pairs
    }
}

/// Squared distances (in cells) from every cell to the nearest set one: two passes of the
/// 1-D lower envelope of parabolas (Felzenszwalb and Huttenlocher, 2012).
fn distance_transform(width: usize, height: usize, set: &[bool]) -> Vec<f64> {
    let far = ((width + height) as f64).powi(2) * 4.0 + 1.0;
    let mut d: Vec<f64> = set.iter().map(|s| if *s { 0.0 } else { far }).collect();
    let n = width.max(height);
    let (mut f, mut out) = (vec![0.0; n], vec![0.0; n]);
    let (mut v, mut z) = (vec![0usize; n], vec![0.0; n + 1]);
    for x in 0..width {
        for y in 0..height {
            f[y] = d[y * width + x];
        }
        envelope(&f[..height], &mut out[..height], &mut v, &mut z);
        for y in 0..height {
            d[y * width + x] = out[y];
        }
    }
    for y in 0..height {
        let row = &mut d[y * width..(y + 1) * width];
        f[..width].copy_from_slice(row);
        envelope(&f[..width], &mut out[..width], &mut v, &mut z);
        row.copy_from_slice(&out[..width]);
    }
    if set.iter().all(|s| !s) {
        d.iter_mut().for_each(|x| *x = f64::INFINITY);
    }
    d
}

/// `out[q] = min_p (q - p)² + f[p]`.
fn envelope(f: &[f64], out: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    if n == 0 {
        return;
    }
    let mut k = 0;
    v[0] = 0;
    z[0] = f64::NEG_INFINITY;
    z[1] = f64::INFINITY;
    for q in 1..n {
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * (q - p) as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
            } else if s <= z[k] {
                // k == 0 and the new parabola wins everywhere.
                v[0] = q;
                z[1] = f64::INFINITY;
                break;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = f64::INFINITY;
                break;
            }
        }
    }
    let mut k = 0;
    for (q, o) in out.iter_mut().enumerate() {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        *o = (q as f64 - p as f64).powi(2) + f[p];
    }
}

/// The distance between segment `a`–`b` and the box `[lo, hi]` (0 when they meet).
pub fn segment_box_distance(a: Vector, b: Vector, lo: Vector, hi: Vector) -> f64 {
    let inside = |p: Vector| p.x >= lo.x && p.x <= hi.x && p.y >= lo.y && p.y <= hi.y;
    if inside(a) || inside(b) {
        return 0.0;
    }
    let corners = [lo, Vector::new(hi.x, lo.y), hi, Vector::new(lo.x, hi.y)];
    (0..4)
        .map(|i| crate::shape::segment_distance(a, b, corners[i], corners[(i + 1) % 4]))
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    const YAML: &str = "image: site.pgm\nmode: trinary\nresolution: 0.05\norigin: [-1.0, 2.0, 0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.1\n";

    /// A P5 image of `rows` (top row first).
    fn pgm(rows: &[&[u8]]) -> Vec<u8> {
        let mut out =
            format!("P5\n# a comment\n{} {}\n255\n", rows[0].len(), rows.len()).into_bytes();
        for r in rows {
            out.extend_from_slice(r);
        }
        out
    }

    #[test]
    fn the_yaml_is_read_and_checked_by_field() {
        let info = MapInfo::parse(YAML).expect("valid");
        assert_eq!(info.resolution, 0.05);
        assert_eq!(info.origin, [-1.0, 2.0, 0.0]);
        let field = |yaml: String| MapInfo::parse(&yaml).unwrap_err().field;
        assert_eq!(field(YAML.replace("0, 2.0, 0]", "0, 2.0, 0.5]")), "origin");
        assert_eq!(field(YAML.replace("0.05", "-1")), "resolution");
        assert_eq!(
            field(YAML.replace("free_thresh: 0.1", "free_thresh: 0.9")),
            "free_thresh"
        );
        assert_eq!(field(YAML.replace("image: site.pgm\n", "")), "image");
        assert_eq!(field(YAML.replace("trinary", "fancy")), "mode");
        assert_eq!(field("resolution: [\n".to_owned()), "resolution");
    }

    #[test]
    fn pixels_become_cells_as_map_server_reads_them() {
        let info = MapInfo::parse(YAML).expect("valid");
        // Top row: black (occupied), white (free); bottom row: grey 205 (unknown), white.
        let grid = OccupancyGrid::decode(&info, &pgm(&[&[0, 254], &[205, 255]])).expect("a map");
        assert_eq!((grid.width, grid.height), (2, 2));
        use Occupancy::*;
        assert_eq!(grid.cells, [Unknown, Free, Occupied, Free]);
        let negated = MapInfo {
            negate: 1,
            ..info.clone()
        };
        let g = OccupancyGrid::decode(&negated, &pgm(&[&[0, 254]])).expect("a map");
        assert_eq!(g.cells, [Free, Occupied]);
        let raw = MapInfo {
            mode: Mode::Raw,
            ..info.clone()
        };
        let g = OccupancyGrid::decode(&raw, &pgm(&[&[0, 100, 50, 200]])).expect("a map");
        assert_eq!(g.cells, [Free, Occupied, Unknown, Unknown]);
        let e = OccupancyGrid::decode(&info, b"P5\n4 4\n255\n\x00\x00").unwrap_err();
        assert_eq!(e.field, "image");
        let e = OccupancyGrid::decode(&info, b"hello").unwrap_err();
        assert_eq!(e.field, "image");
        // A header that claims a huge image is refused before anything is decoded.
        let e = OccupancyGrid::decode(&info, b"P5\n100000 100000\n255\n\x00").unwrap_err();
        assert!(e.reason.contains("more than"), "{e}");
    }

    #[test]
    fn rectangles_cover_every_blocked_cell_and_no_free_one() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        for _ in 0..50 {
            let (w, h) = (rng.random_range(1..30), rng.random_range(1..30));
            let p = rng.random_range(0.0..1.0);
            let blocked: Vec<bool> = (0..w * h).map(|_| rng.random_bool(p)).collect();
            let grid = BlockedGrid::new(w, h, 0.5, [3.0, -2.0], blocked.clone());
            let mut covered = vec![0u8; w * h];
            for [x0, y0, x1, y1] in grid.rectangles() {
                let c = |v: f64, o: f64| ((v - o) / 0.5).round() as usize;
                for y in c(y0, -2.0)..c(y1, -2.0) {
                    for x in c(x0, 3.0)..c(x1, 3.0) {
                        covered[y * w + x] += 1;
                    }
                }
            }
            for i in 0..w * h {
                assert_eq!(covered[i], u8::from(blocked[i]), "cell {i} of {w} x {h}");
            }
        }
    }

    #[test]
    fn the_distance_field_is_exact() {
        let (w, h) = (17, 11);
        let blocked: Vec<bool> = (0..w * h).map(|i| i % 29 == 3 || i == 100).collect();
        let grid = BlockedGrid::new(w, h, 0.1, [0.0, 0.0], blocked.clone());
        let field = grid.distance_field();
        for y in 0..h {
            for x in 0..w {
                let best = (0..w * h)
                    .filter(|i| blocked[*i])
                    .map(|i| {
                        let (bx, by) = ((i % w) as f64, (i / w) as f64);
                        ((bx - x as f64).powi(2) + (by - y as f64).powi(2)).sqrt() * 0.1
                    })
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    (f64::from(field[y * w + x]) - best).abs() < 1e-5,
                    "({x}, {y})"
                );
            }
        }
    }

    #[test]
    fn the_reference_path_goes_round_and_says_when_there_is_none() {
        // A wall across x = 5 cells from y = 0 to 7 of a 10 × 10 grid.
        let blocked: Vec<bool> = (0..100).map(|i| i % 10 == 5 && i / 10 < 8).collect();
        let grid = BlockedGrid::new(10, 10, 1.0, [0.0, 0.0], blocked);
        let length = grid
            .grid_path_length((2, 2), (8, 2), 0.5)
            .expect("round the top");
        // Over (5, 8): 3 diagonal and 3 straight moves up, as many down.
        assert!((length - (6.0 + 6.0 * SQRT_2_F)).abs() < 1e-4, "{length}");
        assert_eq!(
            grid.grid_path_length((2, 2), (8, 2), 2.5),
            None,
            "the gap is too narrow"
        );
        assert_eq!(
            grid.grid_path_length((5, 2), (8, 2), 0.5),
            None,
            "a blocked end"
        );
    }

    const SQRT_2_F: f64 = std::f64::consts::SQRT_2;

    #[test]
    fn a_disc_touches_a_blocked_cell_exactly_when_it_reaches_its_box() {
        let grid = BlockedGrid::new(
            3,
            3,
            1.0,
            [0.0, 0.0],
            vec![false, false, false, false, true, false, false, false, false],
        );
        // The blocked cell is [1, 2] x [1, 2].
        assert!(!grid.disc_touches(Vector::new(0.5, 0.5), 0.5));
        assert!(grid.disc_touches(Vector::new(0.5, 0.5), 0.71));
        assert!(grid.disc_touches(Vector::new(0.5, 1.5), 0.5));
        assert!(!grid.disc_touches(Vector::new(0.5, 1.5), 0.49));
        assert!(grid.segment_touches(Vector::new(0.5, 0.5), Vector::new(2.5, 2.5), 0.0));
        assert!(!grid.segment_touches(Vector::new(0.5, 0.5), Vector::new(2.5, 0.5), 0.49));
        assert!(
            grid.disc_touches(Vector::new(-0.5, 1.5), 0.1),
            "outside the grid is blocked"
        );
    }

    #[test]
    fn random_pairs_keep_their_inflation_from_the_cells_and_the_edges_and_are_connected() {
        // A 6 x 4 m room at 0.1 m with a wall across its middle, open at the top.
        let (w, h) = (60, 40);
        let mut blocked = vec![false; w * h];
        for r in 0..30 {
            blocked[r * w + 30] = true;
        }
        let grid = BlockedGrid::new(w, h, 0.1, [1.0, 2.0], blocked);
        let pairs = grid.random_pairs(4, 0.5, 2.0, 1.0, 7);
        assert_eq!(pairs.len(), 4);
        assert_eq!(pairs, grid.random_pairs(4, 0.5, 2.0, 1.0, 7), "seeded");
        for (a, b) in &pairs {
            for p in [a, b] {
                let edge = (p.x - 1.0).min(7.0 - p.x).min(p.y - 2.0).min(6.0 - p.y);
                assert!(edge > 0.5, "{p:?} is {edge} from the map's edge");
                assert!(!grid.disc_touches(*p, 0.5 - 0.05 - 1e-9), "{p:?}");
            }
            assert!((*b - *a).length() >= 2.0);
        }
    }
}
