//! The scenario file: world bounds, static obstacles, robots and planner settings (TOML).
//!
//! Unknown keys are rejected with the key's name; every number must be finite; polygons must be
//! simple; robots' starts and goals must lie inside the bounds and outside every obstacle
//! inflated by the robot's radius. Errors name the file, the field and the reason.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use parry2d_f64::math::Vector;
use serde::{Deserialize, Serialize};

use crate::Point;
use crate::geometry::{ObstacleShape, polygon_defect};
use crate::motion::{ClockSettings, MorphinSettings, MovingObstacle, RunSettings, Sensors};

/// Why a scenario could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read the scenario: {source}")]
    Io {
        /// The scenario file.
        file: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not valid TOML or does not match the schema (unknown key, wrong type).
    #[error("{file}: {message}")]
    Parse {
        /// The scenario file.
        file: PathBuf,
        /// The parser's message, with the key and line it concerns.
        message: String,
    },
    /// The text parsed but a value is not acceptable.
    #[error("{file}: {field}: {reason}")]
    Invalid {
        /// The scenario file.
        file: PathBuf,
        /// The field, e.g. `obstacles[2].points`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
}

/// The optimizers the planner offers: ISAHS and the paper's baselines.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// Improved self-adaptive harmony search (the paper's section III.A).
    #[default]
    Isahs,
    /// Novel global harmony search (Zou et al.).
    Nghs,
    /// Classic harmony search (Algorithm 1).
    Hs,
    /// Particle swarm optimization.
    Pso,
    /// Differential evolution, DE/rand/1/bin.
    De,
}

impl Algorithm {
    /// All algorithms, in the order of the paper's tables.
    pub const ALL: [Algorithm; 5] = [
        Algorithm::Isahs,
        Algorithm::Nghs,
        Algorithm::Hs,
        Algorithm::Pso,
        Algorithm::De,
    ];

