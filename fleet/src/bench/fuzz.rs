//! `fleet bench fuzz`: a serving fleet under a seeded stream of goal, cancel and task
//! requests, good, odd and broken, sent as a client outside the fleet would (raw queries:
//! JSON text, bincode and garbage bytes), then asked to do real work.
//!
//! Every request must be answered: accepted, or refused with a coded error (`PlanError`). A
//! request that gets no answer, or an answer that is neither, is counted as such. After the
//! stream, every robot gets a task to a free place and the fleet must complete them all:
//! a fleet that is still running and still does its work. The figures are written to
//! `fuzz.json`; `fleet bench fuzz` exits 1 when a request went unanswered, an answer could
//! not be read, a task was not completed or the fleet did not end cleanly.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use proto::Point;
use proto::keys::Role;
use proto::mission::{GoalAccepted, TaskAccepted, TaskListRequest, TaskRequest, TaskState};
use rand::{Rng, RngExt, SeedableRng};
use serde::Serialize;
use tokio_util::sync::CancellationToken;
use transport::{Bus, RawAnswer};

use crate::FleetError;
use crate::bench::lifelong::{Places, Serving};
use crate::launch::run::LaunchConfig;

/// How long one request may wait for its answer (a goal is planned before it is accepted).
const ANSWER: Duration = Duration::from_secs(30);

/// How long the final tasks may take, in wall time.
const WORK: Duration = Duration::from_secs(600);

/// What `fleet bench fuzz` runs.
#[derive(Clone, Debug)]
pub struct FuzzOptions {
    /// A serving scenario (`[run] until = "stopped"`, or made to serve).
    pub scenario: PathBuf,
    /// Requests to send.
    pub requests: usize,
    /// The seed of the requests.
    pub seed: u64,
    /// Where the run and fuzz.json go.
    pub out: PathBuf,
}

/// What the fuzzing measured.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Fuzz {
    /// The scenario.
    pub scenario: String,
    /// Requests sent.
    pub requests: usize,
    /// Requests sent, by kind.
    pub kinds: BTreeMap<String, usize>,
    /// Accepted (a goal's or a task's id, a cancel's status, a list).
    pub accepted: usize,
    /// Refused, by error code.
    pub refused: BTreeMap<String, usize>,
    /// Requests nothing answered within 30 s.
    pub unanswered: usize,
    /// Answers that were neither an answer nor a coded error.
    pub unreadable: usize,
    /// The kinds of the requests unanswered or answered unreadably, with one example each.
    pub problems: BTreeMap<String, (usize, String)>,
    /// Tasks given to the fleet after the stream, one per robot.
    pub tasks_after: usize,
    /// ... and completed.
    pub completed_after: usize,
    /// Whether the fleet ended as it should (Ctrl-C, no contact, no child dead for good).
    pub clean_end: bool,
    /// Wall seconds of the stream.
    pub wall_time: f64,
}

/// One request: its kind (for the tally), key, bytes and encoding.
struct Request {
    kind: &'static str,
    key: String,
    payload: Vec<u8>,
    encoding: &'static str,
}

impl Request {
    fn new(kind: &'static str, key: String, payload: Vec<u8>, encoding: &'static str) -> Request {
        Request {
            kind,
            key,
            payload,
            encoding,
        }
    }
}

/// The stream of requests, seeded.
struct Stream {
    rng: rand_pcg::Pcg64Mcg,
    places: Places,
    robots: Vec<String>,
    keys: proto::keys::Keys,
    bounds: (Point, Point),
}

impl Stream {
    /// A place: mostly free ones, sometimes anywhere in or near the bounds (in walls, out).
    fn place(&mut self) -> Point {
        if self.rng.random_bool(0.6) {
            return self.places.next();
        }
        let (lo, hi) = self.bounds;
        let (w, h) = (hi[0] - lo[0], hi[1] - lo[1]);
        [
            self.rng.random_range(lo[0] - 0.2 * w..hi[0] + 0.2 * w),
            self.rng.random_range(lo[1] - 0.2 * h..hi[1] + 0.2 * h),
        ]
    }

