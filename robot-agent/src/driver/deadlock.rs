//! The deadlock breaker: when a robot is stuck, and who yields to whom.
//!
//! A robot is stuck after `yield_after` seconds slower than a quarter of its speed, or
//! rocking near one place between two escapes ([`Driver::stuck`], [`Driver::rocking`]). A
//! stuck robot with robots of higher priority near it and in sight (closer to their goals;
//! on a tie the smaller id) yields: a half-speed step away from them and to its right
//! ([`Driver::yield_velocity`]), and ORCA lets the others through. Every agent applies the
//! same rule to the same shared states.

use parry2d_f64::math::Vector;

use super::{Driver, SLOW};
use crate::movers::Around;

/// A robot that stays within this fraction of the way its speed covers in `yield_after`
/// seconds of one place, for that long, is stuck whatever speed it wants.
const ROCKING: f64 = 0.05;

impl Driver {
    /// Whether it gets anywhere: slow (under a quarter of its speed, wanting no more), or
    /// rocking (staying near one place, however fast it wants to go: face to face with
    /// another in an aisle, a robot swings between two escapes every tick).
    pub(super) fn note_slowness(&mut self, t: f64) {
        if self.velocity.length().max(self.wanted.length()) < SLOW * self.speed {
            self.slow_since.get_or_insert(t);
        } else {
            self.slow_since = None;
        }
        if self.rocking_since.is_none()
            || (self.position - self.rocking_from).length() > self.rocking()
        {
            self.rocking_since = Some(t);
            self.rocking_from = self.position;
        }
    }

    /// Whether it has been slow or rocking for `yield_after` seconds.
    pub(super) fn stuck(&self, t: f64) -> bool {
        let long =
            |since: Option<f64>| since.is_some_and(|s| t - s >= self.settings.yield_after - 1e-9);
        long(self.slow_since)
            || (long(self.rocking_since)
                && (self.position - self.rocking_from).length() <= self.rocking())
    }

    /// How near one place a robot that is rocking stays ([`ROCKING`]).
    pub(super) fn rocking(&self) -> f64 {
        ROCKING * self.speed * self.settings.yield_after
    }

