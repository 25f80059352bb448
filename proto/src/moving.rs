//! Moving obstacles (`[[moving]]`): their shapes and where they are at any time.
//!
//! A moving obstacle follows its waypoints at a constant speed, back and forth (`ping-pong`)
//! or round (`loop`, which closes the last waypoint back to the first).
//! [`MovingObstacle::state_at`] gives its position and velocity at any time, so the simulator,
//! the tests and the reports agree on where it is. Units are scenario units and seconds.

use map::{Obstacle, Point, to_vector};
use serde::{Deserialize, Serialize};

use crate::validate::{self, Invalid};

/// How a moving obstacle runs along its waypoints.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MotionMode {
    /// To the last waypoint and back, forever.
    #[default]
    PingPong,
    /// To the last waypoint, then straight back to the first, forever.
    Loop,
}

/// A moving obstacle (`[[moving]]`).
///
/// Its shape is an [`Obstacle`] around the obstacle's reference point, the point that follows
/// `path`: in the file a disc of `radius` (a circle centred on the reference point), or
/// (`shape = "polygon"`) a polygon whose `points` are offsets from it. The sensors report a
/// polygon by its bounding circle around that point.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(into = "MovingEntry")]
pub struct MovingObstacle {
    /// Unique id, e.g. `A`; ground truth and, when `[sensors] ids = true`, detections carry it.
    pub id: String,
    /// The shape around the reference point.
    pub shape: Obstacle,
    /// Waypoints, at least one (one means it stands still).
    pub path: Vec<Point>,
    /// Speed along the path, units per second, >= 0.
    pub speed: f64,
    /// `ping-pong` (default) or `loop`.
    pub mode: MotionMode,
    /// Seconds of its motion already done at fleet time 0 (default 0: it starts at the first
    /// waypoint), to set where along its path it is when the run begins.
    pub phase: f64,
}

/// The kind of shape of a `[[moving]]` entry.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
enum ShapeKind {
    #[default]
    Circle,
    Polygon,
}

/// A `[[moving]]` entry as the file spells it.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct MovingEntry {
    id: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    shape: Option<ShapeKind>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    radius: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    points: Option<Vec<Point>>,
    path: Vec<Point>,
    speed: f64,
    #[serde(default)]
    mode: MotionMode,
    #[serde(default)]
    phase: f64,
}

impl From<MovingObstacle> for MovingEntry {
    fn from(m: MovingObstacle) -> MovingEntry {
        let (shape, radius, points) = match m.shape {
            Obstacle::Circle { radius, .. } => (None, Some(radius), None),
            Obstacle::Polygon { points } => (Some(ShapeKind::Polygon), None, Some(points)),
        };
        MovingEntry {
            id: m.id,
            shape,
            radius,
            points,
            path: m.path,
            speed: m.speed,
            mode: m.mode,
            phase: m.phase,
        }
    }
}

impl MovingEntry {
    /// The typed obstacle; the error names the field of the entry.
    fn resolve(self) -> Result<MovingObstacle, Invalid> {
        let shape = match (self.shape.unwrap_or_default(), self.radius, self.points) {
            (ShapeKind::Circle, Some(radius), None) => Obstacle::Circle {
                center: [0.0, 0.0],
                radius,
            },
            (ShapeKind::Circle, _, Some(_)) => {
                return Err(Invalid::new("points", "only a polygon has points"));
            }
            (ShapeKind::Circle, None, None) => {
                return Err(Invalid::new(
                    "radius",
                    "a circular moving obstacle needs a radius",
                ));
            }
            (ShapeKind::Polygon, Some(_), _) => {
                return Err(Invalid::new("radius", "a polygon has points, not a radius"));
            }
            (ShapeKind::Polygon, None, None) => {
                return Err(Invalid::new("points", "a polygon needs points"));
            }
            (ShapeKind::Polygon, None, Some(points)) => Obstacle::Polygon { points },
        };
        Ok(MovingObstacle {
            id: self.id,
            shape,
            path: self.path,
            speed: self.speed,
            mode: self.mode,
            phase: self.phase,
        })
    }
}