    /// The lowercase name used in files, flags and JSON.
    pub fn name(self) -> &'static str {
        match self {
            Algorithm::Isahs => "isahs",
            Algorithm::Nghs => "nghs",
            Algorithm::Hs => "hs",
            Algorithm::Pso => "pso",
            Algorithm::De => "de",
        }
    }

    /// Whether the algorithm belongs to the harmony search family (one new vector per
    /// iteration) rather than the population methods (a whole generation per iteration).
    pub fn is_harmony(self) -> bool {
        matches!(self, Algorithm::Isahs | Algorithm::Nghs | Algorithm::Hs)
    }
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing an unknown algorithm name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{0}` (expected one of isahs, nghs, hs, pso, de)")]
pub struct UnknownAlgorithm(pub String);

impl FromStr for Algorithm {
    type Err = UnknownAlgorithm;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Algorithm::ALL
            .into_iter()
            .find(|a| a.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| UnknownAlgorithm(s.to_owned()))
    }
}

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A free-form description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The world rectangle.
    pub world: World,
    /// Static obstacles; they may extend past the bounds.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    /// The robots and their missions.
    #[serde(default)]
    pub robots: Vec<Robot>,
    /// Overrides of the planner's defaults (the paper's settings).
    #[serde(default)]
    pub planner: PlannerSettings,
    /// Moving obstacles, which the robots know only through detections and tracks.
    #[serde(default)]
    pub moving: Vec<MovingObstacle>,
    /// The simulated sensors.
    #[serde(default)]
    pub sensors: Sensors,
    /// The fleet clock.
    #[serde(default)]
    pub clock: ClockSettings,
    /// Local avoidance (Morphin).
    #[serde(default)]
    pub morphin: MorphinSettings,
    /// The run's limits.
    #[serde(default)]
    pub run: RunSettings,
}

/// The world rectangle. Paths may not leave it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct World {
    /// `[xmin, ymin, xmax, ymax]`.
    pub bounds: [f64; 4],
}

impl World {
    /// Lower-left corner.
    pub fn min(&self) -> Vector {
        Vector::new(self.bounds[0], self.bounds[1])
    }

    /// Upper-right corner.
    pub fn max(&self) -> Vector {
        Vector::new(self.bounds[2], self.bounds[3])
    }
}

/// A static obstacle.
///
/// In TOML and JSON it is internally tagged (`shape = "circle"`, `center`, `radius` or
/// `shape = "polygon"`, `points`); in bincode, which cannot read internally tagged enums, it is
/// externally tagged. [`serde::Serializer::is_human_readable`] tells the two apart.
#[derive(Clone, Debug, PartialEq)]
pub enum Obstacle {
    /// A disc.
    Circle {
        /// Centre `[x, y]`.
        center: Point,
        /// Radius, > 0.
        radius: f64,
    },
    /// A simple polygon, convex or concave, in either orientation.
    Polygon {
        /// Vertices `[[x, y], ...]`, at least three, not closed (the last joins the first).
        points: Vec<Point>,
    },
}

/// The human-readable form of [`Obstacle`].
#[derive(Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase", deny_unknown_fields)]
enum TaggedObstacle {
    Circle { center: Point, radius: f64 },
    Polygon { points: Vec<Point> },
}

/// The binary form of [`Obstacle`].
#[derive(Serialize, Deserialize)]
enum CompactObstacle {
    Circle { center: Point, radius: f64 },
    Polygon { points: Vec<Point> },
}

impl Serialize for Obstacle {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match (self, serializer.is_human_readable()) {
            (Obstacle::Circle { center, radius }, true) => TaggedObstacle::Circle {
                center: *center,
                radius: *radius,
            }
            .serialize(serializer),
            (Obstacle::Polygon { points }, true) => TaggedObstacle::Polygon {
                points: points.clone(),
            }
            .serialize(serializer),
            (Obstacle::Circle { center, radius }, false) => CompactObstacle::Circle {
                center: *center,
                radius: *radius,
            }
            .serialize(serializer),
            (Obstacle::Polygon { points }, false) => CompactObstacle::Polygon {
                points: points.clone(),
            }
            .serialize(serializer),
        }
    }
}

impl<'de> Deserialize<'de> for Obstacle {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Ok(if deserializer.is_human_readable() {
            match TaggedObstacle::deserialize(deserializer)? {
                TaggedObstacle::Circle { center, radius } => Obstacle::Circle { center, radius },
                TaggedObstacle::Polygon { points } => Obstacle::Polygon { points },
            }
        } else {
            match CompactObstacle::deserialize(deserializer)? {
                CompactObstacle::Circle { center, radius } => Obstacle::Circle { center, radius },
                CompactObstacle::Polygon { points } => Obstacle::Polygon { points },
            }
        })
    }
}

impl Obstacle {
    /// The obstacle as parry2d shapes. `None` only for an invalid obstacle, which a loaded
    /// [`Scenario`] never holds.
    pub fn shape(&self) -> Option<ObstacleShape> {
        match self {
            Obstacle::Circle { center, radius } => {
                Some(ObstacleShape::circle(to_vector(*center), *radius))
            }
            Obstacle::Polygon { points } => {
                let pts: Vec<Vector> = points.iter().copied().map(to_vector).collect();
                ObstacleShape::polygon(&pts)
            }
        }
    }
}

/// A robot and its mission.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Unique id, e.g. `r1`.
    pub id: String,
    /// Start `[x, y]`.
    pub start: Point,
    /// Goal `[x, y]`.
    pub goal: Point,
    /// Cruise speed, units per second.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Body radius; obstacles are inflated by it. Default 0 (a point robot, as in the paper).
    #[serde(default)]
    pub radius: f64,
}

fn default_speed() -> f64 {
    1.0
}

/// Planner settings; every field defaults to the paper's value (section IV.B).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// The optimizer.
    pub algorithm: Algorithm,
    /// D, the number of key points (eq. 1).
    pub key_points: usize,
    /// T, iterations of the harmony search family; PSO and DE get `iterations / population`
    /// generations, the same number of evaluations (the paper's 9000 and 150).
    pub iterations: usize,
    /// HMS, the harmony memory size, and the population of PSO and DE.
    pub population: usize,
    /// `[y_L, y_U]`, the range of the key points' offsets from the start–goal line.
    pub range: [f64; 2],
    /// `[v1, v2]`, the weights of length and collision risk (eq. 6).
    pub weights: [f64; 2],
    /// Seed of the first run; run `i` uses `seed + i`.
    pub seed: u64,
    /// Independent optimizer restarts per plan (spread over the cores).
    pub restarts: usize,
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            algorithm: Algorithm::Isahs,
            key_points: 20,
            iterations: 9000,
            population: 60,
            range: [-100.0, 100.0],
            weights: [0.9, 0.1],
            seed: 1,
            restarts: 4,
        }
    }
}

/// `[x, y]` as a parry vector.
pub fn to_vector(p: Point) -> Vector {
    Vector::new(p[0], p[1])
}

impl Scenario {
    /// Reads and validates a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the file, the field and the reason.
    pub fn load(path: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: path.to_owned(),
            source,
        })?;
        Scenario::from_toml(&text, path)
    }

    /// Parses and validates scenario text; `origin` names it in errors.
    ///
    /// # Errors
    /// [`ScenarioError`] naming `origin`, the field and the reason.
    pub fn from_toml(text: &str, origin: impl AsRef<Path>) -> Result<Scenario, ScenarioError> {
        let file = origin.as_ref().to_owned();
        let scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        scenario.validate(&file)?;
        Ok(scenario)
    }

    /// The obstacles as parry2d shapes, in file order.
    pub fn obstacle_shapes(&self) -> Vec<ObstacleShape> {
        self.obstacles.iter().filter_map(Obstacle::shape).collect()
    }

    /// The robot with this id.
    pub fn robot(&self, id: &str) -> Option<&Robot> {
        self.robots.iter().find(|r| r.id == id)
    }

    /// Checks every rule of the schema that serde cannot express.
    ///
    /// # Errors
    /// The first violation found, as [`ScenarioError::Invalid`].
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        let invalid = |field: String, reason: String| ScenarioError::Invalid {
            file: file.to_owned(),
            field,
            reason,
        };
        let b = self.world.bounds;
        finite(&b).map_err(|r| invalid("world.bounds".into(), r))?;
        if !(b[0] < b[2] && b[1] < b[3]) {
            return Err(invalid(
                "world.bounds".into(),
                "expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax".into(),
            ));
        }
        let shapes = obstacle_shapes(&self.obstacles).map_err(|(f, r)| invalid(f, r))?;
        let mut seen = std::collections::HashSet::new();
        for (i, robot) in self.robots.iter().enumerate() {
            let field = |name: &str| format!("robots[{i}].{name}");
            if robot.id.trim().is_empty() {
                return Err(invalid(field("id"), "must not be empty".into()));
            }
            if !seen.insert(robot.id.as_str()) {
                return Err(invalid(
                    field("id"),
                    format!("duplicate robot id `{}`", robot.id),
                ));
            }
            if !(robot.speed.is_finite() && robot.speed > 0.0) {
                return Err(invalid(
                    field("speed"),
                    format!("must be a finite number > 0, got {}", robot.speed),
                ));
            }
            if !(robot.radius.is_finite() && robot.radius >= 0.0) {
                return Err(invalid(
                    field("radius"),
                    format!("must be a finite number >= 0, got {}", robot.radius),
                ));
            }
            for (name, p) in [("start", robot.start), ("goal", robot.goal)] {
                finite(&p).map_err(|r| invalid(field(name), r))?;
                let r = robot.radius;
                if p[0] - r < b[0] || p[0] + r > b[2] || p[1] - r < b[1] || p[1] + r > b[3] {
                    return Err(invalid(
                        field(name),
                        format!("{p:?} is outside the world bounds {b:?} (robot radius {r})"),
                    ));
                }
                if let Some(j) = shapes
                    .iter()
                    .position(|s| s.distance_to_point(to_vector(p)) <= r)
                {
                    return Err(invalid(
                        field(name),
                        format!(
                            "{p:?} is inside obstacles[{j}] (inflated by the robot radius {r})"
                        ),
                    ));
                }
            }
        }
        self.planner
            .validate()
            .map_err(|(name, reason)| invalid(format!("planner.{name}"), reason))?;
        let mut seen = std::collections::HashSet::new();
        for (i, m) in self.moving.iter().enumerate() {
            m.validate()
                .map_err(|(name, reason)| invalid(format!("moving[{i}].{name}"), reason))?;
            if !seen.insert(m.id.as_str()) {
                return Err(invalid(
                    format!("moving[{i}].id"),
                    format!("duplicate moving obstacle id `{}`", m.id),
                ));
            }
        }
        self.sensors
            .validate()
            .map_err(|(name, reason)| invalid(format!("sensors.{name}"), reason))?;
        self.clock
            .validate()
            .map_err(|(name, reason)| invalid(format!("clock.{name}"), reason))?;
        self.morphin
            .validate()
            .map_err(|(name, reason)| invalid(format!("morphin.{name}"), reason))?;
        self.run
            .validate()
            .map_err(|(name, reason)| invalid(format!("run.{name}"), reason))
    }
}

impl PlannerSettings {
    /// Checks the settings' ranges; the error is `(field, reason)`.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(1..=1000).contains(&self.key_points) {
            return Err((
                "key_points",
                format!("must be in 1..=1000, got {}", self.key_points),
            ));
        }
        if self.population < 4 {
            return Err((
                "population",
                format!("must be at least 4, got {}", self.population),
            ));
        }
        if self.iterations < self.population {
            return Err((
                "iterations",
                format!(
                    "must be at least the population ({}), got {}",
                    self.population, self.iterations
                ),
            ));
        }
        if self.restarts == 0 || self.restarts > 1024 {
            return Err((
                "restarts",
                format!("must be in 1..=1024, got {}", self.restarts),
            ));
        }
        finite(&self.range).map_err(|r| ("range", r))?;
        if self.range[0] >= self.range[1] {
            return Err((
                "range",
                format!("expected [low, high] with low < high, got {:?}", self.range),
            ));
        }
        finite(&self.weights).map_err(|r| ("weights", r))?;
        if self.weights.iter().any(|w| *w < 0.0) || self.weights[0] + self.weights[1] <= 0.0 {
            return Err((
                "weights",
                format!("must be >= 0 and not both 0, got {:?}", self.weights),
            ));
        }
        Ok(())
    }
}

/// Validates `obstacles` and builds their shapes; the error is `(field, reason)` with fields
/// named `obstacles[i].…`.
///
/// # Errors
/// The first obstacle that is not finite, has a non-positive radius or is not a simple polygon.
pub fn obstacle_shapes(obstacles: &[Obstacle]) -> Result<Vec<ObstacleShape>, (String, String)> {
    let mut shapes = Vec::with_capacity(obstacles.len());
    for (i, obstacle) in obstacles.iter().enumerate() {
        match obstacle {
            Obstacle::Circle { center, radius } => {
                finite(center).map_err(|r| (format!("obstacles[{i}].center"), r))?;
                if !(radius.is_finite() && *radius > 0.0) {
                    return Err((
                        format!("obstacles[{i}].radius"),
                        format!("must be a finite number > 0, got {radius}"),
                    ));
                }
            }
            Obstacle::Polygon { points } => {
                let pts: Vec<Vector> = points.iter().copied().map(to_vector).collect();
                if let Some(reason) = polygon_defect(&pts) {
                    return Err((format!("obstacles[{i}].points"), reason));
                }
            }
        }
        let shape = obstacle.shape().ok_or_else(|| {
            (
                format!("obstacles[{i}].points"),
                "the polygon cannot be triangulated (is it simple?)".to_owned(),
            )
        })?;
        shapes.push(shape);
    }
    Ok(shapes)
}

fn finite(values: &[f64]) -> Result<(), String> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(format!("element {i} is {}, not a finite number", values[i])),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[[obstacles]]
shape = "circle"
center = [120.0, 50.0]
radius = 10.0
[[obstacles]]
shape = "polygon"
points = [[60.0, 60.0], [80.0, 60.0], [80.0, 90.0], [60.0, 90.0]]
[[robots]]
id = "r1"
start = [30.0, 30.0]
goal = [160.0, 160.0]
speed = 2.0
[planner]
algorithm = "isahs"
"#;

    fn err(text: &str) -> String {
        Scenario::from_toml(text, "test.toml")
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn the_example_of_the_schema_loads() {
        let s = Scenario::from_toml(BASE, "test.toml").expect("valid");
        assert_eq!(s.obstacles.len(), 2);
        assert_eq!(s.robots[0].radius, 0.0);
        assert_eq!(s.planner.key_points, 20);
        assert_eq!(s.obstacle_shapes().len(), 2);
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = err(&BASE.replace("speed = 2.0", "speed = 2.0\nsped = 3.0"));
        assert!(e.contains("test.toml") && e.contains("sped"), "{e}");
        let e = err(&BASE.replace("radius = 10.0", "radius = 10.0\ncolour = \"red\""));
        assert!(e.contains("colour"), "{e}");
        let e = err(&format!("{BASE}\n[bogus]\nx = 1\n"));
        assert!(e.contains("bogus"), "{e}");
    }

    #[test]
    fn malformed_files_get_clear_errors() {
        let cases = [
            ("[world\n", "test.toml"),
            (
                &*BASE.replace("[80.0, 90.0], [60.0, 90.0]", ""),
                "obstacles[1].points",
            ),
            (
                &*BASE.replace(
                    "[[60.0, 60.0], [80.0, 60.0], [80.0, 90.0], [60.0, 90.0]]",
                    "[[60.0, 60.0], [80.0, 90.0], [80.0, 60.0], [60.0, 90.0]]",
                ),
                "not simple",
            ),
            (
                &*BASE.replace("radius = 10.0", "radius = nan"),
                "obstacles[0].radius",
            ),
            (
                &*BASE.replace("center = [120.0, 50.0]", "center = [inf, 50.0]"),
                "obstacles[0].center",
            ),
            (
                &*BASE.replace("start = [30.0, 30.0]", "start = [70.0, 70.0]"),
                "inside obstacles[1]",
            ),
            (
                &*BASE.replace("goal = [160.0, 160.0]", "goal = [260.0, 160.0]"),
                "outside the world",
            ),
            (
                &*BASE.replace("start = [30.0, 30.0]", "start = [nan, 30.0]"),
                "robots[0].start",
            ),
            (
                &format!(
                    "{BASE}\n[[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\ngoal = [2.0, 2.0]\n"
                ),
                "duplicate",
            ),
            (
                &*BASE.replace("algorithm = \"isahs\"", "algorithm = \"gd\""),
                "gd",
            ),
            (
                &*BASE.replace(
                    "bounds = [0.0, 0.0, 200.0, 200.0]",
                    "bounds = [0.0, 0.0, -1.0, 200.0]",
                ),
                "world.bounds",
            ),
        ];
        for (text, needle) in cases {
            let e = err(text);
            assert!(
                e.contains(needle) && e.starts_with("test.toml"),
                "expected `{needle}` in: {e}"
            );
        }
    }

    #[test]
    fn a_robot_radius_inflates_obstacles_for_start_and_goal() {
        let e = err(&BASE.replace("speed = 2.0", "speed = 2.0\nradius = 50.0"));
        assert!(e.contains("robots[0]"), "{e}");
    }

    #[test]
    fn obstacles_may_extend_past_the_bounds() {
        let text = BASE.replace("center = [120.0, 50.0]", "center = [200.0, 50.0]");
        Scenario::from_toml(&text, "test.toml").expect("walls may stick out");
    }

    #[test]
    fn every_shipped_scenario_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).expect("scenarios/") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "toml") {
                Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 4);
    }

    #[test]
    fn the_dynamic_tables_load_and_are_checked() {
        let dynamic = r#"
[[moving]]
id = "A"
radius = 2.0
path = [[90.0, 150.0], [90.0, 130.0]]
speed = 1.1
mode = "ping-pong"
[[moving]]
id = "B"
shape = "polygon"
points = [[-1.0, -1.0], [1.0, -1.0], [0.0, 1.0]]
path = [[20.0, 20.0]]
speed = 0.0
[sensors]
rate_hz = 10.0
noise_std = 0.5
dropout = 0.1
[clock]
mode = "scaled"
factor = 4.0
step = 0.1
"#;
        let s = Scenario::from_toml(&format!("{BASE}{dynamic}"), "t.toml").expect("valid");
        assert_eq!(s.moving.len(), 2);
        assert_eq!(s.clock.wall_period(), Some(0.025));
        assert!((s.moving[1].bounding_radius() - 2f64.sqrt()).abs() < 1e-12);
        for (bad, field) in [
            (
                "[[moving]]\nid = \"A\"\npath = [[1.0, 1.0]]\nspeed = 1.0\n",
                "moving[0].radius",
            ),
            (
                "[[moving]]\nid = \"A\"\nradius = 1.0\npath = []\nspeed = 1.0\n",
                "moving[0].path",
            ),
            (
                "[[moving]]\nid = \"A\"\nradius = 1.0\npath = [[1.0, 1.0]]\nspeed = nan\n",
                "moving[0].speed",
            ),
            (
                "[[moving]]\nid = \"A\"\nradius = 1.0\npath = [[1.0, 1.0]]\nspeed = 1.0\n[[moving]]\nid = \"A\"\nradius = 1.0\npath = [[1.0, 1.0]]\nspeed = 1.0\n",
                "moving[1].id",
            ),
            ("[sensors]\ndropout = 1.5\n", "sensors.dropout"),
            ("[sensors]\nrate_hz = 0.0\n", "sensors.rate_hz"),
            ("[clock]\nmode = \"scaled\"\n", "clock.factor"),
            ("[clock]\nstep = -1.0\n", "clock.step"),
            ("[morphin]\nwindow_radius = 4.0\n", "morphin.window_radius"),
            ("[morphin]\narcs = 0\n", "morphin.arcs"),
        ] {
            let e = err(&format!("{BASE}{bad}"));
            assert!(e.contains(field), "{field}: {e}");
        }
        assert!(err(&format!("{BASE}[clock]\nmode = \"fast\"\n")).contains("fast"));
        assert!(err(&format!("{BASE}[sensors]\nrange = 3.0\n")).contains("range"));
    }

    #[test]
    fn algorithm_names_round_trip() {
        for a in Algorithm::ALL {
            assert_eq!(a.name().parse::<Algorithm>(), Ok(a));
        }
        assert!("sa".parse::<Algorithm>().is_err());
    }
}
