//! Access control by role: `[security]` as zenoh's `access_control`, enforced by a router on
//! every link, and the refusals it makes, counted.
//!
//! The links of the host's unix socket are trusted (they are the launcher's children and the
//! user's own processes). A link whose TLS certificate names a peer of `[security]` may do what
//! the peer's role grants ([`proto::security::Grants`]), nothing else. Any other link (a
//! certificate no entry names, plain `tcp/`) gets nothing at all: zenoh's default permission is
//! deny.
//!
//! Each grant becomes zenoh rules by the direction of the messages it needs:
//! - to publish: put and delete in (the peer's); subscriber declarations out (so that it
//!   knows who listens);
//! - to declare a token: the token in;
//! - to read: subscriber declarations, liveliness subscribers and liveliness queries in;
//!   samples and tokens out;
//! - to ask: queries in, replies out; to serve: queryable declarations and replies in,
//!   queries out.
//!
//! Declarations of subscribers, queryables and liveliness interests going *to* a named peer
//! are allowed on every key: they say where data is wanted, not what it is, and a publisher
//! that hears of no subscriber drops its samples before they leave.
//!
//! zenoh logs each refusal of a named peer at trace level, naming the peer's zenoh id, its
//! certificate, the message and the key; [`Refusals`] is a `tracing` layer that counts them,
//! and keeps the distinct ones for the router to log ([`take_new`]). A peer that matches no
//! entry is refused everything silently by zenoh; it is counted once, as a peer shut out.

use std::collections::{HashMap, HashSet};
use std::fmt::Write as _;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use proto::security::{Peer, PeerRole, Security};
use serde_json::{Value, json};
use tracing::subscriber::Interest;
use tracing::{Event, Metadata, Subscriber};
use tracing_subscriber::layer::{Context, Filter, Layer};

/// zenoh's module of access control: the target of its log events.
const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// Every kind of message a rule can name.
const PUBLISH_IN: &[&str] = &["put", "delete"];
const DECLARATIONS_OUT: &[&str] = &[
    "declare_subscriber",
    "declare_queryable",
    "declare_liveliness_subscriber",
    "liveliness_query",
];
const READ_IN: &[&str] = &[
    "declare_subscriber",
    "declare_liveliness_subscriber",
    "liveliness_query",
];
const READ_OUT: &[&str] = &["put", "delete", "liveliness_token"];
const ALL: &[&str] = &[
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "declare_queryable",
    "reply",
    "liveliness_token",
    "declare_liveliness_subscriber",
    "liveliness_query",
];

fn rule(id: String, messages: &[&str], flow: &str, keys: &[String]) -> Option<Value> {
    (!keys.is_empty()).then(|| {
        json!({
            "id": id,
            "messages": messages,
            "flows": [flow],
            "permission": "allow",
            "key_exprs": keys,
        })
    })
}

/// The rules of peer `i`.
fn peer_rules(i: usize, peer: &Peer) -> Vec<Value> {
    let id = |what: &str| format!("peer{i}-{what}");
    let everything = vec!["**".to_owned()];
    if peer.role == PeerRole::Launcher {
        return ["ingress", "egress"]
            .iter()
            .filter_map(|flow| rule(id(flow), ALL, flow, &everything))
            .collect();
    }
    let g = peer.grants();
    [
        rule(id("publish"), PUBLISH_IN, "ingress", &g.publish),
        rule(id("tokens"), &["liveliness_token"], "ingress", &g.tokens),
        rule(id("read-in"), READ_IN, "ingress", &g.read),
        rule(id("read-out"), READ_OUT, "egress", &g.read),
        rule(id("ask-in"), &["query"], "ingress", &g.ask),
        rule(id("ask-out"), &["reply"], "egress", &g.ask),
        rule(
            id("serve-in"),
            &["declare_queryable", "reply"],
            "ingress",
            &g.serve,
        ),
        rule(id("serve-out"), &["query"], "egress", &g.serve),
        rule(id("declarations"), DECLARATIONS_OUT, "egress", &everything),
    ]
    .into_iter()
    .flatten()
    .collect()
}

