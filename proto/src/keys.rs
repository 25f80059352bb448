//! Key expressions, built in one place. iceoryx2 service names mirror them.
//!
//! Everything of a fleet lives under `fleet/<ns>/`, so several fleets share one zenoh network.

use std::fmt;

/// Why a namespace or id cannot be part of a key expression.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{value}` is not a valid {what}: use 1–64 characters of a–z, 0–9, `-` and `_`")]
pub struct InvalidName {
    /// What was being named.
    pub what: &'static str,
    /// The rejected value.
    pub value: String,
}

/// Whether `value` may be a chunk of a key expression (a namespace, a robot id, a source).
///
/// # Errors
/// [`InvalidName`] naming `what` when it may not.
pub fn check(what: &'static str, value: &str) -> Result<(), InvalidName> {
    let ok = !value.is_empty()
        && value.len() <= 64
        && value
            .bytes()
            .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_');
    if ok {
        Ok(())
    } else {
        Err(InvalidName {
            what,
            value: value.to_owned(),
        })
    }
}

/// The process roles that announce themselves with liveliness tokens.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The planner service.
    Planner,
    /// The simulator.
    Simulator,
    /// The obstacle tracker.
    Tracker,
    /// A robot agent.
    Agent,
    /// A client or tool.
    Client,
    /// The dispatcher of tasks.
    Dispatcher,
    /// A robot whose agent a supervisor restarts when it dies (token id: the robot). While
    /// the token is up, the lockstep clock waits for that robot through its agent's absence.
    Supervised,
    /// The tracker, when a supervisor restarts it (token id: `tracker`). While the token is
    /// up and no tracker is alive, the lockstep clock waits.
    SupervisedTracker,
}

impl fmt::Display for Role {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Role::Planner => "planner",
            Role::Simulator => "simulator",
            Role::Tracker => "tracker",
            Role::Agent => "agent",
            Role::Client => "client",
            Role::Dispatcher => "dispatcher",
            Role::Supervised => "supervised",
            Role::SupervisedTracker => "supervised-tracker",
        })
    }
}

/// The key expressions of one fleet namespace.
///
/// # Example
/// ```
/// let keys = proto::keys::Keys::new("demo").unwrap();
/// assert_eq!(keys.plan(), "fleet/demo/planner/plan");
/// assert_eq!(keys.robot_state("r1").unwrap(), "fleet/demo/robots/r1/state");
/// ```
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Keys {
    root: String,
}

impl Keys {
    /// The keys of namespace `ns`.
    ///
    /// # Errors
    /// [`InvalidName`] when `ns` is not lowercase letters, digits, `-` and `_`.
    pub fn new(ns: &str) -> Result<Keys, InvalidName> {
        check("namespace", ns)?;
        Ok(Keys {
            root: format!("fleet/{ns}"),
        })
    }

    /// `fleet/<ns>`.
    pub fn root(&self) -> &str {
        &self.root
    }

    /// The planner's queryable: `fleet/<ns>/planner/plan`.
    pub fn plan(&self) -> String {
        format!("{}/planner/plan", self.root)
    }

    /// The planners' copies of the plan exchanges: `fleet/<ns>/planner/exchanges`.
    pub fn plan_exchanges(&self) -> String {
        format!("{}/planner/exchanges", self.root)
    }

    /// Detections of one source: `fleet/<ns>/detections/<source>`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad source name.
    pub fn detections(&self, source: &str) -> Result<String, InvalidName> {
        check("source", source)?;
        Ok(format!("{}/detections/{source}", self.root))
    }

    /// Detections of every source: `fleet/<ns>/detections/**`.
    pub fn all_detections(&self) -> String {
        format!("{}/detections/**", self.root)
    }

    /// Tracks: `fleet/<ns>/tracks`.
    pub fn tracks(&self) -> String {
        format!("{}/tracks", self.root)
    }