    fn robot(&mut self) -> String {
        if self.rng.random_bool(0.1) {
            return format!("ghost{}", self.rng.random_range(0..100));
        }
        self.robots[self.rng.random_range(0..self.robots.len())].clone()
    }

    fn places_json(&mut self, n: usize) -> serde_json::Value {
        (0..n).map(|_| self.place()).collect::<Vec<_>>().into()
    }

    /// A goal request, mostly well formed.
    fn goal(&mut self) -> serde_json::Value {
        let waypoints = match self.rng.random_range(0..10) {
            0 => 65 + self.rng.random_range(0..10),
            1..=3 => self.rng.random_range(1..4),
            _ => 0,
        };
        let mut g = serde_json::json!({ "version": 1, "goal": self.place() });
        if waypoints > 0 {
            g["waypoints"] = self.places_json(waypoints);
        }
        if self.rng.random_bool(0.3) {
            g["heading"] = self.rng.random_range(-4.0..4.0).into();
        }
        if self.rng.random_bool(0.2) {
            g["id"] = format!("fz{}", self.rng.random_range(0..1000)).into();
        }
        g
    }

    /// A task request, mostly well formed.
    fn task(&mut self) -> serde_json::Value {
        let n = match self.rng.random_range(0..12) {
            0 => 0,
            1 => 65,
            2..=4 => self.rng.random_range(2..4),
            _ => 1,
        };
        let mut t = serde_json::json!({ "version": 1, "places": self.places_json(n) });
        if self.rng.random_bool(0.3) {
            t["priority"] = self.rng.random_range(-1_000_000i64..1_000_000).into();
        }
        if self.rng.random_bool(0.2) {
            t["robots"] = vec![self.robot()].into();
        }
        t
    }

    /// Breaks a well-formed request: a value of the wrong type or out of range, a field
    /// missing or unknown, a version from the future, text that is no JSON.
    fn break_json(&mut self, mut v: serde_json::Value) -> Vec<u8> {
        let obj = v.as_object_mut().expect("requests are objects");
        let field = obj.keys().next().cloned().unwrap_or_default();
        match self.rng.random_range(0..8) {
            0 => {
                obj.insert("version".into(), 99.into());
            }
            1 => {
                obj.remove("goal");
                obj.remove("places");
            }
            2 => {
                obj.insert("extra".into(), true.into());
            }
            3 => {
                obj.insert(field, "x".into());
            }
            4 => {
                // JSON has no NaN: what a careless client sends is the bare word.
                let text = serde_json::to_string(&v).unwrap_or_default();
                return text
                    .replacen(|c: char| c.is_ascii_digit(), "NaN", 1)
                    .into_bytes();
            }
            5 => {
                let text = serde_json::to_string(&v).unwrap_or_default();
                return text
                    .replacen(|c: char| c.is_ascii_digit(), "1e999", 1)
                    .into_bytes();
            }
            6 => {
                let text = serde_json::to_string(&v).unwrap_or_default();
                let cut = self.rng.random_range(0..text.len().max(1));
                return text.as_bytes()[..cut].to_vec();
            }
            _ => {
                obj.insert("goal".into(), serde_json::json!([1e308, -1e308]));
                obj.insert("places".into(), serde_json::json!([[1e308, 0.0]]));
            }
        }
        serde_json::to_vec(&v).unwrap_or_default()
    }

    fn garbage(&mut self) -> Vec<u8> {
        let n = self.rng.random_range(0..64);
        let mut b = vec![0u8; n];
        self.rng.fill_bytes(&mut b);
        b
    }

