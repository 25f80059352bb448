//! `fleet scenario`: a generated scenario printed as TOML.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::Subcommand;

#[derive(Subcommand)]
pub(crate) enum ScenarioCommand {
    /// A seeded random episode: 200 x 200, 3-7 static obstacles, 2-6 movers slower than the
    /// robots, 1-4 robots (the generator of `fleet bench nav`).
    Random {
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// N robots on a circle of radius max(80, 1.8 N), each going to the opposite point.
    Circle {
        /// Robots.
        #[arg(long, default_value_t = 16)]
        robots: usize,
    },
    /// N robots on each side of a wall swap sides through one gap 6 wide.
    Doorway {
        /// Robots a side.
        #[arg(long, default_value_t = 4)]
        robots: usize,
    },
    /// A scale episode: N robots in a square of side 64 sqrt(N), 0.6 N static obstacles,
    /// N/10 movers.
    Scale {
        /// Robots.
        #[arg(long, default_value_t = 100)]
        robots: usize,
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// N robots (radius 0.3, clearance 0.2, 1 m/s) on random connected start–goal pairs of
    /// a map made by a robot (the generator of `fleet bench nav --map`).
    Map {
        /// The map_server YAML file.
        #[arg(long)]
        map: PathBuf,
        /// Robots.
        #[arg(long, default_value_t = 8)]
        robots: usize,
        /// The seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
}

pub(crate) fn scenario(command: ScenarioCommand) -> Result<ExitCode> {
    let text = match command {
        ScenarioCommand::Random { seed } => {
            fleet::bench::generate::random(seed, &fleet::bench::generate::RandomParams::default())
        }
        ScenarioCommand::Circle { robots } => fleet::bench::generate::circle(robots.max(1)),
        ScenarioCommand::Doorway { robots } => fleet::bench::generate::doorway(robots.max(1)),
        ScenarioCommand::Scale { robots, seed } => fleet::bench::generate::random(
            seed,
            &fleet::bench::generate::RandomParams::scale(robots),
        ),
        ScenarioCommand::Map { map, robots, seed } => {
            let params = fleet::bench::generate::MapParams {
                robots,
                ..fleet::bench::generate::MapParams::default()
            };
            fleet::bench::generate::on_map(&map, seed, &params)?
        }
    };
    print!("{text}");
    Ok(ExitCode::SUCCESS)
}