    /// A robot's state: `fleet/<ns>/robots/<id>/state`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_state(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/state", self.root))
    }

    /// Every robot's state: `fleet/<ns>/robots/*/state`.
    pub fn all_robot_states(&self) -> String {
        format!("{}/robots/*/state", self.root)
    }

    /// A robot's global path, as its agent got it from the planner (a `Plan`, again after
    /// every replan): `fleet/<ns>/robots/<id>/path`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_path(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/path", self.root))
    }

    /// A robot's velocity commands, from its agent to its base:
    /// `fleet/<ns>/robots/<id>/cmd`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_cmd(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/cmd", self.root))
    }

    /// Every robot's velocity commands: `fleet/<ns>/robots/*/cmd`.
    pub fn all_robot_cmds(&self) -> String {
        format!("{}/robots/*/cmd", self.root)
    }

    /// A robot's odometry, from whatever moves it: `fleet/<ns>/robots/<id>/odom`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_odom(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/odom", self.root))
    }

    /// Every robot's odometry: `fleet/<ns>/robots/*/odom`.
    pub fn all_robot_odom(&self) -> String {
        format!("{}/robots/*/odom", self.root)
    }

    /// Every robot's global path: `fleet/<ns>/robots/*/path`.
    pub fn all_robot_paths(&self) -> String {
        format!("{}/robots/*/path", self.root)
    }

    /// A robot's goal queryable, answered by its agent: `fleet/<ns>/robots/<id>/goal`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_goal(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/goal", self.root))
    }

    /// Every robot's goal queryable: `fleet/<ns>/robots/*/goal`.
    pub fn all_robot_goals(&self) -> String {
        format!("{}/robots/*/goal", self.root)
    }

    /// A robot's cancel queryable: `fleet/<ns>/robots/<id>/cancel`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_cancel(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/cancel", self.root))
    }

    /// Every robot's cancel queryable: `fleet/<ns>/robots/*/cancel`.
    pub fn all_robot_cancels(&self) -> String {
        format!("{}/robots/*/cancel", self.root)
    }

    /// A robot's goal status, published by its agent and answered to queries:
    /// `fleet/<ns>/robots/<id>/goal/status`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn robot_goal_status(&self, id: &str) -> Result<String, InvalidName> {
        check("robot id", id)?;
        Ok(format!("{}/robots/{id}/goal/status", self.root))
    }

    /// Every robot's goal status: `fleet/<ns>/robots/*/goal/status`.
    pub fn all_goal_statuses(&self) -> String {
        format!("{}/robots/*/goal/status", self.root)
    }

    /// The key `key_of` names for each robot of `ids` (such as [`Keys::robot_cmd`]): the exact
    /// keys a subscriber of the matching wildcard declares to its session.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad robot id.
    pub fn for_robots<'a>(
        &self,
        ids: impl IntoIterator<Item = &'a str>,
        key_of: fn(&Keys, &str) -> Result<String, InvalidName>,
    ) -> Result<Vec<String>, InvalidName> {
        ids.into_iter().map(|id| key_of(self, id)).collect()
    }

    /// The robot id in a key `fleet/<ns>/robots/<id>/...`, if it is one.
    pub fn robot_of<'k>(&self, key: &'k str) -> Option<&'k str> {
        let rest = key.strip_prefix(&self.root)?.strip_prefix("/robots/")?;
        rest.split('/').next().filter(|id| !id.is_empty())
    }

    /// The dispatcher's queryable for new tasks: `fleet/<ns>/tasks`.
    pub fn tasks(&self) -> String {
        format!("{}/tasks", self.root)
    }

    /// The dispatcher's queryable that cancels a task: `fleet/<ns>/tasks/cancel`.
    pub fn task_cancel(&self) -> String {
        format!("{}/tasks/cancel", self.root)
    }

    /// The dispatcher's queryable that lists the tasks: `fleet/<ns>/tasks/list`.
    pub fn task_list(&self) -> String {
        format!("{}/tasks/list", self.root)
    }

    /// A task's status, published by the dispatcher: `fleet/<ns>/tasks/<id>` (ids are
    /// `t<n>`, never `cancel` or `list`).
    pub fn task_status(&self, id: &str) -> String {
        format!("{}/tasks/{id}", self.root)
    }

    /// Every task's status: `fleet/<ns>/tasks/t$*` (not `cancel` nor `list`).
    pub fn all_task_statuses(&self) -> String {
        format!("{}/tasks/t$*", self.root)
    }

    /// Ground truth of the simulator, for evaluation only (agents never read it):
    /// `fleet/<ns>/truth`.
    pub fn truth(&self) -> String {
        format!("{}/truth", self.root)
    }

    /// The clock: `fleet/<ns>/clock`.
    pub fn clock(&self) -> String {
        format!("{}/clock", self.root)
    }

    /// A liveliness token: `fleet/<ns>/alive/<role>/<id>`.
    ///
    /// # Errors
    /// [`InvalidName`] for a bad id.
    pub fn alive(&self, role: Role, id: &str) -> Result<String, InvalidName> {
        check("process id", id)?;
        Ok(format!("{}/alive/{role}/{id}", self.root))
    }

    /// Every liveliness token of a role: `fleet/<ns>/alive/<role>/*`.
    pub fn all_alive(&self, role: Role) -> String {
        format!("{}/alive/{role}/*", self.root)
    }
}

