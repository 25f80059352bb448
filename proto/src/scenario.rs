//! The scenario file: world bounds, static obstacles, robots and planner settings (TOML).
//!
//! Unknown keys are rejected with the key's name; every number must be finite; polygons must be
//! simple; robots' starts and goals must lie inside the bounds and outside every obstacle
//! inflated by the robot's radius. Errors name the file, the field and the reason.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use map::grid::{BlockedGrid, MapInfo, OccupancyGrid};
use map::motion::{Kinematics, Limits};
use map::world::Placement;
use map::{CollisionWorld, Obstacle, ObstacleShape, Point, Vector, to_vector};
use serde::{Deserialize, Serialize};

use crate::moving::MovingObstacle;
use crate::security::Security;
use crate::settings::{
    Base, ClockMode, ClockSettings, MorphinSettings, PlannerSettings, Realism, RealismValues,
    Ros2Cmd, Ros2Frame, Ros2Settings, RunSettings, Sensors,
};
use crate::validate::{self, Invalid};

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

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A free-form description.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The world rectangle; absent with a `[map]`: the map's extent.
    #[serde(default = "World::unset")]
    pub world: World,
    /// The static world from an occupancy grid (a ROS map_server YAML and image), beside
    /// `obstacles`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub map: Option<MapSettings>,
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
    #[serde(default, deserialize_with = "crate::moving::deserialize_all")]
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
    /// ROS 2 on zenoh; absent: the fleet speaks only its own keys.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ros2: Option<Ros2Settings>,
    /// The remote peers and their roles; absent: every peer of the fleet's authority may say
    /// anything.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub security: Option<Security>,
    /// The world's imperfections in the simulator; absent: commands act at once and exactly,
    /// and the pose reported is the true one (or `[sensors] odom_noise` on it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub realism: Option<Realism>,
    /// The `[map]` as read: its blocked cells and the rectangles that cover them.
    #[serde(skip)]
    pub loaded: LoadedMap,
}

/// `[map]`: a map as robots make them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapSettings {
    /// The map_server YAML file, relative to the scenario file.
    pub image: PathBuf,
    /// What unknown cells are.
    #[serde(default)]
    pub unknown: UnknownCells,
}

/// What a map's unknown cells are for the robots.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum UnknownCells {
    /// Walls: nobody plans or drives through what was not seen.
    #[default]
    Blocked,
    /// Open floor.
    Free,
}

/// A `[map]` as read ([`Scenario::load`]): the blocked cells, and the rectangles covering them
/// as obstacles, after the scenario's own (`obstacles`).
#[derive(Clone, Debug, Default)]
pub struct LoadedMap {
    /// The YAML file.
    pub file: PathBuf,
    /// The cells robots may not touch.
    pub grid: Option<Arc<BlockedGrid>>,
    /// The rectangles covering the blocked cells exactly.
    pub obstacles: Arc<Vec<Obstacle>>,
}

impl PartialEq for LoadedMap {
    fn eq(&self, other: &Self) -> bool {
        self.file == other.file && self.obstacles == other.obstacles
    }
}

