//! Avoiding robots: ORCA's half-planes, keeping right, and the knot a robot plans round.
//!
//! Robots see each other's states and avoid each other reciprocally ([`crate::orca`]): each
//! robot near enough gives a half-plane ([`Driver::robot_planes`]; a robot that arrived is a
//! pillar over a short horizon, with the static clearance). Robots coming head on keep to
//! their right ([`Driver::keep_right`], [`crate::lanes`]), and a robot without progress among
//! robots under way plans round the slow ones of its knot ([`Driver::knot`]).

use parry2d_f64::math::Vector;
use proto::msg::RobotMode;

use super::{Driver, SLOW};
use crate::lanes::{LANE_HOLD, Lane};
use crate::morphin::Mover;
use crate::movers::{Around, Peer};
use crate::orca::{self, HalfPlane, Neighbour};

/// τ of ORCA against a robot that has arrived, at most (seconds).
const STANDING_HORIZON: f64 = 1.0;

impl Driver {
    /// The robots of a knot it is caught in, to plan round: when it is crowded, those under
    /// way within its rolling window and in sight that move at less than [`SLOW`] of its
    /// speed; none otherwise.
    pub fn knot(&self, around: &Around) -> Vec<Mover> {
        if !self.crowded {
            return Vec::new();
        }
        around
            .robots
            .iter()
            .filter(|p| {
                p.under_way()
                    && p.mover.velocity.length() < SLOW * self.speed
                    && self.in_window(p)
                    && self.map.in_sight(self.position, p.mover.position)
            })
            .map(|p| p.mover)
            .collect()
    }

    /// Whether robot `p`'s body reaches into its rolling window.
    pub(super) fn in_window(&self, p: &Peer) -> bool {
        let window = self.morphin.settings().window_radius;
        (p.mover.position - self.position).length() - p.mover.radius <= window + self.radius
    }

    /// The lane rule ([`crate::lanes`]): the point to head for instead of `target`, beside it
    /// on the right while robots come towards it and for [`LANE_HOLD`] seconds after; not
    /// within two seconds of travel of its goal, where it must arrive.
    pub(super) fn keep_right(&mut self, t: f64, target: Vector, around: &Around) -> Vector {
        let to_target = target - self.position;
        if to_target.length() <= 1e-9
            || (self.goal - self.position).length() <= LANE_HOLD * self.speed
        {
            return target;
        }
        let lane = Lane {
            position: self.position,
            dir: to_target / to_target.length(),
            radius: self.radius,
            look: self.settings.robot_horizon * self.speed,
            separation: self.settings.separation,
            speed: self.speed,
        };
        if lane.oncoming(&around.robots, |q| self.map.in_sight(self.position, q)) {
            self.right_until = t + LANE_HOLD;
        }
        if t >= self.right_until {
            return target;
        }
        let keep = self.keep.min(self.level());
        lane.aim(target, |from, to| {
            self.margin_at(from) >= keep
                && self.margin_at(to) >= keep
                && self.map.segment_clear(self.position, to, keep)
        })
    }

    /// ORCA's half-planes for the robots around. A robot that has arrived stays where it is:
    /// it is avoided like a static obstacle, with the static clearance
    /// ([`Driver::standing_gap`]) and over a horizon of [`STANDING_HORIZON`] at most (avoided
    /// over the full horizon it would slow this robot to a crawl metres away from it in a
    /// narrow aisle; in RVO2 too obstacles have their own shorter horizon).
    pub(super) fn robot_planes(&self, dt: f64, around: &Around) -> Vec<HalfPlane> {
        let neighbour = |p: &Peer| Neighbour {
            position: p.mover.position,
            velocity: p.mover.velocity,
            radius: p.mover.radius
                + if p.mode == RobotMode::Arrived {
                    self.standing_gap()
                } else {
                    self.settings.separation
                },
            share: if p.cooperates() { 0.5 } else { 1.0 },
        };
        let (standing, moving): (Vec<&Peer>, Vec<&Peer>) = around
            .robots
            .iter()
            .partition(|p| p.mode == RobotMode::Arrived);
        // Its pose's error counts as body: each robot adds its own.
        let radius =
            self.radius + self.tracking_error(dt) + (2.0 * self.pose_sigma()).min(self.radius);
        let planes = |peers: Vec<&Peer>, horizon: f64| {
            let neighbours: Vec<Neighbour> = peers.into_iter().map(neighbour).collect();
            orca::half_planes(
                self.position,
                self.velocity,
                radius,
                &neighbours,
                horizon,
                dt,
            )
        };
        let mut all = planes(moving, self.settings.robot_horizon);
        all.extend(planes(
            standing,
            self.settings.robot_horizon.min(STANDING_HORIZON),
        ));
        // And never closer to any of them than it can stop from, should it stop at once.
        all.extend(self.braking_planes(dt, &around.robots));
        all
    }

