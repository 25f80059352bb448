//! The settings tables of a scenario: the planner (`[planner]`) and its algorithms, the
//! simulated sensors (`[sensors]`) and their reading schedule, the fleet clock (`[clock]`),
//! local avoidance (`[morphin]`) and the run's limits (`[run]`). Every field has a default;
//! each table checks its own ranges.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::validate::{self, Invalid};

/// Declares [`Algorithm`] from one table: each optimizer's variant, wire name and family. A
/// new optimizer is one line here and one in the planner's `optimizers!` table.
macro_rules! algorithms {
    ($($(#[$doc:meta])* $variant:ident = $name:literal, harmony: $harmony:literal;)*) => {
        /// The optimizers the planner offers: ISAHS and the paper's baselines.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize, schemars::JsonSchema)]
        pub enum Algorithm {
            $($(#[$doc])* #[serde(rename = $name)] $variant,)*
        }

        impl Algorithm {
            /// All algorithms, in the order of the paper's tables.
            pub const ALL: [Algorithm; [$($name),*].len()] = [$(Algorithm::$variant),*];

            /// The lowercase name used in files, flags and JSON.
            pub fn name(self) -> &'static str {
                match self {
                    $(Algorithm::$variant => $name,)*
                }
            }

            /// Whether the algorithm belongs to the harmony search family (one new vector per
            /// iteration) rather than the population methods (a whole generation per
            /// iteration).
            pub fn is_harmony(self) -> bool {
                match self {
                    $(Algorithm::$variant => $harmony,)*
                }
            }
        }
    };
}

algorithms! {
    /// Improved self-adaptive harmony search (the paper's section III.A).
    #[default]
    Isahs = "isahs", harmony: true;
    /// Novel global harmony search (Zou et al.).
    Nghs = "nghs", harmony: true;
    /// Classic harmony search (Algorithm 1).
    Hs = "hs", harmony: true;
    /// Particle swarm optimization.
    Pso = "pso", harmony: false;
    /// Differential evolution, DE/rand/1/bin.
    De = "de", harmony: false;
}

impl fmt::Display for Algorithm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The error of parsing an unknown algorithm name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown algorithm `{name}` (expected one of {list})", name = .0, list = Algorithm::ALL.map(Algorithm::name).join(", "))]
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
    /// The margin every robot keeps from static obstacles beyond its radius, unless its
    /// `[[robots]]` entry says otherwise. Paths are planned on obstacles inflated by radius +
    /// clearance; where only a narrower passage connects start and goal, the planner keeps
    /// less (down to 0) and says so in the plan's `min_clearance`. The paper's point robots
    /// have 0.
    pub clearance: f64,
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
            clearance: 1.0,
        }
    }
}

impl PlannerSettings {
    /// Checks the settings' ranges; the error names the field of the table.
    ///
    /// # Errors
    /// The first field out of range.
    pub fn check(&self) -> Result<(), Invalid> {
        validate::ensure((1..=1000).contains(&self.key_points), "key_points", || {
            format!("must be in 1..=1000, got {}", self.key_points)
        })?;
        validate::ensure(self.population >= 4, "population", || {
            format!("must be at least 4, got {}", self.population)
        })?;
        validate::ensure(self.iterations >= self.population, "iterations", || {
            format!(
                "must be at least the population ({}), got {}",
                self.population, self.iterations
            )
        })?;
        validate::ensure((1..=1024).contains(&self.restarts), "restarts", || {
            format!("must be in 1..=1024, got {}", self.restarts)
        })?;
        validate::finite("range", &self.range)?;
        validate::ensure(self.range[0] < self.range[1], "range", || {
            format!("expected [low, high] with low < high, got {:?}", self.range)
        })?;
        validate::non_negative("clearance", self.clearance)?;
        validate::finite("weights", &self.weights)?;
        validate::ensure(
            self.weights.iter().all(|w| *w >= 0.0) && self.weights[0] + self.weights[1] > 0.0,
            "weights",
            || format!("must be >= 0 and not both 0, got {:?}", self.weights),
        )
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
    /// Standard deviation of the Gaussian noise the simulator adds to each coordinate of the
    /// odometry pose it publishes (the heading gets a tenth of it, in radians).
    #[serde(default)]
    pub odom_noise: f64,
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
            odom_noise: 0.0,
        }
    }
}