impl LoadedMap {
    /// Reads `settings.image` (relative to `base`) and its image.
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the YAML file and its key (or the scenario's
    /// `map.image` when the YAML cannot be read).
    pub fn read(
        settings: &MapSettings,
        base: &Path,
        scenario: &Path,
    ) -> Result<LoadedMap, ScenarioError> {
        let file = base.join(&settings.image);
        let invalid = |file: &Path, field: &str, reason: String| ScenarioError::Invalid {
            file: file.to_owned(),
            field: field.to_owned(),
            reason,
        };
        let yaml = std::fs::read_to_string(&file).map_err(|e| {
            invalid(
                scenario,
                "map.image",
                format!("cannot read {}: {e}", file.display()),
            )
        })?;
        let info = MapInfo::parse(&yaml).map_err(|e| invalid(&file, e.field, e.reason))?;
        let image_file = file.parent().unwrap_or(Path::new(".")).join(&info.image);
        let bytes = std::fs::read(&image_file).map_err(|e| {
            invalid(
                &file,
                "image",
                format!("cannot read {}: {e}", image_file.display()),
            )
        })?;
        let cells = OccupancyGrid::decode(&info, &bytes).map_err(|e| {
            invalid(
                &file,
                e.field,
                format!("{}: {}", image_file.display(), e.reason),
            )
        })?;
        let grid = cells.blocked(settings.unknown == UnknownCells::Blocked);
        Ok(LoadedMap {
            file,
            obstacles: Arc::new(grid.obstacles()),
            grid: Some(Arc::new(grid)),
        })
    }
}

/// Why a robot may not stand at a place ([`Scenario::place_on`]).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum PlaceError {
    /// Outside the world bounds (shrunk by the radius: a place that is not finite too).
    #[error("{0}")]
    OutOfBounds(String),
    /// Inside an obstacle inflated by the robot's radius, or on a blocked cell of the map.
    #[error("{0}")]
    InObstacle(String),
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

/// A robot and its mission.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Robot {
    /// Unique id, e.g. `r1`.
    pub id: String,
    /// Start `[x, y]`.
    pub start: Point,
    /// Goal `[x, y]`; none: the robot waits at its start for a goal sent at run time
    /// ([`Robot::goal`] is then its start).
    #[serde(default, rename = "goal", skip_serializing_if = "Option::is_none")]
    pub given_goal: Option<Point>,
    /// Cruise speed, units per second.
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Body radius; obstacles are inflated by it. Default 0 (a point robot, as in the paper).
    #[serde(default)]
    pub radius: f64,
    /// The margin this robot keeps from static obstacles, beyond its radius; the fleet's
    /// `[planner] clearance` when absent.
    #[serde(default)]
    pub clearance: Option<f64>,
    /// How its base moves: `unicycle` (a differential drive, the default) or `holonomic`.
    #[serde(default)]
    pub kinematics: Kinematics,
    /// Largest rise of its speed per second (units/s²); default `speed / 0.5 s`.
    #[serde(default)]
    pub max_accel: Option<f64>,
    /// Largest fall of its speed per second, braking (units/s²); default `speed / 0.25 s`.
    #[serde(default)]
    pub max_decel: Option<f64>,
    /// Largest turn rate (rad/s); default 2.5.
    #[serde(default)]
    pub max_yaw_rate: Option<f64>,
    /// Largest change of its turn rate per second (rad/s²); default 10.
    #[serde(default)]
    pub max_yaw_accel: Option<f64>,
    /// Seconds of fleet time a velocity command holds: without a newer one the base brakes
    /// to a stop (its watchdog); default 0.5.
    #[serde(default = "default_cmd_timeout")]
    pub cmd_timeout: f64,
    /// What moves it: `fleet` (the simulator, or a live base on the fleet's keys) or `ros2`.
    #[serde(default)]
    pub base: Base,
    /// A ROS 2 robot's namespace, `/<id>` by default.
    #[serde(default)]
    pub ros2_namespace: Option<String>,
    /// The frame of a ROS 2 robot's odometry: `odom` (default) or `map`.
    #[serde(default)]
    pub ros2_frame: Ros2Frame,
    /// What a ROS 2 robot takes on `cmd_vel`: `twist` (default) or `twist_stamped`.
    #[serde(default)]
    pub ros2_cmd: Ros2Cmd,
    /// Seconds between a velocity command and its effect on the base, as the agent is told
    /// it: it drives from where the robot will be then. Default 0, or `[realism]`'s.
    #[serde(default)]
    pub latency: Option<f64>,
    /// The time constant (s) of its motors' first-order lag, as the agent is told it.
    /// Default 0, or `[realism]`'s.
    #[serde(default)]
    pub motor_lag: Option<f64>,
    /// σ (units) of the error of the pose the robot reports, when its odometry does not say
    /// (a covariance): its margins grow by twice the larger of the two. Default 0.
    #[serde(default)]
    pub pose_sigma: Option<f64>,
}

pub use map::motion::{DEFAULT_YAW_ACCEL, DEFAULT_YAW_RATE};

fn default_cmd_timeout() -> f64 {
    0.5
}

