//! A live detection source: one synthetic obstacle moving in a circle, published as JSON
//! `DetectionBatch`es on `fleet/<ns>/detections/<source>`, the way a real sensor driver or a
//! third-party tracker would feed a fleet (see `docs/live-trackers.md`).
//!
//! ```text
//! cargo run -p obstacle-tracker --example circle_obstacle -- \
//!     --center 100,100 --radius 20 --period 20 --rate 10 --connect tcp/127.0.0.1:7447
//! ```
//!
//! The stamp is UNIX time in seconds: a fleet without simulator (`fleet run --no-sim`) runs on
//! that clock. The payload is plain JSON: any zenoh client in any language can send
//! the same bytes.

use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result};
use clap::Parser;
use proto::keys::Role;
use transport::{Bus, TransportConfig};

#[derive(Parser)]
#[command(about = "Publish a synthetic obstacle moving in a circle")]
struct Cli {
    /// Centre of the circle, `x,y`.
    #[arg(long, default_value = "100,100", value_parser = point, allow_hyphen_values = true)]
    center: [f64; 2],
    /// Radius of the circle.
    #[arg(long, default_value_t = 20.0)]
    radius: f64,
    /// Seconds per revolution.
    #[arg(long, default_value_t = 20.0)]
    period: f64,
    /// Size (radius) of the obstacle.
    #[arg(long, default_value_t = 2.0)]
    size: f64,
    /// Detections per second.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Stop after this many seconds (default: until Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// The source's name: the last part of the key.
    #[arg(long, default_value = "circle")]
    source: String,
    /// Send the obstacle's id (as a tracker that already tracks would).
    #[arg(long)]
    with_id: bool,
    #[command(flatten)]
    transport: cli::TransportArgs,
}

fn point(s: &str) -> Result<[f64; 2], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().map_err(|e| e.to_string()))
        .collect::<Result<_, _>>()?;
    match v.as_slice() {
        [x, y] => Ok([*x, *y]),
        _ => Err(format!("expected x,y, got `{s}`")),
    }
}

#[tokio::main]
async fn main() -> Result<()> {
    let cli = Cli::parse();
    anyhow::ensure!(
        cli.rate > 0.0 && cli.period > 0.0,
        "--rate and --period must be > 0"
    );
    let transport = TransportConfig::from(&cli.transport);
    let bus = Bus::open(transport, Role::Client)
        .await
        .context("opening the transport")?;
    let key = bus.keys().detections(&cli.source)?;
    let start = Instant::now();
    let mut ticker = tokio::time::interval(Duration::from_secs_f64(1.0 / cli.rate));
    let omega = std::f64::consts::TAU / cli.period;
    loop {
        tokio::select! {
            _ = ticker.tick() => {}
            _ = tokio::signal::ctrl_c() => break,
        }
        let t = start.elapsed().as_secs_f64();
        let stamp = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        if cli.duration.is_some_and(|d| t > d) {
            break;
        }
        let (x, y) = (
            cli.center[0] + cli.radius * (omega * t).cos(),
            cli.center[1] + cli.radius * (omega * t).sin(),
        );
        // The JSON of a DetectionBatch, written out so that it reads like the contract.
        let id = if cli.with_id {
            r#", "id": "circle-1""#
        } else {
            ""
        };
        let json = format!(
            r#"{{"source": "{}", "stamp": {stamp}, "detections": [{{"position": [{x}, {y}], "radius": {}{id}}}]}}"#,
            cli.source, cli.size
        );
        bus.put_raw(
            &key,
            json.into_bytes(),
            zenoh::bytes::Encoding::APPLICATION_JSON,
        )
        .await?;
    }
    bus.close().await;
    Ok(())
}
