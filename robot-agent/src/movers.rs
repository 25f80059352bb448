//! The movers at a tick: every other robot and every fresh track where it is at the tick's
//! time, the same whichever process hosts which robot.
//!
//! Every robot, hosted here or elsewhere, comes from its state of the tick before, moved on by
//! its velocity to the tick: so each process sees the same robots. Tracks are moved on from their batch's stamp,
//! and a track on top of a robot of the fleet is dropped: a live sensor sees robots too, and
//! the robot's own state describes it better.
//!
//! Each robot looks only at what is near it ([`TickMovers::around`]): robots and tracks sit
//! in a uniform grid built once per tick, and a query visits the cells within reach. The work
//! of a tick grows with the number of robots times their neighbours, not with its square.
//!
//! Nothing a robot decides depends on a robot farther than its [`interest`] (centre to body
//! edge): not the robots around it, not a track dropped for being on top of a robot. The
//! barrier ([`crate::inputs::Barrier`]) counts on it, waiting only for the robots that may be
//! within it.

use std::collections::HashMap;

use map::{Vector, to_vector};
use proto::msg::RobotMode;

use crate::inputs::Inputs;
use crate::morphin::Mover;

/// A track within this distance of a robot's boundary is that robot.
const SAME_AS_ROBOT: f64 = 1.0;

/// How far from a robot whose queries reach `reach` another robot can matter to it, centre to
/// body edge: its reach, or the room an idle robot looks round for a place to stand
/// ([`crate::idle::LOOK`]), whichever is more.
pub fn interest(reach: f64) -> f64 {
    reach.max(crate::idle::LOOK)
}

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

/// A robot of the fleet at a tick, as the others see it.
#[derive(Clone, Debug, PartialEq)]
pub struct Peer {
    /// Its id.
    pub id: String,
    /// Where it is, how it moves, its radius.
    pub mover: Mover,
    /// What it is doing (an arrived or stopped robot does not make way).
    pub mode: RobotMode,
    /// Its distance to its goal: the deadlock breaker's priority.
    pub to_goal: f64,
    /// The velocity it wants (towards its next key point), when it says.
    pub intent: Option<Vector>,
}

impl Peer {
    /// Whether it is still on its way: neither arrived nor idle (a robot stopped because
    /// every motion failed is still under way).
    pub fn under_way(&self) -> bool {
        !matches!(self.mode, RobotMode::Arrived | RobotMode::Idle)
    }

    /// Whether it runs the reciprocal rule (it moves out of the way): not when it stands
    /// still for good or for lack of input.
    pub fn cooperates(&self) -> bool {
        !matches!(
            self.mode,
            RobotMode::Arrived | RobotMode::Stopped | RobotMode::Idle
        )
    }
}

/// What one robot looks at in a tick: the tracks and the other robots within its reach.
#[derive(Clone, Debug, Default)]
pub struct Around {
    /// Tracks that may come within its rolling window during the horizon.
    pub tracks: Vec<Mover>,
    /// Other robots within its reach.
    pub robots: Vec<Peer>,
}

impl Around {
    /// The robots around but those of `ids`, without the tracks.
    pub fn without(&self, ids: &[String]) -> Around {
        Around {
            tracks: Vec::new(),
            robots: self
                .robots
                .iter()
                .filter(|p| !ids.contains(&p.id))
                .cloned()
                .collect(),
        }
    }

    /// Tracks and robots as movers (for the planner's replan around them).
    pub fn movers(&self) -> Vec<Mover> {
        let mut all = self.tracks.clone();
        all.extend(self.robots.iter().map(|p| p.mover));
        all
    }
}

/// The side of a grid cell.
const CELL: f64 = 16.0;

/// Indices of discs in a uniform grid of [`CELL`]-wide cells, by their centres.
#[derive(Clone, Debug, Default)]
struct Grid {
    cells: HashMap<(i64, i64), Vec<u32>>,
    /// The largest radius plus the longest reach of a moving disc: how far past a cell's
    /// edge a disc of the cell may extend.
    spread: f64,
}

