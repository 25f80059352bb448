//! Goals at run time, on the bus: the agent's queryables `fleet/<ns>/robots/*/goal`,
//! `.../cancel` and `.../goal/status`, and the status it publishes.
//!
//! A goal is checked before it is accepted: the request's values (decoding), its size
//! (`too_large`), each place against the robot's map (`goal_out_of_bounds`,
//! `goal_in_obstacle`, naming `goal` or `waypoints[i]`), and a path for every leg from the
//! planner (`unreachable`). Only then does it replace the robot's goal ([`Mission::accept`])
//! and get its id back; every refusal is counted and logged, and changes nothing. A query for
//! a robot of the scenario hosted by another agent is left to that agent; one for a robot the
//! scenario does not have is answered `unknown_robot` (by every agent: the first answer is
//! as good as any).
//!
//! After each tick the robot's mission moves on ([`advance`]): the next leg at a waypoint,
//! success at the goal. Its [`GoalStatus`] is published on every change and once a second.

use std::sync::atomic::Ordering;
use std::time::Duration;

use proto::Scenario;
use proto::mission::{CancelRequest, GoalAccepted, GoalRequest, GoalStatus, StatusRequest};
use proto::msg::{ErrorCode, PROTOCOL_VERSION, Plan, PlanError};
use proto::scenario::PlaceError;
use tracing::{info, warn};
use transport::{Bus, Call, Service, TransportError};

use crate::AgentError;
use crate::hosted::{AgentStats, Hosted};
use crate::mission::{Leg, Next};
use crate::plan_client::{Around, PlanClient};

/// How long the planner may take for the legs of one goal before it is refused.
const PLAN_PATIENCE: Duration = Duration::from_secs(10);

/// The agent's goal queryables.
pub(crate) struct GoalServices {
    goal: Service<GoalRequest>,
    cancel: Service<CancelRequest>,
    status: Service<StatusRequest>,
}

/// A query to one of them.
pub(crate) enum Request {
    Goal(Call, Result<GoalRequest, PlanError>),
    Cancel(Call, Result<CancelRequest, PlanError>),
    Status(Call),
}

impl GoalServices {
    /// Declares the queryables on every robot's keys.
    pub(crate) async fn open(bus: &Bus) -> Result<GoalServices, TransportError> {
        let keys = bus.keys();
        Ok(GoalServices {
            goal: bus
                .serve(&keys.all_robot_goals(), GoalRequest::exceeds)
                .await?,
            cancel: bus.serve(&keys.all_robot_cancels(), |_| None).await?,
            status: bus.serve(&keys.all_goal_statuses(), |_| None).await?,
        })
    }

    /// The next query; `None` when the session closed.
    pub(crate) async fn next(&self) -> Option<Request> {
        tokio::select! {
            c = self.goal.next() => c.map(|(call, r)| Request::Goal(call, r)),
            c = self.cancel.next() => c.map(|(call, r)| Request::Cancel(call, r)),
            c = self.status.next() => c.map(|(call, _)| Request::Status(call)),
        }
    }
}

/// What handling a query needs besides the robots.
pub(crate) struct Context<'a> {
    pub bus: &'a Bus,
    pub scenario: &'a Scenario,
    pub client: &'a PlanClient<'a>,
    pub stats: &'a AgentStats,
}

