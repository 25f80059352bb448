//! `planner bench`: the paper's tables (functions, paths), the complete planner on a map
//! made by a robot, and the service under load ([`super::bench_service`]).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use planner::experiments::{self, FunctionBench, FunctionRow, PathBench, PathRow};
use planner::functions::Function;
use planner::optim::{IsahsParams, ParSchedule};
use proto::{Algorithm, Scenario};

/// Runs a `planner bench` subcommand.
pub(crate) fn bench(command: BenchCommand) -> Result<ExitCode> {
    match command {
        BenchCommand::Map(args) => map(args),
        BenchCommand::Service(args) => super::bench_service::service(args),
        BenchCommand::Functions { common } => functions(&common),
        BenchCommand::Paths {
            scenarios,
            common,
            raw_only,
            svg,
        } => paths(scenarios, &common, raw_only, svg),
    }
}

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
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
    /// The planner service under load: plans per second and round trips with many requests
    /// in flight at once (the service in this process, on a unix socket).
    Service(super::bench_service::ServiceArgs),
}

#[derive(Args)]
pub(crate) struct MapArgs {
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

fn map(args: MapArgs) -> Result<ExitCode> {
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
    let at = |q: f64| experiments::quantile(&ms, q);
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
pub(crate) struct BenchArgs {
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

fn functions(common: &BenchArgs) -> Result<ExitCode> {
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

fn paths(
    scenarios: Vec<PathBuf>,
    common: &BenchArgs,
    raw_only: bool,
    svg: Option<PathBuf>,
) -> Result<ExitCode> {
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
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
            planner::report::environment_svg(&dir.join(format!("{name}.svg")), &scenario, &rows)?;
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