impl Sensors {
    pub(crate) fn check(&self) -> Result<(), Invalid> {
        validate::ensure(
            self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0,
            "rate_hz",
            || format!("must be in (0, 1000], got {}", self.rate_hz),
        )?;
        validate::non_negative("noise_std", self.noise_std)?;
        validate::non_negative("odom_noise", self.odom_noise)?;
        validate::ensure((0.0..=1.0).contains(&self.dropout), "dropout", || {
            format!("must be in [0, 1], got {}", self.dropout)
        })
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
    /// barrier (it rejoins when it reports again). The default, 5, outlasts a link between
    /// hosts that drops for a few seconds (and TCP's retransmission backoff after it), so the
    /// clock waits for the remote robots instead of going on without them.
    #[serde(default = "default_agent_timeout")]
    pub agent_timeout: f64,
}

fn default_step() -> f64 {
    0.1
}

fn default_agent_timeout() -> f64 {
    5.0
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

    pub(crate) fn check(&self) -> Result<(), Invalid> {
        validate::ensure(
            self.step.is_finite() && self.step > 0.0 && self.step <= 10.0,
            "step",
            || format!("must be in (0, 10] seconds, got {}", self.step),
        )?;
        match (self.mode, self.factor) {
            (ClockMode::Scaled, None) => {
                return Err(Invalid::new(
                    "factor",
                    "`scaled` needs a factor, e.g. factor = 4",
                ));
            }
            (ClockMode::Scaled, Some(f)) => validate::positive("factor", f)?,
            (ClockMode::Lockstep | ClockMode::Realtime, Some(_)) => {
                return Err(Invalid::new("factor", "only `scaled` takes a factor"));
            }
            _ => {}
        }
        validate::positive("agent_timeout", self.agent_timeout)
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
    pub(crate) fn check(&self) -> Result<(), Invalid> {
        validate::positive("window_radius", self.window_radius)?;
        validate::positive("collision_distance", self.collision_distance)?;
        validate::positive("horizon", self.horizon)?;
        validate::ensure(
            self.window_radius > self.collision_distance,
            "window_radius",
            || {
                format!(
                    "must be greater than collision_distance ({}), got {}",
                    self.collision_distance, self.window_radius
                )
            },
        )?;
        validate::ensure((1..=181).contains(&self.arcs), "arcs", || {
            format!("must be in 1..=181, got {}", self.arcs)
        })?;
        validate::ensure(
            self.max_steering.is_finite() && (0.0..=180.0).contains(&self.max_steering),
            "max_steering",
            || format!("must be in [0, 180] degrees, got {}", self.max_steering),
        )?;
        validate::ensure(
            self.weights.iter().all(|w| w.is_finite() && *w >= 0.0),
            "weights",
            || format!("must be finite numbers >= 0, got {:?}", self.weights),
        )
    }
}

/// How long a fleet run may take (`[run]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSettings {
    /// When the run ends: once every robot has arrived (`arrived`, the default), or only
    /// when it is stopped (`stopped`: Ctrl-C or SIGTERM, no time limit; goals and tasks come
    /// at run time).
    #[serde(default)]
    pub until: Until,
    /// Seconds of fleet clock by which every robot must have arrived (with `until =
    /// "arrived"`).
    #[serde(default = "default_time_limit")]
    pub time_limit: f64,
    /// What the launcher does when a child process dies.
    #[serde(default)]
    pub restart: RestartPolicy,
    /// Restarts allowed per child; one more death ends the run.
    #[serde(default = "default_max_restarts")]
    pub max_restarts: u32,
    /// Wall seconds before the first restart of a child; each further restart of the same
    /// child waits twice as long as the one before, at most 30 s.
    #[serde(default = "default_restart_backoff")]
    pub restart_backoff: f64,
}

/// When a run ends (`[run] until`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Until {
    /// Once every robot has arrived at its goal, or at the time limit.
    #[default]
    Arrived,
    /// When it is stopped (Ctrl-C, SIGTERM): a fleet that serves goals and tasks.
    Stopped,
}

/// What the launcher does when a child process dies (`[run] restart`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartPolicy {
    /// Start it again, resuming where the fleet is (up to `max_restarts` times).
    #[default]
    OnFailure,
    /// End the run (`child_died`).
    Never,
}

impl std::str::FromStr for RestartPolicy {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "on-failure" => Ok(RestartPolicy::OnFailure),
            "never" => Ok(RestartPolicy::Never),
            _ => Err(format!(
                "unknown restart policy `{s}` (expected on-failure or never)"
            )),
        }
    }
}

fn default_time_limit() -> f64 {
    300.0
}

fn default_max_restarts() -> u32 {
    3
}

