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

use crate::run::{LaunchConfig, run};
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
    v.extend(
        ids.chunks(per_agent.max(1))
            .map(|g| format!("agent-{}", g.join("-"))),
    );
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
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let scenario = out.join(format!("lanes-{n}.toml"));
    std::fs::write(&scenario, lanes(n)).map_err(|e| FleetError::io(&scenario, e))?;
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
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let scenario = out.join(format!("lanes-{n}.toml"));
    std::fs::write(&scenario, lanes(n)).map_err(|e| FleetError::io(&scenario, e))?;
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

/// What `fleet bench nav` runs.
#[derive(Clone, Debug)]
pub struct NavOptions {
    /// Random episodes, seeds `seed..seed + episodes`.
    pub episodes: usize,
    /// The first episode's seed.
    pub seed: u64,
    /// The generator's ranges.
    pub random: crate::generate::RandomParams,
    /// Circles of these many robots.
    pub circles: Vec<usize>,
    /// Doorway swaps of these many robots a side.
    pub doorways: Vec<usize>,
    /// Scale episodes of these many robots ([`crate::generate::RandomParams::scale`]), seed
    /// `seed`.
    pub scale: Vec<usize>,
    /// Robots per agent process.
    pub per_agent: usize,
    /// Maps made by robots (map_server YAML): one episode each, seed `seed`
    /// ([`crate::generate::on_map`]).
    pub maps: Vec<PathBuf>,
    /// The robots of the map episodes.
    pub map_params: crate::generate::MapParams,
    /// Where the scenarios and runs go.
    pub out: PathBuf,
}

/// One run of the navigation bench.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NavRun {
    /// `random`, `circle-N` or `doorway-N`.
    pub group: String,
    /// The scenario's file name.
    pub scenario: String,
    /// How the run ended.
    pub ending: Ending,
    /// Robots.
    pub robots: usize,
    /// Robots arrived.
    pub arrived: usize,
    /// Contacts with static obstacles.
    pub static_contacts: usize,
    /// Contacts with moving obstacles.
    pub mover_contacts: usize,
    /// Contacts between robots.
    pub robot_contacts: usize,
    /// Each arrived robot's arrival time over its straight-line time (distance / speed).
    pub time_ratios: Vec<f64>,
    /// Each robot's driven length over its first path's.
    pub length_ratios: Vec<f64>,
    /// The smallest distance from a robot's boundary to a static obstacle (absent without).
    pub min_clearance: Option<f64>,
    /// Replans.
    pub replans: usize,
    /// Robots whose odometry kept their limits (speed, acceleration, braking, turn rate).
    pub limits_kept: usize,
    /// The largest turn rate any robot drove (rad/s).
    pub max_yaw_rate: f64,
    /// The largest acceleration or braking any robot drove (units/s²).
    pub max_accel: f64,
    /// Fleet seconds.
    pub fleet_time: f64,
    /// Wall seconds.
    pub wall_time: f64,
    /// On a map: the robots' states (`trajectory.csv`) whose disc touches a blocked cell of
    /// the grid itself.
    pub grid_touches: Option<usize>,
}

/// The states of `dir/trajectory.csv` whose robot's disc touches a blocked cell of the
/// scenario's grid; `None` without a map.
fn grid_touches(scenario: &proto::Scenario, dir: &std::path::Path) -> Option<usize> {
    let grid = scenario.loaded.grid.as_ref()?;
    let text = std::fs::read_to_string(dir.join("trajectory.csv")).ok()?;
    let touching = text
        .lines()
        .skip(1)
        .filter(|line| {
            let f: Vec<&str> = line.split(',').collect();
            let (Some(id), Some(x), Some(y)) = (f.get(1), f.get(2), f.get(3)) else {
                return false;
            };
            let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) else {
                return false;
            };
            let radius = scenario.robot(id).map_or(0.0, |r| r.radius);
            grid.disc_touches(map::Vector::new(x, y), radius)
        })
        .count();
    Some(touching)
}

