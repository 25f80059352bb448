//! The agent's half of the plan call: a path for a robot from where it is, waiting for the
//! planner's liveliness token and retrying with backoff while the planner is not up, not
//! reachable or overloaded; and the obstacles of a replan.

use std::time::Duration;

use proto::keys::Role;
use proto::msg::{ErrorCode, Plan, PlanRequest};
use proto::{Obstacle, Scenario};
use tokio::time::Instant;
use tokio_util::sync::CancellationToken;
use tracing::debug;
use transport::{Bus, PlanCallError};

use crate::AgentError;
use crate::driver::Driver;
use crate::morphin::Mover;

/// The first wait before a retry; it doubles up to [`MAX_BACKOFF`].
const FIRST_BACKOFF: Duration = Duration::from_millis(100);

/// The longest wait between retries.
const MAX_BACKOFF: Duration = Duration::from_secs(2);

/// Asks the planner service for paths.
#[derive(Debug)]
pub struct PlanClient<'a> {
    bus: &'a Bus,
    /// How long one request may take.
    timeout: Duration,
    shutdown: &'a CancellationToken,
}

impl<'a> PlanClient<'a> {
    /// A client on `bus` whose requests take at most `timeout` each; it gives up on
    /// `shutdown`.
    pub fn new(bus: &'a Bus, timeout: Duration, shutdown: &'a CancellationToken) -> Self {
        PlanClient {
            bus,
            timeout,
            shutdown,
        }
    }

    /// A path for `driver` from where it is to its goal, on the map `around` says, retrying
    /// for at most `patience`; `None` on shutdown.
    ///
    /// # Errors
    /// [`AgentError::NoPath`] when no planner answered within `patience`,
    /// [`AgentError::Refused`] when the planner refused the mission for good.
    pub async fn plan(
        &self,
        driver: &Driver,
        around: Around,
        patience: Duration,
    ) -> Result<Option<Plan>, AgentError> {
        let p = driver.position();
        let g = driver.goal();
        self.plan_leg(driver, [p.x, p.y], [g.x, g.y], around, patience)
            .await
    }

    /// [`PlanClient::plan`] of a path for `driver`'s robot from `from` to `to`.
    ///
    /// # Errors
    /// As [`PlanClient::plan`].
    pub async fn plan_leg(
        &self,
        driver: &Driver,
        from: proto::Point,
        to: proto::Point,
        around: Around,
        patience: Duration,
    ) -> Result<Option<Plan>, AgentError> {
        let mut request = PlanRequest::new(driver.id(), from, to);
        request.radius = Some(driver.radius());
        request.clearance = Some(driver.clearance());
        match around {
            Around::ServiceMap => {}
            Around::Instead(obstacles) => request.obstacles = Some(obstacles),
            Around::Besides(extra) => request.extra_obstacles = Some(extra),
        }
        let until = Instant::now() + patience;
        let mut backoff = FIRST_BACKOFF;
        loop {
            if self.shutdown.is_cancelled() {
                return Ok(None);
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(AgentError::NoPath {
                    robot: driver.id().to_owned(),
                    patience,
                });
            }
            let result = tokio::select! {
                _ = self.shutdown.cancelled() => return Ok(None),
                r = self.attempt(&request, left) => r,
            };
            match result {
                Ok(plan) => return Ok(Some(plan)),
                Err(AgentError::Refused { code, .. })
                    if matches!(
                        code,
                        ErrorCode::Overloaded | ErrorCode::Internal | ErrorCode::DeadlineExceeded
                    ) =>
                {
                    // A deadline passed on a loaded planner may be met on a quieter one.
                    debug!(robot = driver.id(), %code, "planner busy; retrying");
                }
                Err(AgentError::Transport(e)) => {
                    debug!(robot = driver.id(), error = %e, "planner not reachable; retrying");
                }
                Err(e) => return Err(e),
            }
            tokio::select! {
                _ = self.shutdown.cancelled() => return Ok(None),
                _ = tokio::time::sleep(backoff.min(left)) => {}
            }
            backoff = (backoff * 2).min(MAX_BACKOFF);
        }
    }

    /// One request, once a planner is alive, within `left`.
    async fn attempt(&self, request: &PlanRequest, left: Duration) -> Result<Plan, AgentError> {
        self.bus.wait_for(Role::Planner, left).await?;
        self.bus
            .request_plan(request, self.timeout.min(left))
            .await
            .map_err(|e| match e {
                PlanCallError::Transport(t) => AgentError::Transport(t),
                PlanCallError::Rejected(r) => AgentError::Refused {
                    robot: request.robot.clone(),
                    code: r.error,
                    message: r.message,
                },
            })
    }
}

/// The map a path is planned on.
#[derive(Clone, Debug, PartialEq)]
pub enum Around {
    /// The service's map.
    ServiceMap,
    /// These obstacles instead.
    Instead(Vec<Obstacle>),
    /// The service's map and these obstacles.
    Besides(Vec<Obstacle>),
}

/// How far outside an arrived robot's disc in a replan the robot's own disc stays.
const START_ROOM: f64 = 0.05;

