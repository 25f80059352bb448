//! A clock gate: the test joins the lockstep barrier as a robot of its own, so that fleet time
//! moves only as far as the test lets it.
//!
//! On the lockstep clock the simulator steps only when every robot whose agent is alive has
//! answered the tick. A [`ClockGate`] announces an agent for one robot of the scenario and
//! answers each tick with a state at a fixed position, but never past the time the test
//! allowed ([`ClockGate::allow`]). Between two allowances fleet time stands still however long
//! the test takes, so what a robot does in a phase of the test does not depend on how fast the
//! machine is.

use proto::keys::Role;
use proto::msg::{Clock, RobotMode, RobotState};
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
    /// standing at `position`; ticks are `step` apart. Nothing is answered until
    /// [`ClockGate::allow`].
    pub async fn join(bus: &Bus, robot: &str, position: [f64; 2], step: f64) -> ClockGate {
        let keys = bus.keys();
        let mut clock = bus
            .subscribe::<Clock>(&keys.clock(), 1024)
            .await
            .expect("clock subscriber");
        let state = bus
            .robot_state_publisher(robot)
            .await
            .expect("state publisher");
        let token = bus.announce(Role::Agent, robot).await.expect("token");
        let (until, mut allowed) = watch::channel(f64::NEG_INFINITY);
        let (seen, latest) = watch::channel(f64::NEG_INFINITY);
        let robot = robot.to_owned();
        let task = tokio::spawn(async move {
            let _token = token;
            while let Some(incoming) = clock.recv().await {
                let Incoming::Message { message, .. } = incoming else {
                    continue;
                };
                let t = message.stamp;
                seen.send_replace(t);
                if allowed.wait_for(|&until| t <= until + 1e-9).await.is_err() {
                    return;
                }
                let answer = RobotState {
                    mode: RobotMode::Stopped,
                    ..RobotState::at(&robot, t + step, position)
                };
                if state.publish(&answer).await.is_err() {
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
