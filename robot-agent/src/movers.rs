//! The movers at a tick: every other robot and every fresh track where it is at the tick's
//! time, the same whichever process hosts which robot.
//!
//! Remote robots come from their states, moved on by their velocity to the tick; hosted ones
//! from their drivers before any of them steps. Tracks are moved on from their batch's stamp,
//! and a track on top of a robot of the fleet is dropped: a live sensor sees robots too, and
//! the robot's own state describes it better.

use std::collections::HashMap;

use map::{Vector, to_vector};

use crate::inputs::Inputs;
use crate::morphin::Mover;

/// A track within this distance of a robot's boundary is that robot.
const SAME_AS_ROBOT: f64 = 1.0;

/// A peer robot `age` seconds after its last state `s`. Within `stale_after` it goes on at
/// its velocity. Past that its agent has heard nothing either (a dropped link, a silent clock)
/// and has stopped it, somewhere on the way it was going for at most `stale_after` seconds: it
/// is taken to stand still on that segment, as a disc that covers all of it.
fn peer(s: &proto::msg::RobotState, radius: f64, age: f64, stale_after: f64) -> Mover {
    let v = to_vector(s.velocity);
    let p = to_vector(s.position);
    if age <= stale_after {
        return Mover {
            position: p + v * age,
            velocity: v,
            radius,
        };
    }
    let half = v * (stale_after / 2.0);
    Mover {
        position: p + half,
        velocity: Vector::ZERO,
        radius: radius + half.length(),
    }
}

/// What every hosted robot avoids at one tick.
#[derive(Clone, Debug)]
pub struct TickMovers {
    /// Every robot of the fleet, by id, in id order.
    pub robots: Vec<(String, Mover)>,
    /// The tracks, when fresh; empty when stale.
    pub tracks: Vec<Mover>,
    /// Whether the tracks are fresh (a robot on stale tracks stops).
    pub fresh: bool,
}

impl TickMovers {
    /// The movers at fleet time `t`: the peers of `inputs` (radii from `radius_of`), the
    /// `hosted` robots as their drivers see them, and the tracks when at most `stale_after`
    /// seconds old.
    pub fn at(
        t: f64,
        inputs: &Inputs,
        hosted: impl IntoIterator<Item = (String, Mover)>,
        radius_of: &HashMap<&str, f64>,
        stale_after: f64,
    ) -> TickMovers {
        let mut robots: Vec<(String, Mover)> = inputs
            .peers_at(t)
            .map(|s| {
                let radius = radius_of.get(s.robot.as_str()).copied().unwrap_or(0.0);
                let age = (t - s.stamp).max(0.0);
                (s.robot.clone(), peer(s, radius, age, stale_after))
            })
            .collect();
        robots.extend(hosted);
        // The same order however the robots are spread over processes.
        robots.sort_by(|a, b| a.0.cmp(&b.0));
        let fresh = inputs.fresh_at(t, stale_after);
        let tracks = match &inputs.tracks {
            Some(batch) if fresh => batch
                .tracks
                .iter()
                .map(|tr| {
                    let v = to_vector(tr.velocity);
                    Mover {
                        position: to_vector(tr.position) + v * (t - batch.stamp).max(0.0),
                        velocity: v,
                        radius: tr.radius,
                    }
                })
                .filter(|m| {
                    !robots.iter().any(|(_, r)| {
                        (r.position - m.position).length() <= r.radius + SAME_AS_ROBOT
                    })
                })
                .collect(),
            _ => Vec::new(),
        };
        TickMovers {
            robots,
            tracks,
            fresh,
        }
    }

    /// What robot `id` avoids: the tracks, then every other robot.
    pub fn for_robot(&self, id: &str) -> Vec<Mover> {
        let mut movers = self.tracks.clone();
        movers.extend(
            self.robots
                .iter()
                .filter(|(r, _)| *r != id)
                .map(|(_, m)| *m),
        );
        movers
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inputs::Input;
    use proto::msg::{PROTOCOL_VERSION, RobotMode, RobotState, Track, TrackBatch};

    fn inputs() -> Inputs {
        let mut inputs = Inputs::default();
        inputs.take(Input::Peer(RobotState {
            version: PROTOCOL_VERSION,
            robot: "r2".into(),
            stamp: 1.0,
            position: [10.0, 0.0],
            velocity: [1.0, 0.0],
            heading: 0.0,
            mode: RobotMode::Following,
            radius: 0.0,
            arc: None,
        }));
        inputs.take(Input::Tracks(TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: 1.0,
            tracks: vec![
                // On top of r2: r2 itself, seen by a sensor.
                Track {
                    id: 1,
                    position: [11.0, 0.5],
                    velocity: [1.0, 0.0],
                    radius: 1.0,
                    covariance: None,
                },
                Track {
                    id: 2,
                    position: [0.0, 20.0],
                    velocity: [0.0, -2.0],
                    radius: 2.0,
                    covariance: None,
                },
            ],
        }));
        inputs
    }

    fn hosted() -> Vec<(String, Mover)> {
        vec![(
            "r1".to_owned(),
            Mover {
                position: Vector::new(0.0, 0.0),
                velocity: Vector::new(0.0, 1.0),
                radius: 0.5,
            },
        )]
    }

    #[test]
    fn peers_and_tracks_are_moved_to_the_tick_and_robots_are_not_tracks() {
        let radii = HashMap::from([("r1", 0.5), ("r2", 1.0)]);
        let m = TickMovers::at(1.5, &inputs(), hosted(), &radii, 0.5);
        assert!(m.fresh);
        let ids: Vec<&str> = m.robots.iter().map(|(id, _)| id.as_str()).collect();
        assert_eq!(ids, ["r1", "r2"], "in id order");
        assert_eq!(m.robots[1].1.position, Vector::new(10.5, 0.0));
        assert_eq!(m.robots[1].1.radius, 1.0);
        assert_eq!(m.tracks.len(), 1, "the track on r2 is r2");
        assert_eq!(m.tracks[0].position, Vector::new(0.0, 19.0));
        let r1 = m.for_robot("r1");
        assert_eq!(r1.len(), 2, "the track and r2");
        assert!(r1.iter().all(|x| x.position != Vector::new(0.0, 0.0)));
    }

    #[test]
    fn stale_tracks_are_no_movers() {
        let m = TickMovers::at(1.6, &inputs(), hosted(), &HashMap::new(), 0.5);
        assert!(!m.fresh);
        assert!(m.tracks.is_empty());
        assert_eq!(m.robots.len(), 2, "robots still are");
    }

    #[test]
    fn a_peer_heard_of_no_more_stands_still_where_it_may_have_stopped() {
        let radii = HashMap::from([("r2", 1.0)]);
        // r2's state is of t = 1.0, at (10, 0) going +x at 1; stale after 0.5.
        let fresh = TickMovers::at(1.4, &inputs(), hosted(), &radii, 0.5);
        assert_eq!(fresh.robots[1].1.velocity, Vector::new(1.0, 0.0));
        for t in [1.6, 5.0, 100.0] {
            let m = TickMovers::at(t, &inputs(), hosted(), &radii, 0.5);
            let r2 = m.robots[1].1;
            assert_eq!(r2.velocity, Vector::ZERO, "at {t}");
            // The disc covers every place from the last state to 0.5 s on: x in [10, 10.5].
            assert_eq!(r2.position, Vector::new(10.25, 0.0));
            assert_eq!(r2.radius, 1.25);
        }
    }
}
