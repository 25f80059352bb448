//! Goals from the tools people point with. A pose on `/goal_pose` (what RViz's "2D Goal Pose"
//! publishes by default, and what Foxglove's 3D panel can publish) becomes a fleet task for
//! the best free robot (the dispatcher chooses, as for any task); a pose on
//! `<robot ns>/goal_pose` (the robot's `ros2_namespace`, default `/<id>`) a goal for that
//! robot, which replaces the one it has.
//!
//! The poses come from the live view's clients ([`crate::recording::live`], both kinds of
//! topic) and from ROS 2 (`/goal_pose` by the launcher's node,
//! [`crate::recording::ros2_view`]; the robots' own topics are their agents'); each source
//! hands `(topic, pose)` to the run's [`Intake`], which sends them over the bus as any client of the
//! fleet would (`fleet/<ns>/tasks`, `fleet/<ns>/robots/<id>/goal`) and logs the answer. A pose
//! in another frame than `map`, or not finite, is refused and logged; the fleet goes on.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use proto::mission::{GoalAccepted, GoalRequest, TaskAccepted, TaskRequest};
use proto::ros2::convert::goal_of_pose;
use proto::ros2::msgs::PoseStamped;
use proto::scenario::Scenario;
use tokio::sync::mpsc;
use tokio::task::JoinHandle;
use tokio_util::sync::CancellationToken;
use tracing::{info, warn};
use transport::Bus;

/// The topic whose poses are tasks for the fleet.
pub const FLEET_TOPIC: &str = "/goal_pose";

/// How long the dispatcher or an agent may take to answer.
const CALL_TIMEOUT: Duration = Duration::from_secs(5);

/// Poses waiting to be sent, at most (past that a source drops and counts them).
pub const BACKLOG: usize = 64;

/// A pose from a tool, on the topic it came on.
pub type GoalPose = (String, PoseStamped);

/// Where a pose sends someone.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Target {
    /// A task for the fleet.
    Fleet,
    /// A goal for this robot.
    Robot(String),
}

/// Which topic sends whom.
#[derive(Clone, Debug, Default)]
pub struct Targets {
    robots: HashMap<String, String>,
}

impl Targets {
    /// The targets of `scenario`'s robots: each by its ROS 2 namespace.
    pub fn of(scenario: &Scenario) -> Targets {
        let robots = scenario
            .robots
            .iter()
            .map(|r| {
                (
                    r.ros2_namespace().trim_end_matches('/').to_owned(),
                    r.id.clone(),
                )
            })
            .collect();
        Targets { robots }
    }

    /// Whom a pose on `topic` sends: `/goal_pose` the fleet, `<robot ns>/goal_pose` that
    /// robot; `None` for any other topic.
    pub fn of_topic(&self, topic: &str) -> Option<Target> {
        let topic = format!("/{}", topic.trim_start_matches('/'));
        if topic == FLEET_TOPIC {
            return Some(Target::Fleet);
        }
        let ns = topic.strip_suffix(FLEET_TOPIC)?;
        self.robots.get(ns).cloned().map(Target::Robot)
    }
}

/// The sending of goal poses while a run lasts.
pub struct Intake {
    poses: mpsc::Sender<GoalPose>,
    stop: CancellationToken,
    task: JoinHandle<()>,
}

impl Intake {
    /// Starts sending, on `bus`, the poses given to [`Intake::sender`], for `scenario`'s
    /// robots.
    pub fn start(bus: Arc<Bus>, scenario: &Scenario) -> Intake {
        let (poses, inbox) = mpsc::channel(BACKLOG);
        let stop = CancellationToken::new();
        let task = tokio::spawn(serve(bus, Targets::of(scenario), inbox, stop.clone()));
        Intake { poses, stop, task }
    }

    /// Where a source hands its poses.
    pub fn sender(&self) -> mpsc::Sender<GoalPose> {
        self.poses.clone()
    }

    /// Stops sending (a pose on its way is given up).
    pub async fn stop(self) {
        self.stop.cancel();
        let _ = self.task.await;
    }
}

/// Sends each pose of `poses` until `stop` or until every source has gone.
async fn serve(
    bus: Arc<Bus>,
    targets: Targets,
    mut poses: mpsc::Receiver<GoalPose>,
    stop: CancellationToken,
) {
    loop {
        let (topic, pose) = tokio::select! {
            _ = stop.cancelled() => break,
            p = poses.recv() => match p {
                Some(p) => p,
                None => break,
            },
        };
        match send(&bus, &targets, &topic, &pose).await {
            Ok(what) => info!(topic, "goal pose: {what}"),
            Err(why) => warn!(topic, "goal pose refused: {why}"),
        }
    }
}

/// Sends one pose; what the fleet made of it, or why it was refused.
async fn send(
    bus: &Bus,
    targets: &Targets,
    topic: &str,
    pose: &PoseStamped,
) -> Result<String, String> {
    let target = targets
        .of_topic(topic)
        .ok_or_else(|| format!("`{topic}` is neither {FLEET_TOPIC} nor a robot's goal_pose"))?;
    let (place, heading) = goal_of_pose(pose)?;
    match target {
        Target::Fleet => {
            let task = TaskRequest::to(vec![place]);
            let a: TaskAccepted = bus
                .call(&bus.keys().tasks(), &task, CALL_TIMEOUT)
                .await
                .map_err(|e| e.to_string())?;
            Ok(format!(
                "task {} to ({:.2}, {:.2})",
                a.id, place[0], place[1]
            ))
        }
        Target::Robot(robot) => {
            let mut goal = GoalRequest::to(place, Vec::new());
            goal.heading = Some(heading);
            let key = bus.keys().robot_goal(&robot).map_err(|e| e.to_string())?;
            let a: GoalAccepted = bus
                .call(&key, &goal, CALL_TIMEOUT)
                .await
                .map_err(|e| e.to_string())?;
            Ok(format!(
                "goal {} of {robot} to ({:.2}, {:.2})",
                a.id, place[0], place[1]
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fleet_topic_is_a_task_and_a_robot_s_namespace_its_goal() {
        let scenario = Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 10.0, 10.0]\n\
             [[robots]]\nid = \"r1\"\nstart = [1.0, 1.0]\n\
             [[robots]]\nid = \"r2\"\nstart = [2.0, 1.0]\nros2_namespace = \"/robot2\"\n",
            ".",
        )
        .expect("scenario");
        let t = Targets::of(&scenario);
        assert_eq!(t.of_topic("/goal_pose"), Some(Target::Fleet));
        assert_eq!(t.of_topic("goal_pose"), Some(Target::Fleet));
        assert_eq!(
            t.of_topic("/r1/goal_pose"),
            Some(Target::Robot("r1".into()))
        );
        assert_eq!(
            t.of_topic("/robot2/goal_pose"),
            Some(Target::Robot("r2".into()))
        );
        assert_eq!(t.of_topic("/r2/goal_pose"), None, "r2 is /robot2");
        assert_eq!(t.of_topic("/r3/goal_pose"), None);
        assert_eq!(t.of_topic("/r1/cmd_vel"), None);
    }
}
