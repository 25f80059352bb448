//! A live robot base: a unicycle (differential drive) with limits and a watchdog, in a process
//! of its own, the way a robot's base driver meets a fleet (see `docs/live-robots.md`).
//!
//! ```text
//! cargo run -p simulator --example unicycle_base -- \
//!     --scenario scenarios/live-robot.toml --robot r1 --connect tcp/127.0.0.1:7447
//! ```
//!
//! It reads velocity commands on `fleet/<ns>/robots/<id>/cmd` (either encoding), follows the
//! latest within the robot's limits (`speed`, `max_accel`, `max_decel`, `max_yaw_rate`,
//! `max_yaw_accel` of the scenario, as a real base's motor controller would), brakes to a stop
//! at `max_decel` when no command came for `cmd_timeout` wall seconds (its watchdog), and
//! publishes JSON `Odometry` on `fleet/<ns>/robots/<id>/odom` at `--rate` Hz, stamped with UNIX
//! time: the clock of a fleet without simulator (`fleet run --no-sim`). The robot starts at its
//! scenario `start`, facing its goal.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use clap::Parser;
use map::motion::{self, Pose, Twist};
use proto::Scenario;
use proto::codec::{self, WireEncoding};
use proto::keys::Role;
use proto::msg::{Odometry, VelocityCommand};
use transport::{Bus, Incoming, TransportConfig};

#[derive(Parser)]
#[command(about = "A unicycle robot base with limits and a watchdog")]
struct Cli {
    /// The scenario: the robot's start and limits.
    #[arg(long)]
    scenario: std::path::PathBuf,
    /// The robot's id.
    #[arg(long)]
    robot: String,
    /// Odometry messages per second.
    #[arg(long, default_value_t = 20.0)]
    rate: f64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    anyhow::ensure!(
        cli.rate > 0.0 && cli.rate <= 1000.0,
        "--rate must be in (0, 1000]"
    );
    let scenario = Scenario::load(&cli.scenario)?;
    let robot = scenario
        .robot(&cli.robot)
        .with_context(|| format!("robot `{}` is not in the scenario", cli.robot))?
        .clone();
    let limits = robot.limits();
    let transport = TransportConfig::from(&cli.transport);
    let bus = Bus::open(transport, Role::Client)
        .await
        .context("opening the transport")?;
    let keys = bus.keys();
    let mut commands = bus
        .subscribe::<VelocityCommand>(&keys.robot_cmd(&robot.id)?, 64)
        .await?;
    let odom_key = keys.robot_odom(&robot.id)?;
    let mut pose = Pose {
        x: robot.start[0],
        y: robot.start[1],
        heading: robot.start_heading(),
    };
    let mut twist = Twist::ZERO;
    let mut latest: Option<(Instant, Twist)> = None;
    let (mut refused, mut beyond) = (0u64, 0u64);
    let started = Instant::now();
    // Odometry stamps and integration steps come from the same clock, so that what a reader
    // derives from consecutive samples (acceleration, braking) is what the base did.
    let mut last = unix_now();
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / cli.rate));
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = tokio::signal::ctrl_c() => break,
            cmd = commands.recv() => {
                match cmd {
                    Some(Incoming::Message { message, .. }) if message.robot == robot.id => {
                        let t = message.twist();
                        if limits.bound(t) != t {
                            beyond += 1;
                            tracing::warn!(?t, "a command beyond the limits; clamped");
                        }
                        latest = Some((Instant::now(), t));
                    }
                    Some(_) => refused += 1,
                    None => break,
                }
                continue;
            }
        }
        if cli
            .duration
            .is_some_and(|d| started.elapsed().as_secs_f64() > d)
        {
            break;
        }
        let now = unix_now();
        let dt = (now - last).max(0.0);
        last = now;
        // The watchdog: a command older than cmd_timeout no longer holds.
        let cmd = latest
            .filter(|(at, _)| at.elapsed().as_secs_f64() <= robot.cmd_timeout)
            .map(|(_, t)| t);
        (pose, twist) = motion::step(pose, twist, cmd, &limits, dt);
        let odom = Odometry::new(&robot.id, now, pose, twist);
        let json = codec::encode(&odom, WireEncoding::Json)?;
        bus.put_raw(&odom_key, json, zenoh::bytes::Encoding::APPLICATION_JSON)
            .await?;
    }
    eprintln!(
        "base {}: {refused} commands refused, {beyond} beyond the limits",
        robot.id
    );
    bus.close().await;
    Ok(())
}
