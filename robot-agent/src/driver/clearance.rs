//! The static clearance: the margins a robot keeps from walls, the half it promises, and
//! braking in time.
//!
//! [`Driver::margins`] are the path's margin, half of it and the promise's floor
//! ([`Driver::floor`]); a motion is driven only when the robot can still brake to a stop
//! keeping the floor ([`Driver::can_stop_after`], a roll-out of the base's own ramp), and the
//! speed is regulated down where the error of its pose eats into the margin
//! ([`Driver::regulated`]).

use map::motion::{self, Twist};
use parry2d_f64::math::Vector;

use super::Driver;

/// The share of its first path's margin from static obstacles a robot promises to keep:
/// half, and a twentieth for the distance between the points its checks look at.
pub const PROMISE: f64 = 0.55;

/// How many σ of its pose's error a robot wants between where it believes it is and its
/// promise before it drives at full speed ([`Driver::regulated`]).
const REGULATE_SIGMAS: f64 = 3.0;

/// The least share of its speed a robot slows to for the error of its pose (above the
/// quarter under which the deadlock breaker counts it as making no progress).
pub(super) const REGULATED_MIN: f64 = 0.35;

/// Below this share of its top speed a base counts as stopped (it may reverse).
const STOPPED: f64 = 0.02;

/// The step (s) of the roll-out a command is checked by ([`Driver::can_stop_after`]).
const ROLLOUT_STEP: f64 = 0.05;

/// The most steps of a roll-out (a stop from any speed a robot is given takes fewer).
const ROLLOUT_MAX: usize = 200;

impl Driver {
    /// The margin from static obstacles it promises to keep: [`PROMISE`] of its first path's
    /// (half, and a little for the steps between its checks).
    pub(super) fn promise(&self) -> f64 {
        PROMISE * self.promised.unwrap_or(self.keep)
    }

    /// The share of its speed the robot cruises at along `dir` (a unit vector: the way to its
    /// key point) for the error of its pose: all of it while
    /// [`REGULATE_SIGMAS`] σ fit between the margin where it believes it is and its promise,
    /// less as they do not (down to [`REGULATED_MIN`]), as Nav2's regulated pure pursuit
    /// slows by obstacles. Odometry's error grows with the way driven between localisation
    /// fixes (slip, drift) and a prediction's with speed: a robot that is slower where the
    /// margin is tight is where it believes, and a fix moves it less. Only the cruise is
    /// slowed: an escape, an arc or a yield was chosen at its speed for what it avoids (a
    /// slowed escape left a robot rocking by a wall for good).
    pub(super) fn regulated(&self, dir: Vector) -> f64 {
        let sigma = self.pose_sigma();
        if sigma <= 0.0 {
            return 1.0;
        }
        // Where it is and where it will be within the second ahead, at full speed along its
        // way `dir`: it slows before the tight spot, not in it.
        let ahead = dir * self.speed;
        let tightest = [0.5, 1.0]
            .into_iter()
            .map(|s| self.margin_at(self.position + ahead * s))
            .fold(self.margin_here(), f64::min);
        let room = tightest - self.promise();
        (room / (REGULATE_SIGMAS * sigma)).clamp(REGULATED_MIN, 1.0)
    }

    /// With motors that lag, `cmd` (ramped from `from`) asks for no way against the one the
    /// base still moves: it first brakes to a stop. A lagging base told to reverse crosses
    /// zero at the pace it was braking at, its speed rising the other way up to twice as
    /// fast as its acceleration allows.
    pub(super) fn no_reversal_under_way(&self, cmd: Twist, from: Twist, dt: f64) -> Twist {
        let moving = self.twist.forward.hypot(self.twist.left);
        let against = cmd.forward * self.twist.forward + cmd.left * self.twist.left < 0.0;
        if self.base.motor_lag <= 0.0 || !against || moving <= STOPPED * self.limits.speed {
            return cmd;
        }
        let stop = Twist {
            angular: cmd.angular,
            ..Twist::ZERO
        };
        self.limits.reach(from, stop, dt)
    }

