//! `fleet bench record`: what recording the bus (`--record`) costs a lockstep run: the lanes
//! scenario ([`super::restarts::lanes`]) run in turns without and with a recording.

use std::fmt::Write as _;
use std::path::Path;

use tokio_util::sync::CancellationToken;

use crate::bench::restarts::write_lanes;
use crate::launch::run::{LaunchConfig, run};
use crate::{Ending, FleetError};

/// One run of the recording bench.
#[derive(Clone, Debug)]
pub struct RecordRow {
    /// Whether the run recorded (`--record`).
    pub recorded: bool,
    /// How the run ended.
    pub ending: Ending,
    /// Robots arrived, of all.
    pub arrived: (usize, usize),
    /// Fleet seconds.
    pub fleet_time: f64,
    /// Wall seconds.
    pub wall_time: f64,
    /// Messages recorded, and the file's bytes.
    pub recording: Option<(u64, u64)>,
}

/// Runs the lanes scenario of `n` robots `runs` times without recording and `runs` times with
/// (`--record`), in turns, into `out`: what recording costs a lockstep run.
///
/// # Errors
/// A run that cannot start.
pub async fn recording(
    n: usize,
    per_agent: usize,
    runs: usize,
    out: &Path,
    shutdown: &CancellationToken,
) -> Result<Vec<RecordRow>, FleetError> {
    let scenario = write_lanes(out, n)?;
    let mut rows = Vec::new();
    for k in 0..runs * 2 {
        if shutdown.is_cancelled() {
            break;
        }
        let recorded = k % 2 == 1;
        let dir = out.join(format!(
            "{}-{}",
            if recorded { "record" } else { "plain" },
            k / 2
        ));
        let _ = std::fs::remove_dir_all(&dir);
        let mut options = LaunchConfig::new(&scenario);
        options.out = Some(dir.clone());
        options.robots_per_agent = per_agent;
        options.progress = false;
        options.record = recorded;
        let r = run(options, shutdown.child_token()).await?.report;
        let bytes = std::fs::metadata(dir.join("run.mcap")).map_or(0, |m| m.len());
        rows.push(RecordRow {
            recorded,
            ending: r.ending,
            arrived: (
                r.robots.iter().filter(|x| x.arrived).count(),
                r.robots.len(),
            ),
            fleet_time: r.fleet_time,
            wall_time: r.wall_time,
            recording: r.recording.map(|x| (x.messages, bytes)),
        });
    }
    Ok(rows)
}

/// The recording bench's rows as a Markdown table, with the median slowdown and the file
/// size per robot-minute of fleet time.
pub fn record_table(rows: &[RecordRow]) -> String {
    let mut t = String::from(
        "| record | ending | arrived | fleet s | wall s | messages | MB | kB per robot-minute |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let (messages, mb, per) = match r.recording {
            Some((m, b)) => {
                let robot_minutes = r.arrived.1 as f64 * r.fleet_time / 60.0;
                (
                    m.to_string(),
                    format!("{:.1}", b as f64 / 1e6),
                    format!("{:.0}", b as f64 / 1e3 / robot_minutes.max(1e-9)),
                )
            }
            None => ("-".into(), "-".into(), "-".into()),
        };
        let _ = writeln!(
            t,
            "| {} | {:?} | {}/{} | {:.1} | {:.2} | {messages} | {mb} | {per} |",
            if r.recorded { "yes" } else { "no" },
            r.ending,
            r.arrived.0,
            r.arrived.1,
            r.fleet_time,
            r.wall_time
        );
    }
    let median = |recorded: bool| {
        let mut w: Vec<f64> = rows
            .iter()
            .filter(|r| r.recorded == recorded)
            .map(|r| r.wall_time)
            .collect();
        w.sort_by(f64::total_cmp);
        w.get(w.len() / 2).copied()
    };
    if let (Some(plain), Some(rec)) = (median(false), median(true)) {
        let _ = writeln!(
            t,
            "\nmedian wall time: {plain:.2} s plain, {rec:.2} s recording ({:+.1} %)",
            (rec / plain - 1.0) * 100.0
        );
    }
    t
}