fn default_restart_backoff() -> f64 {
    0.2
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            until: Until::default(),
            time_limit: default_time_limit(),
            restart: RestartPolicy::default(),
            max_restarts: default_max_restarts(),
            restart_backoff: default_restart_backoff(),
        }
    }
}

impl RunSettings {
    pub(crate) fn check(&self) -> Result<(), Invalid> {
        validate::positive("time_limit", self.time_limit)?;
        validate::non_negative("restart_backoff", self.restart_backoff)?;
        validate::ensure(self.restart_backoff <= 60.0, "restart_backoff", || {
            format!("must be at most 60 s, got {}", self.restart_backoff)
        })
    }

    /// Whether the run goes on until it is stopped (no time limit, no end on arrival).
    pub fn serves(&self) -> bool {
        self.until == Until::Stopped
    }

    /// The time limit in force: none when the run goes on until it is stopped.
    pub fn limit(&self) -> f64 {
        if self.serves() {
            f64::INFINITY
        } else {
            self.time_limit
        }
    }

    /// The wall time to wait before restart number `n` (1 for the first) of a child.
    pub fn backoff(&self, n: u32) -> std::time::Duration {
        let doubled = self.restart_backoff * 2f64.powi(n.saturating_sub(1).min(16) as i32);
        std::time::Duration::from_secs_f64(doubled.min(30.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn algorithm_names_round_trip() {
        for a in Algorithm::ALL {
            assert_eq!(a.name().parse::<Algorithm>(), Ok(a));
        }
        assert!("sa".parse::<Algorithm>().is_err());
    }

    #[test]
    fn the_paper_defaults_are_valid() {
        PlannerSettings::default().check().expect("planner");
        MorphinSettings::default().check().expect("morphin");
        ClockSettings::default().check().expect("clock");
        let bad = PlannerSettings {
            population: 2,
            ..PlannerSettings::default()
        };
        assert_eq!(bad.check().unwrap_err().field, "population");
    }
}

/// ROS 2 on zenoh (`[ros2]`): with it, the fleet speaks rmw_zenoh's format to ROS 2 nodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ros2Settings {
    /// The ROS domain (`ROS_DOMAIN_ID`), 0 by default.
    #[serde(default)]
    pub domain: u32,
}

impl Ros2Settings {
    pub(crate) fn check(&self) -> Result<(), Invalid> {
        // ROS 2 domains are 0..=232 (the DDS port formula); rmw_zenoh takes any, ROS tools
        // refuse more.
        validate::ensure(self.domain <= 232, "domain", || {
            format!("{} is not a ROS domain id (0 to 232)", self.domain)
        })
    }
}

/// What moves a robot and tells where it is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Base {
    /// The fleet's own contract (`robots/<id>/cmd`, `robots/<id>/odom`): the simulator, or a
    /// live base speaking it.
    #[default]
    Fleet,
    /// A ROS 2 robot: `<ns>/cmd_vel` out, `<ns>/odom` in, over rmw_zenoh.
    Ros2,
}

/// The frame a ROS 2 robot's odometry is in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ros2Frame {
    /// The scenario's map frame already (a localised robot).
    Map,
    /// Its odometry frame: (0, 0, 0) is where it stands at its `start`, facing its goal.
    #[default]
    Odom,
}

/// The message a ROS 2 robot takes on `cmd_vel`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ros2Cmd {
    /// `geometry_msgs/msg/Twist`.
    #[default]
    Twist,
    /// `geometry_msgs/msg/TwistStamped` (Nav2's default since Jazzy).
    TwistStamped,
}

/// The world's imperfections in the simulator (`[realism]`): every field off (0) by default;
/// `preset = "typical"` fills the ones not given. Lengths are in the scenario's units:
/// `units_per_metre` turns the preset's metres into them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Realism {
    /// A set of values for the fields not given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub preset: Option<RealismPreset>,
    /// Seconds between a command's stamp and the moment the base starts to follow it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub latency: Option<f64>,
    /// Time constant (s) of the motors' first-order lag behind the twist the base's limits
    /// allow.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub motor_lag: Option<f64>,
    /// Mean fraction of the linear speed lost to the wheels' slip (it varies, between none and
    /// twice the mean); the base's odometry does not see it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub slip: Option<f64>,
    /// Odometry error per unit driven (σ, a fraction), growing until a localisation fix.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift_per_metre: Option<f64>,
    /// Odometry heading error per radian turned (σ, a fraction).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drift_per_radian: Option<f64>,
    /// Seconds between localisation fixes, which reset the odometry's drift (0: never).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fix_every: Option<f64>,
    /// σ (units) of the localisation error on the reported pose: a random walk that wanders
    /// about the true pose (pulled back with a 2 s time constant).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub localisation_sigma: Option<f64>,
    /// Scenario units per metre, for the preset's lengths (default: 1 on a map, which is in
    /// metres; else the largest robot radius over 0.3, a typical robot's radius in metres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub units_per_metre: Option<f64>,
    /// Seed of the slip, the drift and the localisation error.
    #[serde(default = "default_seed")]
    pub seed: u64,
}

