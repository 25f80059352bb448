//! Reciprocal avoidance between the robots of the fleet: optimal reciprocal collision
//! avoidance (ORCA; van den Berg, Guy, Lin and Manocha, "Reciprocal n-body collision
//! avoidance", Robotics Research, 2011).
//!
//! Robots are not unknown obstacles: each one knows the others' positions and velocities
//! (their states) and runs the same rule. For every neighbour B, robot A's velocity obstacle
//! for time horizon τ is the set of relative velocities that bring the two discs (radii
//! r_A + r_B + separation) into contact within τ. With `u` the smallest change of the
//! relative velocity that leaves it (towards the closest point of the obstacle's boundary,
//! `n` its outward normal there), A takes its share of the change and keeps to the half-plane
//!
//! `ORCA_A|B = { v : (v − (v_A + share · u)) · n ≥ 0 }`,
//!
//! with share ½ when B runs the same rule and 1 when it does not move for A (an arrived or
//! stopped robot). The new velocity is the one closest to the preferred velocity within all
//! half-planes and the speed limit: a two-dimensional linear program solved incrementally
//! (randomised incremental in the paper; here in the neighbours' order, which is
//! deterministic). When the half-planes leave no velocity, the one that violates the worst of
//! them least is taken (the paper's section 5.3).
//!
//! When each of two robots picks its velocity in its half-plane, they cannot collide within
//! τ; that is the guarantee Morphin's constant-velocity predictions cannot give two robots
//! that react to each other, and why a symmetric crowd no longer freezes into a ring.

use parry2d_f64::math::Vector;

/// Below this, two directions are parallel.
const EPS: f64 = 1e-9;

/// The half-plane of velocities left of a directed line: `(v − point) × direction ≤ 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HalfPlane {
    /// A point on the boundary.
    pub point: Vector,
    /// The boundary's direction (unit); permitted velocities lie to its left.
    pub direction: Vector,
}

impl HalfPlane {
    /// How far `v` lies outside (positive) or inside (negative) the half-plane.
    pub fn violation(&self, v: Vector) -> f64 {
        det(self.direction, self.point - v)
    }
}

/// A neighbour as ORCA sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Neighbour {
    /// Centre.
    pub position: Vector,
    /// Velocity.
    pub velocity: Vector,
    /// Radius, with the separation to keep added.
    pub radius: f64,
    /// This robot's share of the avoidance: ½ when the neighbour runs the same rule, 1 when
    /// it will not move out of the way.
    pub share: f64,
}

fn det(a: Vector, b: Vector) -> f64 {
    a.x * b.y - a.y * b.x
}

/// The ORCA half-planes of a robot at `position` with `velocity` and `radius` among
/// `neighbours`, for time horizon `tau`; `dt` is the step over which a velocity is held (used
/// when two discs already overlap: they are pushed apart within one step).
pub fn half_planes(
    position: Vector,
    velocity: Vector,
    radius: f64,
    neighbours: &[Neighbour],
    tau: f64,
    dt: f64,
) -> Vec<HalfPlane> {
    let tau = tau.max(EPS);
    let dt = dt.max(EPS);
    let mut planes = Vec::with_capacity(neighbours.len());
    for b in neighbours {
        let rel_p = b.position - position;
        let rel_v = velocity - b.velocity;
        let dist2 = rel_p.length_squared();
        let r = radius + b.radius;
        let r2 = r * r;
        let (direction, u) = if dist2 > r2 {
            // w: from the centre of the obstacle's cut-off disc to the relative velocity.
            let w = rel_v - rel_p / tau;
            let w_len2 = w.length_squared();
            let dot = w.dot(rel_p);
            if dot < 0.0 && dot * dot > r2 * w_len2 {
                // Closest to the cut-off disc.
                let w_len = w_len2.sqrt();
                let unit = w / w_len.max(EPS);
                (Vector::new(unit.y, -unit.x), unit * (r / tau - w_len))
            } else {
                // Closest to one of the cone's legs.
                let leg = (dist2 - r2).sqrt();
                let direction = if det(rel_p, w) > 0.0 {
                    Vector::new(rel_p.x * leg - rel_p.y * r, rel_p.x * r + rel_p.y * leg) / dist2
                } else {
                    -Vector::new(rel_p.x * leg + rel_p.y * r, -rel_p.x * r + rel_p.y * leg) / dist2
                };
                (direction, direction * rel_v.dot(direction) - rel_v)
            }
        } else {
            // Already overlapping: leave within one step.
            let w = rel_v - rel_p / dt;
            let w_len = w.length();
            let unit = if w_len > EPS {
                w / w_len
            } else {
                // The relative velocity closes exactly the overlap in one step (for instance
                // both robots on one spot with equal velocities): no direction is better, and
                // this one is arbitrary. Both robots of such a pair pick +x, so this plane alone
                // does not separate them; their preferred velocities, towards their own goals,
                // make the next relative velocity differ.
                Vector::new(1.0, 0.0)
            };
            (Vector::new(unit.y, -unit.x), unit * (r / dt - w_len))
        };
        planes.push(HalfPlane {
            point: velocity + u * b.share,
            direction,
        });
    }
    planes
}

