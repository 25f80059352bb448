//! `fleet`: runs a whole scenario with one command.
//!
//! ```text
//! fleet run SCENARIO [--namespace NS] [--out DIR] [--no-sim] [--robots-per-agent N]
//! fleet router --listen EP [--connect EP] [--tls DIR/NAME] [--scenario FILE]
//! fleet record --namespace NS [--connect EP] [--out FILE] [--keys EXPR]
//! fleet replay FILE [--namespace NS] [--listen EP | --connect EP] [--rate X] [--keys EXPR] [--loop]
//! fleet certs DIR --name NAME [--ip ADDR]
//! fleet goal ROBOT X,Y [--then X,Y ...] | cancel ROBOT | task X,Y [--priority N] | tasks | status
//! fleet bench restarts [--robots N]
//! fleet bench nav [--episodes N] [--circles 8,16] [--doorways 4] [--json]
//! fleet bench lifelong [--map M] [--robots N] [--hours H] [--load saturated | --tasks-per-hour N]
//! fleet scenario random --seed S | circle --robots N | doorway --robots N | map --map M
//! ```
//!
//! Exit status: 0 when every robot arrived without a collision within `[run] time_limit`, 1
//! when not (the report says why), 2 on an error before or outside the run, 130 on Ctrl-C.
//!
//! This file parses and dispatches; each subcommand is a file of [`cmd`].

mod cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

use cmd::bench::BenchCommand;
use cmd::certs::CertsArgs;
use cmd::mission::{CancelArgs, GoalArgs, StatusArgs, TaskArgs, TasksArgs};
use cmd::record::RecordArgs;
use cmd::replay::ReplayArgs;
use cmd::router::RouterArgs;
use cmd::run::RunArgs;
use cmd::scenario::ScenarioCommand;

#[derive(Parser)]
#[command(name = "fleet", version, about = "Runs a fleet scenario end to end")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario: planner, tracker, agents and simulator as child processes.
    Run(RunArgs),
    /// Benchmarks of whole runs.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Write a certificate authority (DIR/ca.pem, DIR/ca.key; reused when there) and, per name,
    /// DIR/NAME.pem and DIR/NAME.key for `--tls DIR/NAME` (private keys mode 0600).
    Certs(CertsArgs),
    /// A host's zenoh router, as zenohd is: the host's processes connect to it (e.g. over a
    /// unix socket) and it links them to the other hosts (tcp/ or tls/). Runs until Ctrl-C.
    Router(RouterArgs),
    /// Record a live fleet's bus to an MCAP file (as `ros2 bag record` does), until Ctrl-C.
    Record(RecordArgs),
    /// Put a recording's messages back on the bus at their recorded pace.
    Replay(ReplayArgs),
    /// Print a generated scenario (TOML) on stdout.
    #[command(subcommand)]
    Scenario(ScenarioCommand),
    /// Send a robot of a running fleet to a place (after others, with --then).
    Goal(GoalArgs),
    /// Cancel a robot's goal (it holds where it is), or a task with --task.
    Cancel(CancelArgs),
    /// Give a running fleet a task: the dispatcher sends the nearest free robot.
    Task(TaskArgs),
    /// List a running fleet's tasks.
    Tasks(TasksArgs),
    /// Each robot of a running fleet: mode, goal, distance left, ETA.
    Status(StatusArgs),
}

fn main() -> ExitCode {
    let Cli { command } = Cli::parse();
    // A router's log is its links coming and going.
    cli::init_tracing(match command {
        Command::Router(_) => "warn,transport=info",
        // The live view's address (port 0 picks one) and its viewers.
        Command::Run(_) | Command::Record(_) => "warn,fleet::recording::live=info",
        // A bench's client connects before the fleet's socket is there: zenoh's retries are
        // no news.
        Command::Bench(_) => "warn,zenoh=error,zenoh_link_unixsock_stream=error",
        // A tool's own session: its answer is what it prints.
        Command::Goal(_)
        | Command::Cancel(_)
        | Command::Task(_)
        | Command::Tasks(_)
        | Command::Status(_) => "error",
        _ => "warn",
    });
    let result = match command {
        Command::Run(args) => cmd::run::run(args),
        Command::Bench(BenchCommand::Restarts(args)) => cmd::bench::restarts(args),
        Command::Bench(BenchCommand::Record(args)) => cmd::bench::record(args),
        Command::Bench(BenchCommand::Nav(args)) => cmd::bench::nav(args),
        Command::Bench(BenchCommand::Lifelong(args)) => cmd::bench::lifelong(args),
        Command::Bench(BenchCommand::Fuzz(args)) => cmd::bench::fuzz(args),
        Command::Scenario(command) => cmd::scenario::scenario(command),
        Command::Certs(args) => cmd::certs::certs(args),
        Command::Router(args) => cmd::router::router(args),
        Command::Record(args) => cmd::record::record(args),
        Command::Replay(args) => cmd::replay::replay(args),
        Command::Goal(args) => cmd::mission::goal(args),
        Command::Cancel(args) => cmd::mission::cancel(args),
        Command::Task(args) => cmd::mission::task(args),
        Command::Tasks(args) => cmd::mission::tasks(args),
        Command::Status(args) => cmd::mission::status(args),
    };
    match result {
        Ok(code) => code,
        Err(err) => {
            eprintln!("fleet: {err:#}");
            ExitCode::from(2)
        }
    }
}
