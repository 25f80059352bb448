//! Escaping: what a robot does when every forward arc fails.
//!
//! Arcs all round, reversing included, down to a quarter of its speed ([`Driver::escape`]);
//! when the walls leave none the robots' half-planes admit, the free one that violates them
//! least, if little ([`Driver::least_violation`]); and never standing still inside a mover's
//! predicted sweep when some motion keeps farther from it ([`Driver::out_of_sweep`]).

use parry2d_f64::math::Vector;
use proto::msg::RobotMode;

use super::{Driver, wrap};
use crate::morphin::{Mover, Steer};

/// The tick a motion all round is judged over for the promise when no tick is at hand.
const TICK: f64 = 0.1;

/// Headings of the escape fan, all round.
const ESCAPE_ARCS: usize = 24;

impl Driver {
    /// Every forward arc collides: an arc all round (turning away, reversing) that is free
    /// by the same rule (the robots' half-planes violated no more than `allowed`); else, when
    /// the walls leave no such motion, the free one that violates them least, if that is
    /// little; else the motion that keeps farthest from the movers' predicted sweeps, when it
    /// keeps farther than standing still; else stop.
    pub(super) fn escape(
        &mut self,
        t: f64,
        dt: f64,
        target: Vector,
        tracks: &[Mover],
        violation: &impl Fn(Vector) -> f64,
        allowed: f64,
    ) {
        let all_round: Vec<f64> = (0..ESCAPE_ARCS)
            .map(|i| wrap(std::f64::consts::TAU * i as f64 / ESCAPE_ARCS as f64))
            .collect();
        let admit = |v: Vector| violation(v) <= allowed;
        if self.escape_arc(t, dt, target, tracks, &all_round, &admit) {
            return;
        }
        // ORCA knows no walls: two robots face to face in an aisle, inside the gap they keep,
        // may each be asked to make room towards its own wall. The free motion that asks
        // least of the half-planes then goes, while that is well under half its speed.
        let floor = self
            .least_violation(target, tracks, &all_round, violation)
            .filter(|f| *f > allowed && *f < 0.5 * self.speed);
        if let Some(floor) = floor {
            let relaxed = |v: Vector| violation(v) <= floor + 1e-6;
            if self.escape_arc(t, dt, target, tracks, &all_round, &relaxed) {
                return;
            }
        }
        match self.out_of_sweep(tracks, &admit) {
            Some(v) => {
                self.drive_velocity(v, dt);
                self.mode = RobotMode::Avoiding;
            }
            None => self.halt(RobotMode::Stopped),
        }
        self.note_progress(t);
    }

    /// The escape's arcs (headings `all_round` from its own), at cruise, half and quarter
    /// speed: in a cluttered map nothing may be free for a whole horizon at cruise speed, and
    /// a quarter of it is a short step out of a corner. Whether it took one.
    pub(super) fn escape_arc(
        &mut self,
        t: f64,
        dt: f64,
        target: Vector,
        tracks: &[Mover],
        all_round: &[f64],
        admit: &impl Fn(Vector) -> bool,
    ) -> bool {
        for speed in [self.speed, self.speed * 0.5, self.speed * 0.25] {
            let motion = self.motion(speed);
            if let Some(arc) = self.morphin.decide_among(
                &motion,
                all_round
                    .iter()
                    .map(|b| Steer::straight(self.heading + b, speed)),
                target,
                tracks,
                &self.map,
                0.0,
                |s: &Steer| admit(s.velocity_at(0.0)) && self.promise_kept(s.velocity_at(0.0), dt),
            ) {
                self.advance(arc.heading, arc.speed * dt, dt);
                self.arc = Some(arc.end);
                self.mode = RobotMode::Avoiding;
                self.note_progress(t);
                return true;
            }
        }
        false
    }