    /// A command that brakes at `max_decel` and asks for the turn rate `angular`: from the
    /// twist the base has reached or from the last command, whichever is slower. Motors that
    /// lag are behind their commands: braked from the twist they reached, every command
    /// would ask for little less than they do, and they would slow at a fraction of their
    /// limit; from a command that a blocked base never reached, it would speed up.
    pub(super) fn brake(&self, angular: f64, dt: f64) -> Twist {
        let wanted = Twist {
            angular,
            ..Twist::ZERO
        };
        let reached = self.limits.reach(self.twist, wanted, dt);
        let commanded = self.limits.reach(self.last_command, wanted, dt);
        let speed = |t: Twist| t.forward.hypot(t.left);
        if speed(commanded) < speed(reached) {
            commanded
        } else {
            reached
        }
    }

    /// Whether, driving `cmd` for `dt` and then braking to a stop, the robot keeps its
    /// [`Driver::floor`] from every static obstacle: the braking distance at its speed is
    /// part of the margin ahead. The base is rolled out as it will move, not along a straight
    /// line: from its (predicted) pose and twist, through its motors' first-order lag towards
    /// `cmd`, then asked for a stop within its limits (speed falling at `max_decel`, turn
    /// rate at `max_yaw_accel`), so that a base turning round an obstacle, which curves on
    /// while it brakes, is judged on the arc it will sweep.
    pub(super) fn can_stop_after(&self, cmd: Twist, dt: f64) -> bool {
        let floor = self.floor();
        let tau = self.base.motor_lag;
        let (mut pose, mut twist, mut asked) = (self.pose(), self.twist, cmd);
        let mut from = self.position;
        let h = ROLLOUT_STEP;
        let brake_time = self
            .twist
            .forward
            .abs()
            .max(self.twist.left.abs())
            .max(cmd.forward.abs())
            / self.limits.max_decel.max(1e-9);
        let steps = ((dt + brake_time + 4.0 * tau) / h)
            .ceil()
            .min(ROLLOUT_MAX as f64) as usize;
        for k in 0..steps.max(1) {
            if k as f64 * h >= dt - 1e-9 {
                asked = self.limits.reach(asked, Twist::ZERO, h);
            }
            twist = motion::lag(twist, asked, h, tau);
            pose = motion::integrate(pose, twist, h);
            let to = Vector::new(pose.x, pose.y);
            if !self.map.segment_clear(from, to, floor) {
                return false;
            }
            from = to;
        }
        true
    }

    /// Whether going straight to `at` and braking there from velocity `v` keeps the
    /// [`Driver::floor`] from every static obstacle.
    pub(super) fn stops_clear(&self, at: Vector, v: Vector) -> bool {
        let speed = v.length();
        // Motors that lag (time constant τ) brake later: about v·τ farther.
        let braking =
            speed * speed / (2.0 * self.limits.max_decel.max(1e-9)) + speed * self.base.motor_lag;
        let stop = if speed > 1e-9 {
            at + v / speed * braking
        } else {
            at
        };
        let floor = self.floor();
        self.map.segment_clear(self.position, at, floor) && self.map.segment_clear(at, stop, floor)
    }

    /// Whether driving `v` for a tick and braking after keeps the [`Driver::floor`]: what a
    /// motion chosen over a longer horizon (an escape, a step out of the way, judged against
    /// the radius alone) must keep at once.
    pub(super) fn promise_kept(&self, v: Vector, dt: f64) -> bool {
        self.stops_clear(self.position + v * dt, v)
    }

    /// The margins tried from static obstacles, largest first: the path's clearance, the
    /// [`Driver::promise`] (and the [`Driver::uncertainty`] of its pose), and the
    /// [`Driver::floor`] when that is less.
    pub(super) fn margins(&self) -> [f64; 3] {
        let promise = (self.promise() + self.uncertainty()).min(self.keep);
        [self.keep, promise, self.floor().min(promise)]
    }