/// Runs the navigation bench: the random episodes, the circles and the doorways, one run
/// each, calling `each` after every run.
///
/// # Errors
/// A run that cannot start.
pub async fn navigation(
    options: &NavOptions,
    shutdown: &CancellationToken,
    mut each: impl FnMut(&NavRun),
) -> Result<Vec<NavRun>, FleetError> {
    use crate::generate;
    let out = &options.out;
    std::fs::create_dir_all(out).map_err(|e| FleetError::io(out, e))?;
    let mut jobs: Vec<(String, String, String)> = Vec::new();
    for k in 0..options.episodes as u64 {
        let seed = options.seed + k;
        jobs.push((
            "random".into(),
            format!("random-{seed}"),
            generate::random(seed, &options.random),
        ));
    }
    for &n in &options.circles {
        jobs.push((
            format!("circle-{n}"),
            format!("circle-{n}"),
            generate::circle(n),
        ));
    }
    for &n in &options.doorways {
        jobs.push((
            format!("doorway-{n}"),
            format!("doorway-{n}"),
            generate::doorway(n),
        ));
    }
    for &n in &options.scale {
        jobs.push((
            format!("scale-{n}"),
            format!("scale-{n}"),
            generate::random(options.seed, &generate::RandomParams::scale(n)),
        ));
    }
    for m in &options.maps {
        let stem = m
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let n = options.map_params.robots;
        jobs.push((
            format!("map-{stem}-{n}"),
            format!("map-{stem}-{n}-{}", options.seed),
            generate::on_map(m, options.seed, &options.map_params)?,
        ));
    }
    let mut runs = Vec::new();
    for (group, name, toml) in jobs {
        if shutdown.is_cancelled() {
            break;
        }
        let file = out.join(format!("{name}.toml"));
        std::fs::write(&file, &toml).map_err(|e| FleetError::io(&file, e))?;
        let scenario = proto::Scenario::from_toml(&toml, &file)?;
        let dir = out.join(&name);
        let _ = std::fs::remove_dir_all(&dir);
        let mut launch = LaunchConfig::new(&file);
        launch.out = Some(dir.clone());
        launch.robots_per_agent = options.per_agent.max(1);
        launch.progress = false;
        let r = run(launch, shutdown.child_token()).await?.report;
        let mut run = nav_run(group, name, &scenario, &r);
        run.grid_touches = grid_touches(&scenario, &dir);
        each(&run);
        runs.push(run);
    }
    Ok(runs)
}

/// The bench's figures of one report.
fn nav_run(group: String, name: String, scenario: &proto::Scenario, r: &crate::Report) -> NavRun {
    let kind = |other: &str| {
        if other.starts_with("obstacle:") {
            0
        } else if other.starts_with("robot:") {
            2
        } else {
            1
        }
    };
    let contacts = |k| r.contacts.iter().filter(|c| kind(&c.other) == k).count();
    let mut time_ratios = Vec::new();
    let mut length_ratios = Vec::new();
    for robot in &r.robots {
        let Some(spec) = scenario.robot(&robot.id) else {
            continue;
        };
        let straight = (spec.goal[0] - spec.start[0]).hypot(spec.goal[1] - spec.start[1]);
        if robot.arrived && straight > 0.0 {
            time_ratios.push(robot.time / (straight / spec.speed));
        }
        if robot.planned_length > 0.0 {
            length_ratios.push(robot.length / robot.planned_length);
        }
    }
    NavRun {
        group,
        scenario: name,
        ending: r.ending,
        robots: r.robots.len(),
        arrived: r.robots.iter().filter(|x| x.arrived).count(),
        static_contacts: contacts(0),
        mover_contacts: contacts(1),
        robot_contacts: contacts(2),
        time_ratios,
        length_ratios,
        min_clearance: r
            .robots
            .iter()
            .filter_map(|x| x.min_clearance_driven)
            .reduce(f64::min),
        replans: r.robots.iter().map(|x| x.replans).sum(),
        limits_kept: r
            .robots
            .iter()
            .filter(|x| x.driven.as_ref().is_some_and(|d| d.limits_kept))
            .count(),
        max_yaw_rate: r
            .robots
            .iter()
            .filter_map(|x| x.driven.as_ref().map(|d| d.max_yaw_rate))
            .fold(0.0, f64::max),
        max_accel: r
            .robots
            .iter()
            .filter_map(|x| x.driven.as_ref().map(|d| d.max_accel.max(d.max_decel)))
            .fold(0.0, f64::max),
        fleet_time: r.fleet_time,
        wall_time: r.wall_time,
        grid_touches: None,
    }
}