fn cell_of(p: Vector) -> (i64, i64) {
    // Saturating casts: a far-away or non-finite point lands in an edge cell.
    ((p.x / CELL).floor() as i64, (p.y / CELL).floor() as i64)
}

impl Grid {
    fn new<'a>(discs: impl Iterator<Item = &'a Mover>, lookahead: f64) -> Grid {
        let mut grid = Grid::default();
        for (i, m) in discs.enumerate() {
            grid.spread = grid.spread.max(m.radius + m.velocity.length() * lookahead);
            grid.cells
                .entry(cell_of(m.position))
                .or_default()
                .push(i as u32);
        }
        grid
    }

    /// The indices of discs whose centre may be within `reach + spread` of `p`, in index
    /// order.
    fn near(&self, p: Vector, reach: f64) -> Vec<u32> {
        let r = reach + self.spread;
        let (lo, hi) = (cell_of(p - Vector::splat(r)), cell_of(p + Vector::splat(r)));
        let mut out = Vec::new();
        let span = |a: i64, b: i64| b.saturating_sub(a).saturating_add(1);
        if span(lo.0, hi.0).saturating_mul(span(lo.1, hi.1)) > self.cells.len() as i64 {
            // Fewer occupied cells than cells in reach: visit the occupied ones.
            for (c, ids) in &self.cells {
                if (lo.0..=hi.0).contains(&c.0) && (lo.1..=hi.1).contains(&c.1) {
                    out.extend_from_slice(ids);
                }
            }
        } else {
            for x in lo.0..=hi.0 {
                for y in lo.1..=hi.1 {
                    if let Some(ids) = self.cells.get(&(x, y)) {
                        out.extend_from_slice(ids);
                    }
                }
            }
        }
        out.sort_unstable();
        out
    }
}

/// What every hosted robot avoids at one tick.
#[derive(Clone, Debug)]
pub struct TickMovers {
    /// Every robot of the fleet, in id order.
    pub robots: Vec<Peer>,
    /// The tracks, when fresh; empty when stale.
    pub tracks: Vec<Mover>,
    /// For each track, the robots (indices of `robots`) it is on top of: a query drops it
    /// when one of them is within its interest.
    on_robots: Vec<Vec<u32>>,
    /// Whether the tracks are fresh (a robot on stale tracks stops).
    pub fresh: bool,
    robot_grid: Grid,
    track_grid: Grid,
    lookahead: f64,
}

/// What the agent knows of each robot of the scenario: its radius and its goal.
pub type FleetInfo<'a> = HashMap<&'a str, (f64, Vector)>;

impl TickMovers {
    /// The movers at fleet time `t`: the robots of `inputs` as their states of `peer_lag`
    /// seconds before say (a robot answers a tick with its state at it, so the states of the
    /// tick before are the ones every process has; radii and goals from `fleet`), moved on to
    /// `t`, and the tracks when at most `stale_after` seconds old. `lookahead` is the horizon
    /// over which a query must find what can come near (a track's speed times it widens its
    /// reach).
    pub fn at(
        t: f64,
        peer_lag: f64,
        inputs: &Inputs,
        fleet: &FleetInfo<'_>,
        stale_after: f64,
        lookahead: f64,
    ) -> TickMovers {
        let robots: Vec<Peer> = inputs
            .peers_at(t - peer_lag)
            .map(|s| {
                let (radius, scenario_goal) = fleet
                    .get(s.robot.as_str())
                    .copied()
                    .unwrap_or((0.0, to_vector(s.position)));
                // Where it says it is going; the scenario's goal when it does not say.
                let goal = s.goal.map_or(scenario_goal, to_vector);
                let age = (t - s.stamp).max(0.0);
                let mover = peer(s, radius, age, stale_after);
                Peer {
                    id: s.robot.clone(),
                    to_goal: (goal - mover.position).length(),
                    mover,
                    mode: s.mode,
                    intent: s.intent.map(to_vector),
                }
            })
            .collect();
        // In the order of the robots' ids (`peers_at`), however they are spread over processes.
        let fresh = inputs.fresh_at(t, stale_after);
        let tracks = match inputs.tracks_of(t) {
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
                .collect::<Vec<Mover>>(),
            _ => Vec::new(),
        };
        let robot_grid = Grid::new(robots.iter().map(|p| &p.mover), 0.0);
        let on_robots = tracks
            .iter()
            .map(|m| {
                let mut on = robot_grid.near(m.position, SAME_AS_ROBOT);
                on.retain(|&i| {
                    let r = &robots[i as usize].mover;
                    (r.position - m.position).length() <= r.radius + SAME_AS_ROBOT
                });
                on
            })
            .collect();
        let track_grid = Grid::new(tracks.iter(), lookahead);
        TickMovers {
            robots,
            tracks,
            on_robots,
            fresh,
            robot_grid,
            track_grid,
            lookahead,
        }
    }

