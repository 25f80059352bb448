//! `fleet bench`: restarts, record and nav.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Subcommand;
use fleet::Ending;

#[derive(Subcommand)]
pub(crate) enum BenchCommand {
    /// Kill each kind of child (planner, tracker, simulator, an agent) with SIGKILL at a
    /// seeded moment of an N-robot run, one run per victim, and tabulate how the runs end.
    Restarts(RestartsArgs),
    /// What --record costs: an N-robot lanes run without and with recording, in turns.
    Record(BenchRecordArgs),
    /// The navigation benchmark: seeded random episodes, circles and doorway swaps; success
    /// rate, contacts by kind, arrival time over straight-line time, driven over planned
    /// length, smallest clearance, wall over fleet time.
    Nav(NavArgs),
    /// Lifelong traffic: hours of fleet time with a seeded stream of tasks on a map or a
    /// random world with movers; tasks completed, failed and lost, throughput, time over
    /// shortest, stalls, contacts, wall over fleet time.
    Lifelong(LifelongArgs),
    /// Good, odd and broken goal, cancel and task requests (JSON, bincode, garbage) against
    /// a serving fleet; every one must be answered, and the fleet must then still do its work.
    Fuzz(FuzzArgs),
}

#[derive(clap::Args)]
pub(crate) struct FuzzArgs {
    /// The serving scenario to start.
    #[arg(long, default_value = "scenarios/warehouse-missions.toml")]
    scenario: PathBuf,
    /// Requests to send.
    #[arg(long, default_value_t = 2000)]
    requests: usize,
    /// The seed of the requests.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print the figures as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Where the run and fuzz.json go.
    #[arg(long, default_value = "runs/bench-fuzz")]
    out: PathBuf,
}

pub(crate) fn fuzz(args: FuzzArgs) -> Result<ExitCode> {
    let options = fleet::bench::fuzz::FuzzOptions {
        scenario: args.scenario,
        requests: args.requests,
        seed: args.seed,
        out: args.out.clone(),
    };
    let m = cli::runtime()?.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::fuzz::fuzz(&options, &shutdown).await
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&m)?);
    } else {
        println!(
            "{} (figures in {}/fuzz.json)",
            m.scenario,
            args.out.display()
        );
        print!("{}", fleet::bench::fuzz::fuzz_table(&m));
    }
    let clean =
        m.unanswered == 0 && m.unreadable == 0 && m.completed_after == m.tasks_after && m.clean_end;
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(clap::Args)]
pub(crate) struct LifelongArgs {
    /// A map made by a robot (map_server YAML); a random world with movers without it.
    #[arg(long)]
    map: Option<PathBuf>,
    /// Robots.
    #[arg(long, default_value_t = 20)]
    robots: usize,
    /// Hours of fleet time.
    #[arg(long, default_value_t = 1.0, value_parser = cli::positive)]
    hours: f64,
    /// `saturated` (always more tasks open than robots); or give --tasks-per-hour.
    #[arg(long, default_value = "saturated", conflicts_with = "tasks_per_hour")]
    load: String,
    /// Tasks arriving at random at this rate per hour of fleet time.
    #[arg(long, value_parser = cli::positive)]
    tasks_per_hour: Option<f64>,
    /// The seed of the world and the tasks.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Kill this child with SIGKILL once, halfway: dispatcher, agent or planner.
    #[arg(long, value_enum)]
    kill: Option<fleet::bench::lifelong::Victim>,
    /// Robots per agent process.
    #[arg(long, default_value_t = 1)]
    robots_per_agent: usize,
    /// Print the figures as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Where the scenario, the run and lifelong.json go.
    #[arg(long, default_value = "runs/bench-lifelong")]
    out: PathBuf,
}

pub(crate) fn lifelong(args: LifelongArgs) -> Result<ExitCode> {
    use fleet::bench::lifelong::Load;
    let load = match (args.tasks_per_hour, args.load.as_str()) {
        (Some(rate), _) => Load::PerHour(rate),
        (None, "saturated") => Load::Saturated,
        (None, other) => anyhow::bail!("unknown load `{other}` (saturated, or --tasks-per-hour N)"),
    };
    let options = fleet::bench::lifelong::LifelongOptions {
        map: args.map,
        robots: args.robots.max(1),
        hours: args.hours,
        load,
        seed: args.seed,
        kill: args.kill,
        per_agent: args.robots_per_agent.max(1),
        out: args.out.clone(),
    };
    let m = cli::runtime()?.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::lifelong::lifelong(&options, &shutdown).await
    })?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&m)?);
    } else {
        println!(
            "{} (figures in {}/lifelong.json)",
            m.scenario,
            args.out.display()
        );
        print!("{}", fleet::bench::lifelong::lifelong_table(&m));
    }
    let clean = m.lost == 0 && m.contacts == 0 && m.stalls == 0 && m.refused == 0;
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(clap::Args)]
pub(crate) struct NavArgs {
    /// Random episodes (seeds --seed, --seed + 1, ...).
    #[arg(long, default_value_t = 20)]
    episodes: usize,
    /// The first episode's seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Circles of these many robots (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "8,16")]
    circles: Vec<usize>,
    /// Doorway swaps of these many robots a side (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "4")]
    doorways: Vec<usize>,
    /// Scale episodes of these many robots: a square of side 64 sqrt(N), 0.6 N static
    /// obstacles, N/10 movers (comma-separated; 0 for none).
    #[arg(long, value_delimiter = ',', default_value = "0")]
    scale: Vec<usize>,
    /// Robots per agent process.
    #[arg(long, default_value_t = 8)]
    robots_per_agent: usize,
    /// Maps made by robots (map_server YAML, repeatable): --map-episodes episodes each of
    /// --robots robots (radius 0.3, clearance 0.2, 1 m/s) on random connected pairs, seeds
    /// --seed, --seed + 1, ...
    #[arg(long)]
    map: Vec<PathBuf>,
    /// Episodes on each --map.
    #[arg(long, default_value_t = 1)]
    map_episodes: usize,
    /// Robots of each --map episode.
    #[arg(long, default_value_t = 8)]
    robots: usize,
    /// Let the random episodes' movers drive over starts and goals (by default their paths
    /// keep d_c from them): a robot that has arrived must step aside.
    #[arg(long)]
    movers_over_goals: bool,
    /// The world's imperfections in the simulator (`typical`): every group's rows are then
    /// named `<group>+typical`.
    #[arg(long)]
    realism: Option<proto::settings::RealismPreset>,
    /// Print the summary and every run as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// Where the scenarios and runs go.
    #[arg(long, default_value = "runs/bench-nav")]
    out: PathBuf,
}

