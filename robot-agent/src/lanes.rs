//! Keeping right: the lane rule for robots that meet head on.
//!
//! Reciprocal avoidance (ORCA) settles an encounter of two robots, but where several meet in
//! a passage from both ends (a gap at a rack's end, an aisle crossed both ways) each robot
//! dodges each other one and the crowd knots: every robot wants the middle of the passage.
//! Road traffic and pedestrian crowds settle it with a convention: keep to one side, so that
//! the two directions form two lanes and no longer meet. A robot with robots coming towards
//! it ahead (within its avoidance horizon, roughly on its line, in sight) aims at a point
//! beside the key point it heads for, shifted to its right by up to two radii, as far as the
//! map leaves its path's clearance there; it keeps that side for [`LANE_HOLD`] seconds after
//! the last one passed. Robots that cross, follow or stand are no reason to change lanes.
//!
//! The rule only moves the velocity a robot prefers; ORCA, the clearance it keeps and the
//! deadlock breaker decide as before from it.

use parry2d_f64::math::Vector;

use crate::movers::Peer;

/// The shifts tried, in radii of the robot, largest first.
const SHIFTS: [f64; 4] = [2.0, 1.5, 1.0, 0.5];

/// Seconds a robot keeps to its right after the last robot coming towards it was seen.
pub const LANE_HOLD: f64 = 2.0;

/// A robot moving within this angle of straight towards another (cosine) comes towards it.
const ONCOMING_COS: f64 = 0.5;

/// A robot slower than this fraction of its speed is not coming: it stands or creeps.
const MOVING: f64 = 0.1;

/// What the lane rule needs of one robot this tick.
#[derive(Clone, Copy, Debug)]
pub struct Lane {
    /// Where it is.
    pub position: Vector,
    /// The unit direction it heads in, towards its key point.
    pub dir: Vector,
    /// Its radius.
    pub radius: f64,
    /// How far ahead robots count (its avoidance horizon at its speed).
    pub look: f64,
    /// The gap robots keep between their boundaries.
    pub separation: f64,
    /// Its cruise speed.
    pub speed: f64,
}

impl Lane {
    /// Whether one of `peers` comes towards it, ahead and roughly on its line, and in sight
    /// (`in_sight`).
    pub fn oncoming(&self, peers: &[Peer], in_sight: impl Fn(Vector) -> bool) -> bool {
        peers.iter().any(|p| {
            if !p.under_way() {
                return false;
            }
            let gap = p.mover.position - self.position;
            let ahead = gap.dot(self.dir);
            let side = (gap.x * self.dir.y - gap.y * self.dir.x).abs();
            let v = p.intent.unwrap_or(p.mover.velocity);
            let reach = self.radius + p.mover.radius;
            ahead > 0.0
                && gap.length() - reach <= self.look
                && side <= 2.0 * reach + self.separation
                && v.length() > MOVING * self.speed
                && v.dot(self.dir) < -ONCOMING_COS * v.length()
                && in_sight(p.mover.position)
        })
    }

    /// The point to aim at instead of `target`: beside it on the right by the largest of
    /// [`SHIFTS`] for which `room` holds at both the shifted target and the shifted
    /// position (the map leaves the path's clearance there and the way to it is free);
    /// `target` itself when none does.
    pub fn aim(&self, target: Vector, room: impl Fn(Vector, Vector) -> bool) -> Vector {
        let right = Vector::new(self.dir.y, -self.dir.x);
        SHIFTS
            .iter()
            .map(|s| right * (s * self.radius))
            .find(|shift| room(self.position + *shift, target + *shift))
            .map_or(target, |shift| target + shift)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::morphin::Mover;
    use proto::msg::RobotMode;

    fn lane() -> Lane {
        Lane {
            position: Vector::ZERO,
            dir: Vector::new(1.0, 0.0),
            radius: 0.3,
            look: 4.0,
            separation: 0.5,
            speed: 1.0,
        }
    }

    fn peer(at: [f64; 2], v: [f64; 2], mode: RobotMode) -> Peer {
        Peer {
            id: "p".into(),
            mover: Mover {
                position: Vector::new(at[0], at[1]),
                velocity: Vector::new(v[0], v[1]),
                radius: 0.3,
            },
            mode,
            to_goal: 5.0,
            intent: None,
        }
    }

    #[test]
    fn only_a_robot_coming_towards_it_ahead_is_oncoming() {
        let l = lane();
        let seen = |_| true;
        let on = RobotMode::Following;
        assert!(l.oncoming(&[peer([3.0, 0.2], [-1.0, 0.0], on)], seen));
        // Behind it, going its way, crossing, standing, far, off its line, out of sight.
        assert!(!l.oncoming(&[peer([-3.0, 0.0], [1.0, 0.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 0.0], [1.0, 0.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 0.0], [0.0, 1.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 0.0], [0.0, 0.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 0.0], [-1.0, 0.0], RobotMode::Arrived)], seen));
        assert!(!l.oncoming(&[peer([9.0, 0.0], [-1.0, 0.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 3.0], [-1.0, 0.0], on)], seen));
        assert!(!l.oncoming(&[peer([3.0, 0.0], [-1.0, 0.0], on)], |_| false));
    }

    #[test]
    fn it_aims_right_of_its_target_as_far_as_the_room_allows() {
        let l = lane();
        let target = Vector::new(5.0, 0.0);
        assert_eq!(l.aim(target, |_, _| true), Vector::new(5.0, -0.6));
        // A wall 0.5 right of its line: only the half-radius shift is left.
        let a = l.aim(target, |p, t| p.y > -0.2 && t.y > -0.2);
        assert!((a - Vector::new(5.0, -0.15)).length() < 1e-12);
        assert_eq!(l.aim(target, |_, _| false), target);
    }
}