    /// What robot `id` at `position` looks at: the tracks that may come within `reach` of
    /// it over the lookahead (at their speed), but those on top of a robot within its
    /// [`interest`] (that robot, seen by a sensor), and the other robots within `reach`
    /// (centre to boundary), both in a deterministic order.
    pub fn around(&self, id: &str, position: Vector, reach: f64) -> Around {
        let interest = interest(reach);
        let is_robot = |i: usize| {
            self.on_robots[i].iter().any(|&j| {
                let r = &self.robots[j as usize].mover;
                (r.position - position).length() - r.radius <= interest
            })
        };
        let tracks = self
            .track_grid
            .near(position, reach)
            .into_iter()
            .filter(|&i| {
                let m = &self.tracks[i as usize];
                (m.position - position).length() - m.radius
                    <= reach + m.velocity.length() * self.lookahead
                    && !is_robot(i as usize)
            })
            .map(|i| self.tracks[i as usize])
            .collect();
        let robots = self
            .robot_grid
            .near(position, reach)
            .into_iter()
            .map(|i| &self.robots[i as usize])
            .filter(|p| {
                p.id != id && (p.mover.position - position).length() - p.mover.radius <= reach
            })
            .cloned()
            .collect();
        Around { tracks, robots }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inputs::Input;
    use proto::msg::{PROTOCOL_VERSION, RobotState, Track, TrackBatch};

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
            intent: None,
            // Where it says it is going now (a waypoint), not the scenario's goal.
            goal: Some([10.5, 5.0]),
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
        // r1, of this agent or another: at (0, 0) at 1.5, going +y at 1.
        inputs.take(Input::Peer(RobotState {
            velocity: [0.0, 1.0],
            ..RobotState::at("r1", 1.0, [0.0, -0.5])
        }));
        inputs
    }

