//! Making way: a robot that has arrived (or holds no goal) and holds up a robot under way
//! steps out of its way, waits, and comes back.
//!
//! [`Driver::step_aside`] decides; [`Driver::make_way`] picks where it ends farthest from the
//! ways of the robots it holds up ([`Driver::ways`], [`Driver::out_of_ways`]), stepping aside,
//! never at one of them, and never closer to any robot than it can stop from, and
//! [`Driver::last_step`] brings it back to its goal once for `yield_after` seconds nobody is
//! held up by it or on its way back.

use parry2d_f64::math::Vector;
use proto::msg::RobotMode;

use super::Driver;
use crate::morphin::Mover;
use crate::movers::Around;
use crate::orca::HalfPlane;

/// Beyond the gap robots under way keep, how far out of their way a robot making way goes.
const MAKE_WAY_SPARE: f64 = 0.15;

impl Driver {
    /// At its goal, a robot still steps out of a mover's way, and out of the way of robots
    /// under way that it holds up; it comes back after.
    pub(super) fn step_aside(&mut self, t: f64, dt: f64, around: &Around, fresh: bool) {
        if !fresh {
            return;
        }
        let planes = self.robot_planes(dt, around);
        let admit = |v: Vector| planes.iter().all(|p| p.violation(v) <= 1e-6);
        if !around.tracks.is_empty() {
            let tracks = self.inflate(&around.tracks);
            if let Some(v) = self.out_of_sweep(&tracks, &admit) {
                self.drive_velocity(v, dt);
                self.mode = RobotMode::Avoiding;
                self.target = self.path.len() - 1;
                self.stall = None;
                return;
            }
        }
        let (ids, ways) = self.ways(around, true);
        let others = self.making_way_planes(dt, around, &ids);
        let clear = |v: Vector| others.iter().all(|p| p.violation(v) <= 1e-6);
        if let Some(v) = self.out_of_ways(&ways, &self.bodies(around), &clear) {
            self.drive_velocity(v, dt);
            self.mode = RobotMode::Avoiding;
            self.target = self.path.len() - 1;
            self.stall = None;
            self.making_way_until = t + self.settings.yield_after;
        }
    }

    /// Making way (it had arrived): keeps out of the way of the robots it holds up, and
    /// stands where it is, until for `yield_after` seconds none is held up by it or in its
    /// way back; then it goes back to its goal. Whether it is still making way.
    pub(super) fn make_way(&mut self, t: f64, dt: f64, around: &Around) -> bool {
        // Once under way, it keeps ahead of them (they are no longer held up).
        let (ids, ways) = self.ways(around, false);
        if !ways.is_empty() || self.way_back_taken(around) {
            self.making_way_until = t + self.settings.yield_after;
        }
        if t >= self.making_way_until {
            return false;
        }
        // Their ways are kept out of by the two bodies and the standing gap; ORCA, which
        // would hold it in front of them, goes for the other robots only.
        let planes = self.making_way_planes(dt, around, &ids);
        let admit = |v: Vector| planes.iter().all(|p| p.violation(v) <= 1e-6);
        match self.out_of_ways(&ways, &self.bodies(around), &admit) {
            Some(v) => self.drive_velocity(v, dt),
            // Still in their way with no motion out of it: the robots' own rules (ORCA, the
            // deadlock breaker) take it from here, as for any robot under way.
            None if !ways.is_empty() => return false,
            None => self.wanted = Vector::ZERO,
        }
        self.mode = RobotMode::Avoiding;
        self.stall = None;
        true
    }

    /// What a robot making way for the robots `ids` keeps to: ORCA's half-planes of the
    /// other robots, and the stopping distance from every robot, theirs too. Out of their
    /// way it must not swerve past one of them closer than it can stop: a robot held up in
    /// front of it brakes to a stop, and the one making way, turning at speed round it, would
    /// drive into it (three contacts in a thousand robots, each an arrived robot that drove
    /// into the robot it made way for as that one stopped).
    fn making_way_planes(&self, dt: f64, around: &Around, ids: &[String]) -> Vec<HalfPlane> {
        let mut planes = self.robot_planes(dt, &around.without(ids));
        planes
            .extend(self.braking_planes(dt, around.robots.iter().filter(|p| ids.contains(&p.id))));
        planes
    }

    /// The robots around as they move now, each as wide as the two bodies and
    /// [`MAKE_WAY_SPARE`]: what a robot making way never comes closer to.
    pub(super) fn bodies(&self, around: &Around) -> Vec<Mover> {
        around
            .robots
            .iter()
            .map(|p| Mover {
                radius: p.mover.radius + self.radius + MAKE_WAY_SPARE,
                ..p.mover
            })
            .collect()
    }

