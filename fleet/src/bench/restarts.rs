//! `fleet bench restarts`: every kind of child of an N-robot run killed with SIGKILL at a
//! seeded moment, one run per victim, beside a run nobody kills.
//!
//! The scenario is generated ([`lanes`]): `n` robots in lanes 7 m apart cross a 200 × 200
//! field, neighbours in opposite directions, through four obstacles moving across the lanes.
//! A victim is killed once the run's `trajectory.csv` holds a seeded number of lines (an
//! event of the run, whatever the machine's speed). Each row says how the run ended, how many
//! robots arrived, the contacts and the restarts.

use std::fmt::Write as _;
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use rand::{RngExt, SeedableRng};
use tokio_util::sync::CancellationToken;

use crate::launch::run::{LaunchConfig, run};
use crate::launch::spec::ChildSpec;
use crate::{Ending, FleetError};

/// The TOML of `n` robots crossing a field in lanes, through four moving obstacles. The field
/// is 200 wide and as tall as the lanes need (at least 200).
pub fn lanes(n: usize) -> String {
    let height = (7.0 * n.saturating_sub(1) as f64 + 40.0).max(200.0);
    let mut toml = format!(
        "description = \"{n} robots in lanes 7 m apart, neighbours in opposite directions, \
         through four obstacles moving across\"\n\n[world]\nbounds = [0.0, 0.0, 200.0, {height:.1}]\n"
    );
    let first = height / 2.0 - (n.saturating_sub(1)) as f64 * 3.5;
    for i in 0..n {
        let y = first + 7.0 * i as f64;
        let (from, to) = if i % 2 == 0 {
            (20.0, 180.0)
        } else {
            (180.0, 20.0)
        };
        let _ = write!(
            toml,
            "\n[[robots]]\nid = \"r{}\"\nstart = [{from:.1}, {y:.1}]\ngoal = [{to:.1}, {y:.1}]\nspeed = {:.1}\nradius = 0.5\n",
            i + 1,
            1.6 + 0.2 * (i % 4) as f64
        );
    }
    for (k, x) in [60.0, 90.0, 120.0, 150.0].iter().enumerate() {
        let (a, b) = if k % 2 == 0 {
            (10.0, height - 10.0)
        } else {
            (height - 10.0, 10.0)
        };
        let _ = write!(
            toml,
            "\n[[moving]]\nid = \"M{k}\"\nradius = 2.0\npath = [[{x:.1}, {a:.1}], [{x:.1}, {b:.1}]]\nspeed = 1.0\n"
        );
    }
    toml.push_str(
        "\n[sensors]\nrate_hz = 10.0\nnoise_std = 0.1\nseed = 3\n\n[clock]\nmode = \"lockstep\"\nstep = 0.1\n\n[run]\ntime_limit = 300.0\n",
    );
    toml
}

/// One run of the bench.
#[derive(Clone, Debug)]
pub struct Row {
    /// The child killed (`-` for none).
    pub victim: String,
    /// Trajectory lines written when it was killed (`None`: not killed).
    pub at_lines: Option<usize>,
    /// How the run ended.
    pub ending: Ending,
    /// Robots arrived, of all.
    pub arrived: (usize, usize),
    /// Contacts.
    pub contacts: usize,
    /// Restarts recorded.
    pub restarts: usize,
    /// Fleet seconds.
    pub fleet_time: f64,
    /// Wall seconds.
    pub wall_time: f64,
}

/// The child names of a run of `n` robots, `per_agent` to a process: who can be killed.
fn victims(n: usize, per_agent: usize) -> Vec<String> {
    let ids: Vec<String> = (1..=n).map(|i| format!("r{i}")).collect();
    let mut v = vec![
        "planner".to_owned(),
        "tracker".to_owned(),
        "simulator".to_owned(),
    ];
    v.extend(ids.chunks(per_agent.max(1)).map(ChildSpec::agent_name));
    v
}

