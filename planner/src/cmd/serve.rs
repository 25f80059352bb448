//! `planner serve` and `planner request`: the plan service on the bus, and one request to it.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Args;
use proto::Scenario;

#[derive(Args)]
pub(crate) struct ServeArgs {
    /// The scenario whose map (bounds, obstacles) and planner settings the service uses.
    #[arg(long)]
    scenario: PathBuf,
    /// Planning threads (default: the cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Requests that may wait for a worker before `overloaded` is answered (default: 64 per
    /// worker).
    #[arg(long)]
    queue: Option<usize>,
    /// The largest iteration budget a request may ask for.
    #[arg(long, default_value_t = 100_000)]
    max_iterations: usize,
    /// The most inline obstacles a request may carry (more: `too_large`).
    #[arg(long, default_value_t = proto::msg::PlanLimits::default().max_obstacles)]
    max_obstacles: usize,
    /// The most polygon vertices, all inline polygons together (more: `too_large`).
    #[arg(long, default_value_t = proto::msg::PlanLimits::default().max_vertices)]
    max_vertices: usize,
    /// Seconds a worker plans one request before answering `deadline_exceeded`.
    #[arg(long, default_value_t = planner::service::DEFAULT_DEADLINE.as_secs_f64(), value_parser = cli::positive)]
    deadline: f64,
    /// This instance's id in its liveliness token.
    #[arg(long)]
    id: Option<String>,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

#[derive(Args)]
pub(crate) struct RequestArgs {
    /// Start, `x,y`.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    start: [f64; 2],
    /// Goal, `x,y`.
    #[arg(long, value_parser = parse_point, allow_hyphen_values = true)]
    goal: [f64; 2],
    /// The robot the path is for.
    #[arg(long, default_value = "cli")]
    robot: String,
    /// The optimizer (isahs, nghs, hs, pso, de).
    #[arg(long)]
    algorithm: Option<String>,
    /// The seed.
    #[arg(long)]
    seed: Option<u64>,
    /// T, iterations of the harmony family.
    #[arg(long)]
    iterations: Option<usize>,
    /// The robot's radius.
    #[arg(long)]
    radius: Option<f64>,
    /// The margin to keep from static obstacles beyond the radius (default: the service's).
    #[arg(long)]
    clearance: Option<f64>,
    /// The faithful optimizer alone.
    #[arg(long)]
    raw: bool,
    /// Print the reply as one JSON object (default: a summary).
    #[arg(long)]
    json: bool,
    /// Seconds to wait for a planner to appear and answer.
    #[arg(long, default_value_t = 10.0, value_parser = cli::positive)]
    timeout: f64,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn parse_point(s: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    match parts.as_slice() {
        [x, y] => Ok([
            x.parse().map_err(|e| format!("`{x}`: {e}"))?,
            y.parse().map_err(|e| format!("`{y}`: {e}"))?,
        ]),
        _ => Err(format!("expected x,y, got `{s}`")),
    }
}

pub(crate) fn serve(args: ServeArgs) -> Result<ExitCode> {
    let scenario = Scenario::load(&args.scenario)?;
    let mut config = planner::service::ServiceConfig::new(scenario);
    if let Some(w) = args.workers {
        config.workers = w.max(1);
        config.queue = 4 * config.workers;
    }
    if let Some(q) = args.queue {
        config.queue = q;
    }
    config.max_iterations = args.max_iterations;
    config.limits = proto::msg::PlanLimits {
        max_obstacles: args.max_obstacles,
        max_vertices: args.max_vertices,
    };
    config.deadline = std::time::Duration::try_from_secs_f64(args.deadline)
        .with_context(|| format!("--deadline {}", args.deadline))?;
    if let Some(id) = args.id {
        config.id = id;
    }
    let transport = transport::TransportConfig::from(&args.transport);
    cli::run_with_bus(
        transport,
        proto::keys::Role::Planner,
        |bus, shutdown| async move {
            let stats = std::sync::Arc::new(planner::service::ServiceStats::default());
            let result = planner::service::run(config, bus, shutdown, stats.clone()).await;
            use std::sync::atomic::Ordering::Relaxed;
            tracing::info!(
                served = stats.served.load(Relaxed),
                rejected = stats.rejected.load(Relaxed),
                overloaded = stats.overloaded.load(Relaxed),
                "planner service stopped"
            );
            result.context("planner service")?;
            Ok(ExitCode::SUCCESS)
        },
    )
}

pub(crate) fn request(args: RequestArgs) -> Result<ExitCode> {
    let timeout = std::time::Duration::from_secs_f64(args.timeout);
    let transport = transport::TransportConfig::from(&args.transport);
    let mut request = proto::msg::PlanRequest::new(args.robot, args.start, args.goal);
    request.algorithm = args.algorithm;
    request.seed = args.seed;
    request.iterations = args.iterations;
    request.radius = args.radius;
    request.clearance = args.clearance;
    request.raw = args.raw.then_some(true);
    cli::runtime_for(transport.uses_tls())?.block_on(async move {
        let bus = transport::Bus::open(transport, proto::keys::Role::Client)
            .await
            .context("opening the transport")?;
        let found = bus.wait_for(proto::keys::Role::Planner, timeout).await;
        let result = match found {
            Ok(_) => bus.request_plan(&request, timeout).await,
            Err(e) => Err(e.into()),
        };
        bus.close().await;
        match result {
            Ok(reply) => {
                if args.json {
                    println!("{}", serde_json::to_string(&reply)?);
                } else {
                    println!(
                        "{}: {} path via {:?}, length {:.3}, clearance {} ({} waypoints, {:.1} ms)",
                        reply.robot,
                        if reply.feasible {
                            "collision-free"
                        } else {
                            "colliding"
                        },
                        reply.method,
                        reply.length,
                        reply
                            .min_clearance
                            .map_or_else(|| "unknown".to_owned(), |c| format!("{c:.3}")),
                        reply.waypoints.len(),
                        reply.elapsed_ms
                    );
                    for p in &reply.waypoints {
                        println!("  {:.3}, {:.3}", p[0], p[1]);
                    }
                }
                Ok(ExitCode::SUCCESS)
            }
            Err(transport::PlanCallError::Rejected(e)) => {
                if args.json {
                    println!("{}", serde_json::to_string(&e)?);
                }
                eprintln!("planner: request rejected: {}: {}", e.error, e.message);
                Ok(ExitCode::from(2))
            }
            Err(e) => Err(e).context("plan request"),
        }
    })
}
