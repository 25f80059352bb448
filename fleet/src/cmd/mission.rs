//! `fleet goal`, `fleet cancel`, `fleet task`, `fleet tasks`, `fleet status`: goals and tasks
//! for a running fleet, from a terminal.
//!
//! Each reaches the fleet by its namespace: on this host through its launcher's unix socket
//! (`fleet run --serve --namespace NS`), or from another host with `--connect` (and `--tls`).
//! A refusal prints the service's code and message and exits 1; no answer exits 2.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Result, bail};
use proto::Point;
use proto::mission::{
    CancelRequest, GoalAccepted, GoalRequest, GoalStatus, StatusRequest, TaskAccepted, TaskCancel,
    TaskList, TaskListRequest, TaskRequest, TaskStatus,
};
use proto::msg::PROTOCOL_VERSION;
use transport::{Bus, CallError, TransportConfig, ZenohMode};

/// How to reach a running fleet.
#[derive(clap::Args)]
pub(crate) struct Reach {
    /// The fleet's namespace (`fleet run --namespace`).
    #[arg(long, default_value = "default")]
    namespace: String,
    /// An endpoint of the fleet to connect to, e.g. a launcher's --listen (tls/10.0.0.1:7447);
    /// default: the launcher of this namespace on this host.
    #[arg(long)]
    connect: Vec<String>,
    /// The TLS identity `DIR/NAME` for `tls/` endpoints (`fleet certs`).
    #[arg(long, value_name = "DIR/NAME")]
    tls: Option<PathBuf>,
    /// Wall seconds to wait for an answer.
    #[arg(long, default_value_t = 30.0, value_parser = cli::positive)]
    timeout: f64,
    /// Print the answer as JSON.
    #[arg(long)]
    json: bool,
}

impl Reach {
    fn config(&self) -> TransportConfig {
        let mut config = TransportConfig::new(self.namespace.clone());
        config.connect = if self.connect.is_empty() {
            let socket = fleet::launch::run::socket_of(&self.namespace);
            vec![format!("unixsock-stream/{}", socket.display())]
        } else {
            self.connect.clone()
        };
        config.mode = Some(ZenohMode::Client);
        config.tls = self.tls.as_deref().map(transport::TlsIdentity::at);
        config.shm = false;
        config
    }

    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout)
    }

    /// Runs `body` with a bus to the fleet.
    fn with_bus<T>(&self, body: impl AsyncFnOnce(&Bus) -> Result<T>) -> Result<T> {
        let config = self.config();
        cli::runtime_for(config.uses_tls())?.block_on(async {
            let bus = Bus::open(config, proto::keys::Role::Client).await?;
            let out = body(&bus).await;
            bus.close().await;
            out
        })
    }
}

/// `X,Y` as a point.
fn point(s: &str) -> Result<Point, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [x, y] => {
            let (x, y) = (
                x.parse::<f64>().map_err(|e| format!("x: {e}"))?,
                y.parse::<f64>().map_err(|e| format!("y: {e}"))?,
            );
            if x.is_finite() && y.is_finite() {
                Ok([x, y])
            } else {
                Err("coordinates must be finite".into())
            }
        }
        _ => Err(format!("`{s}` is not X,Y")),
    }
}

#[derive(clap::Args)]
pub(crate) struct GoalArgs {
    /// The robot.
    robot: String,
    /// The first place, X,Y.
    #[arg(value_parser = point, allow_hyphen_values = true)]
    place: Point,
    /// Places after it, in order (repeatable); the last is the goal, the others waypoints.
    #[arg(long, value_parser = point, allow_hyphen_values = true)]
    then: Vec<Point>,
    /// Your id for the goal.
    #[arg(long)]
    id: Option<String>,
    #[command(flatten)]
    reach: Reach,
}

#[derive(clap::Args)]
pub(crate) struct CancelArgs {
    /// The robot whose goal to cancel (it holds where it is).
    #[arg(required_unless_present = "task")]
    robot: Option<String>,
    /// Cancel this task instead.
    #[arg(long, conflicts_with = "robot")]
    task: Option<String>,
    #[command(flatten)]
    reach: Reach,
}

