//! A robot's goal given at run time, and where it is: the places it has left to visit, the
//! paths of the legs planned when the goal was accepted, and its [`GoalStatus`]. No I/O: the
//! agent's service ([`crate::goals`]) checks and plans a goal, hands it over here, and drives
//! the robot to the place this says is next.
//!
//! A goal is a list of places (the waypoints, then the goal): the robot's [`Driver`] goes for
//! the first; when it arrives there, it goes on along the next leg's path, and when it has
//! arrived at the last the goal has succeeded. A new goal replaces the current one (it is
//! canceled, "replaced by ..."), as Nav2's navigator does; a cancel makes the robot hold
//! where it is. A goal whose robot has gained less than [`PROGRESS`] along its way in
//! [`ABORT_AFTER`] seconds of fleet time is aborted, so that whoever sent it (a dispatcher)
//! can give the work to another robot.

use std::collections::VecDeque;

use proto::Point;
use proto::mission::{GoalState, GoalStatus};
use proto::msg::{PROTOCOL_VERSION, Plan};

use crate::driver::Driver;

/// Seconds of fleet time without [`PROGRESS`] after which a goal is aborted.
pub const ABORT_AFTER: f64 = 120.0;

/// How much of its way a robot must gain to make progress on a goal.
pub const PROGRESS: f64 = 0.5;

/// One leg still to go: its end, and its path when it was planned at acceptance (from the
/// end of the leg before).
#[derive(Clone, Debug)]
pub struct Leg {
    /// Where the leg ends.
    pub to: Point,
    /// Its path, if planned.
    pub plan: Option<Plan>,
}

/// What the robot does next, after a tick.
#[derive(Clone, Debug, PartialEq)]
pub enum Next {
    /// Goes on as it is.
    Same,
    /// Arrived at a waypoint: goes for `to`, along `plan` when there is one (else the agent
    /// plans the leg).
    Leg {
        /// The next place.
        to: Point,
        /// Its path, planned at acceptance.
        plan: Option<Box<Plan>>,
    },
}

/// A robot's goal and its status.
#[derive(Clone, Debug)]
pub struct Mission {
    robot: String,
    id: Option<String>,
    state: GoalState,
    reason: Option<String>,
    /// The place the driver goes for now (the current leg's end).
    current: Option<Point>,
    /// The legs after the current one.
    legs: VecDeque<Leg>,
    /// Ids made so far.
    made: u64,
    /// Whether the status changed since it was last published.
    changed: bool,
    /// Progress: `(since, best)`, the least way left seen and since when.
    progress: Option<(f64, f64)>,
}

impl Mission {
    /// The mission of `robot`, with the scenario's goal when it has one (id `<robot>-g0`,
    /// executing from the start), else none (idle, waiting at its start).
    pub fn new(robot: &str, scenario_goal: Option<Point>) -> Mission {
        let mut m = Mission {
            robot: robot.to_owned(),
            id: None,
            state: GoalState::Idle,
            reason: None,
            current: None,
            legs: VecDeque::new(),
            made: 0,
            changed: true,
            progress: None,
        };
        if let Some(goal) = scenario_goal {
            m.id = Some(format!("{robot}-g0"));
            m.state = GoalState::Executing;
            m.current = Some(goal);
        }
        m
    }

    /// Goes on from `status`, the last one published before the agent was restarted: an
    /// open goal stays open (its later legs are planned when they come), a finished one is
    /// remembered.
    pub fn resume(&mut self, status: &GoalStatus) {
        self.id.clone_from(&status.id);
        self.state = status.state;
        self.reason.clone_from(&status.reason);
        self.changed = true;
        self.legs.clear();
        self.current = None;
        if status.state.is_final() {
            return;
        }
        let mut places: VecDeque<Point> = status.waypoints.iter().copied().collect();
        places.extend(status.goal);
        self.current = places.pop_front();
        self.legs = places
            .into_iter()
            .map(|to| Leg { to, plan: None })
            .collect();
        if self.current.is_none() {
            self.state = GoalState::Idle;
        }
    }

    /// The goal's id; `None` when none was ever given.
    pub fn id(&self) -> Option<&str> {
        self.id.as_deref()
    }

    /// The place the robot goes for now, while the goal is open.
    pub fn current(&self) -> Option<Point> {
        self.current
    }

    /// Where the goal is.
    pub fn state(&self) -> GoalState {
        self.state
    }

