//! `planner`: plan global paths for a scenario's robots and reproduce the paper's tables.
//!
//! ```text
//! planner plan --scenario scenarios/env2.toml            # JSON Lines, one object per run
//! planner bench functions                                # Table 1
//! planner bench paths --svg runs/paths                   # Tables 2–3, with pictures
//! ```
//!
//! This file parses and dispatches; each subcommand is a file of [`cmd`].

mod cmd;

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use cmd::bench::BenchCommand;
use cmd::plan::PlanArgs;
use cmd::serve::{RequestArgs, ServeArgs};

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

fn main() -> ExitCode {
    cli::init_tracing("warn");
    cli::exit_code("planner", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<ExitCode> {
    match cli.command {
        Command::Plan(args) => cmd::plan::plan(args),
        Command::Serve(args) => cmd::serve::serve(args),
        Command::Request(args) => cmd::serve::request(args),
        Command::Bench(command) => cmd::bench::bench(command),
    }
}