#[derive(clap::Args)]
pub(crate) struct TaskArgs {
    /// The first place, X,Y.
    #[arg(value_parser = point, allow_hyphen_values = true)]
    place: Point,
    /// Places after it, in order (repeatable).
    #[arg(long, value_parser = point, allow_hyphen_values = true)]
    then: Vec<Point>,
    /// Higher first.
    #[arg(long, default_value_t = 0, allow_hyphen_values = true)]
    priority: i32,
    /// Only these robots may do it (comma list).
    #[arg(long, value_delimiter = ',')]
    robots: Vec<String>,
    /// Your id for the task.
    #[arg(long)]
    id: Option<String>,
    #[command(flatten)]
    reach: Reach,
}

#[derive(clap::Args)]
pub(crate) struct TasksArgs {
    /// Only the tasks not over yet.
    #[arg(long)]
    open: bool,
    #[command(flatten)]
    reach: Reach,
}

#[derive(clap::Args)]
pub(crate) struct StatusArgs {
    #[command(flatten)]
    reach: Reach,
}

/// What a refused or unanswered call exits with.
fn failed(e: CallError) -> Result<ExitCode> {
    match e {
        CallError::Rejected(r) => {
            eprintln!("refused: {}: {}", r.error, r.message);
            Ok(ExitCode::from(1))
        }
        other => bail!(
            "{other} (is a fleet serving namespace this one? `fleet run --serve --namespace NS`)"
        ),
    }
}

fn print_json<M: serde::Serialize>(m: &M) -> Result<()> {
    println!("{}", serde_json::to_string(m)?);
    Ok(())
}