/// zenoh's `access_control` for `security`: deny by default, the unix socket trusted, and
/// each peer's certificate its role's rules.
pub fn zenoh_access_control(security: &Security) -> Value {
    let everything = vec!["**".to_owned()];
    let mut rules: Vec<Value> = ["ingress", "egress"]
        .iter()
        .filter_map(|flow| rule(format!("trusted-{flow}"), ALL, flow, &everything))
        .collect();
    let mut subjects = vec![json!({ "id": "host", "link_protocols": ["unixsock-stream"] })];
    let mut policies = vec![json!({
        "id": "host",
        "rules": ["trusted-ingress", "trusted-egress"],
        "subjects": ["host"],
    })];
    for (i, peer) in security.peers.iter().enumerate() {
        let own = peer_rules(i, peer);
        let ids: Vec<Value> = own.iter().map(|r| r["id"].clone()).collect();
        rules.extend(own);
        subjects.push(json!({
            "id": format!("peer{i}"),
            "cert_common_names": [peer.name],
            "link_protocols": ["tls", "quic"],
        }));
        policies.push(json!({
            "id": format!("peer{i}"),
            "rules": ids,
            "subjects": [format!("peer{i}")],
        }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

/// Whether [`Refusals`] counts (set when a configuration with access control is made).
static WATCHING: AtomicBool = AtomicBool::new(false);
/// Messages refused to named peers.
static REFUSED: AtomicU64 = AtomicU64::new(0);
/// Peers that matched no entry.
static SHUT_OUT: AtomicU64 = AtomicU64::new(0);
/// The distinct refusals seen, the peers' subjects, and the refusals not yet taken by
/// [`take_new`].
static SEEN: Mutex<Option<Seen>> = Mutex::new(None);
/// The most distinct refusals, and peers, kept for the log.
const MOST_KEPT: usize = 1024;

#[derive(Default)]
struct Seen {
    distinct: HashSet<String>,
    subjects: HashMap<String, String>,
    fresh: Vec<String>,
}

fn seen<T>(f: impl FnOnce(&mut Seen) -> T) -> T {
    let mut seen = SEEN
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    f(seen.get_or_insert_with(Seen::default))
}

/// What access control refused so far in this process.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RefusalCount {
    /// Messages of named peers that their role does not grant.
    pub messages: u64,
    /// Peers (links) that matched no entry of `[security]` and got nothing.
    pub peers_shut_out: u64,
}

/// The refusals counted so far.
pub fn refusals() -> RefusalCount {
    RefusalCount {
        messages: REFUSED.load(Ordering::Relaxed),
        peers_shut_out: SHUT_OUT.load(Ordering::Relaxed),
    }
}

/// The refusals not seen before, since the last call: `peer ZID (CERTIFICATE…) refused:
/// MESSAGE on KEY`, for the router to log.
pub fn take_new() -> Vec<String> {
    seen(|s| std::mem::take(&mut s.fresh))
}

/// How often [`log_refusals`] looks for new refusals.
const LOG_EVERY: std::time::Duration = std::time::Duration::from_millis(500);

/// Logs each new refusal ([`take_new`]) at warn level until `shutdown`, and once more then.
pub async fn log_refusals(shutdown: tokio_util::sync::CancellationToken) {
    loop {
        let stop = tokio::select! {
            () = shutdown.cancelled() => true,
            () = tokio::time::sleep(LOG_EVERY) => false,
        };
        for refusal in take_new() {
            tracing::warn!(%refusal, "access refused");
        }
        if stop {
            return;
        }
    }
}

pub(crate) fn watch() {
    WATCHING.store(true, Ordering::Relaxed);
}

/// One line of zenoh's access-control log.
#[derive(Debug, PartialEq, Eq)]
enum Line<'a> {
    /// `ACL (ingress): caching permissions for `KEY` ...`: the decisions for every kind of
    /// message on KEY follow, computed ahead, not made on a message.
    Caching { key: &'a str },
    /// `ZID on SUBJECT is (un)authorized to WHAT on KEY`, or `Using cached result: ZID is …`.
    Decision {
        zid: &'a str,
        subject: Option<&'a str>,
        allowed: bool,
        what: &'a str,
        key: &'a str,
        cached: bool,
    },
    /// `ZID did not match any configured ACL subject …`.
    NoSubject { zid: &'a str },
}

fn parse(text: &str) -> Option<Line<'_>> {
    if let Some(rest) = text.split_once("caching permissions for `").map(|(_, r)| r) {
        return Some(Line::Caching {
            key: rest.split('`').next()?,
        });
    }
    if let Some((zid, _)) = text.split_once(" did not match any configured ACL subject") {
        return Some(Line::NoSubject { zid });
    }
    let (cached, text) = match text.strip_prefix("Using cached result: ") {
        Some(rest) => (true, rest),
        None => (false, text),
    };
    let (who, allowed, rest) = if let Some((w, r)) = text.split_once(" is unauthorized to ") {
        (w, false, r)
    } else {
        let (w, r) = text.split_once(" is authorized to ")?;
        (w, true, r)
    };
    let (what, key) = rest.rsplit_once(" on ")?;
    let (zid, subject) = match who.split_once(" on ") {
        Some((z, s)) => (z, Some(s)),
        None => (who, None),
    };
    Some(Line::Decision {
        zid,
        subject,
        allowed,
        what,
        key,
        cached,
    })
}

/// Where the decisions computed ahead for a key stand, on one thread: the key, and the kinds
/// of message decided so far.
#[derive(Default)]
struct Ahead {
    key: String,
    kinds: Vec<String>,
}

/// Whether `line` is a refusal made on a message (not one computed ahead), given what came
/// before it on this thread.
fn is_refusal(ahead: &mut Option<Ahead>, line: &Line<'_>) -> bool {
    match *line {
        Line::Caching { key } => {
            *ahead = Some(Ahead {
                key: key.to_owned(),
                kinds: Vec::new(),
            });
            false
        }
        Line::Decision {
            allowed,
            what,
            key,
            cached,
            ..
        } => {
            if !cached
                && let Some(a) = ahead.as_mut()
                && a.key == key
                && !a.kinds.iter().any(|k| k == what)
            {
                a.kinds.push(what.to_owned());
                return false;
            }
            *ahead = None;
            !allowed
        }
        Line::NoSubject { .. } => false,
    }
}

thread_local! {
    static AHEAD: std::cell::RefCell<Option<Ahead>> = const { std::cell::RefCell::new(None) };
}

fn take(line: &Line<'_>) {
    let refused = AHEAD.with(|a| is_refusal(&mut a.borrow_mut(), line));
    // Most lines are allowed decisions made from the cache: nothing to note, no lock taken.
    if !refused && matches!(line, Line::Decision { subject: None, .. }) {
        return;
    }
    match *line {
        Line::Decision {
            zid,
            subject,
            what,
            key,
            ..
        } => seen(|s| {
            if let Some(subject) = subject
                && s.subjects.len() < MOST_KEPT
                && !s.subjects.contains_key(zid)
            {
                s.subjects.insert(zid.to_owned(), subject.to_owned());
            }
            if refused {
                REFUSED.fetch_add(1, Ordering::Relaxed);
                let who = s.subjects.get(zid).map_or("?", String::as_str);
                let text = format!("peer {zid} ({who}) refused: {what} on {key}");
                if s.distinct.len() < MOST_KEPT && s.distinct.insert(text.clone()) {
                    s.fresh.push(text);
                }
            }
        }),
        Line::NoSubject { zid } => {
            SHUT_OUT.fetch_add(1, Ordering::Relaxed);
            let text = format!("peer {zid} matches no [security] entry: it gets nothing");
            seen(|s| s.fresh.push(text));
        }
        Line::Caching { .. } => {}
    }
}

/// A `tracing` layer that counts zenoh's access-control refusals ([`refusals`]); install it
/// beside the log's own layer in every binary that may route (`Refusals::layer()`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Refusals;

impl Refusals {
    /// The layer with its own filter: it sees zenoh's access-control events only, and only
    /// once access control is configured, whatever the log's filter lets through.
    pub fn layer<S>() -> impl Layer<S>
    where
        S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
    {
        Refusals.with_filter(AclEvents)
    }
}

/// The filter of [`Refusals`]: zenoh's access-control events.
struct AclEvents;

fn is_acl(meta: &Metadata<'_>) -> bool {
    meta.is_event() && meta.target() == ACL_TARGET
}

impl<S> Filter<S> for AclEvents {
    fn enabled(&self, meta: &Metadata<'_>, _: &Context<'_, S>) -> bool {
        WATCHING.load(Ordering::Relaxed) && is_acl(meta)
    }

    fn callsite_enabled(&self, meta: &'static Metadata<'static>) -> Interest {
        if is_acl(meta) {
            Interest::sometimes()
        } else {
            Interest::never()
        }
    }
}

/// An event's message, as text.
#[derive(Default)]
struct Message(String);

impl tracing::field::Visit for Message {
    fn record_debug(&mut self, field: &tracing::field::Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

impl<S: Subscriber> Layer<S> for Refusals {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let mut message = Message::default();
        event.record(&mut message);
        if let Some(line) = parse(&message.0) {
            take(&line);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn security() -> Security {
        Security {
            peers: vec![
                Peer {
                    name: "host-b".into(),
                    role: PeerRole::Agent,
                    robots: vec!["r5".into()],
                },
                Peer {
                    name: "screen".into(),
                    role: PeerRole::Viewer,
                    robots: Vec::new(),
                },
            ],
        }
    }

    #[test]
    fn each_peer_gets_its_roles_rules_and_the_socket_everything() {
        let acl = zenoh_access_control(&security());
        assert_eq!(acl["default_permission"], "deny");
        let subjects = acl["subjects"].as_array().unwrap();
        assert_eq!(subjects[0]["link_protocols"][0], "unixsock-stream");
        assert_eq!(subjects[1]["cert_common_names"][0], "host-b");
        let rules = acl["rules"].as_array().unwrap();
        let find = |id: &str| rules.iter().find(|r| r["id"] == id).cloned();
        let publish = find("peer0-publish").expect("the agent publishes");
        assert_eq!(publish["flows"][0], "ingress");
        assert!(
            publish["key_exprs"]
                .as_array()
                .unwrap()
                .contains(&json!("fleet/*/robots/r5/state"))
        );
        assert!(
            find("peer1-publish").is_none(),
            "a viewer publishes nothing"
        );
        assert!(find("peer1-read-out").is_some());
        let policies = acl["policies"].as_array().unwrap();
        assert_eq!(policies.len(), 3);
    }

    #[test]
    fn decisions_computed_ahead_are_not_refusals() {
        let lines = [
            "ACL (ingress): caching permissions for `fleet/a/robots/r1/state` ...",
            "f0 on Interface(lo)+CertCommonName(host-b)+Transport(Tls)+f0 is unauthorized to Query (ingress) on fleet/a/robots/r1/state",
            "f0 on Interface(lo)+CertCommonName(host-b)+Transport(Tls)+f0 is unauthorized to Put (ingress) on fleet/a/robots/r1/state",
            "Using cached result: f0 is unauthorized to Put (ingress) on fleet/a/robots/r1/state",
            "f0 on CertCommonName(host-b) is unauthorized to Put (ingress) on fleet/a/robots/r2/state",
            "f0 on CertCommonName(host-b) is authorized to Put (ingress) on fleet/a/robots/r5/state",
        ];
        let parsed: Vec<Line<'_>> = lines.iter().map(|l| parse(l).expect("a line")).collect();
        assert_eq!(
            parsed[1],
            Line::Decision {
                zid: "f0",
                subject: Some("Interface(lo)+CertCommonName(host-b)+Transport(Tls)+f0"),
                allowed: false,
                what: "Query (ingress)",
                key: "fleet/a/robots/r1/state",
                cached: false,
            }
        );
        let mut ahead = None;
        let refused: Vec<bool> = parsed.iter().map(|l| is_refusal(&mut ahead, l)).collect();
        assert_eq!(refused, [false, false, false, true, true, false]);
        let none = parse(
            "f1 did not match any configured ACL subject. Default permission `Deny` will be applied on all messages",
        );
        assert_eq!(none, Some(Line::NoSubject { zid: "f1" }));
    }

    #[test]
    fn zenoh_takes_the_configuration() {
        let mut config = zenoh::Config::default();
        let text = zenoh_access_control(&security()).to_string();
        config
            .insert_json5("access_control", &text)
            .expect("zenoh's schema");
    }
}