/// One group's line of the navigation table.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct NavSummary {
    /// `random`, `circle-N` or `doorway-N`.
    pub group: String,
    /// Runs.
    pub runs: usize,
    /// Robots, all runs.
    pub robots: usize,
    /// Of them arrived.
    pub arrived: usize,
    /// Contacts with static obstacles, movers and robots.
    pub contacts: [usize; 3],
    /// Mean arrival time over the straight-line time.
    pub time_ratio: Option<f64>,
    /// Mean driven length over the planned length.
    pub length_ratio: Option<f64>,
    /// The smallest clearance to a static obstacle.
    pub min_clearance: Option<f64>,
    /// Robots that kept their kinematic limits, all runs.
    pub limits_kept: usize,
    /// The largest turn rate and acceleration (or braking) driven, all runs.
    pub peaks: [f64; 2],
    /// Wall time over fleet time, all runs.
    pub wall_per_fleet: f64,
    /// On maps: states touching a blocked cell of the grid, all runs.
    pub grid_touches: Option<usize>,
}

/// The runs grouped, in their order.
pub fn nav_summary(runs: &[NavRun]) -> Vec<NavSummary> {
    let mut groups: Vec<&str> = Vec::new();
    for r in runs {
        if !groups.contains(&r.group.as_str()) {
            groups.push(&r.group);
        }
    }
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    groups
        .into_iter()
        .map(|g| {
            let rs: Vec<&NavRun> = runs.iter().filter(|r| r.group == g).collect();
            let fleet: f64 = rs.iter().map(|r| r.fleet_time).sum();
            NavSummary {
                group: g.to_owned(),
                runs: rs.len(),
                robots: rs.iter().map(|r| r.robots).sum(),
                arrived: rs.iter().map(|r| r.arrived).sum(),
                contacts: [
                    rs.iter().map(|r| r.static_contacts).sum(),
                    rs.iter().map(|r| r.mover_contacts).sum(),
                    rs.iter().map(|r| r.robot_contacts).sum(),
                ],
                time_ratio: mean(rs.iter().flat_map(|r| r.time_ratios.clone()).collect()),
                length_ratio: mean(rs.iter().flat_map(|r| r.length_ratios.clone()).collect()),
                min_clearance: rs.iter().filter_map(|r| r.min_clearance).reduce(f64::min),
                limits_kept: rs.iter().map(|r| r.limits_kept).sum(),
                peaks: [
                    rs.iter().map(|r| r.max_yaw_rate).fold(0.0, f64::max),
                    rs.iter().map(|r| r.max_accel).fold(0.0, f64::max),
                ],
                wall_per_fleet: rs.iter().map(|r| r.wall_time).sum::<f64>() / fleet.max(1e-9),
                grid_touches: rs
                    .iter()
                    .filter_map(|r| r.grid_touches)
                    .reduce(|a, b| a + b),
            }
        })
        .collect()
}

/// The navigation table, Markdown.
pub fn nav_table(summary: &[NavSummary]) -> String {
    let mut t = String::from(
        "| scenario | runs | robots | arrived | contacts static/mover/robot | time / straight | driven / planned | min clearance | limits kept (peak rad/s, units/s²) | wall / fleet |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |x: Option<f64>, digits: usize| x.map_or("-".to_owned(), |v| format!("{v:.digits$}"));
    for s in summary {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.1} % | {}/{}/{} | {} | {} | {} | {}/{} ({:.2}, {:.1}) | {:.3} |",
            s.group,
            s.runs,
            s.robots,
            100.0 * s.arrived as f64 / s.robots.max(1) as f64,
            s.contacts[0],
            s.contacts[1],
            s.contacts[2],
            opt(s.time_ratio, 2),
            opt(s.length_ratio, 2),
            opt(s.min_clearance, 2),
            s.limits_kept,
            s.robots,
            s.peaks[0],
            s.peaks[1],
            s.wall_per_fleet
        );
    }
    for s in summary {
        if let Some(n) = s.grid_touches {
            let _ = writeln!(
                t,
                "\n{}: {n} states touching a blocked cell of the map's grid",
                s.group
            );
        }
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
        assert_eq!(v[3], "agent-r1-r2-r3-r4");
        let big = proto::Scenario::from_toml(&lanes(40), "lanes.toml").expect("valid");
        assert_eq!(big.robots.len(), 40);
    }
}