/// Reads the `[[moving]]` entries; an entry whose shape is not one of the two forms is an
/// error naming it (`moving[2].radius: ...`).
pub(crate) fn deserialize_all<'de, D: serde::Deserializer<'de>>(
    deserializer: D,
) -> Result<Vec<MovingObstacle>, D::Error> {
    let entries = Vec::<MovingEntry>::deserialize(deserializer)?;
    entries
        .into_iter()
        .enumerate()
        .map(|(i, e)| {
            e.resolve()
                .map_err(|e| serde::de::Error::custom(e.within(&format!("moving[{i}]"))))
        })
        .collect()
}

/// A moving obstacle's motion along its legs ([`MovingObstacle::motion`]).
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    first: Point,
    /// The closed sequence of segments it runs along, each with its length.
    legs: Vec<(Point, Point, f64)>,
    cycle: f64,
    speed: f64,
    phase: f64,
}

impl Motion {
    /// Position and velocity at time `t` (seconds from the start of the run).
    pub fn state_at(&self, t: f64) -> MotionState {
        let still = MotionState {
            position: self.first,
            velocity: [0.0, 0.0],
        };
        if self.legs.is_empty() || self.speed <= 0.0 || self.cycle <= 0.0 || !t.is_finite() {
            return still;
        }
        let mut s = ((t.max(0.0) + self.phase) * self.speed).rem_euclid(self.cycle);
        for &(a, b, len) in &self.legs {
            if s <= len {
                let u = [(b[0] - a[0]) / len, (b[1] - a[1]) / len];
                return MotionState {
                    position: [a[0] + u[0] * s, a[1] + u[1] * s],
                    velocity: [u[0] * self.speed, u[1] * self.speed],
                };
            }
            s -= len;
        }
        still
    }
}

/// Where a moving obstacle is and how fast it goes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionState {
    /// Reference point.
    pub position: Point,
    /// Velocity.
    pub velocity: Point,
}

impl MovingObstacle {
    /// The radius of the circle that sensors report: the radius of a disc, the largest
    /// distance of a vertex from the reference point for a polygon.
    pub fn bounding_radius(&self) -> f64 {
        self.shape.bounding_radius()
    }

    /// The shape where the obstacle is at time `t`.
    pub fn shape_at(&self, t: f64) -> Obstacle {
        self.shape.at(self.state_at(t).position)
    }

    /// The centre-to-boundary distance from `point` to the obstacle at time `t` (negative
    /// inside a disc, 0 inside a polygon): the measure of the paper's Table 5.
    pub fn distance_at(&self, point: Point, t: f64) -> f64 {
        self.distance_with(&self.motion(), point, t)
    }