/// How fast a robot can stop: its deceleration and the seconds before it starts braking.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Braking {
    /// Its deceleration (units/s²), the neighbour's too.
    pub decel: f64,
    /// Seconds from a neighbour's change to its own braking: the lag of the neighbour's state,
    /// the tick before a command acts and the base's latency.
    pub reaction: f64,
}

/// The half-plane of the velocities from which a robot at `position` with body `radius` still
/// stops short of neighbour `b` (`b.radius` its body, without the separation) if `b` brakes
/// now as hard as it can: with `n` the unit vector towards `b`, `d` the gap between the
/// bodies and `s_b = max(v_B · n, 0)² / 2a` the way `b` itself still goes along `n`, the
/// closing speed `u = v · n` keeps `u·T + u²/2a ≤ d + s_b` (T the reaction), as a driver keeps
/// a stopping distance from the car ahead. ORCA's horizon bounds the relative velocity, not
/// this: a robot following one closely at the same speed has nothing to avoid until the one
/// ahead stops. `None` when the bound is above `max_speed` (it binds nothing).
pub fn braking_plane(
    position: Vector,
    radius: f64,
    b: &Neighbour,
    braking: Braking,
    max_speed: f64,
) -> Option<HalfPlane> {
    let rel_p = b.position - position;
    let dist = rel_p.length();
    if dist < EPS {
        return None;
    }
    let n = rel_p / dist;
    let a = braking.decel.max(EPS);
    let t = braking.reaction.max(0.0);
    let ahead = b.velocity.dot(n).max(0.0);
    let room = dist - radius - b.radius + ahead * ahead / (2.0 * a);
    let u = if room <= 0.0 {
        0.0
    } else {
        a * (-t + (t * t + 2.0 * room / a).sqrt())
    };
    (u < max_speed).then(|| HalfPlane {
        point: n * u,
        direction: Vector::new(-n.y, n.x),
    })
}

/// The velocity within `planes` and `max_speed` closest to `preferred`; when no velocity
/// satisfies every half-plane, the one whose worst violation is least.
pub fn solve(planes: &[HalfPlane], preferred: Vector, max_speed: f64) -> Vector {
    let (failed, v) = program2(planes, max_speed, preferred, false);
    if failed < planes.len() {
        program3(planes, failed, max_speed, v)
    } else {
        v
    }
}