    /// Whether a robot under way is on its way back to its goal (closer to the segment than
    /// the two robots and the gap robots keep).
    pub(super) fn way_back_taken(&self, around: &Around) -> bool {
        around.robots.iter().filter(|p| p.under_way()).any(|p| {
            let d = map::shape::point_segment_distance(p.mover.position, self.position, self.goal);
            d < p.mover.radius + self.radius + self.settings.separation
        })
    }

    /// The ways of the robots under way near it (their way reaches it within the horizon),
    /// only those held up (slower than half what they want) when `held`: each as a mover
    /// going where it wants to, as wide as the two robots and the gap robots under way keep
    /// (a robot making way is under way), and [`MAKE_WAY_SPARE`].
    pub(super) fn ways(&self, around: &Around, held: bool) -> (Vec<String>, Vec<Mover>) {
        around
            .robots
            .iter()
            .filter(|p| p.under_way())
            .filter_map(|p| {
                let want = p.intent?;
                // Near enough that its way reaches this robot within the horizon.
                let near = p.mover.radius
                    + self.radius
                    + self.standing_gap()
                    + want.length() * self.morphin.settings().horizon;
                let slow = p.mover.velocity.length() < 0.5 * want.length();
                (want.length() > 0.05
                    && (slow || !held)
                    && (p.mover.position - self.position).length() <= near)
                    .then(|| {
                        let way = Mover {
                            position: p.mover.position,
                            velocity: want,
                            radius: p.mover.radius
                                + self.radius
                                + self.settings.separation
                                + MAKE_WAY_SPARE,
                        };
                        (p.id.clone(), way)
                    })
            })
            .unzip()
    }

    /// When it stands in `ways` (within the horizon): the velocity, all round at cruise or
    /// half speed, free of static obstacles over the horizon, admitted by `admit` and coming
    /// no closer to `bodies` (the robots as they move now) than they are, that keeps farther
    /// from the ways than standing still and ends farthest from them.
    pub(super) fn out_of_ways(
        &self,
        ways: &[Mover],
        bodies: &[Mover],
        admit: &impl Fn(Vector) -> bool,
    ) -> Option<Vector> {
        let still = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, ways);
        if ways.is_empty() || still >= 0.0 {
            return None;
        }
        // Never towards a robot as it moves now, whatever it wants.
        let near = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, bodies)
            .min(0.0);
        let horizon = self.morphin.settings().horizon;
        let mut best: Option<(f64, Vector)> = None;
        for v in self.free_motions(admit) {
            if self.morphin.sweep_clearance(self.position, v, bodies) < near - 1e-9 {
                continue;
            }
            // Aside, never at one of them: a motion that closes in on a robot it makes way
            // for swerves past it as it comes (their ways swapped ends farthest from them),
            // a gap of the spare at full speed, and that robot, stopping in front of it,
            // is driven into (three contacts in a thousand robots).
            if ways.iter().any(|m| closes_in(self.position, v, m.position)) {
                continue;
            }
            // Among the motions that keep farther from their ways than standing still
            // does, the one that ends farthest from them: off their way, not ahead of
            // them on it.
            let g = self.morphin.sweep_clearance(self.position, v, ways);
            if g <= still + 0.05 {
                continue;
            }
            let end = ways
                .iter()
                .map(|m| {
                    let gap = self.position + v * horizon - (m.position + m.velocity * horizon);
                    gap.length() - m.radius
                })
                .fold(f64::INFINITY, f64::min);
            if best.is_none_or(|(e, _)| end > e) {
                best = Some((end, v));
            }
        }
        best.map(|(_, v)| v)
    }

    /// The last step, straight onto the goal, unless something is in the way: whether it
    /// took it (arrived, or braking onto the goal).
    pub(super) fn last_step(&mut self, t: f64, dt: f64, around: &Around) -> bool {
        let d_c = self.morphin.settings().collision_distance;
        let to_goal = self.goal - self.position;
        if to_goal.length() > (self.speed * dt).max(self.settings.arrive_tolerance) {
            return false;
        }
        let robots_clear = around.robots.iter().all(|p| {
            (p.mover.position - self.goal).length() - p.mover.radius - self.radius
                >= self.settings.separation
        });
        let within = to_goal.length() <= self.settings.arrive_tolerance;
        if !robots_clear {
            // A robot stands at its goal (in lifelong traffic a task's place may be where
            // another waits): within the tolerance it has arrived where it is, once it can
            // stop; it never steps onto the goal through that robot.
            if within && self.velocity.length() <= self.limits.max_decel * dt + 1e-9 {
                self.halt(RobotMode::Arrived);
                return true;
            }
            return false;
        }
        let clear = around
            .tracks
            .iter()
            .all(|m| (m.position - self.goal).length() - m.radius - self.radius >= d_c);
        // Within the tolerance it takes its goal beside a mover that stays where it is,
        // not in front of one that comes at it.
        let nothing_coming = || {
            let tracks = self.inflate(&around.tracks);
            let still = self
                .morphin
                .sweep_clearance(self.goal, Vector::ZERO, &tracks);
            let now = tracks
                .iter()
                .map(|m| (m.position - self.goal).length() - m.radius)
                .fold(f64::INFINITY, f64::min);
            still >= d_c || still >= now - 1e-6
        };
        if clear || (within && nothing_coming()) {
            // Arrived once it is there and can stop within the tick; until then it
            // brakes onto the goal.
            if within && self.velocity.length() <= self.limits.max_decel * dt + 1e-9 {
                self.halt(RobotMode::Arrived);
            } else {
                self.drive_to(self.goal, dt);
                self.mode = RobotMode::Following;
                self.note_progress(t);
            }
            return true;
        }
        false
    }
}