    /// The least `violation` of the robots' half-planes among the escape's straight motions
    /// that are free of static obstacles and movers over the horizon.
    pub(super) fn least_violation(
        &self,
        target: Vector,
        tracks: &[Mover],
        all_round: &[f64],
        violation: &impl Fn(Vector) -> f64,
    ) -> Option<f64> {
        let mut least: Option<f64> = None;
        for speed in [self.speed, self.speed * 0.5, self.speed * 0.25] {
            let motion = self.motion(speed);
            for b in all_round {
                let steer = Steer::straight(self.heading + b, speed);
                let arc = self
                    .morphin
                    .evaluate_steer(&motion, &steer, target, tracks, &self.map, 0.0);
                if arc.score.is_finite() && self.promise_kept(steer.velocity_at(0.0), TICK) {
                    let v = violation(steer.velocity_at(0.0));
                    least = Some(least.map_or(v, |l: f64| l.min(v)));
                }
            }
        }
        least
    }

    /// When standing still would leave the robot inside a mover's predicted sweep (closer
    /// than d_c): the velocity, all round at cruise or half speed, free of static obstacles
    /// over the horizon and admitted by `admit`, that keeps farthest from the movers, if it
    /// keeps farther than standing still. `None`: standing still is safe, or the best there is.
    pub(super) fn out_of_sweep(
        &self,
        tracks: &[Mover],
        admit: &impl Fn(Vector) -> bool,
    ) -> Option<Vector> {
        let d_c = self.morphin.settings().collision_distance;
        let still = self
            .morphin
            .sweep_clearance(self.position, Vector::ZERO, tracks);
        if still >= d_c {
            return None;
        }
        let mut best: Option<(f64, Vector)> = None;
        for v in self.free_motions(admit) {
            let g = self.morphin.sweep_clearance(self.position, v, tracks);
            if best.is_none_or(|(bg, _)| g > bg) {
                best = Some((g, v));
            }
        }
        best.filter(|(g, _)| *g > still + 0.1).map(|(_, v)| v)
    }