    fn fleet() -> FleetInfo<'static> {
        HashMap::from([
            ("r1", (0.5, Vector::new(0.0, 10.0))),
            ("r2", (1.0, Vector::new(30.5, 0.0))),
        ])
    }

    #[test]
    fn peers_and_tracks_are_moved_to_the_tick_and_robots_are_not_tracks_nor_far_from_their_goals() {
        let m = TickMovers::at(1.5, 0.0, &inputs(), &fleet(), 0.5, 3.0);
        assert!(m.fresh);
        let ids: Vec<&str> = m.robots.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(ids, ["r1", "r2"], "in id order");
        assert_eq!(m.robots[1].mover.position, Vector::new(10.5, 0.0));
        assert_eq!(m.robots[1].mover.radius, 1.0);
        assert_eq!(m.robots[1].to_goal, 5.0, "to where its state says it goes");
        assert_eq!(
            m.robots[0].to_goal, 10.0,
            "its state does not say: the scenario's goal"
        );
        let r1 = m.around("r1", Vector::new(0.0, 0.0), 30.0);
        assert_eq!(
            (r1.tracks.len(), r1.robots.len()),
            (1, 1),
            "the track and r2: the track on r2 is r2"
        );
        assert_eq!(r1.tracks[0].position, Vector::new(0.0, 19.0));
        assert_eq!(r1.robots[0].id, "r2");
        // From (-30, 0), looking 38 around: r2 is 39.5 away, beyond r1's interest (and its
        // reach), so the track on top of it, which may come within reach in the lookahead, is
        // a track like any other.
        let beyond = m.around("r1", Vector::new(-30.0, 0.0), 38.0);
        assert!(beyond.robots.is_empty());
        let at: Vec<Vector> = beyond.tracks.iter().map(|t| t.position).collect();
        assert_eq!(at, [Vector::new(11.5, 0.5), Vector::new(0.0, 19.0)]);
    }

    #[test]
    fn a_robot_sees_only_what_is_within_its_reach() {
        let m = TickMovers::at(1.5, 0.0, &inputs(), &fleet(), 0.5, 5.0);
        // r2 is 10.5 away (9.5 to its boundary), the track 19 away (17 to its boundary)
        // moving at 2 towards r1: 10 more in the 5 s lookahead.
        let near = m.around("r1", Vector::new(0.0, 0.0), 9.0);
        assert!(near.robots.is_empty(), "r2 is out of reach");
        assert_eq!(
            near.tracks.len(),
            1,
            "the track comes within reach in the lookahead"
        );
        let far = m.around("r1", Vector::new(-200.0, 0.0), 9.0);
        assert!(far.robots.is_empty() && far.tracks.is_empty());
    }

    #[test]
    fn the_grid_finds_the_same_as_a_scan() {
        let movers: Vec<Mover> = (0..200)
            .map(|i| {
                let a = i as f64 * 0.37;
                Mover {
                    position: Vector::new(a.cos() * (i as f64), a.sin() * (i as f64)),
                    velocity: Vector::ZERO,
                    radius: 0.5 + (i % 3) as f64,
                }
            })
            .collect();
        let grid = Grid::new(movers.iter(), 0.0);
        for q in [
            Vector::new(0.0, 0.0),
            Vector::new(50.0, -30.0),
            Vector::new(-150.0, 90.0),
        ] {
            for reach in [5.0, 20.0, 60.0] {
                let found: Vec<u32> = grid
                    .near(q, reach)
                    .into_iter()
                    .filter(|&i| {
                        let m = &movers[i as usize];
                        (m.position - q).length() - m.radius <= reach
                    })
                    .collect();
                let scan: Vec<u32> = (0..movers.len() as u32)
                    .filter(|&i| {
                        let m = &movers[i as usize];
                        (m.position - q).length() - m.radius <= reach
                    })
                    .collect();
                assert_eq!(found, scan, "at {q:?} within {reach}");
            }
        }
    }

    #[test]
    fn stale_tracks_are_no_movers() {
        let m = TickMovers::at(1.6, 0.0, &inputs(), &fleet(), 0.5, 3.0);
        assert!(!m.fresh);
        assert!(m.tracks.is_empty());
        assert_eq!(m.robots.len(), 2, "robots still are");
    }

    #[test]
    fn a_peer_heard_of_no_more_stands_still_where_it_may_have_stopped() {
        // r2's state is of t = 1.0, at (10, 0) going +x at 1; stale after 0.5.
        let fresh = TickMovers::at(1.4, 0.0, &inputs(), &fleet(), 0.5, 3.0);
        assert_eq!(fresh.robots[1].mover.velocity, Vector::new(1.0, 0.0));
        for t in [1.6, 5.0, 100.0] {
            let m = TickMovers::at(t, 0.0, &inputs(), &fleet(), 0.5, 3.0);
            let r2 = m.robots[1].mover;
            assert_eq!(r2.velocity, Vector::ZERO, "at {t}");
            // The disc covers every place from the last state to 0.5 s on: x in [10, 10.5].
            assert_eq!(r2.position, Vector::new(10.25, 0.0));
            assert_eq!(r2.radius, 1.25);
        }
    }
}
