//! `planner bench service`: the planner service under many robots asking at once.
//!
//! The service runs in this process as `planner serve` runs it, listening on a unix socket in
//! a temporary folder (no network interface); the clients are one other zenoh session, as an
//! agent process driving many robots is, with `--clients` requests in flight at once. Each
//! request is a complete plan between a seeded random pair of free places of the scenario's
//! world (its first robot's radius and clearance). A request answered `overloaded` (the
//! service's queue was full) is sent again after a backoff, as a robot agent does. Prints
//! plans per second of wall time, the round trip's p50 and p99, and the replies by code.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use map::world::Placement;
use planner::service::{self, ServiceConfig, ServiceStats};
use proto::Scenario;
use proto::keys::Role;
use proto::msg::{ErrorCode, PlanRequest};
use rand::{RngExt, SeedableRng};
use tokio::sync::Mutex;
use transport::{Bus, PlanCallError, TransportConfig};

#[derive(Args)]
pub(crate) struct ServiceArgs {
    /// The world planned in (its first robot gives the radius and clearance).
    #[arg(long, default_value = "scenarios/env2.toml")]
    scenario: PathBuf,
    /// Requests in flight at once.
    #[arg(long, default_value_t = 50)]
    clients: usize,
    /// Plans to be answered in all.
    #[arg(long, default_value_t = 2000)]
    requests: usize,
    /// The start–goal pairs' seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The service's planning threads (default: the cores).
    #[arg(long)]
    workers: Option<usize>,
}

/// How long a client waits for one reply before it counts the request as unanswered.
const REPLY_TIMEOUT: Duration = Duration::from_secs(30);

/// What the clients saw.
#[derive(Default)]
struct Tally {
    /// Round trips of the plans answered (ms).
    rtt: Vec<f64>,
    /// Planning time the service reported (ms).
    planned: Vec<f64>,
    /// Error replies by code, and transport failures under `unanswered`.
    refused: BTreeMap<String, usize>,
}

pub(crate) fn service(args: ServiceArgs) -> Result<ExitCode> {
    if args.clients == 0 || args.requests == 0 {
        bail!("--clients and --requests must be at least 1");
    }
    let scenario = Scenario::load(&args.scenario)?;
    let pairs = free_pairs(&scenario, args.requests, args.seed)
        .with_context(|| format!("{}: no free places", args.scenario.display()))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()?;
    let outcome = runtime.block_on(drive(&args, scenario, pairs))?;
    report(&args, &outcome);
    Ok(ExitCode::SUCCESS)
}

/// `n` seeded start–goal pairs of free places of `scenario`'s world, at least a tenth of its
/// diagonal apart; `None` when none is found.
fn free_pairs(scenario: &Scenario, n: usize, seed: u64) -> Option<Vec<([f64; 2], [f64; 2])>> {
    let robot = scenario.robots.first();
    let radius = robot.map_or(0.0, |r| r.radius);
    let world = scenario.collision_world(radius);
    let [x0, y0, x1, y1] = scenario.world.bounds;
    let apart = 0.1 * (x1 - x0).hypot(y1 - y0);
    let mut rng = planner::optim::SeededRng::seed_from_u64(seed);
    let mut free = || {
        (0..10_000).find_map(|_| {
            let p = [rng.random_range(x0..x1), rng.random_range(y0..y1)];
            (world.place(map::to_vector(p)) == Placement::Free).then_some(p)
        })
    };
    let mut pairs = Vec::with_capacity(n);
    while pairs.len() < n {
        let (a, b) = (free()?, free()?);
        if (a[0] - b[0]).hypot(a[1] - b[1]) >= apart {
            pairs.push((a, b));
        }
    }
    Some(pairs)
}

