//! The tasks and what the dispatcher decides about them, with no I/O: a task is queued,
//! given to a robot, followed through the robot's goal status, and ends succeeded, canceled
//! or failed with a reason. [`Queue::assignments`] picks which free robot does which task.
//!
//! A task's goal on its robot has the id `<task>-a<attempt>`, so a status tells which
//! attempt it is about. A task goes back to the queue (attempt counted) when its robot's
//! goal aborts, is canceled or replaced by someone else, when its robot refuses it, or when
//! its robot's agent is gone for good; after [`MAX_ATTEMPTS`] attempts, or when every robot
//! allowed to do it has refused it as unreachable, it fails with the reason.
//!
//! # Assignment
//! The free robots are those whose agent is alive, whose goal is over (or that never had
//! one) and that hold no task. The queued tasks are taken by priority (higher first), then
//! age; of those, as many as there are free robots (skipping tasks that no free robot may
//! do) go through Kuhn–Munkres (`pathfinding`'s) on the negated way from each robot to each
//! task's first place ([`crate::ways`]), so that the sum of the ways is least. A pair with no
//! way is never assigned.

use std::collections::{BTreeMap, HashMap};

use pathfinding::prelude::{Matrix, kuhn_munkres};
use proto::Point;
use proto::mission::{GoalState, GoalStatus, TaskRequest, TaskState, TaskStatus};
use proto::msg::PROTOCOL_VERSION;
use serde::{Deserialize, Serialize};

/// Attempts after which a task fails.
pub const MAX_ATTEMPTS: u32 = 5;

/// How much farther than its way a robot whose goal for a task aborted counts for that
/// task's next attempt: a robot that got stuck on the way is the last choice, not excluded.
pub const AVOID_AFTER_ABORT: f64 = 1000.0;

/// A task as the dispatcher keeps it (and stores it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Its status, as published.
    pub status: TaskStatus,
    /// The robots that refused it as unreachable: not given it again.
    pub refused_by: Vec<String>,
    /// The robot whose goal for it was last aborted (stuck where it was): another free
    /// robot is preferred for the next attempt, as if [`AVOID_AFTER_ABORT`] farther.
    #[serde(default)]
    pub aborted_by: Option<String>,
    /// The stamp of the latest status of its robot that showed its goal (this attempt's).
    #[serde(default)]
    pub seen: Option<f64>,
    /// Its goal is on its way to the robot (the answer has not come): a status without it
    /// means nothing yet. Not stored: a dispatcher started again has nothing on its way.
    #[serde(skip)]
    pub sending: bool,
}

impl Task {
    /// The id of its goal on its robot for the current attempt.
    pub fn goal_id(&self) -> String {
        format!("{}-a{}", self.status.id, self.status.attempts)
    }

    /// Whether `robot` may do it.
    pub fn allows(&self, robot: &str) -> bool {
        (self.status.robots.is_empty() || self.status.robots.iter().any(|r| r == robot))
            && !self.refused_by.iter().any(|r| r == robot)
    }

    fn open(&self) -> bool {
        !self.status.state.is_final()
    }
}

/// What the dispatcher knows of a robot.
#[derive(Clone, Debug, PartialEq)]
pub struct Robot {
    /// Its latest goal status.
    pub status: Option<GoalStatus>,
    /// Whether its agent is alive.
    pub alive: bool,
}

/// Every task.
#[derive(Clone, Debug, Default)]
pub struct Queue {
    tasks: BTreeMap<u64, Task>,
    by_id: HashMap<String, u64>,
    next_seq: u64,
}

/// One decision of [`Queue::assignments`]: task `task` to robot `robot`, `way` away.
#[derive(Clone, Debug, PartialEq)]
pub struct Assignment {
    /// The task's id.
    pub task: String,
    /// The robot.
    pub robot: String,
    /// Its way to the task's first place.
    pub way: f64,
}

impl Queue {
    /// A queue holding `tasks` (as stored).
    pub fn with(tasks: Vec<Task>) -> Queue {
        let mut q = Queue::default();
        for t in tasks {
            q.next_seq = q.next_seq.max(t.status.seq);
            q.by_id.insert(t.status.id.clone(), t.status.seq);
            q.tasks.insert(t.status.seq, t);
        }
        q
    }

