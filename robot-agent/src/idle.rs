//! Robots without work as good neighbours: a robot of a serving fleet that has no goal to
//! go for (it succeeded, or never had one) does not stand where it closes a passage, an
//! aisle or a doorway that another robot could not then get through; it drives to the
//! nearest place close by where it closes none, and keeps making way there as before.
//!
//! Whether a robot closes a passage is read from the map alone, around where it stands:
//! the places where another robot of its size could be while passing it, at
//! `2 r + gap` from its centre, are sampled on that ring. In open space they make one circle,
//! beside a wall one arc; in a corridor too narrow to pass it, or a doorway, the robot cuts
//! them in two arcs or more, one for each way in ([`closes_passage`]). A place to stand
//! ([`spot`]) is searched on rings of growing radius around the robot, the nearest first:
//! free with all of the robot's clearance, closing no passage, away from the other robots,
//! and reached by a straight, free segment (so no planner is needed; an aisle's end is on
//! its axis).
//!
//! A robot given a cancel holds where it was told to, and a fleet that does not serve (its
//! robots' goals all written in the scenario) never moves a robot off its goal.

use map::{CollisionWorld, Vector};

/// Samples on the ring around a robot.
const RING_SAMPLES: usize = 48;

/// Angles tried on each ring of the search.
const SEARCH_ANGLES: usize = 32;

/// The step between the rings of the search.
const SEARCH_STEP: f64 = 0.5;

/// How far a robot looks for a place to stand.
pub const SEARCH_RADIUS: f64 = 8.0;

/// How far from a robot looking for a place to stand the others count (centre to centre):
/// the places it tries, and the room a robot standing there takes.
pub const LOOK: f64 = SEARCH_RADIUS + 2.0;

/// How a robot of radius `radius` stands among the others.
#[derive(Clone, Copy, Debug)]
pub struct Standing {
    /// Its radius.
    pub radius: f64,
    /// The gap it keeps from a robot standing still.
    pub gap: f64,
    /// The clearance it keeps from static obstacles, beyond its radius.
    pub clearance: f64,
}

impl Standing {
    /// How far from its centre another robot's centre passes it.
    fn ring(&self) -> f64 {
        2.0 * self.radius + self.gap
    }
}

/// Whether a robot standing at `p` closes a passage on `world` (the obstacles inflated by
/// the robot's radius, as the driver's map is): the free samples of the ring where another
/// robot of its size would pass it make two arcs or more.
pub fn closes_passage(world: &CollisionWorld, p: Vector, standing: &Standing) -> bool {
    let rho = standing.ring();
    let free: Vec<bool> = (0..RING_SAMPLES)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / RING_SAMPLES as f64;
            world.point_free(p + Vector::new(a.cos(), a.sin()) * rho)
        })
        .collect();
    // The arcs are the runs of free samples, round the ring.
    let starts = (0..RING_SAMPLES)
        .filter(|&k| free[k] && !free[(k + RING_SAMPLES - 1) % RING_SAMPLES])
        .count();
    starts >= 2
}

/// The nearest place within [`SEARCH_RADIUS`] of `p` where a robot stands closing no
/// passage: free with all its clearance, at least two rings' width from every robot of
/// `others`, and reached from `p` by a free segment. `None` when there is none.
pub fn spot(
    world: &CollisionWorld,
    p: Vector,
    others: &[Vector],
    standing: &Standing,
) -> Option<Vector> {
    let rings = (SEARCH_RADIUS / SEARCH_STEP).round() as usize;
    let away = 2.0 * standing.ring();
    for i in 1..=rings {
        let r = i as f64 * SEARCH_STEP;
        for k in 0..SEARCH_ANGLES {
            let a = k as f64 * std::f64::consts::TAU / SEARCH_ANGLES as f64;
            let q = p + Vector::new(a.cos(), a.sin()) * r;
            let good = world.point_free(q)
                && world.clearance(q) >= standing.radius + standing.clearance
                && others.iter().all(|o| (*o - q).length() >= away)
                && world.segment_free(p, q)
                && !closes_passage(world, q, standing);
            if good {
                return Some(q);
            }
        }
    }
    None
}

