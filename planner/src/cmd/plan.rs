//! `planner plan`: paths for a scenario's robots, as JSON Lines.

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::Args;
use planner::plan::{self, PlanMode, PlanOptions};
use proto::{Algorithm, Scenario};

#[derive(Args)]
pub(crate) struct PlanArgs {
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

pub(crate) fn plan(args: PlanArgs) -> Result<ExitCode> {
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
        let (start, goal) = (map::to_vector(robot.start), map::to_vector(robot.goal()));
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