    /// The id a goal gets when its client gave none: `<robot>-g<n>`, `n` counting the goals
    /// this agent made ids for, with the fleet time `t` in milliseconds so that a restarted
    /// agent does not give an id twice.
    pub fn make_id(&mut self, t: f64) -> String {
        self.made += 1;
        format!(
            "{}-g{}-{}",
            self.robot,
            (t.max(0.0) * 1000.0).round() as u64,
            self.made
        )
    }

    /// Takes a goal `id` whose first place is `first` and whose later legs are `legs`
    /// (planned): the current goal, if open, is canceled as replaced. Returns the id it
    /// replaced.
    pub fn accept(&mut self, id: String, first: Point, legs: Vec<Leg>, t: f64) -> Option<String> {
        let replaced = (!self.state.is_final()).then(|| self.id.clone()).flatten();
        self.id = Some(id);
        self.state = GoalState::Accepted;
        self.reason = replaced.as_ref().map(|r| format!("replaces {r}"));
        self.current = Some(first);
        self.legs = legs.into();
        self.changed = true;
        self.progress = Some((t, f64::INFINITY));
        replaced
    }

    /// Cancels the current goal if it is open (and `id`, when given, is its id): whether it
    /// did. The robot is to hold where it is.
    pub fn cancel(&mut self, id: Option<&str>, reason: &str) -> bool {
        if self.state.is_final() || id.is_some_and(|i| Some(i) != self.id.as_deref()) {
            return false;
        }
        self.finish(GoalState::Canceled, Some(reason.to_owned()));
        true
    }

    /// Aborts the current goal (open) with `reason`.
    pub fn abort(&mut self, reason: String) {
        if !self.state.is_final() {
            self.finish(GoalState::Aborted, Some(reason));
        }
    }

    fn finish(&mut self, state: GoalState, reason: Option<String>) {
        self.state = state;
        self.reason = reason;
        self.current = None;
        self.legs.clear();
        self.changed = true;
        self.progress = None;
    }

    /// After the robot's tick at fleet time `t`: the next leg when it arrived at a waypoint,
    /// success when it arrived at the goal, an abort when it made no progress for
    /// [`ABORT_AFTER`] seconds.
    pub fn after_tick(&mut self, driver: &Driver, t: f64) -> Next {
        if self.state.is_final() {
            return Next::Same;
        }
        if self.state == GoalState::Accepted {
            self.state = GoalState::Executing;
            self.changed = true;
        }
        if driver.arrived() {
            return match self.legs.pop_front() {
                Some(leg) => {
                    self.current = Some(leg.to);
                    self.progress = Some((t, f64::INFINITY));
                    self.changed = true;
                    Next::Leg {
                        to: leg.to,
                        plan: leg.plan.map(Box::new),
                    }
                }
                None => {
                    self.finish(GoalState::Succeeded, None);
                    Next::Same
                }
            };
        }
        let left = self.distance_remaining(driver);
        match self.progress {
            Some((_, best)) if left < best - PROGRESS => self.progress = Some((t, left)),
            Some((since, _)) if t - since >= ABORT_AFTER => {
                self.abort(format!(
                    "no progress for {ABORT_AFTER} s ({left:.1} left along the way)"
                ));
            }
            Some(_) => {}
            None => self.progress = Some((t, left)),
        }
        Next::Same
    }

    /// The way left: along the driver's path, then the legs after it.
    pub fn distance_remaining(&self, driver: &Driver) -> f64 {
        if self.state.is_final() {
            return 0.0;
        }
        let mut from = self
            .current
            .unwrap_or([driver.position().x, driver.position().y]);
        let mut left = driver.distance_remaining();
        for leg in &self.legs {
            left += match &leg.plan {
                Some(p) => p.length,
                None => (leg.to[0] - from[0]).hypot(leg.to[1] - from[1]),
            };
            from = leg.to;
        }
        left
    }

    /// Whether the status changed since [`Mission::published`].
    pub fn changed(&self) -> bool {
        self.changed
    }

    /// Notes that the status was published.
    pub fn published(&mut self) {
        self.changed = false;
    }