impl Robot {
    /// What its base can do: the limits of the scenario, else the defaults.
    pub fn limits(&self) -> Limits {
        let typical = Limits::typical(self.kinematics, self.speed);
        Limits {
            max_accel: self.max_accel.unwrap_or(typical.max_accel),
            max_decel: self.max_decel.unwrap_or(typical.max_decel),
            max_yaw_rate: self.max_yaw_rate.unwrap_or(typical.max_yaw_rate),
            max_yaw_accel: self.max_yaw_accel.unwrap_or(typical.max_yaw_accel),
            ..typical
        }
    }

    /// Its goal: the scenario's, else its start (where a robot without one waits).
    pub fn goal(&self) -> Point {
        self.given_goal.unwrap_or(self.start)
    }

    /// The heading it starts with: towards its goal (along x when they coincide).
    pub fn start_heading(&self) -> f64 {
        let goal = self.goal();
        let d = [goal[0] - self.start[0], goal[1] - self.start[1]];
        if d[0] == 0.0 && d[1] == 0.0 {
            0.0
        } else {
            d[1].atan2(d[0])
        }
    }

    /// The margin it keeps from static obstacles: its own `clearance`, else the fleet's
    /// default of `[planner]`.
    pub fn clearance_in(&self, scenario: &Scenario) -> f64 {
        self.clearance.unwrap_or(scenario.planner.clearance)
    }

    /// What its agent is told of its base: command latency and motor lag (its own, else
    /// those `[realism]` gives the simulated base, as a robot's configuration would say what
    /// its base does), and the σ of its pose when its odometry does not report one.
    pub fn base_model(&self, scenario: &Scenario) -> BaseModel {
        let real = scenario.realism();
        BaseModel {
            latency: self.latency.unwrap_or(real.latency),
            motor_lag: self.motor_lag.unwrap_or(real.motor_lag),
            pose_sigma: self.pose_sigma.unwrap_or(0.0),
        }
    }
}

/// What an agent knows of its robot's base beyond its limits ([`Robot::base_model`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BaseModel {
    /// Seconds from a command to its effect.
    pub latency: f64,
    /// Time constant (s) of the motors' first-order lag.
    pub motor_lag: f64,
    /// σ (units) of the reported pose, when the odometry does not say.
    pub pose_sigma: f64,
}

fn default_speed() -> f64 {
    1.0
}

