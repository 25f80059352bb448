//! The [`Supervisor`] owns the child processes of a run: it starts each from its
//! [`ChildSpec`] with the run's common arguments, sends its output to `logs/<name>.log`,
//! reports each exit, and stops them the way Ctrl-C would (SIGINT, so that each releases its
//! iceoryx2 resources), with SIGKILL for those that do not go within the grace period. What an
//! exit means for the run is [`Supervisor::verdict`]'s to say: the one place a restart policy
//! will go.

use std::path::{Path, PathBuf};
use std::process::{ExitStatus, Stdio};
use std::time::Duration;

use nix::sys::signal::{Signal, kill};
use nix::unistd::Pid;
use tokio::sync::mpsc;
use tracing::{debug, warn};

use crate::FleetError;
use crate::record::Ending;
use crate::spec::ChildSpec;

/// A child that exited, and how.
#[derive(Debug)]
pub struct Exit {
    /// The child's name.
    pub name: String,
    /// Its status (`None` when waiting for it failed).
    pub status: Option<ExitStatus>,
}

/// A running child.
#[derive(Debug)]
struct Running {
    name: String,
    pid: Option<u32>,
    exited: bool,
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
}

impl Supervisor {
    /// Children of the binaries in `bin_dir`, logging into `logs`, each given the `common`
    /// arguments (namespace, endpoint, transport flags) and told to follow the liveliness token
    /// `parent` ([`transport::harness::PARENT_ENV`]).
    ///
    /// # Errors
    /// The logs folder cannot be made.
    pub fn new(
        bin_dir: &Path,
        logs: &Path,
        common: Vec<String>,
        parent: String,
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
        let name = spec.name.as_str();
        let path = self.binary(spec.binary)?;
        let log_path = self.logs.join(format!("{name}.log"));
        let log = std::fs::File::create(&log_path).map_err(|e| FleetError::io(&log_path, e))?;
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
        self.running.push(Running {
            name: name.to_owned(),
            pid,
            exited: false,
        });
        Ok(())
    }

    /// The next child to exit.
    pub async fn next_exit(&mut self) -> Option<Exit> {
        let exit = self.exits.recv().await?;
        if let Some(r) = self.running.iter_mut().find(|r| r.name == exit.name) {
            r.exited = true;
        }
        Some(exit)
    }

    /// What the exit of a child means for the run, while it goes: the ending and the problem
    /// to report. `interrupted` says that Ctrl-C was pressed (a Ctrl-C on a terminal reaches
    /// the children too).
    pub fn verdict(&self, exit: Option<&Exit>, interrupted: bool) -> (Ending, Option<String>) {
        if interrupted {
            return (Ending::Interrupted, None);
        }
        match exit {
            // The simulator ends by itself only at `--until`, past the time limit; the ticks
            // that say so may still be queued behind its exit.
            Some(exit) if exit.name == "simulator" && exit.status.is_some_and(|s| s.success()) => {
                (Ending::TimeLimit, None)
            }
            Some(exit) => (
                Ending::ChildDied,
                Some(format!(
                    "{} exited ({}) before the run ended; see {}",
                    exit.name,
                    exit.status
                        .map_or("unknown status".into(), |s| s.to_string()),
                    self.log_of(&exit.name).display()
                )),
            ),
            None => (Ending::ChildDied, None),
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
                warn!(name = %r.name, ?grace, "did not stop after SIGINT; killing it");
                let _ = kill(Pid::from_raw(pid as i32), Signal::SIGKILL);
                killed.push(r.name.clone());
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
    fn an_exit_is_judged_by_who_exited_and_how() {
        let dir = std::env::temp_dir().join(format!("fleet-sup-{}", std::process::id()));
        let sup = Supervisor::new(&dir, &dir.join("logs"), Vec::new(), "p".into()).expect("logs");
        let exit = |name: &str, code: i32| Exit {
            name: name.into(),
            status: Some(ExitStatus::from_raw(code << 8)),
        };
        assert_eq!(
            sup.verdict(Some(&exit("simulator", 0)), false),
            (Ending::TimeLimit, None)
        );
        let (ending, problem) = sup.verdict(Some(&exit("tracker", 1)), false);
        assert_eq!(ending, Ending::ChildDied);
        assert!(problem.is_some_and(|p| p.contains("tracker exited") && p.contains("tracker.log")));
        assert_eq!(
            sup.verdict(Some(&exit("simulator", 1)), false).0,
            Ending::ChildDied
        );
        assert_eq!(
            sup.verdict(Some(&exit("tracker", 1)), true),
            (Ending::Interrupted, None)
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