/// The optimum on the boundary of half-plane `i`, within the speed disc and half-planes
/// `0..i`; `None` when that part of the boundary is empty.
fn program1(
    planes: &[HalfPlane],
    i: usize,
    radius: f64,
    optimum: Vector,
    direction_opt: bool,
) -> Option<Vector> {
    let line = planes[i];
    let dot = line.point.dot(line.direction);
    let disc = dot * dot + radius * radius - line.point.length_squared();
    if disc < 0.0 {
        return None;
    }
    let sq = disc.sqrt();
    let (mut left, mut right) = (-dot - sq, -dot + sq);
    for other in &planes[..i] {
        let denom = det(line.direction, other.direction);
        let numer = det(other.direction, line.point - other.point);
        if denom.abs() <= EPS {
            if numer < 0.0 {
                return None;
            }
            continue;
        }
        let t = numer / denom;
        if denom >= 0.0 {
            right = right.min(t);
        } else {
            left = left.max(t);
        }
        if left > right {
            return None;
        }
    }
    let t = if direction_opt {
        if optimum.dot(line.direction) > 0.0 {
            right
        } else {
            left
        }
    } else {
        line.direction.dot(optimum - line.point).clamp(left, right)
    };
    Some(line.point + line.direction * t)
}

/// The incremental linear program: returns the index of the first half-plane that made it
/// infeasible (`planes.len()` when none did) and the velocity found up to there.
fn program2(
    planes: &[HalfPlane],
    radius: f64,
    optimum: Vector,
    direction_opt: bool,
) -> (usize, Vector) {
    let mut v = if direction_opt {
        optimum * radius
    } else if optimum.length_squared() > radius * radius {
        optimum.normalize() * radius
    } else {
        optimum
    };
    for (i, plane) in planes.iter().enumerate() {
        if plane.violation(v) > 0.0 {
            match program1(planes, i, radius, optimum, direction_opt) {
                Some(next) => v = next,
                None => return (i, v),
            }
        }
    }
    (planes.len(), v)
}