pub(crate) fn nav(args: NavArgs) -> Result<ExitCode> {
    let options = fleet::bench::NavOptions {
        episodes: args.episodes,
        seed: args.seed,
        random: fleet::bench::generate::RandomParams {
            mover_gap: if args.movers_over_goals {
                0.0
            } else {
                fleet::bench::generate::RandomParams::default().mover_gap
            },
            ..fleet::bench::generate::RandomParams::default()
        },
        circles: args.circles.into_iter().filter(|n| *n > 0).collect(),
        doorways: args.doorways.into_iter().filter(|n| *n > 0).collect(),
        scale: args.scale.into_iter().filter(|n| *n > 0).collect(),
        per_agent: args.robots_per_agent.max(1),
        maps: args.map.clone(),
        map_episodes: args.map_episodes.max(1),
        map_params: fleet::bench::generate::MapParams {
            robots: args.robots,
            ..fleet::bench::generate::MapParams::default()
        },
        out: args.out.clone(),
        realism: args.realism,
    };
    let total = options.episodes
        + options.circles.len()
        + options.doorways.len()
        + options.scale.len()
        + options.maps.len() * options.map_episodes;
    let runtime = cli::runtime()?;
    let mut done = 0;
    let runs = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::navigation(&options, &shutdown, |r| {
            done += 1;
            eprintln!(
                "[{done}/{total}] {}: {:?}, {}/{} arrived, contacts {}/{}/{}, {:.1} s fleet, {:.1} s wall",
                r.scenario,
                r.ending,
                r.arrived,
                r.robots,
                r.static_contacts,
                r.mover_contacts,
                r.robot_contacts,
                r.fleet_time,
                r.wall_time
            );
        })
        .await
    })?;
    let summary = fleet::bench::nav_summary(&runs);
    if args.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({ "summary": summary, "runs": runs }))?
        );
    } else {
        println!("runs in {}", args.out.display());
        print!("{}", fleet::bench::nav_table(&summary));
    }
    let clean = runs.iter().all(|r| {
        r.arrived == r.robots
            && r.limits_kept == r.robots
            && r.static_contacts + r.mover_contacts + r.robot_contacts == 0
            && r.grid_touches.unwrap_or(0) == 0
    });
    Ok(if clean {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

#[derive(clap::Args)]
pub(crate) struct BenchRecordArgs {
    /// Robots in the generated lanes scenario.
    #[arg(long, default_value_t = 100)]
    robots: usize,
    /// Robots per agent process.
    #[arg(long, default_value_t = 10)]
    robots_per_agent: usize,
    /// Runs of each kind.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// Where the runs go.
    #[arg(long, default_value = "runs/bench-record")]
    out: PathBuf,
}

pub(crate) fn record(args: BenchRecordArgs) -> Result<ExitCode> {
    let runtime = cli::runtime()?;
    let rows = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::recording(
            args.robots.max(1),
            args.robots_per_agent.max(1),
            args.runs.max(1),
            &args.out,
            &shutdown,
        )
        .await
    })?;
    println!(
        "{} robots, {} per agent; runs in {}",
        args.robots,
        args.robots_per_agent,
        args.out.display()
    );
    print!("{}", fleet::bench::record_table(&rows));
    Ok(ExitCode::SUCCESS)
}

#[derive(clap::Args)]
pub(crate) struct RestartsArgs {
    /// Robots in the generated lanes scenario.
    #[arg(long, default_value_t = 24)]
    robots: usize,
    /// Robots per agent process.
    #[arg(long, default_value_t = 4)]
    robots_per_agent: usize,
    /// Seed of the kill moments and of the agent killed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Where the runs go.
    #[arg(long, default_value = "runs/bench-restarts")]
    out: PathBuf,
}

pub(crate) fn restarts(args: RestartsArgs) -> Result<ExitCode> {
    let runtime = cli::runtime()?;
    let rows = runtime.block_on(async {
        let shutdown = transport::harness::shutdown_token();
        fleet::bench::restarts(
            args.robots.max(1),
            args.robots_per_agent.max(1),
            args.seed,
            &args.out,
            &shutdown,
        )
        .await
    })?;
    println!(
        "{} robots, {} per agent, seed {}; runs in {}",
        args.robots,
        args.robots_per_agent,
        args.seed,
        args.out.display()
    );
    print!("{}", fleet::bench::table(&rows));
    let all_good = rows
        .iter()
        .all(|r| r.ending == Ending::Completed && r.arrived.0 == r.arrived.1 && r.contacts == 0);
    Ok(if all_good {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
