//! The [`Supervisor`] owns the child processes of a run: it starts each from its
//! [`ChildSpec`] with the run's common arguments, sends its output to `logs/<name>.log`,
//! reports each exit, and stops them the way Ctrl-C would (SIGINT, so that each releases its
//! iceoryx2 resources), with SIGKILL for those that do not go within the grace period. What an
//! exit means for the run is [`Supervisor::verdict`]'s to say, by the run's restart policy
//! (`[run] restart`, `max_restarts`, `restart_backoff`): start the child again after a backoff,
//! or end the run. A restarted child's output goes on in the same log, after a marker line.

use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use tokio::sync::mpsc;
use tracing::{debug, warn};

use proto::settings::{RestartPolicy, RunSettings};

use crate::FleetError;
use crate::launch::spec::ChildSpec;
use crate::record::report::Ending;

/// A child that exited, and how.
#[derive(Debug)]
pub struct Exit {
    /// The child's name.
    pub name: String,
    /// Its status (`None` when waiting for it failed).
    pub status: Option<ExitStatus>,
}

/// What an exit means for the run.
#[derive(Clone, Debug, PartialEq)]
pub enum Verdict {
    /// Start the child again after `after`: restart number `attempt` of it.
    Restart {
        /// The child.
        name: String,
        /// Which restart of this child it is (1 for the first).
        attempt: u32,
        /// The backoff before it.
        after: Duration,
        /// Why: how it exited.
        reason: String,
    },
    /// The run ends so, with a problem to report.
    End(Ending, Option<String>),
}

/// A child of the run.
#[derive(Debug)]
struct Running {
    spec: ChildSpec,
    pid: Option<u32>,
    exited: bool,
    restarts: u32,
}

/// The children of a run.
pub struct Supervisor {
    bin_dir: PathBuf,
    logs: PathBuf,
    common: Vec<String>,
    parent: String,
    running: Vec<Running>,
    exits_tx: mpsc::UnboundedSender<Exit>,
    exits: mpsc::UnboundedReceiver<Exit>,
    policy: RunSettings,
}

impl Supervisor {
    /// Children of the binaries in `bin_dir`, logging into `logs`, each given the `common`
    /// arguments (namespace, endpoint, transport flags) and told to follow the liveliness token
    /// `parent` ([`transport::harness::PARENT_ENV`]), restarted by the `policy` of the run's
    /// `[run]` settings.
    ///
    /// # Errors
    /// The logs folder cannot be made.
    pub fn new(
        bin_dir: &Path,
        logs: &Path,
        common: Vec<String>,
        parent: String,
        policy: RunSettings,
    ) -> Result<Supervisor, FleetError> {
        std::fs::create_dir_all(logs).map_err(|e| FleetError::io(logs, e))?;
        let (exits_tx, exits) = mpsc::unbounded_channel();
        Ok(Supervisor {
            bin_dir: bin_dir.to_owned(),
            logs: logs.to_owned(),
            common,
            parent,
            running: Vec::new(),
            exits_tx,
            exits,
            policy,
        })
    }

    /// The path of binary `name`.
    ///
    /// # Errors
    /// [`FleetError::MissingBinary`] when it is not there.
    pub fn binary(&self, name: &str) -> Result<PathBuf, FleetError> {
        let path = self
            .bin_dir
            .join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
        if path.is_file() {
            Ok(path)
        } else {
            Err(FleetError::MissingBinary {
                name: name.to_owned(),
                dir: self.bin_dir.clone(),
            })
        }
    }

    /// Starts the child of `spec` with the common arguments.
    ///
    /// # Errors
    /// The binary is missing or does not start.
    pub fn spawn(&mut self, spec: &ChildSpec) -> Result<(), FleetError> {
        let pid = self.start(spec, None)?;
        self.running.push(Running {
            spec: spec.clone(),
            pid,
            exited: false,
            restarts: 0,
        });
        Ok(())
    }

    /// Starts child `name` again, as restart number `attempt`, with `extra` arguments (a
    /// snapshot to resume from) after its own.
    ///
    /// # Errors
    /// The binary is missing or does not start.
    pub fn restart(
        &mut self,
        name: &str,
        attempt: u32,
        extra: &[String],
    ) -> Result<(), FleetError> {
        let Some(i) = self.running.iter().position(|r| r.spec.name == name) else {
            return Ok(());
        };
        let mut spec = self.running[i].spec.clone();
        spec.args.extend(extra.iter().cloned());
        let pid = self.start(&spec, Some(attempt))?;
        let r = &mut self.running[i];
        r.pid = pid;
        r.exited = false;
        r.restarts = attempt;
        Ok(())
    }