    /// The status at fleet time `t`, of a robot that `driver` drives.
    pub fn status(&self, driver: &Driver, t: f64) -> GoalStatus {
        let left = self.distance_remaining(driver);
        let time = left / driver.speed().max(1e-9);
        let goal = self.legs.back().map(|l| l.to).or(self.current).or_else(|| {
            // A finished goal: where it was (the driver's goal).
            self.id.as_ref().map(|_| [driver.goal().x, driver.goal().y])
        });
        let mut waypoints: Vec<Point> = self.current.into_iter().collect();
        waypoints.extend(self.legs.iter().map(|l| l.to));
        waypoints.pop();
        let p = driver.position();
        GoalStatus {
            version: PROTOCOL_VERSION,
            robot: self.robot.clone(),
            stamp: t,
            id: self.id.clone(),
            state: self.state,
            reason: self.reason.clone(),
            goal,
            waypoints,
            distance_remaining: left,
            time_remaining: time,
            eta: t + time,
            position: [p.x, p.y],
            mode: driver.mode(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::driver::DriverSettings;
    use proto::Scenario;

    fn driver() -> Driver {
        let s = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"r\"\nstart = [10.0, 10.0]\nspeed = 2.0\nradius = 0.5\n",
            "t.toml",
        )
        .expect("valid");
        let mut d = Driver::new(&s.robots[0], &s, DriverSettings::default());
        d.set_path(&[[10.0, 10.0]], None);
        d
    }

    #[test]
    fn a_robot_without_a_goal_is_idle_and_a_new_goal_replaces_the_open_one() {
        let d = driver();
        let mut m = Mission::new("r", None);
        assert_eq!(m.status(&d, 0.0).state, GoalState::Idle);
        assert_eq!(m.status(&d, 0.0).goal, None);
        let a = m.make_id(1.0);
        assert_eq!(m.accept(a.clone(), [20.0, 10.0], vec![], 1.0), None);
        let b = m.make_id(1.0);
        assert_ne!(a, b);
        assert_eq!(m.accept(b, [30.0, 10.0], vec![], 1.0), Some(a));
        assert!(
            !m.cancel(Some("nope"), "asked"),
            "another goal's id cancels nothing"
        );
        assert!(m.cancel(None, "asked"));
        assert_eq!(m.state(), GoalState::Canceled);
        assert!(!m.cancel(None, "again"), "nothing open to cancel");
    }

    #[test]
    fn waypoints_are_legs_and_the_last_one_succeeds() {
        let mut d = driver();
        let mut m = Mission::new("r", None);
        let legs = vec![
            Leg {
                to: [10.0, 20.0],
                plan: None,
            },
            Leg {
                to: [20.0, 20.0],
                plan: None,
            },
        ];
        m.accept("x".into(), [10.0, 10.0], legs, 0.0);
        let s = m.status(&d, 0.0);
        assert_eq!(s.goal, Some([20.0, 20.0]));
        assert_eq!(s.waypoints, vec![[10.0, 10.0], [10.0, 20.0]]);
        assert!((s.distance_remaining - 20.0).abs() < 1e-9, "{s:?}");
        // The driver is at its first place: it arrives there and the next leg starts.
        let around = crate::movers::Around::default();
        d.step(0.0, 0.1, &around, true);
        assert!(d.arrived());
        assert_eq!(
            m.after_tick(&d, 0.1),
            Next::Leg {
                to: [10.0, 20.0],
                plan: None
            }
        );
        assert_eq!(m.state(), GoalState::Executing);
        m.after_tick(&d, 0.2);
        assert_eq!(m.after_tick(&d, 0.3), Next::Same);
        assert_eq!(m.state(), GoalState::Succeeded);
    }

    #[test]
    fn a_goal_without_progress_is_aborted() {
        let mut d = driver();
        d.set_goal([50.0, 10.0]);
        d.set_path(&[[10.0, 10.0], [50.0, 10.0]], None);
        let mut m = Mission::new("r", None);
        m.accept("x".into(), [50.0, 10.0], vec![], 0.0);
        m.after_tick(&d, 0.0);
        m.after_tick(&d, 1.0);
        assert_eq!(m.state(), GoalState::Executing);
        m.after_tick(&d, 1.0 + ABORT_AFTER);
        assert_eq!(m.state(), GoalState::Aborted);
        assert!(
            m.status(&d, 200.0)
                .reason
                .is_some_and(|r| r.contains("no progress"))
        );
    }

    #[test]
    fn a_restarted_agent_goes_on_with_the_open_goal() {
        let d = driver();
        let mut m = Mission::new("r", None);
        m.accept(
            "x".into(),
            [10.0, 20.0],
            vec![Leg {
                to: [30.0, 30.0],
                plan: None,
            }],
            0.0,
        );
        let status = m.status(&d, 5.0);
        let mut again = Mission::new("r", None);
        again.resume(&status);
        assert_eq!(again.id(), Some("x"));
        assert_eq!(again.status(&d, 5.0).goal, Some([30.0, 30.0]));
        assert_eq!(again.status(&d, 5.0).waypoints, vec![[10.0, 20.0]]);
    }
}
