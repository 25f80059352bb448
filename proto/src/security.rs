//! `[security]`: the remote peers of a fleet, each named by its certificate's common name, and
//! what each role may say and hear on the bus.
//!
//! A peer admitted over mutual TLS is trusted only as far as its role goes: an agent publishes
//! its own robots' keys, a source its own detections, a viewer nothing at all. The grants are
//! key expressions under `fleet/*/` (any namespace of the fleet), one list per kind of message
//! ([`Grants`]); `transport` turns them into zenoh's access control, enforced by the routers.
//! A certificate no entry names gets nothing.
//!
//! ```toml
//! [[security.peers]]
//! name = "host-b"         # the common name of its certificate (`fleet certs --name host-b`)
//! role = "agent"
//! robots = ["r5", "r6"]
//! ```

use std::collections::HashSet;

use serde::{Deserialize, Serialize};

use crate::keys;
use crate::validate::{self, Invalid};

/// The `[security]` table.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Security {
    /// The peers on other hosts, by certificate common name.
    #[serde(default)]
    pub peers: Vec<Peer>,
}

/// One remote peer: a host (its `fleet router`) or a single process.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Peer {
    /// The common name of its certificate.
    pub name: String,
    /// What it is.
    pub role: PeerRole,
    /// For an agent: the robots it drives.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub robots: Vec<String>,
}

/// What a remote peer is, and so what it may do ([`Peer::grants`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeerRole {
    /// The agent of some robots (`robots`).
    Agent,
    /// A live sensor or tracker of its own: detections under its name.
    Source,
    /// The obstacle tracker.
    Tracker,
    /// The planner service.
    Planner,
    /// The simulator.
    Simulator,
    /// A viewer or recorder: it only listens.
    Viewer,
    /// An operator or a fleet manager: it listens, and sends goals and tasks
    /// (`robots/*/goal`, `robots/*/cancel`, `tasks/**`).
    Operator,
    /// A launcher (or a host's router towards it): everything.
    Launcher,
}

/// What a peer may do, as key expressions. Reading is subscribing, and querying liveliness.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Grants {
    /// Keys it may put and delete on.
    pub publish: Vec<String>,
    /// Liveliness tokens it may declare.
    pub tokens: Vec<String>,
    /// Keys it may subscribe to, and liveliness it may watch.
    pub read: Vec<String>,
    /// Queryables it may query (and get replies from).
    pub ask: Vec<String>,
    /// Queryables it may declare (and reply from).
    pub serve: Vec<String>,
}

/// Every namespace of the fleet.
const FLEET: &str = "fleet/*";

fn under(rest: &[&str]) -> Vec<String> {
    rest.iter().map(|r| format!("{FLEET}/{r}")).collect()
}

impl Peer {
    /// What it may do.
    pub fn grants(&self) -> Grants {
        let alive = |role: &str| format!("{FLEET}/alive/{role}/*");
        let watch = format!("{FLEET}/alive/**");
        match self.role {
            PeerRole::Agent => {
                let mut g = Grants {
                    read: under(&[
                        "clock",
                        "tracks",
                        "robots/*/state",
                        "robots/*/path",
                        "robots/*/goal/status",
                    ]),
                    ask: under(&["planner/plan"]),
                    // Goals come to every agent's queryables; each answers for its robots.
                    serve: under(&["robots/*/goal", "robots/*/cancel", "robots/*/goal/status"]),
                    ..Grants::default()
                };
                g.read.push(watch);
                for r in &self.robots {
                    for what in ["state", "path", "cmd", "odom", "goal/status"] {
                        g.publish.push(format!("{FLEET}/robots/{r}/{what}"));
                    }
                    g.read.push(format!("{FLEET}/robots/{r}/odom"));
                    g.tokens.push(format!("{FLEET}/alive/agent/{r}"));
                }
                g
            }
            PeerRole::Source => Grants {
                publish: vec![format!("{FLEET}/detections/{}", self.name)],
                read: vec![format!("{FLEET}/clock"), watch],
                ..Grants::default()
            },
            PeerRole::Tracker => Grants {
                publish: under(&["tracks"]),
                tokens: vec![alive("tracker")],
                read: [under(&["detections/**", "clock"]), vec![watch]].concat(),
                ..Grants::default()
            },
            PeerRole::Planner => Grants {
                publish: under(&["planner/exchanges"]),
                tokens: vec![alive("planner")],
                read: [under(&["clock"]), vec![watch]].concat(),
                serve: under(&["planner/plan"]),
                ..Grants::default()
            },
            PeerRole::Simulator => Grants {
                publish: under(&["clock", "truth", "detections/**", "robots/*/odom"]),
                tokens: vec![alive("simulator")],
                read: [
                    under(&["robots/*/cmd", "robots/*/state", "robots/*/path"]),
                    vec![watch],
                ]
                .concat(),
                ..Grants::default()
            },
            PeerRole::Viewer => Grants {
                read: vec!["**".to_owned()],
                ..Grants::default()
            },
            PeerRole::Operator => Grants {
                read: vec!["**".to_owned()],
                ask: under(&[
                    "robots/*/goal",
                    "robots/*/cancel",
                    "robots/*/goal/status",
                    "tasks",
                    "tasks/**",
                ]),
                ..Grants::default()
            },
            PeerRole::Launcher => {
                let all = vec!["**".to_owned()];
                Grants {
                    publish: all.clone(),
                    tokens: all.clone(),
                    read: all.clone(),
                    ask: all.clone(),
                    serve: all,
                }
            }
        }
    }
}

