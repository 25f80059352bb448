//! A clock gate: the test joins the lockstep barrier as a robot of its own, so that fleet time
//! moves only as far as the test lets it.
//!
//! On the lockstep clock each robot steps when its agent has answered its tick, and an agent
//! answers a tick only when the robots that may come near its own have answered the tick
//! before. A [`ClockGate`] is the agent of one robot of the scenario: it answers each tick of
//! its robot's odometry with a zero command and a state at a fixed position (where it says it
//! stands, near the robots the test watches), but never past the time the test allowed
//! ([`ClockGate::allow`]). Between two allowances the fleet time of the robots near that
//! position stands still however long the test takes, so what a robot does in a phase of the
//! test does not depend on how fast the machine is.

use map::motion::Twist;
use proto::keys::Role;
use proto::msg::{Odometry, RobotMode, RobotState, VelocityCommand};
use tokio::sync::watch;
use transport::{Bus, Incoming};

/// The test's robot in the lockstep barrier.
pub struct ClockGate {
    /// Fleet time up to which ticks are answered.
    until: watch::Sender<f64>,
    /// The latest tick seen.
    latest: watch::Receiver<f64>,
    task: tokio::task::JoinHandle<()>,
}

impl ClockGate {
    /// Joins the barrier as robot `robot` (a robot of the scenario that no agent hosts),
    /// saying it stands at `position`. Nothing is answered until [`ClockGate::allow`].
    pub async fn join(bus: &Bus, robot: &str, position: [f64; 2]) -> ClockGate {
        let keys = bus.keys();
        let mut odometry = bus
            .subscribe::<Odometry>(&keys.robot_odom(robot).expect("key"), 1024)
            .await
            .expect("odometry subscriber");
        let state = bus
            .robot_state_publisher(robot)
            .await
            .expect("state publisher");
        let cmd = bus
            .publisher::<VelocityCommand>(&keys.robot_cmd(robot).expect("key"))
            .await
            .expect("command publisher");
        let token = bus.announce(Role::Agent, robot).await.expect("token");
        let (until, mut allowed) = watch::channel(f64::NEG_INFINITY);
        let (seen, latest) = watch::channel(f64::NEG_INFINITY);
        let robot = robot.to_owned();
        let task = tokio::spawn(async move {
            let _token = token;
            let mut answered = f64::NEG_INFINITY;
            while let Some(incoming) = odometry.recv().await {
                let Incoming::Message { message, .. } = incoming else {
                    continue;
                };
                let t = message.stamp;
                if t <= answered + 1e-9 {
                    continue;
                }
                seen.send_replace(t);
                if allowed.wait_for(|&until| t <= until + 1e-9).await.is_err() {
                    return;
                }
                answered = t;
                let answer = RobotState {
                    mode: RobotMode::Stopped,
                    ..RobotState::at(&robot, t, position)
                };
                if state.publish(&answer).await.is_err()
                    || cmd
                        .put(&VelocityCommand::new(&robot, t, Twist::ZERO))
                        .await
                        .is_err()
                {
                    return;
                }
            }
        });
        ClockGate {
            until,
            latest,
            task,
        }
    }

    /// Lets fleet time run `seconds` past the latest tick seen (from 0 before the first);
    /// returns the time up to which ticks are now answered.
    pub fn allow(&self, seconds: f64) -> f64 {
        let until = self.latest.borrow().max(0.0) + seconds;
        self.until.send_replace(until);
        until
    }
}

impl Drop for ClockGate {
    fn drop(&mut self) {
        self.task.abort();
    }
}