/// Runs the service and the clients until every pair was answered or refused.
async fn drive(
    args: &ServiceArgs,
    scenario: Scenario,
    pairs: Vec<([f64; 2], [f64; 2])>,
) -> Result<(Tally, Duration)> {
    let dir = TempDir::new()?;
    let endpoint = format!("unixsock-stream/{}", dir.0.join("plan.sock").display());
    let ns = format!("plan-bench-{}", std::process::id());
    let mut server = TransportConfig::new(&ns);
    server.listen = vec![endpoint.clone()];
    server.shm = false;
    let bus = Arc::new(Bus::open(server, Role::Planner).await?);
    let mut config = ServiceConfig::new(scenario.clone());
    if let Some(w) = args.workers {
        config.workers = w.max(1);
    }
    let shutdown = tokio_util::sync::CancellationToken::new();
    let served = tokio::spawn(service::run(
        config,
        bus.clone(),
        shutdown.clone(),
        Arc::new(ServiceStats::default()),
    ));
    let mut client = TransportConfig::new(&ns);
    client.connect = vec![endpoint];
    client.shm = false;
    let c = Arc::new(Bus::open(client, Role::Client).await?);
    c.wait_for(Role::Planner, Duration::from_secs(10)).await?;
    let robot = scenario.robots.first();
    let clearance = robot.map(|r| r.clearance_in(&scenario));
    let radius = robot.map(|r| r.radius);
    let queue = Arc::new(Mutex::new(pairs.into_iter().enumerate()));
    let tally = Arc::new(Mutex::new(Tally::default()));
    let began = Instant::now();
    let clients: Vec<_> = (0..args.clients)
        .map(|_| {
            let (c, queue, tally) = (c.clone(), queue.clone(), tally.clone());
            tokio::spawn(async move {
                loop {
                    let Some((i, (start, goal))) = queue.lock().await.next() else {
                        break;
                    };
                    let request = PlanRequest {
                        radius,
                        clearance,
                        ..PlanRequest::new(format!("r{i}"), start, goal)
                    };
                    ask(&c, &request, &tally).await;
                }
            })
        })
        .collect();
    for client in clients {
        client.await?;
    }
    let wall = began.elapsed();
    shutdown.cancel();
    let _ = served.await;
    let tally = std::mem::take(&mut *tally.lock().await);
    Ok((tally, wall))
}

/// The folder of the service's socket, removed however the bench ends.
struct TempDir(PathBuf);

impl TempDir {
    fn new() -> std::io::Result<TempDir> {
        let dir = std::env::temp_dir().join(format!("planner-bench-{}", std::process::id()));
        std::fs::create_dir_all(&dir)?;
        Ok(TempDir(dir))
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The first wait before a request answered `overloaded` is sent again; it doubles up to
/// [`MAX_BACKOFF`] (a robot agent's backoff).
const FIRST_BACKOFF: Duration = Duration::from_millis(100);

/// The longest wait between two tries.
const MAX_BACKOFF: Duration = Duration::from_secs(2);

/// Sends `request` until it is answered with a plan or a refusal other than `overloaded`.
async fn ask(c: &Bus, request: &PlanRequest, tally: &Mutex<Tally>) {
    let mut backoff = FIRST_BACKOFF;
    loop {
        let t = Instant::now();
        let reply = c.request_plan(request, REPLY_TIMEOUT).await;
        let mut tally = tally.lock().await;
        match reply {
            Ok(plan) => {
                tally.rtt.push(t.elapsed().as_secs_f64() * 1e3);
                tally.planned.push(plan.elapsed_ms);
                return;
            }
            Err(PlanCallError::Rejected(e)) if e.error == ErrorCode::Overloaded => {
                *tally
                    .refused
                    .entry("overloaded (sent again)".into())
                    .or_default() += 1;
            }
            Err(PlanCallError::Rejected(e)) => {
                *tally.refused.entry(e.error.to_string()).or_default() += 1;
                return;
            }
            Err(PlanCallError::Transport(_)) => {
                *tally.refused.entry("unanswered".into()).or_default() += 1;
                return;
            }
        }
        drop(tally);
        tokio::time::sleep(backoff).await;
        backoff = (backoff * 2).min(MAX_BACKOFF);
    }
}

fn report(args: &ServiceArgs, (tally, wall): &(Tally, Duration)) {
    let at = |v: &[f64], q: f64| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        planner::experiments::quantile(&v, q)
    };
    let secs = wall.as_secs_f64();
    println!(
        "{}: {} plans answered of {} requests, {} in flight at once, in {secs:.2} s",
        args.scenario.display(),
        tally.rtt.len(),
        args.requests,
        args.clients
    );
    println!(
        "{:.0} plans per second; round trip p50 {:.1} ms, p99 {:.1} ms; planning p50 {:.2} ms",
        tally.rtt.len() as f64 / secs,
        at(&tally.rtt, 0.5),
        at(&tally.rtt, 0.99),
        at(&tally.planned, 0.5)
    );
    for (code, n) in &tally.refused {
        println!("  {code}: {n}");
    }
}