/// The infeasible case: from half-plane `begin` on, moves `v` to the velocity that minimises
/// the largest violation (a linear program in one more dimension, projected on each line).
fn program3(planes: &[HalfPlane], begin: usize, radius: f64, mut v: Vector) -> Vector {
    let mut distance = 0.0;
    for i in begin..planes.len() {
        let line = planes[i];
        if line.violation(v) <= distance {
            continue;
        }
        let mut projected = Vec::with_capacity(i);
        for other in &planes[..i] {
            let denom = det(line.direction, other.direction);
            let point = if denom.abs() <= EPS {
                if line.direction.dot(other.direction) > 0.0 {
                    // Same direction: the other adds nothing here.
                    continue;
                }
                (line.point + other.point) * 0.5
            } else {
                line.point
                    + line.direction * (det(other.direction, line.point - other.point) / denom)
            };
            let d = other.direction - line.direction;
            let len = d.length();
            if len <= EPS {
                continue;
            }
            projected.push(HalfPlane {
                point,
                direction: d / len,
            });
        }
        let keep = v;
        let normal = Vector::new(-line.direction.y, line.direction.x);
        let (failed, next) = program2(&projected, radius, normal, true);
        v = if failed < projected.len() { keep } else { next };
        distance = line.violation(v);
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_behind_another_keeps_the_distance_it_needs_to_stop() {
        let braking = Braking {
            decel: 4.0,
            reaction: 0.2,
        };
        let ahead = |gap: f64, v: f64| Neighbour {
            position: Vector::new(0.6 + gap, 0.0),
            velocity: Vector::new(v, 0.0),
            radius: 0.3,
            share: 0.5,
        };
        let bound = |gap: f64, v: f64| {
            braking_plane(Vector::ZERO, 0.3, &ahead(gap, v), braking, 1.0).map(|p| p.point.x)
        };
        // Far enough, or the one ahead fast enough: no bound under its speed.
        assert_eq!(bound(1.0, 0.0), None);
        assert_eq!(bound(0.3, 1.0), None);
        // 0.2 ahead of one that stands: u·0.2 + u²/8 = 0.2 gives u ≈ 0.70.
        let u = bound(0.2, 0.0).unwrap();
        assert!((u * 0.2 + u * u / 8.0 - 0.2).abs() < 1e-9 && u > 0.69 && u < 0.71);
        // Touching: it may not close at all; it may still back off or pass sideways.
        let plane = braking_plane(Vector::ZERO, 0.3, &ahead(0.0, 0.0), braking, 1.0).unwrap();
        assert!(plane.violation(Vector::new(0.1, 0.0)) > 0.0);
        assert!(plane.violation(Vector::new(-0.1, 0.5)) <= 0.0);
    }

    fn v(x: f64, y: f64) -> Vector {
        Vector::new(x, y)
    }

    #[test]
    fn alone_the_preferred_velocity_is_kept_within_the_speed_limit() {
        assert_eq!(solve(&[], v(1.0, 0.5), 2.0), v(1.0, 0.5));
        let capped = solve(&[], v(3.0, 4.0), 2.0);
        assert!((capped.length() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_half_plane_is_respected_and_the_closest_velocity_chosen() {
        // Permitted: y >= 0 (left of the +x direction through the origin).
        let plane = HalfPlane {
            point: v(0.0, 0.0),
            direction: v(1.0, 0.0),
        };
        let out = solve(&[plane], v(1.0, -1.0), 2.0);
        assert!((out - v(1.0, 0.0)).length() < 1e-12, "{out:?}");
        assert!(plane.violation(out) <= 1e-12);
    }

    #[test]
    fn contradicting_half_planes_give_the_least_violation() {
        // y >= 1 and y <= -1: the best is y = 0, violating both by 1.
        let planes = [
            HalfPlane {
                point: v(0.0, 1.0),
                direction: v(1.0, 0.0),
            },
            HalfPlane {
                point: v(0.0, -1.0),
                direction: v(-1.0, 0.0),
            },
        ];
        let out = solve(&planes, v(1.0, 0.0), 2.0);
        assert!(out.y.abs() < 1e-9, "{out:?}");
    }

    /// Two robots head-on, each solving its own half-planes with the other's last velocity:
    /// they turn the same way (each to its own right or each to its left) and never touch.
    #[test]
    fn two_robots_head_on_pass_without_touching() {
        let (mut a, mut b) = (v(0.0, 0.0), v(20.0, 0.0));
        let (mut va, mut vb) = (v(2.0, 0.0), v(-2.0, 0.0));
        let (ga, gb) = (v(20.0, 0.0), v(0.0, 0.0));
        let dt = 0.1;
        let mut min = f64::INFINITY;
        for _ in 0..300 {
            let pa = (ga - a).normalize() * 2.0;
            let pb = (gb - b).normalize() * 2.0;
            let na = Neighbour {
                position: b,
                velocity: vb,
                radius: 0.5 + 0.25,
                share: 0.5,
            };
            let nb = Neighbour {
                position: a,
                velocity: va,
                radius: 0.5 + 0.25,
                share: 0.5,
            };
            let new_a = solve(&half_planes(a, va, 0.5, &[na], 5.0, dt), pa, 2.0);
            let new_b = solve(&half_planes(b, vb, 0.5, &[nb], 5.0, dt), pb, 2.0);
            (va, vb) = (new_a, new_b);
            a += va * dt;
            b += vb * dt;
            min = min.min((a - b).length() - 1.0);
            if (a - ga).length() < 0.2 && (b - gb).length() < 0.2 {
                break;
            }
        }
        assert!(min > 0.0, "touched: {min}");
        assert!(a.x > 15.0 && b.x < 5.0, "got past each other: {a:?} {b:?}");
    }

    #[test]
    fn a_robot_that_will_not_move_gets_the_whole_avoidance() {
        // A still neighbour straight ahead, 3 away: with share 1 the half-plane demands the
        // whole change, with share ½ only half of it.
        let still = |share| Neighbour {
            position: v(3.0, 0.0),
            velocity: v(0.0, 0.0),
            radius: 1.0,
            share,
        };
        let full = half_planes(v(0.0, 0.0), v(2.0, 0.0), 0.5, &[still(1.0)], 2.0, 0.1)[0];
        let half = half_planes(v(0.0, 0.0), v(2.0, 0.0), 0.5, &[still(0.5)], 2.0, 0.1)[0];
        assert!(full.violation(v(2.0, 0.0)) > half.violation(v(2.0, 0.0)));
        assert!(half.violation(v(2.0, 0.0)) > 0.0);
    }
}