    /// The least margin from static obstacles it ever keeps, the promise of its clearance:
    /// half the path's (escapes, braking and making way may spend the other half, not more),
    /// grown by the [`Driver::uncertainty`] of its pose, so that it holds where the robot
    /// really is; or, when it is closer already (it started there, or was put there), the
    /// margin it has where it is: never closer than that.
    pub(super) fn floor(&self) -> f64 {
        (self.promise() + self.uncertainty()).min(self.margin_here())
    }

    /// The margin beyond its radius the robot has where it is, up to the path's clearance:
    /// to the nearest static obstacle and to the bounds, a hair less (so that a step that
    /// keeps it is free).
    pub(super) fn level(&self) -> f64 {
        self.margin_here().min(self.keep)
    }

    /// The margin beyond its radius the robot has where it is, to the nearest static
    /// obstacle and to the bounds, a hair less.
    pub(super) fn margin_here(&self) -> f64 {
        self.margin_at(self.position)
    }

    /// The margin beyond its radius the robot would have at `p`, as [`Driver::margin_here`].
    pub(super) fn margin_at(&self, p: Vector) -> f64 {
        let (lo, hi) = self.map.free_bounds();
        let bounds = (p.x - lo.x).min(hi.x - p.x).min(p.y - lo.y).min(hi.y - p.y);
        let obstacles = self.map.clearance(p) - self.radius;
        (obstacles.min(bounds) - 1e-6).max(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::Pose;
    use proto::Scenario;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::morphin::Mover;
    use crate::movers::Around;

    #[test]
    fn a_robot_too_fast_for_the_wall_ahead_brakes_in_time() {
        // A wall across the way at x = 52; the robot comes at it at full speed from wherever
        // it still can stop: it never touches it, whatever its avoidance wants.
        let text = "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[52.0, 20.0], [60.0, 20.0], [60.0, 80.0], [52.0, 80.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [40.0, 50.0]\ngoal = [100.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "wall.toml").expect("valid");
        for x in [51.0, 51.1, 51.2] {
            let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
            d.set_path(&[[x, 50.0], [100.0, 50.0]], None);
            let twist = Twist {
                forward: 2.0,
                left: 0.0,
                angular: 0.0,
            };
            d.observe_pose(
                0.0,
                Pose {
                    x,
                    y: 50.0,
                    heading: 0.0,
                },
                twist,
            );
            let mut t = 0.0;
            for _ in 0..20 {
                let st = simulate_tick(&mut d, t, 0.1, &Around::default(), true);
                assert!(st.position[0] <= 51.5 + 1e-9, "from {x}: {st:?}");
                t += 0.1;
            }
        }
    }

    #[test]
    fn the_clearance_is_kept_from_a_wall_beside_the_path_when_dodging() {
        // A wall just below the path at y = 47..48; a mover comes head-on. The robot (radius
        // 0.5, clearance 1) passes on the left rather than squeezing past the wall.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[10.0, 47.0], [90.0, 47.0], [90.0, 48.0], [10.0, 48.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [5.0, 50.0]\ngoal = [95.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "wall.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        assert_eq!(d.clearance(), 1.0, "the fleet default");
        d.set_path(&[[5.0, 50.0], [95.0, 50.0]], None);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        let mut mover = Vector::new(60.0, 50.0);
        while !d.arrived() && t < 100.0 {
            let m = Mover {
                position: mover,
                velocity: Vector::new(-1.0, 0.0),
                radius: 1.0,
            };
            simulate_tick(&mut d, t, 0.1, &tracks(&[m]), true);
            mover.x -= 0.1;
            closest = closest.min(s.collision_world(0.0).clearance(d.position()) - 0.5);
            t += 0.1;
        }
        assert!(d.arrived());
        assert!(closest >= 1.0 - 1e-6, "came within {closest} of the wall");
    }
}