    /// Starts the process of `spec` (restart number `attempt`, if one), its output into its
    /// log; returns its pid.
    fn start(&mut self, spec: &ChildSpec, attempt: Option<u32>) -> Result<Option<u32>, FleetError> {
        let name = spec.name.as_str();
        let path = self.binary(spec.binary)?;
        let log_path = self.logs.join(format!("{name}.log"));
        let mut log = std::fs::OpenOptions::new()
            .create(true)
            .write(true)
            .append(attempt.is_some())
            .truncate(attempt.is_none())
            .open(&log_path)
            .map_err(|e| FleetError::io(&log_path, e))?;
        if let Some(n) = attempt {
            std::io::Write::write_all(&mut log, format!("--- fleet: restart {n} ---\n").as_bytes())
                .map_err(|e| FleetError::io(&log_path, e))?;
        }
        let err_log = log.try_clone().map_err(|e| FleetError::io(&log_path, e))?;
        let mut command = tokio::process::Command::new(&path);
        command
            .args(spec.command_line(&self.common))
            .env(transport::harness::PARENT_ENV, &self.parent)
            .stdin(Stdio::null())
            .stdout(Stdio::from(log))
            .stderr(Stdio::from(err_log))
            // A safety net only: children are stopped with SIGINT first.
            .kill_on_drop(true);
        let mut child = command.spawn().map_err(|e| FleetError::Spawn {
            name: name.to_owned(),
            source: e,
        })?;
        debug!(%name, pid = ?child.id(), args = ?spec.args, "started");
        let pid = child.id();
        // Who ran, for the post-mortem (and the tests that check nothing is left behind).
        let pids = self.logs.join("pids.txt");
        let line = format!("{name} {}\n", pid.unwrap_or(0));
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&pids)
            .and_then(|mut f| std::io::Write::write_all(&mut f, line.as_bytes()))
            .map_err(|e| FleetError::io(&pids, e))?;
        let tx = self.exits_tx.clone();
        let n = name.to_owned();
        tokio::spawn(async move {
            let status = child.wait().await.ok();
            let _ = tx.send(Exit { name: n, status });
        });
        Ok(pid)
    }

    /// Whether child `name` resumes from a snapshot when restarted (the simulator, the
    /// tracker and the agents; the planner keeps nothing and starts afresh).
    pub fn resumes(&self, name: &str) -> bool {
        self.running.iter().any(|r| {
            r.spec.name == name
                && matches!(
                    r.spec.binary,
                    "simulator" | "obstacle-tracker" | "robot-agent"
                )
        })
    }

    /// The next child to exit.
    pub async fn next_exit(&mut self) -> Option<Exit> {
        let exit = self.exits.recv().await?;
        if let Some(r) = self.running.iter_mut().find(|r| r.spec.name == exit.name) {
            r.exited = true;
        }
        Some(exit)
    }

    /// What the exit of a child means for the run, while it goes: a restart, or the ending
    /// and the problem to report. `interrupted` says that Ctrl-C was pressed (a Ctrl-C on a
    /// terminal reaches the children too).
    pub fn verdict(&self, exit: Option<&Exit>, interrupted: bool) -> Verdict {
        if interrupted {
            return Verdict::End(Ending::Interrupted, None);
        }
        let Some(exit) = exit else {
            return Verdict::End(Ending::ChildDied, None);
        };
        // The simulator ends by itself only at `--until`, past the time limit; the ticks that
        // say so may still be queued behind its exit.
        if exit.name == "simulator" && exit.status.is_some_and(|s| s.success()) {
            return Verdict::End(Ending::TimeLimit, None);
        }
        let reason = exit
            .status
            .map_or("unknown status".into(), |s| s.to_string());
        let restarts = self
            .running
            .iter()
            .find(|r| r.spec.name == exit.name)
            .map_or(0, |r| r.restarts);
        let log = self.log_of(&exit.name);
        match self.policy.restart {
            RestartPolicy::OnFailure if restarts < self.policy.max_restarts => Verdict::Restart {
                name: exit.name.clone(),
                attempt: restarts + 1,
                after: self.policy.backoff(restarts + 1),
                reason,
            },
            RestartPolicy::OnFailure => Verdict::End(
                Ending::ChildDied,
                Some(format!(
                    "{} exited ({reason}) again after {restarts} restarts (max_restarts = {}); see {}",
                    exit.name,
                    self.policy.max_restarts,
                    log.display()
                )),
            ),
            RestartPolicy::Never => Verdict::End(
                Ending::ChildDied,
                Some(format!(
                    "{} exited ({reason}) before the run ended (restart = \"never\"); see {}",
                    exit.name,
                    log.display()
                )),
            ),
        }
    }

    /// Where child `name` writes its output.
    pub fn log_of(&self, name: &str) -> PathBuf {
        self.logs.join(format!("{name}.log"))
    }

    /// Stops every child still running: SIGINT to all, in reverse order of start, then
    /// SIGKILL to those still there after `grace`. Returns the names of the killed ones.
    pub async fn stop(&mut self, grace: Duration) -> Vec<String> {
        for r in self.running.iter().rev().filter(|r| !r.exited) {
            if let Some(pid) = r.pid {
                let _ = kill(Pid::from_raw(pid as i32), Signal::SIGINT);
            }
        }
        let until = tokio::time::Instant::now() + grace;
        while self.running.iter().any(|r| !r.exited) {
            match tokio::time::timeout_at(until, self.next_exit()).await {
                Ok(Some(exit)) => debug!(name = %exit.name, status = ?exit.status, "stopped"),
                Ok(None) | Err(_) => break,
            }
        }
        let mut killed = Vec::new();
        for r in self.running.iter().filter(|r| !r.exited) {
            if let Some(pid) = r.pid {
                warn!(name = %r.spec.name, ?grace, "did not stop after SIGINT; killing it");
                let _ = kill(Pid::from_raw(pid as i32), Signal::SIGKILL);
                killed.push(r.spec.name.clone());
            }
        }
        while self.running.iter().any(|r| !r.exited) {
            match tokio::time::timeout(Duration::from_secs(5), self.next_exit()).await {
                Ok(Some(_)) => {}
                Ok(None) | Err(_) => break,
            }
        }
        killed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    #[test]
    fn an_exit_is_judged_by_who_exited_how_and_the_restart_policy() {
        let dir = std::env::temp_dir().join(format!("fleet-sup-{}", std::process::id()));
        let never = RunSettings {
            restart: RestartPolicy::Never,
            ..RunSettings::default()
        };
        let sup =
            Supervisor::new(&dir, &dir.join("logs"), Vec::new(), "p".into(), never).expect("logs");
        let exit = |name: &str, code: i32| Exit {
            name: name.into(),
            status: Some(ExitStatus::from_raw(code << 8)),
        };
        assert_eq!(
            sup.verdict(Some(&exit("simulator", 0)), false),
            Verdict::End(Ending::TimeLimit, None)
        );
        let Verdict::End(ending, Some(problem)) = sup.verdict(Some(&exit("tracker", 1)), false)
        else {
            panic!("never restarts");
        };
        assert_eq!(ending, Ending::ChildDied);
        assert!(problem.contains("tracker exited") && problem.contains("tracker.log"));
        assert_eq!(
            sup.verdict(Some(&exit("tracker", 1)), true),
            Verdict::End(Ending::Interrupted, None)
        );

        let mut sup = Supervisor::new(
            &dir,
            &dir.join("logs"),
            Vec::new(),
            "p".into(),
            RunSettings::default(),
        )
        .expect("logs");
        // A child of the run that died: restarted, each time after a longer backoff, until
        // its restarts are used up.
        sup.running.push(Running {
            spec: ChildSpec {
                name: "tracker".into(),
                binary: "obstacle-tracker",
                args: Vec::new(),
            },
            pid: None,
            exited: true,
            restarts: 0,
        });
        let mut backoffs = Vec::new();
        for attempt in 1..=3 {
            match sup.verdict(Some(&exit("tracker", 137)), false) {
                Verdict::Restart {
                    name,
                    attempt: a,
                    after,
                    reason,
                } => {
                    assert_eq!((name.as_str(), a), ("tracker", attempt));
                    assert!(reason.contains("137"), "{reason}");
                    backoffs.push(after);
                }
                other => panic!("restart {attempt}: {other:?}"),
            }
            sup.running[0].restarts = attempt;
        }
        assert!(
            backoffs.windows(2).all(|w| w[1] == w[0] * 2),
            "{backoffs:?}"
        );
        let Verdict::End(Ending::ChildDied, Some(problem)) =
            sup.verdict(Some(&exit("tracker", 137)), false)
        else {
            panic!("restarts used up");
        };
        assert!(problem.contains("after 3 restarts"), "{problem}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