/// The static map plus a disc around each mover near the robot and around each robot that has
/// arrived near it (`arrived`: it stays, and makes no way), so that a new path goes round what
/// blocks it. A mover's disc is its radius and half of d_c, an arrived robot's its radius and
/// the gap ORCA keeps from it ([`Driver::standing_gap`] and the robot's tracking error),
/// shrunk when the robot is closer (never below its body). Discs that would swallow the
/// robot's position or goal are left out.
/// With a `[map]` (thousands of cell rectangles) only the discs travel, beside the service's
/// map; otherwise the scenario's obstacles travel with them.
pub fn replan_obstacles(
    scenario: &Scenario,
    driver: &Driver,
    movers: &[Mover],
    arrived: &[Mover],
) -> Around {
    let mut obstacles = if scenario.map.is_some() {
        Vec::new()
    } else {
        scenario.obstacles.clone()
    };
    let d_c = scenario.morphin.collision_distance;
    // The gap ORCA keeps from an arrived robot's boundary.
    let gap = driver.standing_gap() + driver.tracking_error(scenario.clock.step);
    // A mover's disc is left out with half a metre to spare (it moves); an arrived robot's
    // only when the robot or its goal is inside it.
    let discs = movers
        .iter()
        .map(|m| (m, m.radius + d_c * 0.5, 0.5, false))
        .chain(arrived.iter().map(|m| (m, m.radius + gap, 0.0, true)));
    for (m, radius, spare, standing) in discs {
        let from_robot = (m.position - driver.position()).length();
        // The robot stands at the edge of the gap ORCA keeps (a hair inside or outside it):
        // an arrived robot's disc shrinks to leave the robot outside it, down to its body.
        let radius = if standing {
            radius.min(from_robot - driver.radius() - START_ROOM)
        } else {
            radius
        };
        let keep_clear = radius + driver.radius() + spare;
        if (standing && radius < m.radius)
            || from_robot <= keep_clear
            || (m.position - driver.goal()).length() <= keep_clear
            || from_robot > scenario.morphin.window_radius * 2.0
        {
            continue;
        }
        obstacles.push(Obstacle::Circle {
            center: [m.position.x, m.position.y],
            radius,
        });
    }
    if scenario.map.is_some() {
        Around::Besides(obstacles)
    } else {
        Around::Instead(obstacles)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::driver::DriverSettings;
    use map::Vector;

    #[test]
    fn a_replan_adds_the_movers_and_arrived_robots_near_the_robot_but_none_on_it_or_its_goal() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[robots]]\nid = \"r1\"\nstart = [10.0, 10.0]\ngoal = [100.0, 10.0]\n",
            "t.toml",
        )
        .expect("valid");
        let driver = Driver::new(&scenario.robots[0], &scenario, DriverSettings::default());
        let mover = |x: f64, y: f64| Mover {
            position: Vector::new(x, y),
            velocity: Vector::ZERO,
            radius: 1.0,
        };
        let movers = [
            mover(20.0, 10.0),  // ahead: becomes a disc of 1 + d_c / 2
            mover(11.0, 10.0),  // on the robot
            mover(99.0, 10.0),  // on the goal
            mover(10.0, 100.0), // far away
        ];
        // A robot that arrived ahead: a disc of its radius and the separation.
        let arrived = [Mover {
            radius: 0.5,
            ..mover(25.0, 14.0)
        }];
        let obstacles = replan_obstacles(&scenario, &driver, &movers, &arrived);
        assert_eq!(
            obstacles,
            Around::Instead(vec![
                Obstacle::Circle {
                    center: [20.0, 10.0],
                    radius: 3.5,
                },
                Obstacle::Circle {
                    center: [25.0, 14.0],
                    radius: 0.5 + driver.standing_gap() + driver.tracking_error(0.1),
                }
            ])
        );
    }

    #[test]
    fn an_arrived_robot_at_the_edge_of_the_gap_shrinks_to_leave_the_robot_outside() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 200.0, 200.0]\n\
             [[robots]]\nid = \"r1\"\nstart = [10.0, 10.0]\ngoal = [100.0, 10.0]\nradius = 0.3\n",
            "t.toml",
        )
        .expect("valid");
        let driver = Driver::new(&scenario.robots[0], &scenario, DriverSettings::default());
        let full = 0.3 + driver.standing_gap() + driver.tracking_error(0.1);
        let standing = |x: f64| Mover {
            position: Vector::new(x, 10.0),
            velocity: Vector::ZERO,
            radius: 0.3,
        };
        // Where ORCA leaves it, a hair inside the gap; and one closer than two bodies and the
        // room, which the replan cannot leave the robot outside of.
        let edge = 10.0 + full + 0.3 - 1e-3;
        let arrived = [standing(edge), standing(10.0 + 0.6 + START_ROOM * 0.5)];
        let Around::Instead(obstacles) = replan_obstacles(&scenario, &driver, &[], &arrived) else {
            panic!("no map");
        };
        assert_eq!(
            obstacles,
            vec![Obstacle::Circle {
                center: [edge, 10.0],
                radius: edge - 10.0 - 0.3 - START_ROOM,
            }]
        );
    }

    #[test]
    fn on_a_map_a_replan_sends_only_the_movers_beside_the_services_map() {
        let map = concat!(env!("CARGO_MANIFEST_DIR"), "/../maps/depot.yaml");
        let text = format!(
            "[map]\nimage = {map:?}\n[[robots]]\nid = \"r1\"\nstart = [2.0, 2.0]\n\
             goal = [10.0, 2.2]\nradius = 0.3\nspeed = 1.0\n"
        );
        let scenario = Scenario::from_toml(&text, "depot.toml").expect("valid");
        let driver = Driver::new(&scenario.robots[0], &scenario, DriverSettings::default());
        let mover = Mover {
            position: Vector::new(6.0, 2.1),
            velocity: Vector::ZERO,
            radius: 0.3,
        };
        match replan_obstacles(&scenario, &driver, &[mover], &[]) {
            Around::Besides(extra) => assert_eq!(extra.len(), 1, "{extra:?}"),
            other => panic!("{other:?}"),
        }
    }
}