    /// Takes a new task (checked by the caller) at fleet time `t`; returns it, to be stored
    /// before it is acknowledged.
    pub fn submit(&mut self, request: &TaskRequest, t: f64) -> &Task {
        self.next_seq += 1;
        let seq = self.next_seq;
        let id = format!("t{seq}");
        let task = Task {
            status: TaskStatus {
                version: PROTOCOL_VERSION,
                id: id.clone(),
                client_id: request.id.clone(),
                state: TaskState::Queued,
                robot: None,
                reason: None,
                places: request.places.clone(),
                priority: request.priority,
                robots: request.robots.clone(),
                seq,
                submitted: t,
                assigned: None,
                finished: None,
                attempts: 0,
                planned_way: None,
            },
            refused_by: Vec::new(),
            aborted_by: None,
            seen: None,
            sending: false,
        };
        self.by_id.insert(id, seq);
        self.tasks.entry(seq).or_insert(task)
    }

    /// The task `id`.
    pub fn get(&self, id: &str) -> Option<&Task> {
        self.by_id.get(id).and_then(|s| self.tasks.get(s))
    }

    fn get_mut(&mut self, id: &str) -> Option<&mut Task> {
        let seq = *self.by_id.get(id)?;
        self.tasks.get_mut(&seq)
    }

    /// Every task, in the order they were accepted.
    pub fn all(&self) -> impl Iterator<Item = &Task> {
        self.tasks.values()
    }

    /// The open task robot `robot` holds.
    pub fn held_by(&self, robot: &str) -> Option<&Task> {
        self.tasks.values().find(|t| {
            t.open()
                && t.status.robot.as_deref() == Some(robot)
                && t.status.state != TaskState::Queued
        })
    }

    /// Cancels task `id` at `t`: the canceled task, and the robot and goal id to cancel when
    /// it was given to one; `None` for no such task. A task already over stays as it is.
    pub fn cancel(&mut self, id: &str, t: f64) -> Option<(Task, Option<(String, String)>)> {
        let task = self.get_mut(id)?;
        if task.status.state.is_final() {
            return Some((task.clone(), None));
        }
        let goal = match task.status.state {
            TaskState::Assigned | TaskState::Executing => {
                task.status.robot.clone().map(|r| (r, task.goal_id()))
            }
            _ => None,
        };
        task.status.state = TaskState::Canceled;
        task.status.reason = Some("canceled by a client".into());
        task.status.finished = Some(t);
        Some((task.clone(), goal))
    }

    /// Gives task `id` to `robot` at `t`, `way` away: the task, to be stored before its goal
    /// is sent.
    pub fn assign(&mut self, id: &str, robot: &str, way: f64, t: f64) -> Option<&Task> {
        let task = self.get_mut(id)?;
        task.status.state = TaskState::Assigned;
        task.status.robot = Some(robot.to_owned());
        task.status.attempts += 1;
        task.status.assigned = Some(t);
        task.status.reason = None;
        task.status.planned_way = Some(way);
        task.seen = None;
        task.sending = true;
        Some(task)
    }

    /// The answer about task `id`'s goal came (whatever it was).
    pub fn answered(&mut self, id: &str) {
        if let Some(task) = self.get_mut(id) {
            task.sending = false;
        }
    }

    /// Task `id`'s robot accepted its goal at fleet time `stamp`: it is executing, and a
    /// later status without the goal means it is not any more.
    pub fn accepted(&mut self, id: &str, stamp: f64) -> Option<&Task> {
        let task = self.get_mut(id)?;
        task.seen = Some(task.seen.map_or(stamp, |s| s.max(stamp)));
        self.started(id)
    }

    /// Task `id`'s robot shows its goal: it is executing.
    pub fn started(&mut self, id: &str) -> Option<&Task> {
        let task = self.get_mut(id)?;
        (task.status.state == TaskState::Assigned).then(|| {
            task.status.state = TaskState::Executing;
            &*task
        })
    }

