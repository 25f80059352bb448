//! Who can come near this agent's robots: the peers' speed bounds, where each hosted robot
//! looks in a tick (for the barrier, [`crate::inputs::Barrier::look_at`]), and how much wider
//! the state board's reader takes states in ([`transport::StateInterest`]).

use proto::scenario::Scenario;

use crate::driver::{Driver, DriverSettings, reach_of};
use crate::inputs::{Look, PeerBound};
use crate::movers::interest;

/// How much faster than its cruise speed a robot is taken to go at most, and by how much more
/// (m/s), where the barrier decides whether it can come near (a base overshoots a command, a
/// measured speed is noisy).
const SPEED_BOUND: (f64, f64) = (1.5, 0.5);

/// Seconds of its cruise speed a robot of this agent is taken to move, beyond a tick, between
/// where it was at the tick before and where it looks from at the tick (its base's latency,
/// its pose's correction).
const LOOK_SLACK: f64 = 1.0;

/// The bounds of the robots `peers` (see [`PeerBound`]), with how far each looks when its
/// agent drives it with `settings`.
pub fn bounds_of(
    scenario: &Scenario,
    peers: &[String],
    settings: &DriverSettings,
) -> Vec<PeerBound> {
    let step = scenario.clock.step;
    let window = scenario.morphin.window_radius;
    peers
        .iter()
        .map(|id| {
            scenario.robot(id).map_or(
                PeerBound {
                    radius: 0.0,
                    speed: f64::INFINITY,
                    look: 0.0,
                },
                |r| PeerBound {
                    radius: r.radius,
                    speed: r.speed * SPEED_BOUND.0 + SPEED_BOUND.1,
                    look: look_radius(reach_of(window, r.radius, r.speed, settings), r.speed, step),
                },
            )
        })
        .collect()
}

/// How far a robot that reaches `reach` at cruise `speed` looks in a tick of `step`.
fn look_radius(reach: f64, speed: f64, step: f64) -> f64 {
    interest(reach) + speed * (step + LOOK_SLACK) + 0.5
}

/// Where hosted robot `d` looks in the tick after one of `step` (see [`Look`]): its
/// [`crate::movers::interest`] around where it was at the tick before, widened by what it may
/// move until then.
pub fn look_of(d: &Driver, step: f64) -> Look {
    let p = d.position();
    Look {
        centre: [p.x, p.y],
        radius: look_radius(d.reach(), d.speed(), step),
    }
}

/// Seconds of fleet time between two states of a robot far from every robot of this agent
/// that the agent takes from the board (it skips the others; see [`StateInterest`]).
pub const BOARD_EVERY: f64 = 1.0;

/// How much wider than where this agent's robots look it takes the board's states in, so that
/// every state the barrier may wait for is taken. What the barrier knows of a peer far away
/// may be [`BOARD_EVERY`] (and two ticks) old: from that state to the one the reader skips,
/// and on to the tick, a peer (`bounds`) moves at most its speed bound, twice over; its body
/// reaches its radius beyond its centre; two metres spare cover the robots here moving
/// between the look the reader skipped by (a tick or two before) and the barrier's.
pub fn board_margin(bounds: &[PeerBound], step: f64) -> f64 {
    let (speed, radius) = bounds.iter().fold((0.0_f64, 0.0_f64), |(v, r), b| {
        (v.max(b.speed), r.max(b.radius))
    });
    2.0 * speed * (BOARD_EVERY + 2.0 * step) + radius + 2.0
}

/// The farthest a peer (`bounds`) looks: the barrier may wait for a peer by as much farther
/// than this agent's shortest look as that goes beyond it, since nearness is judged alike
/// from both sides, and the board's reader takes its states in that much wider too.
pub fn widest_look(bounds: &[PeerBound]) -> f64 {
    bounds.iter().map(|b| b.look).fold(0.0_f64, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::inputs::{Barrier, Input, Inputs};
    use proto::msg::RobotState;
    use proto::settings::Sensors;
    use transport::Liveliness;

    /// A state the board's reader skips is never one the barrier waits for: whatever the age
    /// of what the barrier knows of the peer (up to [`BOARD_EVERY`] and two ticks), however
    /// far, for a peer going straight at the robot or away from it at its bound, and for a
    /// robot that moved half a metre away from where the reader's disc was.
    #[test]
    fn the_barrier_never_waits_for_a_state_the_board_skips() {
        let step = 0.1;
        // The peer looks farther than the robot: the barrier waits for it from farther.
        let bound = PeerBound {
            radius: 0.5,
            speed: 2.0,
            look: 20.0,
        };
        let look = Look {
            centre: [0.0, 0.0],
            radius: 12.0,
        };
        let margin = board_margin(&[bound], step) + (widest_look(&[bound]) - look.radius).max(0.0);
        let t = 10.0;
        let tp = t - step;
        let mut checked = 0;
        for age_ticks in 0..=(BOARD_EVERY / step) as i32 + 1 {
            let stamp = tp - f64::from(age_ticks) * step;
            for (k, away) in (0..400).flat_map(|k| [(k, -1.0), (k, 1.0)]) {
                let known = f64::from(k) * 0.25;
                // The skipped state at tp, where the peer got to at its bound; the reader
                // looked from half a metre farther away.
                let skipped = known + away * bound.speed * (tp - stamp);
                let reader_skips = skipped.abs() + 0.5 > look.radius + margin;
                let mut barrier = Barrier::new(vec!["p".into()], &Sensors::default())
                    .with_odometry(step, Vec::new())
                    .with_bounds(vec![bound]);
                barrier.follow_agents(Liveliness::Up("p".into()));
                barrier.look_at(vec![look]);
                let mut inputs = Inputs::default();
                inputs.take(Input::Peer(RobotState {
                    velocity: [away * bound.speed, 0.0],
                    ..RobotState::at("p", stamp, [known, 0.0])
                }));
                barrier.begin(t, &inputs);
                let waits = !barrier.missing(t, &inputs).peers.is_empty();
                assert!(
                    !(reader_skips && waits),
                    "known {known} at {stamp}: skipped at {skipped}, yet waited for"
                );
                checked += usize::from(reader_skips);
            }
        }
        assert!(checked > 1000, "{checked}");
    }
}
