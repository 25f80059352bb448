//! The world's imperfections (`[realism]` of the scenario, [`proto::settings::Realism`]), for
//! one robot's base: what a real base does that the exact simulation does not. No I/O; every
//! random draw from the robot's own seeded generator.
//!
//! - **Latency**: a command acts `latency` seconds after its stamp; until then the base
//!   follows the one before.
//! - **Motor lag**: the base's controller ramps its setpoint towards the command within its
//!   limits (from the setpoint, as ros2_control's diff_drive_controller limits speed), and the
//!   motors follow the setpoint with a first-order lag of time constant `motor_lag`: each step
//!   closes `1 − e^(−dt/τ)` of the gap. Braking thus runs at the base's limit, `τ` late.
//! - **Slip**: the base moves `1 − s` of the linear speed its wheels turn at, `s` varying
//!   (a random walk between none and twice the mean `slip`, redrawn about once a second);
//!   its odometry counts the wheels, so it believes it went farther.
//! - **Odometry drift**: the odometry integrates the wheels' twist, with a Gaussian error of
//!   σ `drift_per_metre` per unit driven and `drift_per_radian` per radian turned; a
//!   localisation fix every `fix_every` seconds puts it back on the true pose.
//! - **Localisation error**: the pose reported is the odometry's plus an error that wanders
//!   (an Ornstein–Uhlenbeck walk of stationary σ `localisation_sigma`, time constant
//!   [`LOCALISATION_TAU`]), as an estimate from a scan matcher does.
//!
//! Collisions and the ground truth use the true pose; the agent gets the reported one.

use std::collections::VecDeque;

use map::motion::{self, Limits, Pose, Twist};
use proto::settings::RealismValues;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

/// Time constant (s) with which the localisation error is pulled back to the truth.
pub const LOCALISATION_TAU: f64 = 2.0;

/// Seconds over which the slip's fraction wanders (its time constant).
const SLIP_TAU: f64 = 1.0;

/// One robot's imperfect base.
#[derive(Debug)]
pub struct RealBase {
    values: RealismValues,
    /// Commands waiting for their latency: (when they act, stamp, twist).
    waiting: VecDeque<(f64, f64, Twist)>,
    /// The controller's setpoint, ramped within the limits; the motors lag behind it.
    setpoint: Twist,
    /// The slip's current fraction.
    slip: f64,
    /// The odometry's pose (drifting since the last fix).
    odometry: Pose,
    /// The localisation error added to it: x, y, heading.
    error: [f64; 3],
    /// When the last fix was.
    fixed_at: f64,
    /// Wheel travel since the last fix, and the variance its drift added.
    since_fix: (f64, f64),
    rng: Pcg64Mcg,
}

/// A standard normal draw.
fn gauss(rng: &mut Pcg64Mcg) -> f64 {
    Normal::new(0.0, 1.0).map_or(0.0, |n| n.sample(rng))
}

impl RealBase {
    /// The base of a robot starting at `pose`, its draws seeded by `seed`.
    pub fn new(values: RealismValues, pose: Pose, seed: u64) -> RealBase {
        RealBase {
            values,
            waiting: VecDeque::new(),
            setpoint: Twist::ZERO,
            slip: values.slip,
            odometry: pose,
            error: [0.0; 3],
            fixed_at: 0.0,
            since_fix: (0.0, 0.0),
            rng: Pcg64Mcg::seed_from_u64(seed),
        }
    }

    /// Takes a command stamped `stamp`: it acts at `stamp + latency`.
    pub fn command(&mut self, stamp: f64, twist: Twist) {
        self.waiting
            .push_back((stamp + self.values.latency, stamp, twist));
    }

    /// The newest command that acts by `now`, with its stamp; older ones are dropped.
    pub fn acting(&mut self, now: f64) -> Option<(f64, Twist)> {
        let mut acting = None;
        while let Some(&(at, stamp, twist)) = self.waiting.front() {
            if at > now + 1e-9 {
                break;
            }
            acting = Some((stamp, twist));
            self.waiting.pop_front();
        }
        acting
    }

    /// One step of `dt` from the true `pose` with the motors at `current`, asked for `cmd`
    /// (`None`: brake): the new true pose and the motors' twist (what the odometry counts).
    /// The odometry follows, with its drift.
    pub fn step(
        &mut self,
        pose: Pose,
        current: Twist,
        cmd: Option<Twist>,
        limits: &Limits,
        dt: f64,
    ) -> (Pose, Twist) {
        let from = if self.values.motor_lag > 0.0 {
            self.setpoint
        } else {
            current
        };
        self.setpoint = limits.reach(from, cmd.unwrap_or(Twist::ZERO), dt);
        let twist = motion::lag(current, self.setpoint, dt, self.values.motor_lag);
        self.wander_slip(dt);
        let moved = Twist {
            forward: twist.forward * (1.0 - self.slip),
            left: twist.left * (1.0 - self.slip),
            angular: twist.angular,
        };
        let next = motion::integrate(pose, moved, dt);
        self.drift(twist, dt);
        (next, twist)
    }