    /// Task `id` goes back to the queue (`reason`), or fails when it has had its attempts or
    /// no robot may do it any more; `refused` names a robot that cannot reach it.
    pub fn requeue(
        &mut self,
        id: &str,
        reason: String,
        refused: Option<&str>,
        robots: &[String],
        t: f64,
    ) -> Option<&Task> {
        let task = self.get_mut(id)?;
        if task.status.state.is_final() {
            return None;
        }
        if let Some(r) = refused {
            task.refused_by.push(r.to_owned());
        }
        let anyone = robots.iter().any(|r| task.allows(r));
        if task.status.attempts >= MAX_ATTEMPTS || !anyone {
            task.status.state = TaskState::Failed;
            task.status.finished = Some(t);
            task.status.reason = Some(if anyone {
                format!(
                    "{reason} (attempt {} of {MAX_ATTEMPTS})",
                    task.status.attempts
                )
            } else {
                format!("{reason}; no other robot may do it")
            });
        } else {
            task.status.state = TaskState::Queued;
            task.status.reason = Some(reason);
        }
        Some(task)
    }

    /// What `status` of its robot means for the task the robot holds: the task, changed,
    /// when it did (succeeded, started, or back to the queue); `robots` are every robot's id.
    pub fn on_status(&mut self, status: &GoalStatus, robots: &[String], t: f64) -> Option<Task> {
        let held = self.held_by(&status.robot)?;
        let (id, goal) = (held.status.id.clone(), held.goal_id());
        if status.id.as_deref() != Some(goal.as_str()) {
            // Another goal (an operator's), or none (its agent started again without it),
            // after the robot had ours; or, with no goal on its way, a robot that never got
            // it (a dispatcher killed as it sent it).
            let lost = match held.seen {
                Some(seen) => status.stamp > seen,
                None => !held.sending,
            };
            if !lost {
                return None;
            }
            let why = match &status.id {
                Some(other) => format!("its robot {} took another goal ({other})", status.robot),
                None => format!("its robot {} has no goal", status.robot),
            };
            return self.requeue(&id, why, None, robots, t).cloned();
        }
        if let Some(task) = self.get_mut(&id) {
            task.seen = Some(task.seen.map_or(status.stamp, |s| s.max(status.stamp)));
        }
        match status.state {
            GoalState::Succeeded => {
                let task = self.get_mut(&id)?;
                task.status.state = TaskState::Succeeded;
                task.status.finished = Some(t);
                task.status.reason = None;
                Some(task.clone())
            }
            GoalState::Aborted | GoalState::Canceled => {
                if status.state == GoalState::Aborted
                    && let Some(task) = self.get_mut(&id)
                {
                    task.aborted_by = Some(status.robot.clone());
                }
                let why = format!(
                    "its goal on {} was {}: {}",
                    status.robot,
                    status.state.as_str(),
                    status.reason.as_deref().unwrap_or("no reason given")
                );
                self.requeue(&id, why, None, robots, t).cloned()
            }
            GoalState::Accepted | GoalState::Executing => self.started(&id).cloned(),
            GoalState::Idle => None,
        }
    }

    /// Whether any task is queued.
    pub fn has_waiting(&self) -> bool {
        self.tasks
            .values()
            .any(|t| t.status.state == TaskState::Queued)
    }

    /// Whether task `id` is queued.
    pub fn is_waiting(&self, id: &str) -> bool {
        self.get(id)
            .is_some_and(|t| t.status.state == TaskState::Queued)
    }

    /// The queued tasks in the order they are given out: priority, then age.
    fn waiting(&self) -> Vec<&Task> {
        let mut q: Vec<&Task> = self
            .tasks
            .values()
            .filter(|t| t.status.state == TaskState::Queued)
            .collect();
        q.sort_by_key(|t| (std::cmp::Reverse(t.status.priority), t.status.seq));
        q
    }