impl Security {
    /// Names are key-safe and unique; an agent names one or more robots of `robots`, each
    /// driven by one agent only; no other role names robots.
    ///
    /// # Errors
    /// [`Invalid`] naming the entry (`peers[2].robots`) and the reason.
    pub fn check(&self, robots: &[&str]) -> Result<(), Invalid> {
        let mut names = HashSet::new();
        let mut driven = HashSet::new();
        validate::each("peers", &self.peers, |peer| {
            validate::ensure(plain_name(&peer.name), "name", || {
                format!(
                    "`{}` is not a certificate name: 1–64 of A–Z, a–z, 0–9, `.`, `-`, `_`",
                    peer.name
                )
            })?;
            if peer.role == PeerRole::Source {
                // Its name is a key: `detections/<name>`.
                keys::check("source name", &peer.name)
                    .map_err(|e| Invalid::new("name", e.to_string()))?;
            }
            validate::ensure(names.insert(peer.name.as_str()), "name", || {
                format!("`{}` is named twice", peer.name)
            })?;
            if peer.role != PeerRole::Agent {
                return validate::ensure(peer.robots.is_empty(), "robots", || {
                    "only an agent drives robots".into()
                });
            }
            validate::ensure(!peer.robots.is_empty(), "robots", || {
                "an agent names the robots it drives".into()
            })?;
            for r in &peer.robots {
                validate::ensure(robots.contains(&r.as_str()), "robots", || {
                    format!("`{r}` is no robot of the scenario")
                })?;
                validate::ensure(driven.insert(r.as_str()), "robots", || {
                    format!("`{r}` is another agent's too")
                })?;
            }
            Ok(())
        })
    }
}

fn plain_name(name: &str) -> bool {
    (1..=64).contains(&name.len())
        && name
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'.' | b'-' | b'_'))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn peer(name: &str, role: PeerRole, robots: &[&str]) -> Peer {
        Peer {
            name: name.into(),
            role,
            robots: robots.iter().map(|r| (*r).to_owned()).collect(),
        }
    }

    #[test]
    fn an_agent_publishes_only_its_own_robots_keys() {
        let g = peer("host-b", PeerRole::Agent, &["r5", "r6"]).grants();
        assert!(g.publish.contains(&"fleet/*/robots/r5/state".to_owned()));
        assert!(g.publish.contains(&"fleet/*/robots/r6/odom".to_owned()));
        assert!(
            g.publish
                .iter()
                .all(|k| k.contains("/r5/") || k.contains("/r6/"))
        );
        assert_eq!(
            g.tokens,
            ["fleet/*/alive/agent/r5", "fleet/*/alive/agent/r6"]
        );
        assert_eq!(g.ask, ["fleet/*/planner/plan"]);
        // Goals come to every agent; each answers for its own robots.
        assert_eq!(
            g.serve,
            [
                "fleet/*/robots/*/goal",
                "fleet/*/robots/*/cancel",
                "fleet/*/robots/*/goal/status"
            ]
        );
    }

    #[test]
    fn an_operator_sends_goals_and_tasks_and_publishes_nothing() {
        let o = peer("wms", PeerRole::Operator, &[]).grants();
        assert!(o.publish.is_empty() && o.tokens.is_empty() && o.serve.is_empty());
        assert!(o.ask.contains(&"fleet/*/robots/*/goal".to_owned()));
        assert!(o.ask.contains(&"fleet/*/tasks".to_owned()));
        assert!(!o.ask.contains(&"fleet/*/planner/plan".to_owned()));
    }

    #[test]
    fn a_source_publishes_its_detections_and_a_viewer_nothing() {
        let s = peer("camera-1", PeerRole::Source, &[]).grants();
        assert_eq!(s.publish, ["fleet/*/detections/camera-1"]);
        let v = peer("screen", PeerRole::Viewer, &[]).grants();
        assert!(v.publish.is_empty() && v.tokens.is_empty() && v.ask.is_empty());
        assert_eq!(v.read, ["**"]);
    }

    #[test]
    fn unknown_roles_duplicate_names_and_stray_robots_are_refused() {
        let toml = "[[peers]]\nname = \"a\"\nrole = \"admin\"\n";
        assert!(toml::from_str::<Security>(toml).is_err());
        let robots = ["r1", "r2"];
        let check = |peers: Vec<Peer>| Security { peers }.check(&robots);
        let twice = check(vec![
            peer("a", PeerRole::Viewer, &[]),
            peer("a", PeerRole::Source, &[]),
        ]);
        assert_eq!(twice.unwrap_err().field, "peers[1].name");
        let stray = check(vec![peer("a", PeerRole::Agent, &["r9"])]);
        assert!(stray.unwrap_err().reason.contains("r9"));
        let shared = check(vec![
            peer("a", PeerRole::Agent, &["r1"]),
            peer("b", PeerRole::Agent, &["r1", "r2"]),
        ]);
        assert_eq!(shared.unwrap_err().field, "peers[1].robots");
        let none = check(vec![peer("a", PeerRole::Agent, &[])]);
        assert_eq!(none.unwrap_err().field, "peers[0].robots");
        let viewer = check(vec![peer("a", PeerRole::Viewer, &["r1"])]);
        assert_eq!(viewer.unwrap_err().field, "peers[0].robots");
        let bad = |name, role| check(vec![peer(name, role, &[])]).unwrap_err().field;
        assert_eq!(bad("host b", PeerRole::Viewer), "peers[0].name");
        assert_eq!(bad("Camera", PeerRole::Source), "peers[0].name");
        assert!(check(vec![peer("hostB", PeerRole::Viewer, &[])]).is_ok());
        assert!(check(vec![peer("b", PeerRole::Agent, &["r1", "r2"])]).is_ok());
    }
}