/// When a robot without work last looked at where it stands.
#[derive(Clone, Copy, Debug, Default)]
pub struct Idle {
    /// Where it looked, and when (fleet time).
    looked: Option<(Vector, f64)>,
}

impl Idle {
    /// How long a robot that found no place waits before it looks again (fleet seconds).
    pub const AGAIN_AFTER: f64 = 10.0;

    /// Whether a robot standing without work at `p` at `t` should look now: it has not
    /// looked here, or looked more than [`Idle::AGAIN_AFTER`] ago.
    pub fn should_look(&self, p: Vector, t: f64) -> bool {
        match self.looked {
            Some((at, when)) => (at - p).length() > 0.05 || t - when >= Idle::AGAIN_AFTER,
            None => true,
        }
    }

    /// Notes that it looked at `p` at `t`.
    pub fn looked(&mut self, p: Vector, t: f64) {
        self.looked = Some((p, t));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use map::ObstacleShape;

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> ObstacleShape {
        ObstacleShape::polygon(&[v(x0, y0), v(x1, y0), v(x1, y1), v(x0, y1)]).expect("rect")
    }

    /// A hall 40 × 20 with a wall at x = 20 that has a doorway 1.6 wide at y = 10, and an
    /// aisle 1.6 wide between two racks on the left.
    fn world(radius: f64) -> CollisionWorld {
        CollisionWorld::new(
            v(0.0, 0.0),
            v(40.0, 20.0),
            vec![
                rect(19.8, 0.0, 20.2, 9.2),
                rect(19.8, 10.8, 20.2, 20.0),
                rect(4.0, 2.0, 14.0, 5.2),
                rect(4.0, 6.8, 14.0, 10.0),
            ],
            radius,
        )
    }

    const STANDING: Standing = Standing {
        radius: 0.3,
        gap: 0.2,
        clearance: 0.2,
    };

    #[test]
    fn a_doorway_and_an_aisle_are_closed_the_open_hall_is_not() {
        let w = world(0.3);
        assert!(
            closes_passage(&w, v(20.0, 10.0), &STANDING),
            "in the doorway"
        );
        assert!(closes_passage(&w, v(9.0, 6.0), &STANDING), "in the aisle");
        assert!(!closes_passage(&w, v(30.0, 10.0), &STANDING), "in the open");
        assert!(
            !closes_passage(&w, v(30.0, 0.6), &STANDING),
            "beside a wall"
        );
    }

    #[test]
    fn the_spot_is_near_out_of_the_passage_and_away_from_the_others() {
        let w = world(0.3);
        let at = v(20.0, 10.0);
        let s = spot(&w, at, &[], &STANDING).expect("a place near the doorway");
        assert!((s - at).length() <= 3.0, "{s:?}");
        assert!(!closes_passage(&w, s, &STANDING));
        assert!(w.segment_free(at, s));
        // With a robot standing there, another place.
        let other = spot(&w, at, &[s], &STANDING).expect("another place");
        assert!((other - s).length() >= 2.0 * (2.0 * 0.3 + 0.2) - 1e-9);
        // Down the aisle, the way out is along it.
        let a = spot(&w, v(9.0, 6.0), &[], &STANDING).expect("out of the aisle");
        assert!(a.x < 4.0 - 0.3 || a.x > 14.0 + 0.3, "{a:?}");
    }

    #[test]
    fn it_looks_once_per_place_and_again_later() {
        let mut idle = Idle::default();
        assert!(idle.should_look(v(1.0, 1.0), 0.0));
        idle.looked(v(1.0, 1.0), 0.0);
        assert!(!idle.should_look(v(1.0, 1.0), 5.0));
        assert!(idle.should_look(v(1.0, 1.0), Idle::AGAIN_AFTER));
        assert!(idle.should_look(v(2.0, 1.0), 5.0));
    }
}