    /// The velocities all round (from its heading, [`ESCAPE_ARCS`] of them) at cruise and
    /// half speed that `admit` admits and that are free of static obstacles over the horizon.
    pub(super) fn free_motions<'a>(
        &'a self,
        admit: &'a impl Fn(Vector) -> bool,
    ) -> impl Iterator<Item = Vector> + 'a {
        let horizon = self.morphin.settings().horizon;
        [self.speed, self.speed * 0.5]
            .into_iter()
            .flat_map(move |speed| {
                (0..ESCAPE_ARCS).filter_map(move |i| {
                    let h = self.heading + std::f64::consts::TAU * i as f64 / ESCAPE_ARCS as f64;
                    let v = Vector::new(h.cos(), h.sin()) * speed;
                    let free = admit(v)
                        && self
                            .map
                            .segment_free(self.position, self.position + v * horizon)
                        && self.promise_kept(v, TICK);
                    free.then_some(v)
                })
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::motion::{Pose, Twist};
    use proto::Scenario;

    use crate::driver::testing::*;
    use crate::driver::{DriverSettings, simulate_tick};
    use crate::movers::Around;

    #[test]
    fn a_robot_that_every_arc_fails_leaves_a_movers_sweep_rather_than_wait_in_it() {
        // A wall just ahead (every forward arc of 6 runs into it) and a mover coming fast from
        // behind: every arc, all round, comes within d_c of it, and standing still it would
        // drive into the robot. The robot moves out of its way (sideways) instead of stopping.
        let text = "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[53.0, 0.0], [60.0, 0.0], [60.0, 100.0], [53.0, 100.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [90.0, 50.0]\nspeed = 2.0\nradius = 0.5\n";
        let s = Scenario::from_toml(text, "sweep.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(
            &[[50.0, 50.0], [50.0, 95.0], [90.0, 95.0], [90.0, 50.0]],
            None,
        );
        d.target = 3;
        let mover = Mover {
            position: Vector::new(40.0, 50.0),
            velocity: Vector::new(4.0, 0.0),
            radius: 1.0,
        };
        let st = simulate_tick(&mut d, 0.0, 0.1, &tracks(&[mover]), true);
        assert_eq!(st.mode, RobotMode::Avoiding, "{st:?}");
        // A unicycle heading east turns first, then drives out of the mover's way.
        let mut closest = f64::INFINITY;
        for k in 1..40 {
            let t = f64::from(k) * 0.1;
            let m = Mover {
                position: mover.position + mover.velocity * t,
                ..mover
            };
            simulate_tick(&mut d, t, 0.1, &tracks(&[m]), true);
            closest = closest.min((d.position() - m.position).length() - 1.5);
        }
        assert!(closest > 0.0, "the mover hit it: {closest}");
        assert!(
            (d.position().y - 50.0).abs() > 1.0,
            "moved aside: {:?}",
            d.position()
        );
    }

    #[test]
    fn a_robot_facing_a_dead_end_turns_round_instead_of_stopping() {
        // A pocket open to the west; the robot inside heads east, where its target is: every
        // arc of the ±90° fan runs into a wall, an arc all round does not.
        let text = "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[52.0, 40.0], [60.0, 40.0], [60.0, 60.0], [52.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 52.0], [52.0, 52.0], [52.0, 60.0], [40.0, 60.0]]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[40.0, 40.0], [52.0, 40.0], [52.0, 48.0], [40.0, 48.0]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [100.0, 50.0]\nspeed = 2.0\n";
        let s = Scenario::from_toml(text, "pocket.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[50.0, 50.0], [100.0, 50.0]], None);
        // It drives up to its clearance from the east wall, then turns round.
        let mut t = 0.0;
        let mut turned = false;
        for _ in 0..30 {
            let st = simulate_tick(&mut d, t, 0.1, &Around::default(), true);
            assert_ne!(st.mode, RobotMode::Stopped, "{st:?}");
            assert!(st.position[0] <= 51.0 + 1e-6, "kept its clearance: {st:?}");
            turned |= st.mode == RobotMode::Avoiding && st.velocity[0] < 0.0;
            t += 0.1;
        }
        assert!(turned, "it never turned round");
    }

    #[test]
    fn a_differential_drive_base_by_a_pillar_turns_on_the_spot_towards_its_way_out() {
        // A pillar of 6 cm just off its front right, 2 cm from its boundary; its way out lies
        // 1.1 rad to its left. Going on along its heading would touch the pillar, so its base
        // brakes; it still turns where it stands (a disc turning sweeps nothing new) until the
        // way out is ahead, then drives to its goal.
        let (dir, gap) = (-1.0f64, 0.3 + 0.02 + 0.03);
        let (px, py) = (50.0 + gap * dir.cos(), 50.0 + gap * dir.sin());
        let text = format!(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[obstacles]]\nshape = \"polygon\"\npoints = [[{}, {}], [{}, {}], [{}, {}], [{}, {}]]\n\
             [[robots]]\nid = \"r\"\nstart = [50.0, 50.0]\ngoal = [52.5, 51.7]\nspeed = 1.0\nradius = 0.3\n",
            px - 0.03,
            py - 0.03,
            px + 0.03,
            py - 0.03,
            px + 0.03,
            py + 0.03,
            px - 0.03,
            py + 0.03
        );
        let s = Scenario::from_toml(&text, "pillar.toml").expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[50.0, 50.0], [52.5, 51.7]], Some(0.0));
        let pose = Pose {
            x: 50.0,
            y: 50.0,
            heading: -0.5,
        };
        d.observe_pose(0.0, pose, Twist::ZERO);
        let world = s.collision_world(0.3);
        let mut t = 0.0;
        while !d.arrived() && t < 20.0 {
            simulate_tick(&mut d, t, 0.1, &Around::default(), true);
            assert!(
                world.segment_free(d.position(), d.position()),
                "touched at {t}"
            );
            t += 0.1;
        }
        assert!(d.arrived(), "still at {:?} after {t:.1} s", d.position());
    }
}
