//! The dynamic part of a scenario: moving obstacles (`[[moving]]`), the simulated sensors
//! (`[sensors]`) and the fleet clock (`[clock]`).
//!
//! A moving obstacle follows its waypoints at a constant speed, back and forth (`ping-pong`)
//! or round (`loop`, which closes the last waypoint back to the first). [`MovingObstacle::state_at`]
//! gives its position and velocity at any time, so the simulator, the tests and the reports
//! agree on where it is. Units are scenario units and seconds.

use serde::{Deserialize, Serialize};

use crate::Point;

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
/// Its shape is a disc of `radius`, or (`shape = "polygon"`) a polygon whose `points` are
/// given relative to the obstacle's reference point, the point that follows `path`. The
/// sensors report a polygon by its bounding circle around that point.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MovingObstacle {
    /// Unique id, e.g. `A`; ground truth and, when `[sensors] ids = true`, detections carry it.
    pub id: String,
    /// `circle` (default) or `polygon`.
    #[serde(default)]
    pub shape: Option<String>,
    /// Radius of a circular obstacle.
    #[serde(default)]
    pub radius: Option<f64>,
    /// Vertices of a polygonal obstacle, relative to its reference point.
    #[serde(default)]
    pub points: Option<Vec<Point>>,
    /// Waypoints, at least one (one means it stands still).
    pub path: Vec<Point>,
    /// Speed along the path, units per second, >= 0.
    pub speed: f64,
    /// `ping-pong` (default) or `loop`.
    #[serde(default)]
    pub mode: MotionMode,
    /// Seconds of its motion already done at fleet time 0 (default 0: it starts at the first
    /// waypoint), to set where along its path it is when the run begins.
    #[serde(default)]
    pub phase: f64,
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
    /// Whether the obstacle is a polygon.
    pub fn is_polygon(&self) -> bool {
        self.shape.as_deref() == Some("polygon")
    }

    /// The radius of the circle that sensors report: the radius of a disc, the largest
    /// distance of a vertex from the reference point for a polygon.
    pub fn bounding_radius(&self) -> f64 {
        match (&self.points, self.is_polygon()) {
            (Some(points), true) => points.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max),
            _ => self.radius.unwrap_or(0.0),
        }
    }

    /// The centre-to-boundary distance from `point` to the obstacle at time `t` (negative
    /// inside a disc, 0 inside a polygon): the measure of the paper's Table 5.
    pub fn distance_at(&self, point: Point, t: f64) -> f64 {
        let at = self.state_at(t).position;
        match (&self.points, self.is_polygon()) {
            (Some(points), true) => {
                let pts: Vec<_> = points
                    .iter()
                    .map(|p| crate::scenario::to_vector([at[0] + p[0], at[1] + p[1]]))
                    .collect();
                crate::ObstacleShape::polygon(&pts)
                    .map(|shape| shape.distance_to_point(crate::scenario::to_vector(point)))
                    .unwrap_or_else(|| (point[0] - at[0]).hypot(point[1] - at[1]))
            }
            _ => (point[0] - at[0]).hypot(point[1] - at[1]) - self.radius.unwrap_or(0.0),
        }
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
        let first = self.path.first().copied().unwrap_or([0.0, 0.0]);
        let legs = self.legs();
        let cycle: f64 = legs
            .iter()
            .map(|(a, b)| (b[0] - a[0]).hypot(b[1] - a[1]))
            .sum();
        let still = MotionState {
            position: first,
            velocity: [0.0, 0.0],
        };
        if legs.is_empty() || self.speed <= 0.0 || cycle <= 0.0 || !t.is_finite() {
            return still;
        }
        let mut s = ((t.max(0.0) + self.phase) * self.speed).rem_euclid(cycle);
        for (a, b) in &legs {
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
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

    /// Checks the fields; the error is `(field, reason)` with the field relative to the entry.
    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.id.trim().is_empty() {
            return Err(("id", "must not be empty".into()));
        }
        match self.shape.as_deref() {
            None | Some("circle") => {
                if self.points.is_some() {
                    return Err(("points", "only a polygon has points".into()));
                }
                match self.radius {
                    Some(r) if r.is_finite() && r > 0.0 => {}
                    Some(r) => {
                        return Err(("radius", format!("must be a finite number > 0, got {r}")));
                    }
                    None => {
                        return Err(("radius", "a circular moving obstacle needs a radius".into()));
                    }
                }
            }
            Some("polygon") => {
                if self.radius.is_some() {
                    return Err(("radius", "a polygon has points, not a radius".into()));
                }
                let points = self
                    .points
                    .as_ref()
                    .ok_or(("points", "a polygon needs points".to_owned()))?;
                let pts: Vec<_> = points
                    .iter()
                    .copied()
                    .map(crate::scenario::to_vector)
                    .collect();
                if let Some(reason) = crate::geometry::polygon_defect(&pts) {
                    return Err(("points", reason));
                }
            }
            Some(other) => {
                return Err((
                    "shape",
                    format!("unknown shape `{other}`, expected `circle` or `polygon`"),
                ));
            }
        }
        if self.path.is_empty() {
            return Err(("path", "needs at least one waypoint".into()));
        }
        if let Some(i) = self
            .path
            .iter()
            .position(|p| !(p[0].is_finite() && p[1].is_finite()))
        {
            return Err((
                "path",
                format!("waypoint {i} is not finite: {:?}", self.path[i]),
            ));
        }
        if !(self.phase.is_finite() && self.phase >= 0.0) {
            return Err((
                "phase",
                format!("must be a finite number >= 0, got {}", self.phase),
            ));
        }
        if !(self.speed.is_finite() && self.speed >= 0.0) {
            return Err((
                "speed",
                format!("must be a finite number >= 0, got {}", self.speed),
            ));
        }
        Ok(())
    }
}