    /// The slip's fraction, a walk about its mean within [0, 2 × mean].
    fn wander_slip(&mut self, dt: f64) {
        let mean = self.values.slip;
        if mean <= 0.0 {
            return;
        }
        let k = (dt / SLIP_TAU).min(1.0);
        let kick = mean * (2.0 * k).sqrt() * gauss(&mut self.rng);
        self.slip = (self.slip + k * (mean - self.slip) + kick).clamp(0.0, 2.0 * mean);
    }

    /// The odometry integrates the wheels' `twist` over `dt`, with its errors.
    fn drift(&mut self, twist: Twist, dt: f64) {
        let mut odo = motion::integrate(self.odometry, twist, dt);
        let driven = twist.speed() * dt;
        let turned = twist.angular.abs() * dt;
        let v = self.values;
        self.since_fix.0 += driven;
        self.since_fix.1 += (v.drift_per_metre * driven).powi(2);
        if v.drift_per_metre > 0.0 && driven > 0.0 {
            odo.x += v.drift_per_metre * driven * gauss(&mut self.rng);
            odo.y += v.drift_per_metre * driven * gauss(&mut self.rng);
        }
        if v.drift_per_radian > 0.0 && turned > 0.0 {
            odo.heading =
                motion::wrap(odo.heading + v.drift_per_radian * turned * gauss(&mut self.rng));
        }
        self.odometry = odo;
    }

    /// The σ of the reported position's error as a localisation would state it: the
    /// localisation σ, the odometry's drift since the last fix, and the slip's mean over the
    /// wheel travel since then (the odometry counts the wheels).
    pub fn position_sigma(&self) -> f64 {
        let v = self.values;
        let (travel, drift) = self.since_fix;
        (v.localisation_sigma.powi(2) + drift + (v.slip * travel).powi(2)).sqrt()
    }