    /// Which free robot (`free`: ids and positions) does which queued task: the first tasks
    /// by priority and age, as many as there are free robots, assigned to make the sum of the
    /// ways least; `way(robot, task)` is the way from the robot to the task's first place
    /// (`None`: no way).
    pub fn assignments(
        &self,
        free: &[(String, Point)],
        mut way: impl FnMut(&(String, Point), &Task) -> Option<f64>,
    ) -> Vec<Assignment> {
        if free.is_empty() {
            return Vec::new();
        }
        let mut rows: Vec<(&Task, Vec<Option<f64>>)> = Vec::new();
        for task in self.waiting() {
            if rows.len() == free.len() {
                break;
            }
            let ways: Vec<Option<f64>> = free
                .iter()
                .map(|r| {
                    if task.allows(&r.0) {
                        way(r, task)
                    } else {
                        None
                    }
                })
                .collect();
            if ways.iter().any(Option::is_some) {
                rows.push((task, ways));
            }
        }
        if rows.is_empty() {
            return Vec::new();
        }
        // Kuhn–Munkres maximises integer weights: the negated way in millimetres, and far
        // below any real way for a pair with none.
        const NONE: i64 = -1_000_000_000_000;
        let weights = Matrix::from_rows(rows.iter().map(|(task, ways)| {
            ways.iter()
                .zip(free)
                .map(|(w, (robot, _))| {
                    let avoid = if task.aborted_by.as_deref() == Some(robot.as_str()) {
                        AVOID_AFTER_ABORT
                    } else {
                        0.0
                    };
                    w.map_or(NONE, |w| -((w + avoid) * 1000.0).round() as i64)
                })
                .collect::<Vec<i64>>()
        }));
        let Ok(weights) = weights else {
            return Vec::new();
        };
        let (_, columns) = kuhn_munkres(&weights);
        rows.iter()
            .zip(columns)
            .filter_map(|((task, ways), c)| {
                ways[c].map(|w| Assignment {
                    task: task.status.id.clone(),
                    robot: free[c].0.clone(),
                    way: w,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request(places: Vec<Point>) -> TaskRequest {
        TaskRequest::to(places)
    }

    fn status(robot: &str, id: Option<&str>, state: GoalState, stamp: f64) -> GoalStatus {
        GoalStatus {
            version: PROTOCOL_VERSION,
            robot: robot.into(),
            stamp,
            id: id.map(str::to_owned),
            state,
            reason: None,
            goal: None,
            waypoints: Vec::new(),
            distance_remaining: 0.0,
            time_remaining: 0.0,
            eta: stamp,
            position: [0.0, 0.0],
            mode: proto::msg::RobotMode::Arrived,
        }
    }

    fn straight(r: &(String, Point), t: &Task) -> Option<f64> {
        let p = t.status.places[0];
        Some((p[0] - r.1[0]).hypot(p[1] - r.1[1]))
    }

    #[test]
    fn several_tasks_go_to_the_robots_that_make_the_ways_least() {
        let mut q = Queue::default();
        q.submit(&request(vec![[9.0, 0.0]]), 0.0);
        q.submit(&request(vec![[0.0, 0.0]]), 0.0);
        // Greedy in task order, t1 would take a (4 away) and leave b 16 from t2 (20 in all);
        // t1 to b and t2 to a is 7 + 5.
        let free = vec![("a".to_owned(), [5.0, 0.0]), ("b".to_owned(), [16.0, 0.0])];
        let mut got = q.assignments(&free, straight);
        got.sort_by(|x, y| x.task.cmp(&y.task));
        assert_eq!(got.len(), 2);
        assert_eq!((got[0].task.as_str(), got[0].robot.as_str()), ("t1", "b"));
        assert_eq!((got[1].task.as_str(), got[1].robot.as_str()), ("t2", "a"));
    }

    #[test]
    fn priority_then_age_and_never_without_a_way() {
        let mut q = Queue::default();
        q.submit(&request(vec![[1.0, 0.0]]), 0.0);
        let mut urgent = request(vec![[50.0, 0.0]]);
        urgent.priority = 5;
        q.submit(&urgent, 1.0);
        let free = vec![("a".to_owned(), [0.0, 0.0])];
        let got = q.assignments(&free, straight);
        assert_eq!(
            got[0].task, "t2",
            "the higher priority first, though farther"
        );
        assert!(
            q.assignments(&free, |_, _| None).is_empty(),
            "no way, no assignment"
        );
        let mut only_b = request(vec![[1.0, 0.0]]);
        only_b.robots = vec!["b".into()];
        let mut q = Queue::default();
        q.submit(&only_b, 0.0);
        assert!(q.assignments(&free, straight).is_empty(), "a may not do it");
    }

    #[test]
    fn a_task_follows_its_robots_goal_to_the_end() {
        let robots = vec!["a".to_owned(), "b".to_owned()];
        let mut q = Queue::default();
        q.submit(&request(vec![[1.0, 0.0]]), 0.0);
        let goal = q
            .assign("t1", "a", 1.0, 1.0)
            .map(Task::goal_id)
            .expect("there");
        assert_eq!(goal, "t1-a1");
        assert_eq!(q.held_by("a").map(|t| t.status.id.as_str()), Some("t1"));
        let started = q.on_status(
            &status("a", Some(&goal), GoalState::Executing, 1.5),
            &robots,
            1.5,
        );
        assert_eq!(started.map(|t| t.status.state), Some(TaskState::Executing));
        // Aborted: back to the queue, counted.
        let back = q.on_status(
            &status("a", Some(&goal), GoalState::Aborted, 3.0),
            &robots,
            3.0,
        );
        assert_eq!(back.map(|t| t.status.state), Some(TaskState::Queued));
        let goal = q
            .assign("t1", "b", 1.0, 4.0)
            .map(Task::goal_id)
            .expect("there");
        assert_eq!(goal, "t1-a2");
        // An old status of b's previous goal changes nothing; success ends it.
        assert!(
            q.on_status(
                &status("b", Some("x"), GoalState::Succeeded, 4.5),
                &robots,
                4.5
            )
            .is_none()
        );
        let done = q.on_status(
            &status("b", Some(&goal), GoalState::Succeeded, 9.0),
            &robots,
            9.0,
        );
        assert_eq!(done.map(|t| t.status.state), Some(TaskState::Succeeded));
        assert!(q.held_by("b").is_none());
    }

    #[test]
    fn a_robot_whose_goal_aborted_is_the_last_choice_for_that_task() {
        let robots = vec!["a".to_owned(), "b".to_owned()];
        let mut q = Queue::default();
        q.submit(&request(vec![[1.0, 0.0]]), 0.0);
        let goal = q
            .assign("t1", "a", 1.0, 1.0)
            .map(Task::goal_id)
            .expect("there");
        q.on_status(
            &status("a", Some(&goal), GoalState::Aborted, 3.0),
            &robots,
            3.0,
        );
        // a is nearer (1 against 20), but got stuck with it: b takes it.
        let both = vec![("a".to_owned(), [0.0, 0.0]), ("b".to_owned(), [21.0, 0.0])];
        let got = q.assignments(&both, straight);
        assert_eq!((got[0].robot.as_str(), got[0].way), ("b", 20.0));
        // a alone still gets it: preferred against, not excluded.
        let got = q.assignments(&both[..1], straight);
        assert_eq!((got[0].robot.as_str(), got[0].way), ("a", 1.0));
        // A goal canceled (by an operator) is no mark against the robot.
        let goal = q
            .assign("t1", "a", 1.0, 4.0)
            .map(Task::goal_id)
            .expect("there");
        q.get_mut("t1").expect("there").aborted_by = None;
        q.on_status(
            &status("a", Some(&goal), GoalState::Canceled, 5.0),
            &robots,
            5.0,
        );
        assert_eq!(q.assignments(&both, straight)[0].robot, "a");
    }

    #[test]
    fn a_task_nobody_can_reach_fails_with_the_reason() {
        let robots = vec!["a".to_owned()];
        let mut q = Queue::default();
        q.submit(&request(vec![[1.0, 0.0]]), 0.0);
        q.assign("t1", "a", 1.0, 1.0);
        let failed = q
            .requeue(
                "t1",
                "unreachable: walled in".into(),
                Some("a"),
                &robots,
                2.0,
            )
            .cloned()
            .expect("there");
        assert_eq!(failed.status.state, TaskState::Failed);
        assert!(
            failed
                .status
                .reason
                .is_some_and(|r| r.contains("walled in"))
        );
    }

    #[test]
    fn a_goal_replaced_by_someone_else_sends_the_task_back() {
        let robots = vec!["a".to_owned()];
        let mut q = Queue::default();
        q.submit(&request(vec![[1.0, 0.0]]), 0.0);
        let goal = q
            .assign("t1", "a", 1.0, 1.0)
            .map(Task::goal_id)
            .expect("there");
        q.on_status(
            &status("a", Some(&goal), GoalState::Executing, 1.2),
            &robots,
            1.2,
        );
        let back = q.on_status(
            &status("a", Some("op-1"), GoalState::Executing, 5.0),
            &robots,
            5.0,
        );
        assert!(back.is_some_and(|t| t.status.state == TaskState::Queued
            && t.status.reason.is_some_and(|r| r.contains("op-1"))));
        let (canceled, goal) = q.cancel("t1", 6.0).expect("there");
        assert_eq!(canceled.status.state, TaskState::Canceled);
        assert_eq!(goal, None, "queued: no robot to tell");
        let again = Queue::with(q.all().cloned().collect());
        assert_eq!(
            again.get("t1").map(|t| t.status.state),
            Some(TaskState::Canceled)
        );
    }
}