    /// The next request.
    fn next(&mut self) -> Request {
        const JSON: &str = "application/json";
        let keys = self.keys.clone();
        let goal_key = |r: &str| keys.robot_goal(r).unwrap_or_else(|_| keys.tasks());
        let json = |v: &serde_json::Value| serde_json::to_vec(v).unwrap_or_default();
        let at = |kind, key, payload| Request::new(kind, key, payload, JSON);
        match self.rng.random_range(0..20) {
            0..=4 => {
                let (r, g) = (self.robot(), self.goal());
                at("goal", goal_key(&r), json(&g))
            }
            5..=7 => {
                let (r, g) = (self.robot(), self.goal());
                at("goal, broken", goal_key(&r), self.break_json(g))
            }
            8..=10 => at("task", keys.tasks(), json(&self.task())),
            11..=12 => {
                let t = self.task();
                at("task, broken", keys.tasks(), self.break_json(t))
            }
            13 => {
                let key = keys
                    .robot_cancel(&self.robot())
                    .unwrap_or_else(|_| keys.tasks());
                at("cancel", key, json(&serde_json::json!({ "version": 1 })))
            }
            14 => {
                let id = format!("t{}", self.rng.random_range(0..200));
                let c = serde_json::json!({ "version": 1, "id": id });
                at("task cancel", keys.task_cancel(), json(&c))
            }
            15 => {
                let l = serde_json::json!({ "version": 1, "open": self.rng.random_bool(0.5) });
                at("task list", keys.task_list(), json(&l))
            }
            16..=17 => {
                let r = self.robot();
                let key = if self.rng.random_bool(0.5) {
                    goal_key(&r)
                } else {
                    keys.tasks()
                };
                let bytes = self.garbage();
                Request::new(
                    "bincode garbage",
                    key,
                    bytes,
                    proto::codec::BINCODE_ENCODING,
                )
            }
            18 => at("json garbage", keys.tasks(), self.garbage()),
            _ => {
                let r = self.robot();
                let g = json(&self.goal());
                Request::new("unknown encoding", goal_key(&r), g, "text/csv")
            }
        }
    }
}

/// Tallies `answer` to `request` into `m`.
fn tally(m: &mut Fuzz, request: &Request, answer: Option<RawAnswer>) {
    let problem = |m: &mut Fuzz| {
        let example = format!(
            "{} {}: {}",
            request.key,
            request.encoding,
            String::from_utf8_lossy(&request.payload)
        );
        let e = m
            .problems
            .entry(request.kind.to_owned())
            .or_insert((0, example));
        e.0 += 1;
    };
    match answer {
        None => {
            m.unanswered += 1;
            problem(m);
        }
        Some(a) if a.error => match a.refusal() {
            Some(e) => *m.refused.entry(e.error.to_string()).or_default() += 1,
            None => {
                m.unreadable += 1;
                problem(m);
            }
        },
        Some(a) => {
            let readable = a.answer::<GoalAccepted>().is_some()
                || a.answer::<TaskAccepted>().is_some()
                || a.answer::<proto::mission::GoalStatus>().is_some()
                || a.answer::<proto::mission::TaskStatus>().is_some()
                || a.answer::<proto::mission::TaskList>().is_some();
            if readable {
                m.accepted += 1;
            } else {
                m.unreadable += 1;
                problem(m);
            }
        }
    }
}

/// Runs the fuzzing bench.
///
/// # Errors
/// The scenario cannot be read, the fleet cannot start, or the bus fails.
pub async fn fuzz(options: &FuzzOptions, shutdown: &CancellationToken) -> Result<Fuzz, FleetError> {
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let s = proto::Scenario::load(&options.scenario)?;
    let ns = format!("fuzz-{}", std::process::id());
    let dir = out.join("run");
    let _ = std::fs::remove_dir_all(&dir);
    let mut launch = LaunchConfig::new(&options.scenario);
    launch.out = Some(dir.clone());
    launch.namespace = Some(ns.clone());
    let fleet = Serving::start(launch, &ns, shutdown).await?;
    let result = stream(options, &s, &fleet.bus, shutdown).await;
    let outcome = fleet.stop().await?;
    let mut m = result?;
    m.scenario = options.scenario.display().to_string();
    m.clean_end = outcome.report.success && outcome.report.contacts.is_empty();
    let json = serde_json::to_string_pretty(&m).map_err(|e| FleetError::io(out, e.into()))?;
    let file = out.join("fuzz.json");
    std::fs::write(&file, json + "\n").map_err(|e| FleetError::io(&file, e))?;
    Ok(m)
}