    /// The pose the robot reports at `now`, its true pose being `truth`: the odometry's
    /// (put back on the truth at a fix) plus the localisation error, moved on by `dt`.
    pub fn reported(&mut self, truth: Pose, now: f64, dt: f64) -> Pose {
        let v = self.values;
        if v.fix_every > 0.0 && now - self.fixed_at >= v.fix_every - 1e-9 {
            self.odometry = truth;
            self.fixed_at = now;
            self.since_fix = (0.0, 0.0);
        }
        if v.localisation_sigma > 0.0 {
            let k = (dt / LOCALISATION_TAU).min(1.0);
            let sigmas = [v.localisation_sigma, v.localisation_sigma, 0.0];
            for (e, s) in self.error.iter_mut().zip(sigmas) {
                *e += -k * *e + s * (2.0 * k).sqrt() * gauss(&mut self.rng);
            }
        }
        Pose {
            x: self.odometry.x + self.error[0],
            y: self.odometry.y + self.error[1],
            heading: motion::wrap(self.odometry.heading + self.error[2]),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::Kinematics;

    fn values() -> RealismValues {
        RealismValues::default()
    }

    fn limits() -> Limits {
        Limits::typical(Kinematics::Unicycle, 1.0)
    }

    /// A base whose only imperfection is motors lagging with time constant `tau`.
    fn lagging(tau: f64) -> RealBase {
        RealBase::new(
            RealismValues {
                motor_lag: tau,
                ..values()
            },
            Pose::default(),
            1,
        )
    }

    fn ahead(speed: f64) -> Twist {
        Twist {
            forward: speed,
            ..Twist::ZERO
        }
    }

    #[test]
    fn a_command_acts_after_the_latency() {
        let mut b = RealBase::new(
            RealismValues {
                latency: 0.1,
                ..values()
            },
            Pose::default(),
            1,
        );
        b.command(1.0, ahead(1.0));
        assert_eq!(b.acting(1.05), None);
        b.command(1.05, ahead(0.5));
        assert_eq!(b.acting(1.1), Some((1.0, ahead(1.0))));
        assert_eq!(b.acting(1.2), Some((1.05, ahead(0.5))));
        assert_eq!(b.acting(1.3), None);
    }

    #[test]
    fn the_motors_lag_with_their_time_constant() {
        let tau = 0.1;
        let mut b = lagging(tau);
        // Limits that allow the step at once: the lag alone shapes the response.
        let free = Limits {
            max_accel: 1e6,
            max_decel: 1e6,
            max_yaw_accel: 1e6,
            ..limits()
        };
        let (mut pose, mut twist) = (Pose::default(), Twist::ZERO);
        for _ in 0..10 {
            (pose, twist) = b.step(pose, twist, Some(ahead(1.0)), &free, 0.01);
        }
        // After one time constant: 1 − 1/e of the way.
        let want = 1.0 - (-1.0_f64).exp();
        assert!((twist.forward - want).abs() < 0.01, "{twist:?}");
        assert!(pose.x > 0.0 && pose.x < 0.1 * 0.5, "{pose:?}");
    }

    #[test]
    fn lagging_motors_brake_at_the_limit_a_time_constant_late() {
        let tau = 0.1;
        let mut b = lagging(tau);
        let limits = limits();
        let (mut pose, mut twist) = (Pose::default(), Twist::ZERO);
        for _ in 0..300 {
            (pose, twist) = b.step(pose, twist, Some(ahead(1.0)), &limits, 0.01);
        }
        assert!((twist.forward - 1.0).abs() < 1e-3, "{twist:?}");
        let from = pose.x;
        for _ in 0..300 {
            (pose, twist) = b.step(pose, twist, None, &limits, 0.01);
        }
        // The setpoint ramps down at max_decel; the motors follow it τ late: the stop takes
        // v² / 2·max_decel and about v·τ more, not the far longer way of a lag braked from
        // the speed it reached.
        let stop = pose.x - from;
        let ramp = 1.0 / (2.0 * limits.max_decel);
        assert!(twist.forward.abs() < 1e-3, "{twist:?}");
        assert!(
            stop > ramp && stop < ramp + 1.1 * tau,
            "stop {stop}, ramp {ramp}"
        );
    }

    #[test]
    fn slip_loses_way_the_odometry_counts() {
        let mut b = RealBase::new(
            RealismValues {
                slip: 0.05,
                ..values()
            },
            Pose::default(),
            7,
        );
        let (mut pose, mut twist) = (Pose::default(), ahead(1.0));
        let mut reported = Pose::default();
        for i in 0..1000 {
            (pose, twist) = b.step(pose, twist, Some(ahead(1.0)), &limits(), 0.01);
            reported = b.reported(pose, f64::from(i) * 0.01, 0.01);
        }
        // 10 s at 1: the wheels turned 10, the base went about 5 % less.
        let lost = 1.0 - pose.x / 10.0;
        assert!((0.02..0.08).contains(&lost), "lost {lost}");
        assert!(
            (reported.x - 10.0).abs() < 1e-6,
            "odometry counts the wheels: {reported:?}"
        );
    }

    #[test]
    fn a_fix_puts_the_drifting_odometry_back_and_the_localisation_error_stays_near_sigma() {
        let sigma = 0.03;
        let mut b = RealBase::new(
            RealismValues {
                drift_per_metre: 0.05,
                fix_every: 1.0,
                localisation_sigma: sigma,
                ..values()
            },
            Pose::default(),
            3,
        );
        let (mut pose, mut twist) = (Pose::default(), ahead(1.0));
        let mut errors = Vec::new();
        for i in 1..=20_000 {
            (pose, twist) = b.step(pose, twist, Some(ahead(1.0)), &limits(), 0.01);
            let r = b.reported(pose, f64::from(i) * 0.01, 0.01);
            errors.push((r.x - pose.x).hypot(r.y - pose.y));
        }
        // Drift over at most 1 s (σ 0.05 per unit) and the walk (σ 0.03 per axis): the error
        // is centimetres, and it does not grow over 200 s.
        let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
        assert!(rms > sigma * 0.8 && rms < 0.12, "rms {rms}");
        let late = &errors[15_000..];
        let late_rms = (late.iter().map(|e| e * e).sum::<f64>() / late.len() as f64).sqrt();
        assert!(late_rms < 0.15, "late rms {late_rms}");
    }

    #[test]
    fn the_same_seed_gives_the_same_run() {
        let v = RealismValues {
            slip: 0.05,
            drift_per_metre: 0.02,
            localisation_sigma: 0.03,
            fix_every: 1.0,
            ..values()
        };
        let run = |seed| {
            let mut b = RealBase::new(v, Pose::default(), seed);
            let (mut pose, mut twist) = (Pose::default(), Twist::ZERO);
            let mut last = Pose::default();
            for i in 0..500 {
                (pose, twist) = b.step(pose, twist, Some(ahead(1.0)), &limits(), 0.01);
                last = b.reported(pose, f64::from(i) * 0.01, 0.01);
            }
            (pose, last)
        };
        assert_eq!(run(5), run(5));
        assert_ne!(run(5), run(6));
    }
}