    /// The closed sequence of segments the obstacle runs along, in order.
    fn legs(&self) -> Vec<(Point, Point)> {
        let mut legs: Vec<(Point, Point)> = self.path.windows(2).map(|w| (w[0], w[1])).collect();
        match self.mode {
            MotionMode::Loop => {
                if let (Some(&last), Some(&first)) = (self.path.last(), self.path.first())
                    && self.path.len() > 1
                {
                    legs.push((last, first));
                }
            }
            MotionMode::PingPong => {
                let back: Vec<(Point, Point)> = legs.iter().rev().map(|&(a, b)| (b, a)).collect();
                legs.extend(back);
            }
        }
        legs.retain(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]) > 0.0);
        legs
    }

    /// Position and velocity at time `t` (seconds from the start of the run, when the obstacle
    /// is at its first waypoint).
    pub fn state_at(&self, t: f64) -> MotionState {
        self.motion().state_at(t)
    }

    /// Its motion with the legs worked out once: for evaluating it many times (every robot
    /// state of a run against every obstacle).
    pub fn motion(&self) -> Motion {
        let legs: Vec<(Point, Point, f64)> = self
            .legs()
            .into_iter()
            .map(|(a, b)| (a, b, (b[0] - a[0]).hypot(b[1] - a[1])))
            .collect();
        Motion {
            first: self.path.first().copied().unwrap_or([0.0, 0.0]),
            cycle: legs.iter().map(|l| l.2).sum(),
            legs,
            speed: self.speed,
            phase: self.phase,
        }
    }

    /// [`MovingObstacle::distance_at`] with its [`Motion`] worked out already.
    pub fn distance_with(&self, motion: &Motion, point: Point, t: f64) -> f64 {
        let at = motion.state_at(t).position;
        match &self.shape {
            Obstacle::Polygon { .. } => self
                .shape
                .at(at)
                .shape()
                .map(|shape| shape.distance_to_point(to_vector(point)))
                .unwrap_or_else(|| (point[0] - at[0]).hypot(point[1] - at[1])),
            Obstacle::Circle { radius, .. } => (point[0] - at[0]).hypot(point[1] - at[1]) - radius,
        }
    }

    /// Checks the fields; the error names the field of the entry.
    pub(crate) fn check(&self) -> Result<(), Invalid> {
        validate::ensure(!self.id.trim().is_empty(), "id", || {
            "must not be empty".into()
        })?;
        self.shape.solid().map_err(Invalid::from)?;
        validate::ensure(!self.path.is_empty(), "path", || {
            "needs at least one waypoint".into()
        })?;
        if let Some(i) = self
            .path
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err(Invalid::new(
                "path",
                format!("waypoint {i} is not finite: {:?}", self.path[i]),
            ));
        }
        validate::non_negative("phase", self.phase)?;
        validate::non_negative("speed", self.speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving(path: Vec<Point>, mode: MotionMode) -> MovingObstacle {
        MovingObstacle {
            id: "A".into(),
            shape: Obstacle::Circle {
                center: [0.0, 0.0],
                radius: 2.0,
            },
            path,
            speed: 1.0,
            mode,
            phase: 0.0,
        }
    }

    #[test]
    fn a_phase_starts_the_motion_part_way() {
        let mut m = moving(vec![[0.0, 0.0], [10.0, 0.0]], MotionMode::PingPong);
        m.phase = 4.0;
        assert!(close(m.state_at(0.0).position, [4.0, 0.0]));
        assert!(close(m.state_at(8.0).position, [8.0, 0.0]));
        assert!(close(m.state_at(8.0).velocity, [-1.0, 0.0]));
    }

    fn close(a: Point, b: Point) -> bool {
        (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9
    }

    #[test]
    fn ping_pong_goes_back_and_forth() {
        let m = moving(vec![[0.0, 0.0], [10.0, 0.0]], MotionMode::PingPong);
        assert!(close(m.state_at(0.0).position, [0.0, 0.0]));
        assert!(close(m.state_at(4.0).position, [4.0, 0.0]));
        assert!(close(m.state_at(4.0).velocity, [1.0, 0.0]));
        assert!(close(m.state_at(13.0).position, [7.0, 0.0]));
        assert!(close(m.state_at(13.0).velocity, [-1.0, 0.0]));
        assert!(close(m.state_at(21.0).position, [1.0, 0.0]));
    }

    #[test]
    fn a_loop_closes_back_to_the_first_waypoint() {
        let m = moving(
            vec![[0.0, 0.0], [10.0, 0.0], [10.0, 10.0]],
            MotionMode::Loop,
        );
        assert!(close(m.state_at(15.0).position, [10.0, 5.0]));
        let cycle = 20.0 + 200f64.sqrt();
        assert!(close(m.state_at(cycle + 1.0).position, [1.0, 0.0]));
        let back = m.state_at(22.0).velocity;
        assert!((back[0] + back[1].abs()).abs() < 1e-9 && back[0] < 0.0);
    }

    #[test]
    fn one_waypoint_or_no_speed_stands_still() {
        let m = moving(vec![[3.0, 4.0]], MotionMode::Loop);
        assert_eq!(m.state_at(7.0).position, [3.0, 4.0]);
        assert_eq!(m.state_at(7.0).velocity, [0.0, 0.0]);
    }
}