/// The simulated sensors (`[sensors]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sensors {
    /// Detections per second of fleet time.
    #[serde(default = "default_rate")]
    pub rate_hz: f64,
    /// Standard deviation of the Gaussian noise added to each coordinate of a detection.
    #[serde(default)]
    pub noise_std: f64,
    /// Probability that a detection is missed.
    #[serde(default)]
    pub dropout: f64,
    /// Whether detections carry the obstacle's id (a source that already tracks); raw sensors
    /// have none.
    #[serde(default)]
    pub ids: bool,
    /// Seed of the noise and the dropout.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

fn default_rate() -> f64 {
    10.0
}

fn default_seed() -> u64 {
    1
}

impl Default for Sensors {
    fn default() -> Self {
        Sensors {
            rate_hz: default_rate(),
            noise_std: 0.0,
            dropout: 0.0,
            ids: false,
            seed: default_seed(),
        }
    }
}

impl Sensors {
    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err((
                "rate_hz",
                format!("must be in (0, 1000], got {}", self.rate_hz),
            ));
        }
        if !(self.noise_std.is_finite() && self.noise_std >= 0.0) {
            return Err((
                "noise_std",
                format!("must be a finite number >= 0, got {}", self.noise_std),
            ));
        }
        if !(0.0..=1.0).contains(&self.dropout) {
            return Err((
                "dropout",
                format!("must be in [0, 1], got {}", self.dropout),
            ));
        }
        Ok(())
    }
}

/// When readings of a `[sensors]` table fall due on the fleet clock: at 0 and then once per
/// `1 / rate_hz`, checked at the ticks. The simulator publishes a reading when one is due, and
/// a lockstep agent uses the same schedule to know when to wait for the tracks of a tick.
#[derive(Clone, Debug)]
pub struct ReadingSchedule {
    period: f64,
    next: f64,
}

impl ReadingSchedule {
    /// The schedule of these (validated) settings.
    pub fn new(settings: &Sensors) -> ReadingSchedule {
        ReadingSchedule {
            period: 1.0 / settings.rate_hz,
            next: 0.0,
        }
    }

    /// Whether a reading is due at fleet time `t` (ticks in increasing order); if so, the
    /// next one is scheduled.
    pub fn due(&mut self, t: f64) -> bool {
        // A little slack so that 0.1 s steps hit a 10 Hz rate despite rounding.
        if t + 1e-9 < self.next {
            return false;
        }
        while self.next <= t + 1e-9 {
            self.next += self.period;
        }
        true
    }
}

/// How the fleet clock runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockMode {
    /// A tick advances when every robot agent has reported its state for the current one:
    /// reproducible, and as fast as the CPUs allow.
    #[default]
    Lockstep,
    /// One tick per `step` seconds of wall time.
    Realtime,
    /// `factor` ticks' worth of fleet time per second of wall time.
    Scaled,
}

/// The fleet clock (`[clock]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClockSettings {
    /// `lockstep` (default), `realtime` or `scaled`.
    #[serde(default)]
    pub mode: ClockMode,
    /// Fleet seconds per tick.
    #[serde(default = "default_step")]
    pub step: f64,
    /// Speed-up of `scaled` (2 = twice real time).
    #[serde(default)]
    pub factor: Option<f64>,
    /// Wall seconds a lockstep tick waits for a silent agent before dropping it from the
    /// barrier (it rejoins when it reports again).
    #[serde(default = "default_agent_timeout")]
    pub agent_timeout: f64,
}

fn default_step() -> f64 {
    0.1
}

fn default_agent_timeout() -> f64 {
    2.0
}

impl Default for ClockSettings {
    fn default() -> Self {
        ClockSettings {
            mode: ClockMode::default(),
            step: default_step(),
            factor: None,
            agent_timeout: default_agent_timeout(),
        }
    }
}

