//! [`ChildSpec`]: one child process of a run and its command line.
//!
//! Every child gets, besides its own arguments, the run's common ones (namespace, the
//! launcher's endpoint, client mode, the encoding, `--no-shm`) and the launcher's liveliness
//! token in [`transport::harness::PARENT_ENV`], which it follows. A child is a zenoh client of
//! the launcher, which is the host's router: it listens nowhere.

use proto::Scenario;
use proto::settings::RealismPreset;

/// The binaries a run needs.
pub const BINARIES: [&str; 4] = ["planner", "obstacle-tracker", "robot-agent", "simulator"];

/// The binary a run that serves tasks needs besides [`BINARIES`].
pub const DISPATCHER: &str = "dispatcher";

/// One child: its name in logs and reports, its binary and its own arguments.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ChildSpec {
    /// The child's name (`planner`, `tracker`, `agent-r1`, `agent-r1..r4`, `simulator`).
    pub name: String,
    /// The binary it runs.
    pub binary: &'static str,
    /// Its own arguments; the common ones follow them.
    pub args: Vec<String>,
}

impl ChildSpec {
    /// The planner service on the scenario's map.
    pub fn planner(scenario_file: &str) -> ChildSpec {
        ChildSpec {
            name: "planner".into(),
            binary: "planner",
            args: vec!["serve".into(), "--scenario".into(), scenario_file.into()],
        }
    }

    /// The obstacle tracker. With the simulator it is told the simulated sensor's noise; live
    /// sources set their own.
    pub fn tracker(scenario: &Scenario, simulated: bool) -> ChildSpec {
        let args = if simulated {
            vec![
                "--measurement-std".to_owned(),
                format!("{}", scenario.sensors.noise_std.max(0.05)),
            ]
        } else {
            Vec::new()
        };
        ChildSpec {
            name: "tracker".into(),
            binary: "obstacle-tracker",
            args,
        }
    }

    /// One agent process for the robots `group`; on a live clock it never waits for inputs.
    pub fn agent(
        scenario_file: &str,
        group: &[String],
        realtime: bool,
        realism: Option<RealismPreset>,
    ) -> ChildSpec {
        let mut args = vec![
            "--scenario".to_owned(),
            scenario_file.to_owned(),
            "--robots".to_owned(),
            group.join(","),
        ];
        if realtime {
            args.push("--realtime".into());
        }
        if let Some(preset) = realism {
            args.extend(["--realism".into(), preset.as_str().into()]);
        }
        ChildSpec {
            name: ChildSpec::agent_name(group),
            binary: "robot-agent",
            args,
        }
    }

    /// The name of the agent of the robots `group`: `agent-r1` for one, `agent-r1..r50` (its
    /// first and last) for more, so that a log file's name does not grow with the robots
    /// an agent drives.
    pub fn agent_name(group: &[String]) -> String {
        match group {
            [] => "agent".to_owned(),
            [one] => format!("agent-{one}"),
            [first, .., last] => format!("agent-{first}..{last}"),
        }
    }

    /// The agents of the robots `ids`, `per_agent` robots per process.
    pub fn agents(
        scenario_file: &str,
        ids: &[String],
        per_agent: usize,
        realtime: bool,
        realism: Option<RealismPreset>,
    ) -> Vec<ChildSpec> {
        ids.chunks(per_agent.max(1))
            .map(|group| ChildSpec::agent(scenario_file, group, realtime, realism))
            .collect()
    }

    /// The simulator, which waits for every agent and stops a second past the time limit
    /// (never, with an infinite one: a run until it is stopped), with a `[realism]` preset
    /// over the scenario's if given.
    pub fn simulator(
        scenario_file: &str,
        time_limit: f64,
        realism: Option<RealismPreset>,
    ) -> ChildSpec {
        let mut args: Vec<String> = vec![
            "--scenario".into(),
            scenario_file.into(),
            "--wait-agents".into(),
            "300".into(),
        ];
        if time_limit.is_finite() {
            args.extend(["--until".into(), format!("{}", time_limit + 1.0)]);
        }
        if let Some(preset) = realism {
            args.extend(["--realism".into(), preset.as_str().into()]);
        }
        ChildSpec {
            name: "simulator".into(),
            binary: "simulator",
            args,
        }
    }

    /// The dispatcher of tasks, its queue kept in `store` (a restarted one goes on from it).
    pub fn dispatcher(scenario_file: &str, store: &str) -> ChildSpec {
        ChildSpec {
            name: "dispatcher".into(),
            binary: "dispatcher",
            args: vec![
                "--scenario".into(),
                scenario_file.into(),
                "--store".into(),
                store.into(),
            ],
        }
    }

    /// The whole command line after the binary: its own arguments, then `common`.
    pub fn command_line(&self, common: &[String]) -> Vec<String> {
        self.args.iter().chain(common).cloned().collect()
    }
}

