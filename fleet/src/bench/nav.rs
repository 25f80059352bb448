//! `fleet bench nav`: seeded random episodes, circles, doorway swaps, scale episodes and
//! maps made by robots, each a whole `fleet run` on the lockstep clock, summed up per group
//! (robots arrived, contacts by kind, time over straight-line time, driven over planned
//! length, smallest clearance, limits kept, wall over fleet time).

use std::fmt::Write as _;
use std::path::PathBuf;

use tokio_util::sync::CancellationToken;

use crate::launch::run::{LaunchConfig, run};
use crate::{Ending, FleetError};

/// What `fleet bench nav` runs.
#[derive(Clone, Debug)]
pub struct NavOptions {
    /// Random episodes, seeds `seed..seed + episodes`.
    pub episodes: usize,
    /// The first episode's seed.
    pub seed: u64,
    /// The generator's ranges.
    pub random: crate::bench::generate::RandomParams,
    /// Circles of these many robots.
    pub circles: Vec<usize>,
    /// Doorway swaps of these many robots a side.
    pub doorways: Vec<usize>,
    /// Scale episodes of these many robots ([`crate::bench::generate::RandomParams::scale`]), seed
    /// `seed`.
    pub scale: Vec<usize>,
    /// Robots per agent process.
    pub per_agent: usize,
    /// Maps made by robots (map_server YAML): `map_episodes` episodes each, seeds `seed`,
    /// `seed + 1`, ... ([`crate::bench::generate::on_map`]).
    pub maps: Vec<PathBuf>,
    /// Episodes on each map.
    pub map_episodes: usize,
    /// The robots of the map episodes.
    pub map_params: crate::bench::generate::MapParams,
    /// Where the scenarios and runs go.
    pub out: PathBuf,
    /// A `[realism]` preset for every run ([`LaunchConfig::realism`]); its groups are named
    /// `<group>+<preset>`.
    pub realism: Option<proto::settings::RealismPreset>,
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
    /// The smallest clearance to a static obstacle as a fraction of the robot's declared
    /// clearance (or of its plan's, where that is smaller), over the robots.
    pub clearance_kept: Option<f64>,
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
    use crate::bench::generate;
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
        for k in 0..options.map_episodes.max(1) as u64 {
            let seed = options.seed + k;
            jobs.push((
                format!("map-{stem}-{n}"),
                format!("map-{stem}-{n}-{seed}"),
                generate::on_map(m, seed, &options.map_params)?,
            ));
        }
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
        launch.realism = options.realism;
        let r = run(launch, shutdown.child_token()).await?.report;
        let group = match options.realism {
            Some(preset) => format!("{group}+{}", preset.as_str()),
            None => group,
        };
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
        let straight = (spec.goal()[0] - spec.start[0]).hypot(spec.goal()[1] - spec.start[1]);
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
        clearance_kept: clearance_kept(scenario, r),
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

/// The smallest clearance driven over what each robot was to keep: its declared clearance,
/// or its plan's where that is smaller (a passage narrower than the declared one); robots
/// with nothing to keep are left out.
fn clearance_kept(scenario: &proto::Scenario, r: &crate::Report) -> Option<f64> {
    r.robots
        .iter()
        .filter_map(|x| {
            let declared = scenario.robot(&x.id)?.clearance_in(scenario);
            let owed = x
                .min_clearance_planned
                .map_or(declared, |p| p.min(declared));
            (owed > 1e-9).then_some(x.min_clearance_driven? / owed)
        })
        .reduce(f64::min)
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
    /// The smallest clearance kept as a fraction of what was to be kept ([`NavRun`]'s).
    pub clearance_kept: Option<f64>,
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
                clearance_kept: rs.iter().filter_map(|r| r.clearance_kept).reduce(f64::min),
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
        "| scenario | runs | robots | arrived | contacts static/mover/robot | time / straight | driven / planned | min clearance (of declared) | limits kept (peak rad/s, units/s²) | wall / fleet |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let opt = |x: Option<f64>, digits: usize| x.map_or("-".to_owned(), |v| format!("{v:.digits$}"));
    for s in summary {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {:.1} % | {}/{}/{} | {} | {} | {} ({}) | {}/{} ({:.2}, {:.1}) | {:.3} |",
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
            opt(s.clearance_kept, 2),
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