impl ClockSettings {
    /// Wall seconds per tick, `None` for lockstep.
    pub fn wall_period(&self) -> Option<f64> {
        match self.mode {
            ClockMode::Lockstep => None,
            ClockMode::Realtime => Some(self.step),
            ClockMode::Scaled => Some(self.step / self.factor.unwrap_or(1.0)),
        }
    }

    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 10.0) {
            return Err((
                "step",
                format!("must be in (0, 10] seconds, got {}", self.step),
            ));
        }
        match (self.mode, self.factor) {
            (ClockMode::Scaled, None) => {
                return Err(("factor", "`scaled` needs a factor, e.g. factor = 4".into()));
            }
            (ClockMode::Scaled, Some(f)) if !(f.is_finite() && f > 0.0) => {
                return Err(("factor", format!("must be a finite number > 0, got {f}")));
            }
            (ClockMode::Lockstep | ClockMode::Realtime, Some(_)) => {
                return Err(("factor", "only `scaled` takes a factor".into()));
            }
            _ => {}
        }
        if !(self.agent_timeout.is_finite() && self.agent_timeout > 0.0) {
            return Err((
                "agent_timeout",
                format!("must be a finite number > 0, got {}", self.agent_timeout),
            ));
        }
        Ok(())
    }
}

/// Local avoidance with Morphin (`[morphin]`, section III.B of the paper).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MorphinSettings {
    /// Radius of the rolling window: tracks inside it put the robot on early warning.
    #[serde(default = "default_window")]
    pub window_radius: f64,
    /// d_c: the predicted centre-to-boundary distance below which a collision is predicted.
    #[serde(default = "default_collision_distance")]
    pub collision_distance: f64,
    /// Number of predicted arc paths in the fan (odd, so that straight ahead is one of them).
    #[serde(default = "default_arcs")]
    pub arcs: usize,
    /// The largest steering angle of the fan, degrees either side.
    #[serde(default = "default_max_steering")]
    pub max_steering: f64,
    /// How far ahead an arc is predicted, seconds.
    #[serde(default = "default_horizon")]
    pub horizon: f64,
    /// γ1, γ2, γ3 of eq. (8).
    #[serde(default = "default_gammas")]
    pub weights: [f64; 3],
}

fn default_window() -> f64 {
    12.0
}
fn default_collision_distance() -> f64 {
    5.0
}
fn default_arcs() -> usize {
    15
}
fn default_max_steering() -> f64 {
    90.0
}
fn default_horizon() -> f64 {
    3.0
}
fn default_gammas() -> [f64; 3] {
    [0.98, 0.02, 0.0]
}

impl Default for MorphinSettings {
    fn default() -> Self {
        MorphinSettings {
            window_radius: default_window(),
            collision_distance: default_collision_distance(),
            arcs: default_arcs(),
            max_steering: default_max_steering(),
            horizon: default_horizon(),
            weights: default_gammas(),
        }
    }
}

impl MorphinSettings {
    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err((name, format!("must be a finite number > 0, got {v}")))
            }
        };
        positive("window_radius", self.window_radius)?;
        positive("collision_distance", self.collision_distance)?;
        positive("horizon", self.horizon)?;
        if self.window_radius <= self.collision_distance {
            return Err((
                "window_radius",
                format!(
                    "must be greater than collision_distance ({}), got {}",
                    self.collision_distance, self.window_radius
                ),
            ));
        }
        if !(1..=181).contains(&self.arcs) {
            return Err(("arcs", format!("must be in 1..=181, got {}", self.arcs)));
        }
        if !(self.max_steering.is_finite()
            && self.max_steering >= 0.0
            && self.max_steering <= 180.0)
        {
            return Err((
                "max_steering",
                format!("must be in [0, 180] degrees, got {}", self.max_steering),
            ));
        }
        if self.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err((
                "weights",
                format!("must be finite numbers >= 0, got {:?}", self.weights),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn moving(path: Vec<Point>, mode: MotionMode) -> MovingObstacle {
        MovingObstacle {
            id: "A".into(),
            shape: None,
            radius: Some(2.0),
            points: None,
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

/// How long a fleet run may take (`[run]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// Seconds of fleet clock by which every robot must have arrived.
    #[serde(default = "default_time_limit")]
    pub time_limit: f64,
}

fn default_time_limit() -> f64 {
    300.0
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            time_limit: default_time_limit(),
        }
    }
}

impl RunSettings {
    pub(crate) fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.time_limit.is_finite() && self.time_limit > 0.0) {
            return Err((
                "time_limit",
                format!("must be a finite number > 0, got {}", self.time_limit),
            ));
        }
        Ok(())
    }
}