impl Scenario {
    /// The `[realism]` values (all 0 without one). Its preset's lengths are scaled by the
    /// scenario's units per metre: 1 on a `[map]` (maps are in metres), else the largest robot
    /// radius over 0.3 m (a typical robot's), unless `units_per_metre` says.
    pub fn realism(&self) -> RealismValues {
        let Some(r) = &self.realism else {
            return RealismValues::default();
        };
        let units = if self.map.is_some() {
            1.0
        } else {
            self.robots.iter().map(|r| r.radius).fold(0.3, f64::max) / 0.3
        };
        r.values(units)
    }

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
        let mut scenario: Scenario = toml::from_str(text).map_err(|e| ScenarioError::Parse {
            file: file.clone(),
            message: e.to_string().trim_end().to_owned(),
        })?;
        if let Some(settings) = &scenario.map {
            let base = file.parent().unwrap_or(Path::new(""));
            scenario.loaded = LoadedMap::read(settings, base, &file)?;
            if scenario.world.is_unset()
                && let Some(grid) = &scenario.loaded.grid
            {
                scenario.world.bounds = grid.extent();
            }
        }
        scenario.validate(&file)?;
        Ok(scenario)
    }

    /// The obstacles as parry2d shapes, in file order, then the map's rectangles.
    pub fn obstacle_shapes(&self) -> Vec<ObstacleShape> {
        self.all_obstacles().filter_map(Obstacle::shape).collect()
    }

    /// The scenario's obstacles, then the rectangles of its map's blocked cells.
    pub fn all_obstacles(&self) -> impl Iterator<Item = &Obstacle> {
        self.obstacles.iter().chain(self.loaded.obstacles.iter())
    }

    /// The map's blocked cells, and where their rectangles are in [`Scenario::obstacle_shapes`].
    pub fn grid_part(&self) -> Option<(Arc<BlockedGrid>, std::ops::Range<usize>)> {
        let grid = self.loaded.grid.clone()?;
        let first = self.obstacles.len();
        Some((grid, first..first + self.loaded.obstacles.len()))
    }

    /// The robot with this id.
    pub fn robot(&self, id: &str) -> Option<&Robot> {
        self.robots.iter().find(|r| r.id == id)
    }

    /// The static map for a robot of `radius`: the world bounds and the obstacles inflated by
    /// it.
    pub fn collision_world(&self, radius: f64) -> CollisionWorld {
        let world = CollisionWorld::new(
            self.world.min(),
            self.world.max(),
            self.obstacle_shapes(),
            radius,
        );
        match self.grid_part() {
            Some((grid, rects)) => world.with_grid(grid, rects),
            None => world,
        }
    }

    /// Whether a robot may stand at `p` on `map` (the collision world of its radius,
    /// [`Scenario::collision_world`]): inside the bounds and outside every obstacle inflated
    /// by the radius. The goals of a run are checked with it as the scenario's are.
    ///
    /// # Errors
    /// [`PlaceError`] saying where `p` is.
    pub fn place_on(&self, map: &CollisionWorld, p: Point) -> Result<(), PlaceError> {
        let (b, r) = (self.world.bounds, map.radius());
        match map.place(to_vector(p)) {
            Placement::Free => Ok(()),
            Placement::OutOfBounds => Err(PlaceError::OutOfBounds(format!(
                "{p:?} is outside the world bounds {b:?} (robot radius {r})"
            ))),
            Placement::InObstacle(j) if j >= self.obstacles.len() => {
                Err(PlaceError::InObstacle(format!(
                    "{p:?} is on a blocked or unknown cell of the map {} (or within the robot \
                     radius {r} of one)",
                    self.loaded.file.display()
                )))
            }
            Placement::InObstacle(j) => Err(PlaceError::InObstacle(format!(
                "{p:?} is inside obstacles[{j}] (inflated by the robot radius {r})"
            ))),
        }
    }

    /// Checks every rule of the schema that serde cannot express.
    ///
    /// # Errors
    /// The first violation found, as [`ScenarioError::Invalid`].
    pub fn validate(&self, file: &Path) -> Result<(), ScenarioError> {
        self.check().map_err(|e| ScenarioError::Invalid {
            file: file.to_owned(),
            field: e.field,
            reason: e.reason,
        })
    }

    /// The rules of [`Scenario::validate`], with fields named from the top of the file.
    fn check(&self) -> Result<(), Invalid> {
        self.world.check().map_err(|e| e.within("world"))?;
        validate::each("obstacles", &self.obstacles, |o| {
            o.solid().map(drop).map_err(Invalid::from)
        })?;
        let mut seen = HashSet::new();
        validate::each("robots", &self.robots, |robot| {
            robot.check()?;
            validate::ensure(seen.insert(robot.id.as_str()), "id", || {
                format!("duplicate robot id `{}`", robot.id)
            })?;
            let map = self.collision_world(robot.radius);
            for (name, p) in [("start", robot.start), ("goal", robot.goal())] {
                if let Err(e) = self.place_on(&map, p) {
                    return Err(Invalid::new(name, e.to_string()));
                }
            }
            Ok(())
        })?;
        self.planner.check().map_err(|e| e.within("planner"))?;
        let mut seen = HashSet::new();
        validate::each("moving", &self.moving, |m| {
            m.check()?;
            validate::ensure(seen.insert(m.id.as_str()), "id", || {
                format!("duplicate moving obstacle id `{}`", m.id)
            })
        })?;
        self.sensors.check().map_err(|e| e.within("sensors"))?;
        self.clock.check().map_err(|e| e.within("clock"))?;
        self.morphin.check().map_err(|e| e.within("morphin"))?;
        self.run.check().map_err(|e| e.within("run"))?;
        if let Some(r) = &self.ros2 {
            r.check().map_err(|e| e.within("ros2"))?;
        }
        if let Some(r) = &self.realism {
            r.check().map_err(|e| e.within("realism"))?;
        }
        if let Some(s) = &self.security {
            let robots: Vec<&str> = self.robots.iter().map(|r| r.id.as_str()).collect();
            s.check(&robots).map_err(|e| e.within("security"))?;
        }
        self.check_ros2_robots()
    }

    /// A ROS 2 robot needs `[ros2]` and real time (its base keeps its own clock), and a
    /// namespace of its own.
    fn check_ros2_robots(&self) -> Result<(), Invalid> {
        let mut namespaces = HashSet::new();
        validate::each("robots", &self.robots, |robot| {
            if robot.base != Base::Ros2 {
                return Ok(());
            }
            validate::ensure(self.ros2.is_some(), "base", || {
                "a ROS 2 base needs a [ros2] table (its domain)".into()
            })?;
            validate::ensure(self.clock.mode == ClockMode::Realtime, "base", || {
                "a ROS 2 base runs on its own time: [clock] mode = \"realtime\"".into()
            })?;
            let ns = robot.ros2_namespace();
            validate::ensure(valid_ros_namespace(&ns), "ros2_namespace", || {
                format!("`{ns}` is not a ROS namespace (/name[/name...], letters, digits, _)")
            })?;
            validate::ensure(namespaces.insert(ns.clone()), "ros2_namespace", || {
                format!("`{ns}` is another robot's too")
            })
        })
    }
}