/// Sends the stream, then a task per robot, and waits for them.
async fn stream(
    options: &FuzzOptions,
    s: &proto::Scenario,
    bus: &Bus,
    shutdown: &CancellationToken,
) -> Result<Fuzz, FleetError> {
    bus.wait_for(Role::Dispatcher, Duration::from_secs(300))
        .await?;
    // Every robot's agent up (a query before its queryable is declared has no answer).
    let until = Instant::now() + Duration::from_secs(300);
    while bus.alive(Role::Agent).await?.len() < s.robots.len() && Instant::now() < until {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    let world = s.collision_world(0.0);
    let (lo, hi) = world.free_bounds();
    let mut st = Stream {
        rng: rand_pcg::Pcg64Mcg::seed_from_u64(options.seed ^ 0xf022),
        places: Places::new(s, options.seed),
        robots: s.robots.iter().map(|r| r.id.clone()).collect(),
        keys: bus.keys().clone(),
        bounds: ([lo.x, lo.y], [hi.x, hi.y]),
    };
    let mut m = Fuzz::default();
    let started = Instant::now();
    for _ in 0..options.requests {
        if shutdown.is_cancelled() {
            break;
        }
        let r = st.next();
        *m.kinds.entry(r.kind.to_owned()).or_default() += 1;
        m.requests += 1;
        let answer = bus
            .call_raw(&r.key, r.payload.clone(), r.encoding, ANSWER)
            .await
            .map_err(|e| FleetError::io(&options.out, std::io::Error::other(e.to_string())))?;
        tally(&mut m, &r, answer);
    }
    m.wall_time = started.elapsed().as_secs_f64();
    work_after(&mut m, &mut st, bus, shutdown).await;
    Ok(m)
}

/// One task per robot to a free place after the stream, followed until they are done.
async fn work_after(m: &mut Fuzz, st: &mut Stream, bus: &Bus, shutdown: &CancellationToken) {
    let keys = bus.keys().clone();
    let mut ids = Vec::new();
    for robot in st.robots.clone() {
        let mut task = TaskRequest::to(vec![st.places.next()]);
        task.robots = vec![robot];
        if let Ok(a) = bus
            .call::<_, TaskAccepted>(&keys.tasks(), &task, ANSWER)
            .await
        {
            ids.push(a.id);
        }
    }
    m.tasks_after = st.robots.len();
    let until = Instant::now() + WORK;
    while Instant::now() < until && !shutdown.is_cancelled() {
        let list = bus
            .call::<_, proto::mission::TaskList>(
                &keys.task_list(),
                &TaskListRequest::default(),
                ANSWER,
            )
            .await
            .unwrap_or_default();
        m.completed_after = list
            .tasks
            .iter()
            .filter(|t| ids.contains(&t.id) && t.state == TaskState::Succeeded)
            .count();
        if m.completed_after == ids.len() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(500)).await;
    }
}

/// The figures as a table.
pub fn fuzz_table(m: &Fuzz) -> String {
    let mut out = format!(
        "{} requests in {:.0} s: {} accepted, {} refused, {} unanswered, {} unreadable\n",
        m.requests,
        m.wall_time,
        m.accepted,
        m.refused.values().sum::<usize>(),
        m.unanswered,
        m.unreadable
    );
    for (code, n) in &m.refused {
        out += &format!("  refused {code}: {n}\n");
    }
    for (kind, n) in &m.kinds {
        out += &format!("  sent {kind}: {n}\n");
    }
    for (kind, (n, example)) in &m.problems {
        out += &format!("  not answered as it should ({kind}): {n}, e.g. {example}\n");
    }
    out += &format!(
        "afterwards: {}/{} tasks completed, fleet ended {}\n",
        m.completed_after,
        m.tasks_after,
        if m.clean_end { "cleanly" } else { "badly" }
    );
    out
}