/// The processes on the launcher's host that may share one hot stream, for `agents` agent
/// processes: they, the planner, the tracker, the simulator and the launcher, and room for
/// restarted children whose dead predecessors are not cleaned up yet; never fewer than
/// [`transport::DEFAULT_SHM_PEERS`].
pub fn shm_peers(agents: usize) -> usize {
    (agents + 4 + 8).max(transport::DEFAULT_SHM_PEERS)
}

/// The robots of one process the state board makes room for, for `robots_per_agent`: never
/// fewer than [`transport::DEFAULT_SHM_BURST`], so that a process started by hand with the
/// default joins the board.
pub fn shm_burst(robots_per_agent: usize) -> usize {
    robots_per_agent.max(transport::DEFAULT_SHM_BURST)
}

/// The arguments every child of a run gets: it is a client of the launcher at `endpoint`, and
/// its shared memory is off (`shm` `None`) or sized for `(peers, burst)`: that many processes
/// ([`shm_peers`]), that many robots in one ([`shm_burst`]).
pub fn common_args(
    namespace: &str,
    endpoint: &str,
    encoding: &str,
    shm: Option<(usize, usize)>,
) -> Vec<String> {
    let mut common = vec![
        "--namespace".to_owned(),
        namespace.to_owned(),
        "--connect".to_owned(),
        endpoint.to_owned(),
        "--mode".to_owned(),
        "client".to_owned(),
        "--encoding".to_owned(),
        encoding.to_owned(),
    ];
    match shm {
        None => common.push("--no-shm".into()),
        Some((peers, burst)) => common.extend([
            "--shm-peers".to_owned(),
            peers.to_string(),
            "--shm-burst".to_owned(),
            burst.to_string(),
        ]),
    }
    common
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ids(s: &Scenario) -> Vec<String> {
        s.robots.iter().map(|r| r.id.clone()).collect()
    }

    fn scenario() -> Scenario {
        Scenario::from_toml(
            "[world]\nbounds = [0.0, 0.0, 100.0, 100.0]\n\
             [[robots]]\nid = \"a\"\nstart = [1.0, 1.0]\ngoal = [9.0, 9.0]\n\
             [[robots]]\nid = \"b\"\nstart = [2.0, 1.0]\ngoal = [8.0, 9.0]\n\
             [[robots]]\nid = \"c\"\nstart = [3.0, 1.0]\ngoal = [7.0, 9.0]\n\
             [sensors]\nnoise_std = 0.5\n",
            "s.toml",
        )
        .expect("valid")
    }

    #[test]
    fn each_child_knows_its_command_line() {
        let common = common_args("ns", "unixsock-stream//tmp/x.sock", "bincode", None);
        assert_eq!(
            ChildSpec::planner("s.toml").command_line(&common),
            [
                "serve",
                "--scenario",
                "s.toml",
                "--namespace",
                "ns",
                "--connect",
                "unixsock-stream//tmp/x.sock",
                "--mode",
                "client",
                "--encoding",
                "bincode",
                "--no-shm"
            ]
        );
        let s = scenario();
        assert_eq!(
            ChildSpec::tracker(&s, true).args,
            ["--measurement-std", "0.5"]
        );
        assert!(ChildSpec::tracker(&s, false).args.is_empty());
        let shm = common_args("ns", "e", "json", Some((shm_peers(100), shm_burst(50))));
        assert_eq!(
            shm[shm.len() - 4..],
            ["--shm-peers", "112", "--shm-burst", "50"],
            "100 agents and more"
        );
        assert_eq!(shm_peers(2), transport::DEFAULT_SHM_PEERS);
        assert_eq!(
            ChildSpec::simulator("s.toml", 300.0, None).args[5],
            "301",
            "a second past the limit"
        );
        assert!(
            !ChildSpec::simulator("s.toml", f64::INFINITY, None)
                .args
                .contains(&"--until".to_owned()),
            "no limit until it is stopped"
        );
    }

    #[test]
    fn robots_are_grouped_into_agent_processes() {
        let agents = ChildSpec::agents("s.toml", &ids(&scenario()), 2, false, None);
        let names: Vec<&str> = agents.iter().map(|a| a.name.as_str()).collect();
        assert_eq!(names, ["agent-a..b", "agent-c"]);
        let many: Vec<String> = (1..=1000).map(|i| format!("r{i}")).collect();
        assert_eq!(ChildSpec::agent_name(&many[..50]), "agent-r1..r50");
        assert_eq!(agents[0].args[3], "a,b");
        let live = ChildSpec::agents("s.toml", &ids(&scenario()), 0, true, None);
        assert_eq!(live.len(), 3);
        assert_eq!(live[0].args.last().map(String::as_str), Some("--realtime"));
        // Agents are told the preset the simulator's bases have.
        let real = ChildSpec::agents(
            "s.toml",
            &ids(&scenario()),
            2,
            false,
            Some(RealismPreset::Typical),
        );
        assert!(
            real[0]
                .args
                .ends_with(&["--realism".to_owned(), "typical".to_owned()])
        );
    }
}