/// Kills `victim` (by `logs/pids.txt`) once `dir/trajectory.csv` has `lines` lines, unless
/// `done` comes first; whether it did.
async fn kill_when(dir: PathBuf, victim: String, lines: usize, done: CancellationToken) -> bool {
    let csv = dir.join("trajectory.csv");
    let pids = dir.join("logs/pids.txt");
    // Lines counted so far, and the bytes they took: only what was appended since is read.
    let (mut written, mut read) = (0usize, 0u64);
    loop {
        tokio::select! {
            _ = done.cancelled() => return false,
            _ = tokio::time::sleep(Duration::from_millis(10)) => {}
        }
        if let Ok(mut file) = std::fs::File::open(&csv) {
            let mut appended = Vec::new();
            if file.seek(SeekFrom::Start(read)).is_ok() && file.read_to_end(&mut appended).is_ok() {
                read += appended.len() as u64;
                written += appended.iter().filter(|&&b| b == b'\n').count();
            }
        }
        if written < lines {
            continue;
        }
        let pid = std::fs::read_to_string(&pids).ok().and_then(|t| {
            t.lines()
                .filter_map(|l| l.split_once(' '))
                .find(|(name, _)| *name == victim)
                .and_then(|(_, pid)| pid.trim().parse::<i32>().ok())
        });
        if let Some(pid) = pid {
            return kill(Pid::from_raw(pid), Signal::SIGKILL).is_ok();
        }
    }
}

/// Writes the lanes scenario of `n` robots to `out/lanes-N.toml` (making `out`).
pub(crate) fn write_lanes(out: &Path, n: usize) -> Result<PathBuf, FleetError> {
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let scenario = out.join(format!("lanes-{n}.toml"));
    std::fs::write(&scenario, lanes(n)).map_err(|e| FleetError::io(&scenario, e))?;
    Ok(scenario)
}

/// Runs the bench: a run nobody kills, then one per kind of child (the planner, the tracker,
/// the simulator, and one agent drawn by `seed`), each killed after a seeded number of
/// trajectory lines; the runs go into `out`.
///
/// # Errors
/// A run that cannot start (a missing binary, a folder that cannot be written).
pub async fn restarts(
    n: usize,
    per_agent: usize,
    seed: u64,
    out: &Path,
    shutdown: &CancellationToken,
) -> Result<Vec<Row>, FleetError> {
    let scenario = write_lanes(out, n)?;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let all = victims(n, per_agent);
    let agents = &all[3..];
    let mut plan: Vec<String> = vec!["-".into()];
    plan.extend(all[..3].iter().cloned());
    plan.push(agents[rng.random_range(0..agents.len())].clone());
    let mut rows = Vec::new();
    for victim in plan {
        if shutdown.is_cancelled() {
            break;
        }
        // A run writes n lines a tick, 10 ticks a fleet second, for about 100 s: between
        // n·100 and n·500 lines is 10 to 50 s into it.
        let at_lines = rng.random_range(n * 100..n * 500);
        let dir = out.join(if victim == "-" { "none" } else { &victim });
        let _ = std::fs::remove_dir_all(&dir);
        let mut options = LaunchConfig::new(&scenario);
        options.out = Some(dir.clone());
        options.robots_per_agent = per_agent;
        options.progress = false;
        let done = CancellationToken::new();
        let killer = (victim != "-").then(|| {
            tokio::spawn(kill_when(
                dir.clone(),
                victim.clone(),
                at_lines,
                done.clone(),
            ))
        });
        let outcome = run(options, shutdown.child_token()).await;
        done.cancel();
        let killed = match killer {
            Some(k) => k.await.unwrap_or(false),
            None => false,
        };
        let r = outcome?.report;
        rows.push(Row {
            victim,
            at_lines: killed.then_some(at_lines),
            ending: r.ending,
            arrived: (
                r.robots.iter().filter(|x| x.arrived).count(),
                r.robots.len(),
            ),
            contacts: r.contacts.len(),
            restarts: r.restarts.len(),
            fleet_time: r.fleet_time,
            wall_time: r.wall_time,
        });
    }
    Ok(rows)
}

/// The rows as a Markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut t = String::from(
        "| killed | after lines | ending | arrived | contacts | restarts | fleet s | wall s |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let _ = writeln!(
            t,
            "| {} | {} | {:?} | {}/{} | {} | {} | {:.1} | {:.1} |",
            r.victim,
            r.at_lines.map_or("-".into(), |l| l.to_string()),
            r.ending,
            r.arrived.0,
            r.arrived.1,
            r.contacts,
            r.restarts,
            r.fleet_time,
            r.wall_time
        );
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lanes_scenario_is_valid_and_its_victims_are_its_children() {
        let s = proto::Scenario::from_toml(&lanes(24), "lanes.toml").expect("valid");
        assert_eq!(s.robots.len(), 24);
        assert_eq!(s.moving.len(), 4);
        assert_eq!(s.robots[1].start, [180.0, 27.0]);
        let v = victims(24, 4);
        assert_eq!(v.len(), 3 + 6);
        assert_eq!(v[3], "agent-r1..r4");
        let big = proto::Scenario::from_toml(&lanes(40), "lanes.toml").expect("valid");
        assert_eq!(big.robots.len(), 40);
    }
}