impl World {
    /// No `[world]` in the file (yet).
    fn unset() -> World {
        World {
            bounds: [f64::NAN; 4],
        }
    }

    /// Whether the file had no `[world]` and no map gave it one.
    pub fn is_unset(&self) -> bool {
        self.bounds.iter().all(|b| b.is_nan())
    }

    fn check(&self) -> Result<(), Invalid> {
        validate::ensure(!self.is_unset(), "", || {
            "missing: a scenario needs [world] bounds or a [map] image".into()
        })?;
        let b = self.bounds;
        validate::finite("bounds", &b)?;
        validate::ensure(b[0] < b[2] && b[1] < b[3], "bounds", || {
            "expected [xmin, ymin, xmax, ymax] with xmin < xmax and ymin < ymax".into()
        })
    }
}

/// `/robot1`, `/site/robot_2`: a slash, then names of letters, digits and `_` not starting
/// with a digit, separated by single slashes.
fn valid_ros_namespace(ns: &str) -> bool {
    let Some(rest) = ns.strip_prefix('/') else {
        return false;
    };
    !rest.is_empty()
        && rest.split('/').all(|n| {
            n.chars()
                .next()
                .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
                && n.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        })
}

impl Robot {
    /// Its ROS 2 namespace: `ros2_namespace`, or `/<id>`.
    pub fn ros2_namespace(&self) -> String {
        self.ros2_namespace
            .clone()
            .unwrap_or_else(|| format!("/{}", self.id))
    }

