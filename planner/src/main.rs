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
use planner::plan::{self, PlanMode, PlanRequest};
use planner::world::CollisionWorld;
use proto::{Algorithm, Scenario};
use serde_json::json;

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
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(err) => {
            eprintln!("planner: {err:#}");
            ExitCode::FAILURE
        }
    }
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Plan(args) => plan_command(args),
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
        let world = CollisionWorld::from_scenario(&scenario, robot.radius);
        for run in 0..args.runs {
            let request = PlanRequest {
                start: proto::scenario::to_vector(robot.start),
                goal: proto::scenario::to_vector(robot.goal),
                settings: settings.clone(),
                seed: seed + run as u64,
                mode: if args.raw {
                    PlanMode::Raw
                } else {
                    PlanMode::Complete
                },
                curve_stride: 0,
            };
            let plan =
                plan::plan(&world, &request).with_context(|| format!("robot {}", robot.id))?;
            all_feasible &= plan.feasible;
            let mut line = serde_json::to_value(&plan)?;
            if let Some(obj) = line.as_object_mut() {
                obj.insert("robot".into(), json!(robot.id));
            }
            writeln!(out, "{line}")?;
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
            "{} (shortest path {:.3})",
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