/// What a published key of a namespace carries: one message type per topic.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topic {
    /// `clock`: [`crate::msg::Clock`].
    Clock,
    /// `detections/<source>`: [`crate::msg::DetectionBatch`].
    Detections,
    /// `truth`: [`crate::msg::GroundTruth`].
    Truth,
    /// `tracks`: [`crate::msg::TrackBatch`].
    Tracks,
    /// `robots/<id>/state`: [`crate::msg::RobotState`].
    RobotState,
    /// `robots/<id>/path`: [`crate::msg::Plan`].
    RobotPath,
    /// `planner/exchanges`: [`crate::msg::PlanExchange`].
    PlanExchange,
    /// `robots/<id>/cmd`: [`crate::msg::VelocityCommand`].
    RobotCmd,
    /// `robots/<id>/odom`: [`crate::msg::Odometry`].
    RobotOdom,
}

impl Keys {
    /// The topic of `key`, a key of this namespace; `None` for any other key (liveliness
    /// tokens, the plan queryable, other namespaces).
    pub fn topic(&self, key: &str) -> Option<Topic> {
        let rest = key.strip_prefix(&self.root)?.strip_prefix('/')?;
        let parts: Vec<&str> = rest.split('/').collect();
        match parts.as_slice() {
            ["clock"] => Some(Topic::Clock),
            ["truth"] => Some(Topic::Truth),
            ["tracks"] => Some(Topic::Tracks),
            ["planner", "exchanges"] => Some(Topic::PlanExchange),
            ["detections", source, ..] if !source.is_empty() => Some(Topic::Detections),
            ["robots", id, "state"] if !id.is_empty() => Some(Topic::RobotState),
            ["robots", id, "path"] if !id.is_empty() => Some(Topic::RobotPath),
            ["robots", id, "cmd"] if !id.is_empty() => Some(Topic::RobotCmd),
            ["robots", id, "odom"] if !id.is_empty() => Some(Topic::RobotOdom),
            _ => None,
        }
    }

    /// Every key of this namespace: `fleet/<ns>/**`.
    pub fn everything(&self) -> String {
        format!("{}/**", self.root)
    }
}

/// The robot id of a key `fleet/<ns>/robots/<id>/<what>`; `None` for another key.
pub fn robot_of(key: &str) -> Option<&str> {
    let mut parts = key.rsplit('/');
    let (_what, id, robots) = (parts.next()?, parts.next()?, parts.next()?);
    (robots == "robots" && !id.is_empty()).then_some(id)
}

/// The id at the end of a liveliness key `fleet/<ns>/alive/<role>/<id>`.
pub fn id_of(key: &str) -> String {
    key.rsplit('/').next().unwrap_or_default().to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_lowercase_and_namespaced() {
        let k = Keys::new("ns-1").unwrap();
        assert_eq!(k.detections("sim").unwrap(), "fleet/ns-1/detections/sim");
        assert_eq!(k.all_detections(), "fleet/ns-1/detections/**");
        assert_eq!(k.tracks(), "fleet/ns-1/tracks");
        assert_eq!(k.clock(), "fleet/ns-1/clock");
        assert_eq!(
            k.alive(Role::Planner, "p1").unwrap(),
            "fleet/ns-1/alive/planner/p1"
        );
        assert_eq!(k.all_alive(Role::Agent), "fleet/ns-1/alive/agent/*");
        assert!(Keys::new("Bad/ns").is_err());
        assert!(Keys::new("").is_err());
        assert!(k.robot_state("r*").is_err());
        assert_eq!(k.topic("fleet/ns-1/clock"), Some(Topic::Clock));
        assert_eq!(
            k.topic("fleet/ns-1/detections/sim"),
            Some(Topic::Detections)
        );
        assert_eq!(
            k.topic("fleet/ns-1/robots/r1/state"),
            Some(Topic::RobotState)
        );
        assert_eq!(k.topic("fleet/ns-1/robots/r1/path"), Some(Topic::RobotPath));
        assert_eq!(k.topic("fleet/ns-1/tracks"), Some(Topic::Tracks));
        assert_eq!(
            k.topic("fleet/ns-1/planner/exchanges"),
            Some(Topic::PlanExchange)
        );
        assert_eq!(k.topic("fleet/ns-1/planner/plan"), None, "the queryable");
        assert_eq!(k.topic("fleet/ns-1/truth"), Some(Topic::Truth));
        assert_eq!(k.topic("fleet/ns-1/alive/agent/r1"), None);
        assert_eq!(k.topic("fleet/ns-2/clock"), None);
        assert_eq!(k.topic("fleet/ns-1/robots/r1"), None);
    }
}