    /// The robot's own fields (the map is checked by the scenario).
    fn check(&self) -> Result<(), Invalid> {
        validate::ensure(!self.id.trim().is_empty(), "id", || {
            "must not be empty".into()
        })?;
        validate::positive("speed", self.speed)?;
        validate::non_negative("radius", self.radius)?;
        if let Some(c) = self.clearance {
            validate::non_negative("clearance", c)?;
        }
        for (field, v) in [
            ("max_accel", self.max_accel),
            ("max_decel", self.max_decel),
            ("max_yaw_rate", self.max_yaw_rate),
            ("max_yaw_accel", self.max_yaw_accel),
        ] {
            if let Some(v) = v {
                validate::positive(field, v)?;
            }
        }
        validate::positive("cmd_timeout", self.cmd_timeout)?;
        for (field, v) in [
            ("latency", self.latency),
            ("motor_lag", self.motor_lag),
            ("pose_sigma", self.pose_sigma),
        ] {
            if let Some(v) = v {
                validate::non_negative(field, v)?;
            }
        }
        validate::finite("start", &self.start)?;
        match &self.given_goal {
            Some(goal) => validate::finite("goal", goal),
            None => Ok(()),
        }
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
    fn realism_is_off_unless_asked_and_its_preset_is_scaled_to_the_units() {
        let s = Scenario::from_toml(BASE, "test.toml").expect("valid");
        assert!(!s.realism().any());
        // r1 has radius 0 here: the units are taken as metres (0.3 / 0.3).
        let typical = Scenario::from_toml(
            &format!("{BASE}[realism]\npreset = \"typical\"\nslip = 0.1\n"),
            "test.toml",
        )
        .expect("valid");
        let v = typical.realism();
        assert_eq!((v.latency, v.motor_lag, v.slip), (0.1, 0.1, 0.1));
        assert!((v.localisation_sigma - 0.03).abs() < 1e-12);
        let big = BASE.replace("speed = 2.0", "speed = 2.0\nradius = 1.5");
        let scaled = Scenario::from_toml(
            &format!("{big}[realism]\npreset = \"typical\"\n"),
            "test.toml",
        )
        .expect("valid");
        assert!((scaled.realism().localisation_sigma - 0.15).abs() < 1e-12);
        for (bad, field) in [
            ("[realism]\nslip = 0.7\n", "realism.slip"),
            ("[realism]\nlatency = -1.0\n", "realism.latency"),
            ("[realism]\npreset = \"harsh\"\n", "harsh"),
            (
                "[realism]\nunits_per_metre = 0.0\n",
                "realism.units_per_metre",
            ),
        ] {
            let e = err(&format!("{BASE}{bad}"));
            assert!(e.contains(field), "{field}: {e}");
        }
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
    fn a_ros2_robot_needs_ros2_real_time_and_a_namespace_of_its_own() {
        let ros = BASE.replace("speed = 2.0", "speed = 2.0\nbase = \"ros2\"");
        let e = err(&ros);
        assert!(e.contains("robots[0].base") && e.contains("[ros2]"), "{e}");
        let with_table = format!("{ros}\n[ros2]\ndomain = 3\n");
        let e = err(&with_table);
        assert!(e.contains("realtime"), "{e}");
        let realtime = format!("{with_table}[clock]\nmode = \"realtime\"\n");
        let s = Scenario::from_toml(&realtime, "test.toml").expect("valid");
        assert_eq!(s.robots[0].ros2_namespace(), format!("/{}", s.robots[0].id));
        assert_eq!(s.ros2.as_ref().map(|r| r.domain), Some(3));
        for bad in ["robot1", "/", "/a//b", "/1robot", "/a-b", "/a/"] {
            let text = realtime.replace(
                "base = \"ros2\"",
                &format!("base = \"ros2\"\nros2_namespace = \"{bad}\""),
            );
            let e = err(&text);
            assert!(e.contains("ros2_namespace"), "{bad}: {e}");
        }
        let e = err(&realtime.replace("domain = 3", "domain = 300"));
        assert!(e.contains("ros2.domain"), "{e}");
        let e = err(&realtime.replace("base = \"ros2\"", "base = \"ros3\""));
        assert!(e.contains("ros3"), "{e}");
    }

    #[test]
    fn security_roles_are_known_names_unique_and_robots_real() {
        let peers = |body: &str| format!("{BASE}\n[[security.peers]]\n{body}\n");
        let e = err(&peers("name = \"host-b\"\nrole = \"admin\""));
        assert!(e.contains("admin") && e.contains("agent"), "{e}");
        let twice = format!(
            "{}[[security.peers]]\nname = \"screen\"\nrole = \"source\"\n",
            peers("name = \"screen\"\nrole = \"viewer\"")
        );
        let e = err(&twice);
        assert!(e.contains("security.peers[1].name"), "{e}");
        let e = err(&peers(
            "name = \"host-b\"\nrole = \"agent\"\nrobots = [\"nobody\"]",
        ));
        assert!(
            e.contains("security.peers[0].robots") && e.contains("nobody"),
            "{e}"
        );
        let id = &Scenario::from_toml(BASE, "test.toml")
            .expect("valid")
            .robots[0]
            .id;
        let ok = peers(&format!(
            "name = \"host-b\"\nrole = \"agent\"\nrobots = [\"{id}\"]"
        ));
        let s = Scenario::from_toml(&ok, "test.toml").expect("valid");
        assert_eq!(s.security.map(|x| x.peers.len()), Some(1));
    }

    /// A folder of its own under the temp directory, with `files` written in it.
    fn folder(name: &str, files: &[(&str, &[u8])]) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("map-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("dir");
        for (f, bytes) in files {
            std::fs::write(dir.join(f), bytes).expect("file");
        }
        dir
    }

    const MAP_YAML: &str = "image: site.pgm\nresolution: 0.5\norigin: [0.0, 0.0, 0.0]\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n";

    /// A 20 × 10 map at 0.5 m: free but for a wall at x = 5–5.5 from the bottom up to
    /// y = 3.5 (the image's column 10, all but its top three rows) and an unknown cell at the
    /// top left.
    fn site_pgm() -> Vec<u8> {
        let (w, h) = (20usize, 10usize);
        let mut out = format!("P5\n{w} {h}\n255\n").into_bytes();
        for y in 0..h {
            for x in 0..w {
                out.push(if x == 10 && y > 2 {
                    0
                } else if x == 0 && y == 0 {
                    205
                } else {
                    254
                });
            }
        }
        out
    }

    #[test]
    fn a_map_gives_the_world_its_bounds_and_its_blocked_cells() {
        let pgm = site_pgm();
        let dir = folder(
            "ok",
            &[("site.yaml", MAP_YAML.as_bytes()), ("site.pgm", &pgm)],
        );
        let text = "[map]\nimage = \"site.yaml\"\n[[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\ngoal = [9.0, 1.0]\nradius = 0.2\n";
        std::fs::write(dir.join("s.toml"), text).expect("scenario");
        let s = Scenario::load(dir.join("s.toml")).expect("valid");
        assert_eq!(s.world.bounds, [0.0, 0.0, 10.0, 5.0]);
        // The wall (7 cells) and the unknown cell: two rectangles.
        assert_eq!(s.loaded.obstacles.len(), 2);
        let world = s.collision_world(0.2);
        assert!(world.grid().is_some());
        assert!(!world.point_free(Vector::new(5.2, 0.5)));
        assert!(world.point_free(Vector::new(5.2, 4.2)), "above the wall");
        // A goal on the column is refused, naming the map.
        std::fs::write(dir.join("s.toml"), text.replace("[9.0, 1.0]", "[5.2, 3.0]"))
            .expect("scenario");
        let e = Scenario::load(dir.join("s.toml")).unwrap_err().to_string();
        assert!(
            e.contains("robots[0].goal") && e.contains("site.yaml"),
            "{e}"
        );
        // Unknown cells may be free.
        let free = text.replace(
            "image = \"site.yaml\"",
            "image = \"site.yaml\"\nunknown = \"free\"",
        );
        std::fs::write(dir.join("s.toml"), free).expect("scenario");
        assert_eq!(
            Scenario::load(dir.join("s.toml"))
                .expect("valid")
                .loaded
                .obstacles
                .len(),
            1
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_maps_are_refused_naming_the_file_and_the_field() {
        let pgm = site_pgm();
        let scenario = "[map]\nimage = \"site.yaml\"\n";
        let cases: [(&str, String, Vec<u8>, &str, &str); 5] = [
            (
                "missing-yaml",
                String::new(),
                pgm.clone(),
                "s.toml",
                "map.image",
            ),
            (
                "missing-image",
                MAP_YAML.replace("site.pgm", "gone.pgm"),
                pgm.clone(),
                "site.yaml",
                "image",
            ),
            (
                "truncated",
                MAP_YAML.to_owned(),
                pgm[..60].to_vec(),
                "site.yaml",
                "image",
            ),
            (
                "header",
                MAP_YAML.to_owned(),
                b"P5\nten ten\n255\n".to_vec(),
                "site.yaml",
                "image",
            ),
            (
                "yaw",
                MAP_YAML.replace("0.0, 0.0, 0.0]", "0.0, 0.0, 1.57]"),
                pgm.clone(),
                "site.yaml",
                "origin",
            ),
        ];
        for (name, yaml, image, file, field) in cases {
            let mut files: Vec<(&str, &[u8])> =
                vec![("site.pgm", &image), ("s.toml", scenario.as_bytes())];
            if !yaml.is_empty() {
                files.push(("site.yaml", yaml.as_bytes()));
            }
            let dir = folder(name, &files);
            match Scenario::load(dir.join("s.toml")) {
                Err(ScenarioError::Invalid {
                    file: f,
                    field: g,
                    reason,
                }) => {
                    assert!(f.ends_with(file), "{name}: {f:?}");
                    assert_eq!(g, field, "{name}: {reason}");
                }
                other => panic!("{name}: {other:?}"),
            }
            let _ = std::fs::remove_dir_all(&dir);
        }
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
}