/// The presets of `[realism]`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RealismPreset {
    /// 0.1 s latency, 0.1 s motor lag, 5 % slip, odometry drift of 2 % per metre and per
    /// radian fixed every second, 3 cm localisation σ.
    Typical,
}

impl RealismPreset {
    /// Its name in a scenario and on a command line.
    pub fn as_str(self) -> &'static str {
        match self {
            RealismPreset::Typical => "typical",
        }
    }

    /// The `[realism]` of a scenario with this preset applied: the preset of the scenario's
    /// table replaced, its own values kept (a preset alone without one).
    pub fn apply(self, realism: &mut Option<Realism>) {
        realism.get_or_insert_with(Realism::typical).preset = Some(self);
    }
}

impl std::str::FromStr for RealismPreset {
    type Err = String;

    fn from_str(s: &str) -> Result<RealismPreset, String> {
        match s {
            "typical" => Ok(RealismPreset::Typical),
            _ => Err(format!("unknown realism preset `{s}` (typical)")),
        }
    }
}

/// The values of a `[realism]`, resolved: the preset filled in and scaled.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RealismValues {
    /// Seconds.
    pub latency: f64,
    /// Seconds.
    pub motor_lag: f64,
    /// Mean fraction lost.
    pub slip: f64,
    /// σ per unit driven.
    pub drift_per_metre: f64,
    /// σ per radian turned.
    pub drift_per_radian: f64,
    /// Seconds (0: never).
    pub fix_every: f64,
    /// Units.
    pub localisation_sigma: f64,
}

impl RealismValues {
    /// Whether anything is imperfect.
    pub fn any(&self) -> bool {
        *self != RealismValues::default()
    }
}

impl Realism {
    /// The preset "typical" alone.
    pub fn typical() -> Realism {
        Realism {
            preset: Some(RealismPreset::Typical),
            seed: default_seed(),
            ..Realism::default()
        }
    }

    /// The values, given `units_per_metre` unless the table says it.
    pub fn values(&self, units_per_metre: f64) -> RealismValues {
        let scale = self.units_per_metre.unwrap_or(units_per_metre);
        let preset = match self.preset {
            Some(RealismPreset::Typical) => RealismValues {
                latency: 0.1,
                motor_lag: 0.1,
                slip: 0.05,
                drift_per_metre: 0.02,
                drift_per_radian: 0.02,
                fix_every: 1.0,
                localisation_sigma: 0.03 * scale,
            },
            None => RealismValues::default(),
        };
        RealismValues {
            latency: self.latency.unwrap_or(preset.latency),
            motor_lag: self.motor_lag.unwrap_or(preset.motor_lag),
            slip: self.slip.unwrap_or(preset.slip),
            drift_per_metre: self.drift_per_metre.unwrap_or(preset.drift_per_metre),
            drift_per_radian: self.drift_per_radian.unwrap_or(preset.drift_per_radian),
            fix_every: self.fix_every.unwrap_or(preset.fix_every),
            localisation_sigma: self.localisation_sigma.unwrap_or(preset.localisation_sigma),
        }
    }

    pub(crate) fn check(&self) -> Result<(), Invalid> {
        for (name, v) in [
            ("latency", self.latency),
            ("motor_lag", self.motor_lag),
            ("drift_per_metre", self.drift_per_metre),
            ("drift_per_radian", self.drift_per_radian),
            ("fix_every", self.fix_every),
            ("localisation_sigma", self.localisation_sigma),
        ] {
            if let Some(v) = v {
                validate::non_negative(name, v)?;
            }
        }
        if let Some(s) = self.slip {
            validate::ensure((0.0..0.5).contains(&s), "slip", || {
                format!("must be in [0, 0.5), got {s}")
            })?;
        }
        if let Some(u) = self.units_per_metre {
            validate::ensure(u.is_finite() && u > 0.0, "units_per_metre", || {
                format!("must be > 0, got {u}")
            })?;
        }
        Ok(())
    }
}