/// Answers `request` at fleet time `t`.
///
/// # Errors
/// The bus failed (an answer or a publication could not be sent).
pub(crate) async fn handle(
    request: Request,
    hosted: &mut [Hosted],
    t: f64,
    cx: &Context<'_>,
) -> Result<(), AgentError> {
    match request {
        Request::Status(call) => {
            for h in hosted.iter() {
                let key = cx
                    .bus
                    .keys()
                    .robot_goal_status(h.driver.id())
                    .map_err(TransportError::from)?;
                if transport::key_matches(call.key(), &key) {
                    call.reply_at(&key, &h.mission.status(&h.driver, t)).await?;
                }
            }
            Ok(())
        }
        Request::Goal(call, request) => {
            let Some(h) = robot_of(&call, hosted, cx).await? else {
                return Ok(());
            };
            match request {
                Ok(goal) => take_goal(call, goal, h, t, cx).await,
                Err(e) => refuse(call, h.driver.id(), e, cx).await,
            }
        }
        Request::Cancel(call, request) => {
            let Some(h) = robot_of(&call, hosted, cx).await? else {
                return Ok(());
            };
            match request {
                Ok(cancel) => {
                    if h.mission
                        .cancel(cancel.id.as_deref(), "canceled by a client")
                    {
                        info!(robot = %h.driver.id(), id = ?h.mission.id(), stamp = t, "goal canceled; holding here");
                        h.driver.hold();
                        publish_status(h, t).await?;
                    }
                    call.reply(&h.mission.status(&h.driver, t)).await?;
                    Ok(())
                }
                Err(e) => refuse(call, h.driver.id(), e, cx).await,
            }
        }
    }
}

/// The hosted robot a goal or cancel query is for; `None` when it is not hosted here (then
/// a robot the scenario does not have is refused `unknown_robot`).
async fn robot_of<'h>(
    call: &Call,
    hosted: &'h mut [Hosted],
    cx: &Context<'_>,
) -> Result<Option<&'h mut Hosted>, AgentError> {
    let id = cx
        .bus
        .keys()
        .robot_of(call.key())
        .unwrap_or_default()
        .to_owned();
    if let Some(h) = hosted.iter_mut().find(|h| h.driver.id() == id) {
        return Ok(Some(h));
    }
    if cx.scenario.robot(&id).is_none() && !id.contains('*') {
        cx.stats.bad_requests.fetch_add(1, Ordering::Relaxed);
        warn!(robot = %id, key = %call.key(), "refused a goal for a robot the fleet does not have");
        let e = PlanError::new(
            ErrorCode::UnknownRobot,
            format!("the fleet has no robot `{id}`"),
        );
        // The query is answered once by each agent; a closed one is not a failure.
        let _ = call.reject(&e).await;
    }
    Ok(None)
}

/// Refuses a request: counted, logged, answered with `error`.
async fn refuse(
    call: Call,
    robot: &str,
    error: PlanError,
    cx: &Context<'_>,
) -> Result<(), AgentError> {
    cx.stats.bad_requests.fetch_add(1, Ordering::Relaxed);
    warn!(robot, key = %call.key(), code = %error.error, message = %error.message, "refused a request");
    call.reject(&error).await?;
    Ok(())
}

/// Checks, plans and takes goal `goal` for `h`, or refuses it.
async fn take_goal(
    call: Call,
    goal: GoalRequest,
    h: &mut Hosted,
    t: f64,
    cx: &Context<'_>,
) -> Result<(), AgentError> {
    let places = goal.places();
    let n = goal.waypoints.len();
    let field = |i: usize| {
        if i < n {
            format!("waypoints[{i}]")
        } else {
            "goal".to_owned()
        }
    };
    for (i, p) in places.iter().enumerate() {
        if let Err(e) = cx.scenario.place_on(h.driver.map(), *p) {
            let code = match e {
                PlaceError::OutOfBounds(_) => ErrorCode::GoalOutOfBounds,
                PlaceError::InObstacle(_) => ErrorCode::GoalInObstacle,
            };
            let error = PlanError::new(code, format!("{}: {e}", field(i)));
            return refuse(call, h.driver.id(), error, cx).await;
        }
    }
    let here = [h.driver.position().x, h.driver.position().y];
    let mut plans: Vec<Plan> = Vec::with_capacity(places.len());
    for (i, to) in places.iter().enumerate() {
        let from = if i == 0 { here } else { places[i - 1] };
        match leg(h, from, *to, cx).await {
            Ok(Some(plan)) => plans.push(plan),
            Ok(None) => return Ok(()),
            Err(e) => {
                let error = PlanError::new(e.error, format!("{}: {}", field(i), e.message));
                return refuse(call, h.driver.id(), error, cx).await;
            }
        }
    }
    let id = match goal.id {
        Some(id) => id,
        None => h.mission.make_id(t),
    };
    let mut plans = plans.into_iter();
    let Some(first) = plans.next() else {
        return Ok(());
    };
    let legs: Vec<Leg> = places[1..]
        .iter()
        .zip(plans)
        .map(|(to, plan)| Leg {
            to: *to,
            plan: Some(plan),
        })
        .collect();
    let replaced = h.mission.accept(id.clone(), places[0], legs, t);
    h.driver.set_goal(places[0]);
    h.driver.set_path(&first.waypoints, first.min_clearance);
    h.path.put(&first).await?;
    cx.stats.goals.fetch_add(1, Ordering::Relaxed);
    info!(robot = %h.driver.id(), %id, ?replaced, places = places.len(), stamp = t, "goal accepted");
    publish_status(h, t).await?;
    call.reply(&GoalAccepted {
        version: PROTOCOL_VERSION,
        robot: h.driver.id().to_owned(),
        id,
        stamp: t,
    })
    .await?;
    Ok(())
}