pub(crate) fn goal(args: GoalArgs) -> Result<ExitCode> {
    let mut places = vec![args.place];
    places.extend(args.then);
    let goal_place = places.pop().unwrap_or(args.place);
    let mut request = GoalRequest::to(goal_place, places);
    request.id = args.id;
    let reach = &args.reach;
    let key = proto::keys::Keys::new(&reach.namespace)?.robot_goal(&args.robot)?;
    reach.with_bus(async |bus| {
        match bus
            .call::<_, GoalAccepted>(&key, &request, reach.timeout())
            .await
        {
            Ok(a) if reach.json => print_json(&a).map(|()| ExitCode::SUCCESS),
            Ok(a) => {
                println!("{}: goal {} accepted", a.robot, a.id);
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => failed(e),
        }
    })
}

pub(crate) fn cancel(args: CancelArgs) -> Result<ExitCode> {
    let reach = &args.reach;
    let keys = proto::keys::Keys::new(&reach.namespace)?;
    reach.with_bus(async |bus| match (&args.task, &args.robot) {
        (Some(task), _) => {
            let request = TaskCancel {
                version: PROTOCOL_VERSION,
                id: task.clone(),
            };
            match bus
                .call::<_, TaskStatus>(&keys.task_cancel(), &request, reach.timeout())
                .await
            {
                Ok(s) if reach.json => print_json(&s).map(|()| ExitCode::SUCCESS),
                Ok(s) => {
                    println!("{}: {}", s.id, s.state.as_str());
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => failed(e),
            }
        }
        (None, Some(robot)) => {
            let key = keys.robot_cancel(robot)?;
            match bus
                .call::<_, GoalStatus>(&key, &CancelRequest::default(), reach.timeout())
                .await
            {
                Ok(s) if reach.json => print_json(&s).map(|()| ExitCode::SUCCESS),
                Ok(s) => {
                    println!(
                        "{}: goal {} {}",
                        s.robot,
                        s.id.as_deref().unwrap_or("-"),
                        s.state.as_str()
                    );
                    Ok(ExitCode::SUCCESS)
                }
                Err(e) => failed(e),
            }
        }
        (None, None) => bail!("say which robot, or --task ID"),
    })
}

pub(crate) fn task(args: TaskArgs) -> Result<ExitCode> {
    let mut places = vec![args.place];
    places.extend(args.then);
    let mut request = TaskRequest::to(places);
    request.priority = args.priority;
    request.robots = args.robots;
    request.id = args.id;
    let reach = &args.reach;
    let key = proto::keys::Keys::new(&reach.namespace)?.tasks();
    reach.with_bus(async |bus| {
        match bus
            .call::<_, TaskAccepted>(&key, &request, reach.timeout())
            .await
        {
            Ok(a) if reach.json => print_json(&a).map(|()| ExitCode::SUCCESS),
            Ok(a) => {
                println!("task {} accepted", a.id);
                Ok(ExitCode::SUCCESS)
            }
            Err(e) => failed(e),
        }
    })
}

fn places(p: &[Point]) -> String {
    p.iter()
        .map(|[x, y]| format!("{x:.2},{y:.2}"))
        .collect::<Vec<_>>()
        .join(" ")
}

pub(crate) fn tasks(args: TasksArgs) -> Result<ExitCode> {
    let reach = &args.reach;
    let key = proto::keys::Keys::new(&reach.namespace)?.task_list();
    let request = TaskListRequest {
        open: args.open,
        ..TaskListRequest::default()
    };
    reach.with_bus(async |bus| {
        let list = match bus
            .call::<_, TaskList>(&key, &request, reach.timeout())
            .await
        {
            Ok(list) => list,
            Err(e) => return failed(e),
        };
        if reach.json {
            print_json(&list)?;
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "{:<8} {:<10} {:<8} {:>4} {:>3}  {:<28} reason",
            "task", "state", "robot", "prio", "try", "places"
        );
        for t in &list.tasks {
            println!(
                "{:<8} {:<10} {:<8} {:>4} {:>3}  {:<28} {}",
                t.id,
                t.state.as_str(),
                t.robot.as_deref().unwrap_or("-"),
                t.priority,
                t.attempts,
                places(&t.places),
                t.reason.as_deref().unwrap_or("")
            );
        }
        Ok(ExitCode::SUCCESS)
    })
}

pub(crate) fn status(args: StatusArgs) -> Result<ExitCode> {
    let reach = &args.reach;
    let key = proto::keys::Keys::new(&reach.namespace)?.all_goal_statuses();
    let request = StatusRequest::default();
    let wait = reach.timeout().min(Duration::from_secs(3));
    reach.with_bus(async |bus| {
        let mut all: Vec<GoalStatus> =
            match bus.call_all::<_, GoalStatus>(&key, &request, wait).await {
                Ok(replies) => replies.into_iter().filter_map(|(_, r)| r.ok()).collect(),
                Err(e) => return failed(e),
            };
        all.sort_by(|a, b| a.robot.cmp(&b.robot));
        all.dedup_by(|a, b| a.robot == b.robot);
        if all.is_empty() {
            bail!(
                "no robot answered in namespace `{}` (is the fleet running?)",
                reach.namespace
            );
        }
        if reach.json {
            for s in &all {
                print_json(s)?;
            }
            return Ok(ExitCode::SUCCESS);
        }
        println!(
            "{:<8} {:<14} {:<18} {:<10} {:>9} {:>9}  place",
            "robot", "mode", "goal", "state", "left", "eta"
        );
        for s in &all {
            println!(
                "{:<8} {:<14} {:<18} {:<10} {:>9.1} {:>9.1}  {}",
                s.robot,
                s.mode.as_str(),
                s.id.as_deref().unwrap_or("-"),
                s.state.as_str(),
                s.distance_remaining,
                s.eta,
                s.goal.map_or_else(|| "-".into(), |g| places(&[g]))
            );
        }
        Ok(ExitCode::SUCCESS)
    })
}

#[cfg(test)]
mod tests {
    use super::point;

    #[test]
    fn places_are_x_comma_y() {
        assert_eq!(point("1.5,-2"), Ok([1.5, -2.0]));
        assert_eq!(point(" 3 , 4 "), Ok([3.0, 4.0]));
        assert!(point("1").is_err());
        assert!(point("1,2,3").is_err());
        assert!(point("nan,1").is_err());
        assert!(point("a,1").is_err());
    }
}
