//! `planner`: plan global paths for a scenario's robots and reproduce the paper's tables.
//!
//! ```text
//! planner plan --scenario scenarios/env2.toml            # JSON Lines, one object per run
//! planner bench functions                                # Table 1
//! planner bench paths --svg runs/paths                   # Tables 2–3, with pictures
//! ```

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use planner::experiments::{self, FunctionBench, FunctionRow, PathBench, PathRow};
use planner::functions::Function;
use planner::optim::{IsahsParams, ParSchedule};
use planner::plan::{self, PlanMode, PlanOptions};
use proto::{Algorithm, Scenario};

#[derive(Parser)]
#[command(
    name = "planner",
    version,
    about = "Global path planning with ISAHS and its baselines"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Plan paths for the robots of a scenario; prints JSON Lines, one object per run.
    Plan(PlanArgs),
    /// Reproduce the paper's tables.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Serve plan requests on fleet/<ns>/planner/plan until Ctrl-C.
    Serve(ServeArgs),
    /// Send one plan request to a running service and print the reply.
    Request(RequestArgs),
}

#[derive(Args)]
struct ServeArgs {
    /// The scenario whose map (bounds, obstacles) and planner settings the service uses.
    #[arg(long)]
    scenario: PathBuf,
    /// Planning threads (default: the cores).
    #[arg(long)]
    workers: Option<usize>,
    /// Requests that may wait for a worker before `overloaded` is answered (default: 4 per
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
struct RequestArgs {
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

fn serve_command(args: ServeArgs) -> Result<ExitCode> {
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

fn request_command(args: RequestArgs) -> Result<ExitCode> {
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

#[derive(Args)]
struct PlanArgs {
    /// The scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Plan for this robot only (default: every robot of the file).
    #[arg(long)]
    robot: Option<String>,
    /// The optimizer (default: the scenario's, else isahs).
    #[arg(long)]
    algorithm: Option<Algorithm>,
    /// Seed of the first run; run i uses seed + i (default: the scenario's, else 1).
    #[arg(long)]
    seed: Option<u64>,
    /// Independent runs per robot.
    #[arg(long, default_value_t = 1)]
    runs: usize,
    /// The faithful optimizer alone: no visibility graph, no restarts, no tightening.
    #[arg(long)]
    raw: bool,
    /// Optimizer restarts per plan (default: the scenario's, else 4).
    #[arg(long)]
    restarts: Option<usize>,
    /// T, iterations of the harmony family (default: the scenario's, else 9000).
    #[arg(long)]
    iterations: Option<usize>,
    /// The margin to keep from static obstacles beyond the radius (default: the robot's,
    /// else the scenario's `[planner] clearance`, else 1). Where start and goal are not
    /// connected at that margin a smaller one is used; the plan's `min_clearance` says which.
    #[arg(long, value_parser = cli::non_negative)]
    clearance: Option<f64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum ParReading {
    /// PAR declines from PAR_max to PAR_min (the text and Fig. 3).
    Declining,
    /// Eq. (12) as printed (rises from 0).
    Printed,
}

impl From<ParReading> for ParSchedule {
    fn from(p: ParReading) -> Self {
        match p {
            ParReading::Declining => ParSchedule::Declining,
            ParReading::Printed => ParSchedule::Printed,
        }
    }
}

#[derive(Subcommand)]
enum BenchCommand {
    /// Table 1: the ten benchmark functions, D = 10, 30 runs.
    Functions {
        #[command(flatten)]
        common: BenchArgs,
    },
    /// Tables 2–3: static path planning on the shipped environments, 30 runs.
    Paths {
        /// Environments (default: scenarios/env1.toml, env2.toml, env3.toml).
        #[arg(long = "scenario")]
        scenarios: Vec<PathBuf>,
        #[command(flatten)]
        common: BenchArgs,
        /// Skip the complete planner's runs (raw optimizers only).
        #[arg(long)]
        raw_only: bool,
        /// Write a picture per environment and a convergence plot into this folder.
        #[arg(long)]
        svg: Option<PathBuf>,
    },
    /// The complete planner on a map made by a robot (map_server YAML): load time, plan time,
    /// and each path checked against the grid (touches a blocked cell? longer than 8-connected
    /// grid A*?).
    Map(MapArgs),
}

#[derive(Args)]
struct MapArgs {
    /// The map_server YAML file.
    #[arg(long)]
    map: PathBuf,
    /// Random connected start–goal pairs.
    #[arg(long, default_value_t = 50)]
    pairs: usize,
    /// The pairs' seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The robot's radius (metres).
    #[arg(long, default_value_t = 0.3)]
    radius: f64,
    /// The clearance it keeps beyond its radius.
    #[arg(long, default_value_t = 0.2)]
    clearance: f64,
    /// Unknown cells are free (default: blocked).
    #[arg(long)]
    unknown_free: bool,
    /// Every pair as JSON Lines after the summary.
    #[arg(long)]
    json: bool,
}

fn bench_map(args: MapArgs) -> Result<ExitCode> {
    let map = std::fs::canonicalize(&args.map)
        .with_context(|| format!("reading {}", args.map.display()))?;
    let text = format!(
        "[map]\nimage = {:?}\nunknown = \"{}\"\n[planner]\nclearance = {}\n",
        map.display().to_string(),
        if args.unknown_free { "free" } else { "blocked" },
        args.clearance
    );
    let began = std::time::Instant::now();
    let scenario = Scenario::from_toml(&text, &map)?;
    let world = scenario.collision_world(args.radius + args.clearance);
    if let Some((grid, _)) = world.grid() {
        let _ = grid.distance_field();
    }
    let load_ms = began.elapsed().as_secs_f64() * 1e3;
    let cfg = experiments::MapBench {
        pairs: args.pairs,
        seed: args.seed,
        radius: args.radius,
        clearance: args.clearance,
        min_length: 2.0,
    };
    let rows = experiments::bench_map(&cfg, &scenario)?;
    let mut ms: Vec<f64> = rows.iter().map(|r| r.ms).collect();
    ms.sort_by(f64::total_cmp);
    let at = |q: f64| {
        ms.get(((ms.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(f64::NAN)
    };
    let ratios: Vec<f64> = rows
        .iter()
        .filter(|r| r.feasible)
        .map(|r| r.length / r.grid_length)
        .collect();
    let worst = ratios.iter().copied().fold(0.0, f64::max);
    let mean = ratios.iter().sum::<f64>() / ratios.len().max(1) as f64;
    println!(
        "{}: {} obstacles (cell rectangles), load and build {load_ms:.0} ms",
        args.map.display(),
        world.obstacles().len()
    );
    println!(
        "{} pairs (seed {}, radius {}, clearance {}): {} feasible, {} touching a blocked cell, {} longer than grid A*",
        rows.len(),
        args.seed,
        args.radius,
        args.clearance,
        rows.iter().filter(|r| r.feasible).count(),
        rows.iter().filter(|r| r.touches).count(),
        rows.iter()
            .filter(|r| r.feasible && r.length > r.grid_length + 1e-9)
            .count(),
    );
    println!(
        "plan ms: median {:.1}, p95 {:.1}, max {:.1}; length / grid A*: mean {mean:.3}, worst {worst:.3}",
        at(0.5),
        at(0.95),
        at(1.0)
    );
    if args.json {
        for r in &rows {
            println!("{}", serde_json::to_string(r)?);
        }
    }
    let clean = rows
        .iter()
        .all(|r| r.feasible && !r.touches && r.length <= r.grid_length + 1e-9);
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Flags shared by both benchmarks.
#[derive(Args)]
struct BenchArgs {
    /// Independent runs per case and algorithm.
    #[arg(long, default_value_t = 30)]
    runs: usize,
    /// T of the harmony family; PSO and DE get T / 60 generations [default: 90000 for
    /// functions, 9000 for paths].
    #[arg(long)]
    iterations: Option<usize>,
    /// The reading of eq. (12) for ISAHS.
    #[arg(long, value_enum, default_value_t = ParReading::Declining)]
    par: ParReading,
    /// Seed of run 0.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// JSON Lines, one object per case and algorithm.
    #[arg(long)]
    json: bool,
}

impl BenchArgs {
    fn isahs(&self) -> IsahsParams {
        IsahsParams {
            par_schedule: self.par.into(),
            ..IsahsParams::default()
        }
    }
}

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("planner", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Plan(args) => plan_command(args),
        Command::Serve(args) => serve_command(args),
        Command::Request(args) => request_command(args),
        Command::Bench(BenchCommand::Map(args)) => bench_map(args),
        Command::Bench(BenchCommand::Functions { common }) => {
            let cfg = FunctionBench {
                runs: common.runs,
                iterations: common.iterations.unwrap_or(90_000),
                seed: common.seed,
                isahs: common.isahs(),
                ..FunctionBench::default()
            };
            let rows = experiments::bench_functions(&cfg, &Function::ALL, &Algorithm::ALL);
            print_function_rows(&rows, common.json)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench(BenchCommand::Paths {
            scenarios,
            common,
            raw_only,
            svg,
        }) => {
            let scenarios = if scenarios.is_empty() {
                (1..=3)
                    .map(|i| PathBuf::from(format!("scenarios/env{i}.toml")))
                    .collect()
            } else {
                scenarios
            };
            for file in &scenarios {
                let scenario = Scenario::load(file)?;
                let name = file
                    .file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default();
                let mut settings = scenario.planner.clone();
                settings.iterations = common.iterations.unwrap_or(9000);
                let cfg = PathBench {
                    runs: common.runs,
                    settings,
                    seed: common.seed,
                    isahs: common.isahs(),
                    complete: !raw_only,
                };
                let rows = experiments::bench_paths(&cfg, &name, &scenario, &Algorithm::ALL)
                    .with_context(|| format!("benchmarking {}", file.display()))?;
                if let Some(dir) = &svg {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("creating {}", dir.display()))?;
                    planner::report::environment_svg(
                        &dir.join(format!("{name}.svg")),
                        &scenario,
                        &rows,
                    )?;
                    planner::report::convergence_svg(
                        &dir.join(format!("{name}-convergence.svg")),
                        &name,
                        &rows,
                    )?;
                }
                print_path_rows(&rows, common.json)?;
            }
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn plan_command(args: PlanArgs) -> Result<ExitCode> {
    if args.runs == 0 {
        bail!("--runs must be at least 1");
    }
    let scenario = Scenario::load(&args.scenario)?;
    let robots: Vec<&proto::Robot> = match &args.robot {
        Some(id) => vec![
            scenario
                .robot(id)
                .with_context(|| format!("{}: no robot `{id}`", args.scenario.display()))?,
        ],
        None => scenario.robots.iter().collect(),
    };
    if robots.is_empty() {
        bail!("{}: the scenario has no robots", args.scenario.display());
    }
    let mut settings = scenario.planner.clone();
    if let Some(a) = args.algorithm {
        settings.algorithm = a;
    }
    if let Some(r) = args.restarts {
        settings.restarts = r;
    }
    if let Some(t) = args.iterations {
        settings.iterations = t;
    }
    let seed = args.seed.unwrap_or(settings.seed);
    let mut out = std::io::stdout().lock();
    let mut all_feasible = true;
    for robot in robots {
        let clearance = args.clearance.unwrap_or(robot.clearance_in(&scenario));
        let world_for = |margin: f64| scenario.collision_world(robot.radius + margin);
        let (start, goal) = (map::to_vector(robot.start), map::to_vector(robot.goal));
        for run in 0..args.runs {
            let options = PlanOptions {
                mode: if args.raw {
                    PlanMode::Raw
                } else {
                    PlanMode::Complete
                },
                ..PlanOptions::new(settings.clone(), seed + run as u64)
            };
            let plan = plan::plan_with_clearance(world_for, clearance, start, goal, &options)
                .with_context(|| format!("robot {}", robot.id))?
                .for_robot(&robot.id);
            all_feasible &= plan.feasible;
            writeln!(out, "{}", serde_json::to_string(&plan)?)?;
        }
    }
    out.flush()?;
    if all_feasible {
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!("planner: no collision-free path found for at least one run (feasible: false)");
        Ok(ExitCode::from(2))
    }
}

fn print_function_rows(rows: &[FunctionRow], json: bool) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if json {
        for r in rows {
            writeln!(out, "{}", serde_json::to_string(r)?)?;
        }
        return Ok(());
    }
    writeln!(
        out,
        "{:<5} {:<24} {:<5} {:>10} {:>10} {:>10}",
        "fn", "name", "alg", "best", "mean", "std"
    )?;
    for r in rows {
        writeln!(
            out,
            "{:<5} {:<24} {:<5} {:>10.2e} {:>10.2e} {:>10.2e}",
            r.function, r.name, r.algorithm, r.best, r.mean, r.std
        )?;
    }
    Ok(())
}

fn print_path_rows(rows: &[PathRow], json: bool) -> Result<()> {
    let mut out = std::io::stdout().lock();
    if json {
        for r in rows {
            writeln!(out, "{}", serde_json::to_string(r)?)?;
        }
        return Ok(());
    }
    if let Some(first) = rows.first() {
        writeln!(
            out,
            "{} (shortest path {:.3}, clearance 0: obstacles inflated by the robot radius alone, as in the paper)",
            first.environment, first.shortest
        )?;
    }
    writeln!(
        out,
        "  {:<6} {:>9} {:>9} {:>8} {:>9} {:>7} {:>9} | {:>8} {:>9} {:>9} {:>9}",
        "alg",
        "best f",
        "mean f",
        "std",
        "time ms",
        "success",
        "best len",
        "complete",
        "mean/opt",
        "worst/opt",
        "time ms"
    )?;
    for r in rows {
        writeln!(
            out,
            "  {:<6} {:>9.4} {:>9.4} {:>8.4} {:>9.2} {:>4}/{:<2} {:>9.3} | {:>5}/{:<2} {:>9.5} {:>9.5} {:>9.2}",
            r.algorithm.name(),
            r.best,
            r.mean,
            r.std,
            r.time_ms,
            r.success,
            r.runs,
            r.best_length,
            r.complete_success,
            r.runs,
            r.complete_ratio,
            r.complete_worst_ratio,
            r.complete_time_ms
        )?;
    }
    Ok(())
}