/// A path for `h`'s robot from `from` to `to` on the service's map, or the error a goal
/// through it gets; `Ok(None)` on shutdown.
async fn leg(
    h: &Hosted,
    from: proto::Point,
    to: proto::Point,
    cx: &Context<'_>,
) -> Result<Option<Plan>, PlanError> {
    match cx
        .client
        .plan_leg(&h.driver, from, to, Around::ServiceMap, PLAN_PATIENCE)
        .await
    {
        Ok(Some(plan)) if plan.feasible => Ok(Some(plan)),
        Ok(Some(_)) => Err(PlanError::new(
            ErrorCode::Unreachable,
            format!("no collision-free path from {from:?} to {to:?}"),
        )),
        Ok(None) => Ok(None),
        Err(AgentError::Refused { code, message, .. }) => Err(PlanError::new(
            match code {
                ErrorCode::GoalInObstacle | ErrorCode::GoalOutOfBounds => code,
                _ => ErrorCode::Unreachable,
            },
            message,
        )),
        Err(e) => Err(PlanError::new(ErrorCode::Overloaded, e.to_string())),
    }
}

/// Moves `h`'s mission on after its tick at `t`: the next leg at a waypoint (planned now when
/// it was not at acceptance), success at the goal, an abort without progress; publishes the
/// status when it changed, and once a second.
///
/// # Errors
/// The bus failed.
pub(crate) async fn advance(h: &mut Hosted, t: f64, cx: &Context<'_>) -> Result<(), AgentError> {
    if let Next::Leg { to, plan } = h.mission.after_tick(&h.driver, t) {
        h.driver.set_goal(to);
        let here = [h.driver.position().x, h.driver.position().y];
        let plan = match plan {
            Some(plan) => Some(*plan),
            None => match leg(h, here, to, cx).await {
                Ok(plan) => plan,
                Err(e) => {
                    h.mission
                        .abort(format!("no path to the next waypoint: {}", e.message));
                    h.driver.hold();
                    None
                }
            },
        };
        if let Some(plan) = plan {
            h.driver.set_path(&plan.waypoints, plan.min_clearance);
            h.path.put(&plan).await?;
        }
    }
    if h.mission.changed() || t - h.status_at >= 1.0 - 1e-9 {
        publish_status(h, t).await?;
    }
    Ok(())
}

/// Publishes `h`'s goal status at `t`.
async fn publish_status(h: &mut Hosted, t: f64) -> Result<(), AgentError> {
    let status: GoalStatus = h.mission.status(&h.driver, t);
    h.status.put(&status).await?;
    h.mission.published();
    h.status_at = t;
    Ok(())
}