    /// The deadlock breaker: after `yield_after` seconds slow or rocking ([`Driver::stuck`]),
    /// with robots of higher priority (closer to their goals; on a tie the smaller id) under
    /// way within its rolling window (stopped ones too, not those that arrived), the velocity with which this robot gives way: half speed, away
    /// from them and to the right of its way `dir`, for `yield_after` seconds or until none
    /// is near. `None`: it goes on.
    pub(super) fn yield_velocity(
        &mut self,
        t: f64,
        dir: Vector,
        around: &Around,
    ) -> Option<Vector> {
        let stuck = self.stuck(t);
        if t >= self.yield_until && !stuck {
            return None;
        }
        let mine = ((self.goal - self.position).length(), self.id.as_str());
        let mut away = Vector::ZERO;
        let mut any = false;
        for p in &around.robots {
            let gap = p.mover.position - self.position;
            // A robot that stopped because every motion failed is still under way: two of
            // them face to face would otherwise wait for each other for good.
            // Nor is a robot behind a wall in its way (a robot in the next aisle, closer to
            // its goal, would make it back off from its own for nothing).
            if !self.in_window(p)
                || !p.under_way()
                || !self.map.in_sight(self.position, p.mover.position)
            {
                continue;
            }
            let theirs = (p.to_goal, p.id.as_str());
            let higher =
                theirs.0 < mine.0 - 1e-9 || (theirs.0 <= mine.0 + 1e-9 && theirs.1 < mine.1);
            if higher {
                any = true;
                if gap.length() > 1e-9 {
                    away -= gap / gap.length();
                }
            }
        }
        if !any {
            self.yield_until = t;
            return None;
        }
        if t >= self.yield_until {
            self.yield_until = t + self.settings.yield_after;
        }
        let right = Vector::new(dir.y, -dir.x);
        let way = away + right * 0.5;
        let way = if way.length() > 1e-9 {
            way / way.length()
        } else {
            right
        };
        Some(way * (self.speed * 0.5))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::Scenario;
    use proto::msg::RobotMode;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::morphin::Mover;
    use crate::movers::Peer;

    #[test]
    fn the_deadlock_breaker_makes_the_lower_priority_robots_yield() {
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"a\"\nstart = [50.0, 50.0]\ngoal = [60.0, 50.0]\nspeed = 2.0\n\
             [[robots]]\nid = \"b\"\nstart = [52.0, 50.0]\ngoal = [30.0, 50.0]\nspeed = 2.0\n\
             [[robots]]\nid = \"c\"\nstart = [48.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 2.0\n";
        let s = Scenario::from_toml(text, "crowd.toml").expect("valid");
        let mut drivers: Vec<Driver> = s
            .robots
            .iter()
            .map(|r| {
                let mut d = Driver::new(r, &s, DriverSettings::default());
                d.set_path(&[r.start, r.goal()], None);
                d
            })
            .collect();
        let all: Vec<Peer> = drivers.iter().map(Driver::as_peer).collect();
        let around = |i: usize| {
            peers(
                all.iter()
                    .enumerate()
                    .filter(|(j, _)| *j != i)
                    .map(|(_, p)| p.clone())
                    .collect(),
            )
        };
        let dir = Vector::new(1.0, 0.0);
        for (i, d) in drivers.iter_mut().enumerate() {
            // Not stalled yet: nobody yields.
            assert!(d.yield_velocity(0.0, dir, &around(i)).is_none());
            d.slow_since = Some(0.0);
        }
        // a is 10 from its goal, c 22, b 22: a goes on; b and c tie, and b (the smaller id)
        // goes before c.
        assert!(drivers[0].yield_velocity(2.5, dir, &around(0)).is_none());
        let b = drivers[1]
            .yield_velocity(2.5, dir, &around(1))
            .expect("b yields to a");
        let c = drivers[2]
            .yield_velocity(2.5, dir, &around(2))
            .expect("c yields");
        assert!((b.length() - 1.0).abs() < 1e-9 && (c.length() - 1.0).abs() < 1e-9);
        // c is left of a and b: it backs off to the left (away), and to its right a little.
        assert!(c.x < 0.0, "{c:?}");
        // Arrived robots are no one to yield to.
        drivers[0].mode = RobotMode::Arrived;
        let mut all_b = around(1);
        all_b.robots.retain(|p| p.id != "c");
        all_b.robots[0].mode = RobotMode::Arrived;
        assert!(drivers[1].yield_velocity(2.5, dir, &all_b).is_none());
    }

    #[test]
    fn two_robots_face_to_face_in_an_aisle_do_not_wait_for_each_other_for_good() {
        // An aisle 1.7 wide (walls at y = 48.3 and y = 50); two robots of radius 0.3 inside
        // the gap robots keep (1.1 between centres, plus the tracking error), the other one
        // stopped because every motion failed it. ORCA, which knows no walls, asks this one
        // to make room towards its wall: it must still find a way, not stop for good.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 50.0], [56.0, 50.0], [56.0, 52.0], [40.0, 52.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 46.0], [49.2, 46.0], [49.2, 48.3], [40.0, 48.3]]\n\
             [[robots]]\nid = \"r7\"\nstart = [49.052, 49.458]\ngoal = [38.0, 49.2]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.heading = 2.221;
        d.set_path(&[[49.052, 49.458], [38.0, 49.2]], Some(0.158));
        let other = Vector::new(48.128, 48.848);
        let stopped = Peer {
            id: "r8".into(),
            mover: Mover {
                position: other,
                velocity: Vector::ZERO,
                radius: 0.3,
            },
            mode: RobotMode::Stopped,
            to_goal: 4.15,
            intent: None,
        };
        let around = peers(vec![stopped]);
        let start = d.position();
        let (mut t, mut moved, mut closest) = (0.0, 0.0f64, f64::INFINITY);
        while t < 8.0 {
            simulate_tick(&mut d, t, 0.1, &around, true);
            moved = moved.max((d.position() - start).length());
            closest = closest.min((d.position() - other).length() - 0.6);
            assert!(
                d.map.point_free(d.position()),
                "in a wall at {:?}",
                d.position()
            );
            t += 0.1;
        }
        assert!(
            moved > 0.2,
            "stood still: moved {moved:.3}, {:?}",
            d.state(t)
        );
        assert!(closest > 0.0, "touched the other robot: {closest}");
    }

    #[test]
    fn two_robots_meeting_in_a_one_metre_aisle_get_through_it() {
        // An aisle 1 m wide and 20 m long (y 49.5 to 50.5), open at both ends: two robots of
        // radius 0.3 and clearance 0.2 meet in its middle. One of them must back out of it.
        let text = "[world]\nbounds = [20.0, 40.0, 80.0, 60.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 40.0], [60.0, 40.0], [60.0, 49.5], [40.0, 49.5]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 50.5], [60.0, 50.5], [60.0, 60.0], [40.0, 60.0]]\n\
             [[robots]]\nid = \"a\"\nstart = [44.0, 50.0]\ngoal = [70.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n\
             [[robots]]\nid = \"b\"\nstart = [56.0, 50.0]\ngoal = [30.0, 50.0]\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n";
        let s = Scenario::from_toml(text, "aisle.toml").expect("valid");
        let mut drivers = straight_drivers(&s);
        let (t, closest) = drive_together(&mut drivers, 300.0);
        all_through(&drivers, t, closest);
    }

    #[test]
    fn four_robots_at_a_crossing_of_one_metre_aisles_get_through_it() {
        // Two aisles 1 m wide cross at (50, 50), each 20 m long and open at both ends; a
        // robot comes down each arm towards the opposite one.
        let block = |x0: f64, y0: f64, x1: f64, y1: f64| {
            format!(
                "[[obstacles]]\nshape = \"polygon\"\npoints = [[{x0}, {y0}], [{x1}, {y0}], [{x1}, {y1}], [{x0}, {y1}]]\n"
            )
        };
        let mut text = String::from("[world]\nbounds = [30.0, 30.0, 70.0, 70.0]\n");
        for (x0, x1) in [(40.0, 49.5), (50.5, 60.0)] {
            for (y0, y1) in [(40.0, 49.5), (50.5, 60.0)] {
                text += &block(x0, y0, x1, y1);
            }
        }
        for (id, start, goal) in [
            ("a", [44.0, 50.0], [66.0, 50.0]),
            ("b", [56.0, 50.0], [34.0, 50.0]),
            ("c", [50.0, 45.0], [50.0, 66.0]),
            ("d", [50.0, 55.5], [50.0, 34.0]),
        ] {
            text += &format!(
                "[[robots]]\nid = \"{id}\"\nstart = {start:?}\ngoal = {goal:?}\nspeed = 1.0\nradius = 0.3\nclearance = 0.2\n"
            );
        }
        let s = Scenario::from_toml(&text, "crossing.toml").expect("valid");
        let mut drivers = straight_drivers(&s);
        let (t, closest) = drive_together(&mut drivers, 600.0);
        all_through(&drivers, t, closest);
    }
}