/// Whether velocity `v` at `from` closes in on a robot at `at`.
fn closes_in(from: Vector, v: Vector, at: Vector) -> bool {
    v.dot(at - from) > 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::movers::Peer;

    #[test]
    fn a_robot_standing_at_its_goal_is_not_driven_into() {
        // Another robot (radius 0.5, as this one) has arrived 0.9 beyond the goal: stepping
        // onto the goal would touch it. The robot arrives short of it, within the
        // tolerance, never touching it.
        let (s, mut d) = open();
        d.set_path(&[[80.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(80.0, 50.0);
        let other = Peer {
            id: "r2".into(),
            mover: Mover {
                position: Vector::new(90.9, 50.0),
                velocity: Vector::ZERO,
                radius: 0.5,
            },
            mode: RobotMode::Arrived,
            to_goal: 0.0,
            intent: None,
        };
        let around = peers(vec![other.clone()]);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        while !d.arrived() && t < 60.0 {
            simulate_tick(&mut d, t, s.clock.step, &around, true);
            closest = closest.min((d.position() - other.mover.position).length() - 1.0);
            t += s.clock.step;
        }
        assert!(d.arrived(), "it arrives: {:?}", d.state(t));
        assert!(closest > 0.0, "it touched the robot at its goal: {closest}");
        assert!((d.position() - d.goal()).length() <= DriverSettings::default().arrive_tolerance);
    }

    #[test]
    fn an_arrived_robot_steps_out_of_a_movers_way_and_comes_back() {
        let (s, mut d) = open();
        d.set_path(&[[10.0, 50.0], [90.0, 50.0]], None);
        d.position = Vector::new(90.0, 50.0);
        let st = simulate_tick(&mut d, 0.0, s.clock.step, &Around::default(), true);
        assert_eq!(st.mode, RobotMode::Arrived);
        // A mover drives along y = 50 over the goal, from the west at 1.5.
        let mut mover = Vector::new(75.0, 50.0);
        let mut t = 0.1;
        let mut left = false;
        let mut closest = f64::INFINITY;
        while t < 60.0 {
            let m = Mover {
                position: mover,
                velocity: Vector::new(1.5, 0.0),
                radius: 1.0,
            };
            let st = simulate_tick(&mut d, t, s.clock.step, &tracks(&[m]), true);
            left |= st.mode != RobotMode::Arrived;
            closest = closest.min((d.position() - mover).length() - 1.0);
            mover.x += 1.5 * s.clock.step;
            t += s.clock.step;
        }
        assert!(left, "it never moved off its goal");
        assert!(closest > 0.5, "the mover came within {closest}");
        assert!(d.arrived(), "back on its goal: {:?}", d.state(t));
        assert!((d.position() - d.goal()).length() <= DriverSettings::default().arrive_tolerance);
    }

    #[test]
    fn a_robot_passes_one_that_arrived_in_an_aisle_keeping_the_static_clearance() {
        // An aisle between walls at y = 49 and y = 51.2; a robot that has arrived stands in it
        // at (50, 50.6). The way past it below is 0.4 wide for the centre of a robot that keeps
        // its clearance (0.2) from it, none for one that keeps the separation robots under way
        // keep (0.5): it passes, as it would pass a pillar.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 48.0], [70.0, 48.0], [70.0, 49.0], [30.0, 49.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 51.2], [70.0, 51.2], [70.0, 52.0], [30.0, 52.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [40.0, 49.5]\ngoal = [60.0, 49.5]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        assert!((d.standing_gap() - 0.2).abs() < 1e-12);
        d.set_path(&[[40.0, 49.5], [60.0, 49.5]], None);
        let standing = Peer {
            id: "q".into(),
            mover: Mover {
                position: Vector::new(50.0, 50.6),
                velocity: Vector::ZERO,
                radius: 0.3,
            },
            mode: RobotMode::Arrived,
            to_goal: 0.0,
            intent: None,
        };
        let around = peers(vec![standing]);
        let mut t = 0.0;
        let mut closest = f64::INFINITY;
        while !d.arrived() && t < 60.0 {
            simulate_tick(&mut d, t, 0.1, &around, true);
            closest = closest.min((d.position() - Vector::new(50.0, 50.6)).length() - 0.6);
            t += 0.1;
        }
        assert!(d.arrived(), "still at {:?} after {t:.1} s", d.position());
        assert!(closest > 0.0, "touched the standing robot: {closest}");
    }

    #[test]
    fn a_robot_that_arrived_in_a_corridor_makes_way_and_comes_back() {
        // A corridor 1.2 wide (y 49.4 to 50.6) with a bay above it at x 55.5 to 57.5. Robot a
        // arrives in the corridor before the bay; robot b comes along the corridor and cannot
        // pass it (two bodies and the gap need 1.4): a goes on ahead of b into the bay, b
        // passes, a goes back to its goal.
        let text = "[world]\nbounds = [30.0, 40.0, 80.0, 60.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 40.0], [80.0, 40.0], [80.0, 49.4], [30.0, 49.4]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[30.0, 50.6], [55.5, 50.6], [55.5, 60.0], [30.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[57.5, 50.6], [80.0, 50.6], [80.0, 60.0], [57.5, 60.0]]\n\
             [[robots]]\nid = \"a\"\nstart = [60.0, 50.0]\ngoal = [52.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n\
             [[robots]]\nid = \"b\"\nstart = [33.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "corridor.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, DriverSettings::default());
                d.set_path(&[r.start, r.goal()], Some(0.0));
                d
            })
            .collect();
        let (mut t, mut closest, mut made_way) = (0.0, f64::INFINITY, false);
        while t < 200.0 && !drivers.iter().all(Driver::arrived) {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for d in drivers.iter_mut() {
                let others = all.iter().filter(|p| p.id != d.id).cloned().collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            closest = closest.min((drivers[0].position() - drivers[1].position()).length() - 0.6);
            made_way |= drivers[0].position().y > 50.3;
            t += 0.1;
        }
        assert!(
            made_way,
            "a never stepped into the bay: {t:.1} s, {:?}",
            drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
        );
        assert!(
            drivers.iter().all(Driver::arrived),
            "not all arrived after {t:.1} s: {:?}",
            drivers.iter().map(|d| d.state(t)).collect::<Vec<_>>()
        );
        assert!((drivers[0].position() - Vector::new(52.0, 50.0)).length() < 0.5);
        assert!(closest > 0.0, "they touched: {closest}");
    }

    #[test]
    fn a_robot_making_way_steps_aside_not_past_the_robot_it_makes_way_for() {
        // Robot a (2.355 m/s) comes straight at b, which has arrived, and brakes in front
        // of it; b makes way. Swerving past a as it came (their ends swapped lie farthest
        // from a's way), b came within 0.3 of it, and in a thousand robots such a robot,
        // stopping, was driven into. b steps aside, and keeps the gap of robots under way.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"a\"\nstart = [53.38, 14.39]\ngoal = [27.76, 79.56]\nspeed = 2.355\nradius = 0.5\n\
             [[robots]]\nid = \"b\"\nstart = [43.07, 40.62]\ngoal = [43.144, 40.697]\nspeed = 2.083\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "swap.toml").expect("valid");
        let mut drivers = straight_drivers(&s);
        let (mut t, mut closest, mut made_way) = (0.0, f64::INFINITY, false);
        while t < 40.0 && !drivers[0].arrived() {
            let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
            for d in drivers.iter_mut() {
                let others = all.iter().filter(|p| p.id != d.id).cloned().collect();
                simulate_tick(d, t, 0.1, &peers(others), true);
            }
            let (a, b) = (&drivers[0], &drivers[1]);
            closest = closest.min((a.position() - b.position()).length() - 1.0);
            made_way |= b.mode() == RobotMode::Avoiding && t < b.making_way_until;
            t += 0.1;
        }
        assert!(made_way, "b never made way");
        assert!(drivers[0].arrived(), "a went on: {:?}", drivers[0].state(t));
        let separation = DriverSettings::default().separation;
        assert!(closest > separation, "b came within {closest:.3} of a");
    }
}