    /// For each of `robots`, the half-plane of the velocities from which this robot still
    /// stops short of it should it stop at once ([`orca::braking_plane`]): kept from every
    /// robot, the ones it makes way for too.
    pub(super) fn braking_planes<'a>(
        &self,
        dt: f64,
        robots: impl IntoIterator<Item = &'a Peer>,
    ) -> Vec<HalfPlane> {
        let braking = orca::Braking {
            decel: self.limits.max_decel,
            reaction: 2.0 * dt + self.base.motor_lag,
        };
        let body = self.radius + (2.0 * self.pose_sigma()).min(self.radius);
        robots
            .into_iter()
            .filter_map(|p| {
                let b = Neighbour {
                    position: p.mover.position,
                    velocity: p.mover.velocity,
                    radius: p.mover.radius,
                    share: 1.0,
                };
                orca::braking_plane(self.position, body, &b, braking, self.speed)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, KNOT_AFTER, simulate_tick};

    /// Two drivers that see each other as movers, stepped in lockstep until both arrive;
    /// returns the smallest boundary-to-boundary distance between them.
    fn encounter(a: ([f64; 2], [f64; 2]), b: ([f64; 2], [f64; 2])) -> f64 {
        let text = format!(
            "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[robots]]\nid = \"a\"\nstart = {:?}\ngoal = {:?}\nspeed = 2.0\nradius = 0.5\n\
             [[robots]]\nid = \"b\"\nstart = {:?}\ngoal = {:?}\nspeed = 2.0\nradius = 0.5\n",
            a.0, a.1, b.0, b.1
        );
        let s = Scenario::from_toml(&text, "encounter.toml").expect("valid");
        let mut da = Driver::new(&s.robots[0], &s, DriverSettings::default());
        let mut db = Driver::new(&s.robots[1], &s, DriverSettings::default());
        da.set_path(&[a.0, a.1], None);
        db.set_path(&[b.0, b.1], None);
        let mut min = f64::INFINITY;
        let mut t = 0.0;
        while !(da.arrived() && db.arrived()) {
            assert!(t < 200.0, "still not arrived: {da:?} {db:?}");
            let (pa, pb) = (da.as_peer(), db.as_peer());
            simulate_tick(&mut da, t, 0.1, &peers(vec![pb]), true);
            simulate_tick(&mut db, t, 0.1, &peers(vec![pa]), true);
            min = min.min((da.position() - db.position()).length() - 1.0);
            t += 0.1;
        }
        min
    }

    #[test]
    fn two_robots_head_on_pass_each_other() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([180.0, 100.0], [20.0, 100.0]),
        );
        assert!(min >= 0.25, "came within {min}");
    }

    #[test]
    fn two_robots_crossing_keep_their_distance() {
        let min = encounter(
            ([20.0, 100.0], [180.0, 100.0]),
            ([100.0, 20.0], [100.0, 180.0]),
        );
        assert!(min >= 0.25, "came within {min}");
    }

    /// `n` robots evenly on a circle, each driving to the opposite point, every one seeing
    /// all the others: (arrived, smallest gap between two robots, mean arrival time over the
    /// straight-line time).
    fn antipodal(n: usize, radius: f64) -> (usize, f64, f64) {
        antipodal_with(n, radius, DriverSettings::default())
    }

    fn antipodal_with(n: usize, radius: f64, settings: DriverSettings) -> (usize, f64, f64) {
        let c = 100.0 + radius;
        let mut text = format!("[world]\nbounds = [0.0, 0.0, {0}, {0}]\n", 2.0 * c);
        for i in 0..n {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            let (x, y) = (c + radius * a.cos(), c + radius * a.sin());
            text.push_str(&format!(
                "[[robots]]\nid = \"r{i:03}\"\nstart = [{x}, {y}]\ngoal = [{}, {}]\nspeed = 2.0\nradius = 0.5\n",
                2.0 * c - x,
                2.0 * c - y
            ));
        }
        let s = Scenario::from_toml(&text, "circle.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, settings.clone());
                d.set_path(&[r.start, r.goal()], None);
                d
            })
            .collect();
        let mut arrival = vec![None; n];
        let mut min = f64::INFINITY;
        let mut t = 0.0;
        while t < 4.0 * radius && arrival.iter().any(Option::is_none) {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for (i, d) in drivers.iter_mut().enumerate() {
                let others = all
                    .iter()
                    .enumerate()
                    .filter(|(j, p)| {
                        *j != i && (p.mover.position - d.position()).length() <= d.reach()
                    })
                    .map(|(_, p)| p.clone())
                    .collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            t += 0.1;
            for (i, d) in drivers.iter().enumerate() {
                if d.arrived() && arrival[i].is_none() {
                    arrival[i] = Some(t);
                }
                for e in &drivers[i + 1..] {
                    min = min.min((d.position() - e.position()).length() - 1.0);
                }
            }
        }
        let arrived: Vec<f64> = arrival.iter().flatten().copied().collect();
        let straight = 2.0 * radius / 2.0;
        let mean = arrived.iter().sum::<f64>() / arrived.len().max(1) as f64 / straight;
        (arrived.len(), min, mean)
    }

    #[test]
    fn a_symmetric_circle_of_robots_dissolves() {
        for n in [8, 16] {
            let (arrived, min, mean) = antipodal(n, 80.0);
            assert_eq!(arrived, n, "{n} robots: {arrived} arrived");
            assert!(min > 0.0, "{n} robots touched: {min}");
            assert!(
                mean <= 1.5,
                "{n} robots: mean time {mean} x the straight line"
            );
        }
    }

    #[test]
    #[ignore = "a tuning sweep: cargo test -p robot-agent tune -- --ignored --nocapture"]
    fn tune() {
        let env = |k: &str, d: f64| {
            std::env::var(k)
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(d)
        };
        let settings = DriverSettings {
            robot_horizon: env("TAU", 4.0),
            yield_after: env("YIELD", 2.0),
            separation: env("SEP", 0.5),
            ..DriverSettings::default()
        };
        for n in [16, 32, 64, 100] {
            let r = (1.8 * n as f64).max(80.0);
            let (arrived, min, mean) = antipodal_with(n, r, settings.clone());
            println!("n {n}: arrived {arrived}, min gap {min:.3}, time ratio {mean:.3}");
        }
    }

    #[test]
    fn a_robot_caught_in_a_knot_plans_round_the_slow_robots_of_it() {
        let (_, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(10.0, 50.0);
        let peer = |x: f64, y: f64, v: f64, mode: RobotMode| Peer {
            id: format!("p{x}"),
            mover: Mover {
                position: Vector::new(x, y),
                velocity: Vector::new(v, 0.0),
                radius: 0.5,
            },
            mode,
            to_goal: 30.0,
            intent: None,
        };
        let around = peers(vec![
            peer(11.5, 50.0, 0.05, RobotMode::Avoiding),
            peer(10.0, 51.5, 0.0, RobotMode::Yielding),
            peer(8.5, 50.0, 1.5, RobotMode::Following),
            peer(10.0, 48.5, 0.0, RobotMode::Arrived),
        ]);
        d.crowded = true;
        d.stall = Some((0.0, 1, 80.0));
        assert!(!d.wants_replan(KNOT_AFTER - 1.0));
        assert!(d.wants_replan(KNOT_AFTER));
        let knot = d.knot(&around);
        let at: Vec<[f64; 2]> = knot.iter().map(|m| [m.position.x, m.position.y]).collect();
        assert_eq!(at, vec![[11.5, 50.0], [10.0, 51.5]]);
        d.crowded = false;
        assert!(d.knot(&around).is_empty());
    }
}
