//! The lockstep barrier: which robots a tick waits for, and for how long.
//!
//! The barrier holds the robots whose agents are alive (liveliness
//! `fleet/<ns>/alive/agent/<robot>`). A tick towards `t_{k+1}` is complete when every member
//! has reported a state stamped `t_{k+1}` or later. A member silent for `agent_timeout` wall
//! seconds is dropped (it is *silent*) and rejoins with its next report. A robot a supervisor
//! restarts (`fleet/<ns>/alive/supervised/<robot>`) stays a member while its agent is away,
//! and is not timed out; while the tracker is supervised and none is alive, no tick is
//! complete. Plain data: the simulator's loop feeds it liveliness changes, states and the
//! time.

use std::collections::{HashMap, HashSet};
use std::time::Duration;

use tokio::time::Instant;

/// Stamps this close count as equal.
const STAMP_EPS: f64 = 1e-9;

/// A robot in the barrier.
#[derive(Debug)]
struct Member {
    /// The stamp of its latest state.
    reported: f64,
    /// When the current tick began waiting for it.
    since: Instant,
}

/// Who a lockstep tick waits for.
#[derive(Debug)]
pub struct Barrier {
    /// The scenario's robots.
    known: HashSet<String>,
    /// Robots whose agents are alive.
    up: HashSet<String>,
    members: HashMap<String, Member>,
    /// Robots dropped after the timeout: out of the barrier until they report again.
    silent: HashSet<String>,
    /// Robots a supervisor restarts: when their agent goes away they stay members (the clock
    /// waits for them) and are not timed out until their agent is back.
    supervised: HashSet<String>,
    /// Supervised members whose agent is away (being restarted).
    away: HashSet<String>,
    /// Trackers alive.
    trackers: HashSet<String>,
    /// Whether a supervisor restarts the tracker: then no tick steps while none is alive.
    tracker_supervised: bool,
    /// The stamp of each robot's latest state.
    latest: HashMap<String, f64>,
    timeout: Duration,
}

/// What a liveliness change did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Change {
    /// A robot of the scenario is up.
    Up,
    /// A robot the scenario does not have was announced.
    Unknown,
    /// A member's agent went away; it left the barrier.
    Left,
    /// A supervised member's agent went away; the barrier waits for its restart.
    Away,
    /// An agent that was not a member went away.
    Gone,
}

impl Barrier {
    /// The barrier of the robots `known`, dropping members silent for `timeout`.
    pub fn new<'a>(known: impl IntoIterator<Item = &'a str>, timeout: Duration) -> Barrier {
        Barrier {
            known: known.into_iter().map(str::to_owned).collect(),
            up: HashSet::new(),
            members: HashMap::new(),
            silent: HashSet::new(),
            supervised: HashSet::new(),
            away: HashSet::new(),
            trackers: HashSet::new(),
            tracker_supervised: false,
            latest: HashMap::new(),
            timeout,
        }
    }

    /// Robot `id`'s agent is up.
    pub fn up(&mut self, id: String) -> Change {
        if self.known.contains(&id) {
            self.away.remove(&id);
            self.up.insert(id);
            Change::Up
        } else {
            Change::Unknown
        }
    }

    /// Robot `id`'s agent is gone. A supervised member stays in the barrier, away.
    pub fn down(&mut self, id: &str) -> Change {
        self.up.remove(id);
        self.silent.remove(id);
        if self.supervised.contains(id) && self.members.contains_key(id) {
            self.away.insert(id.to_owned());
            return Change::Away;
        }
        if self.members.remove(id).is_some() {
            Change::Left
        } else {
            Change::Gone
        }
    }

    /// Whether robot `id` is supervised: `true` from its supervisor's token on, `false` when
    /// the token goes (then a member that is away leaves).
    pub fn supervise(&mut self, id: &str, supervised: bool) {
        if supervised {
            self.supervised.insert(id.to_owned());
        } else {
            self.supervised.remove(id);
            if self.away.remove(id) {
                self.members.remove(id);
            }
        }
    }

    /// A tracker is up (`true`) or gone.
    pub fn tracker(&mut self, id: &str, up: bool) {
        if up {
            self.trackers.insert(id.to_owned());
        } else {
            self.trackers.remove(id);
        }
    }

    /// Whether a supervisor restarts the tracker.
    pub fn supervise_tracker(&mut self, supervised: bool) {
        self.tracker_supervised = supervised;
    }

    /// Whether the clock waits for a supervised tracker that is being restarted.
    pub fn tracker_away(&self) -> bool {
        self.tracker_supervised && self.trackers.is_empty()
    }

    /// The members whose agent is away, sorted.
    pub fn away(&self) -> Vec<&str> {
        let mut away: Vec<&str> = self.away.iter().map(String::as_str).collect();
        away.sort_unstable();
        away
    }

    /// Whether an agent of every known robot is up.
    pub fn all_up(&self) -> bool {
        self.known.iter().all(|id| self.up.contains(id))
    }

    /// The known robots with no agent up, sorted.
    pub fn missing(&self) -> Vec<&str> {
        let mut missing: Vec<&str> = self
            .known
            .iter()
            .filter(|id| !self.up.contains(*id))
            .map(String::as_str)
            .collect();
        missing.sort_unstable();
        missing
    }

    /// Starts waiting for a tick at `now`: every live agent's robot is a member, unless it
    /// went silent.
    pub fn begin(&mut self, now: Instant) {
        for id in self.up.iter().filter(|id| !self.silent.contains(*id)) {
            self.members.entry(id.clone()).or_insert(Member {
                reported: self.latest.get(id).copied().unwrap_or(f64::NEG_INFINITY),
                since: now,
            });
        }
        for m in self.members.values_mut() {
            m.since = now;
        }
    }

    /// Robot `id` reported a state stamped `stamp`, during a tick that began at `began`.
    pub fn reported(&mut self, id: &str, stamp: f64, began: Instant) {
        if self.up.contains(id) {
            self.silent.remove(id);
            let m = self.members.entry(id.to_owned()).or_insert(Member {
                reported: f64::NEG_INFINITY,
                since: began,
            });
            m.reported = m.reported.max(stamp);
        }
        self.latest.insert(id.to_owned(), stamp);
    }

    /// Whether every member has reported time `next` (and no supervised tracker is away).
    pub fn complete(&self, next: f64) -> bool {
        !self.tracker_away()
            && self
                .members
                .values()
                .all(|m| m.reported >= next - STAMP_EPS)
    }

    /// When the first member that has not reported `next` times out; `None` when none can
    /// (all reported, or away: members away do not time out).
    pub fn deadline(&self, next: f64) -> Option<Instant> {
        self.members
            .iter()
            .filter(|(id, m)| !self.away.contains(*id) && m.reported < next - STAMP_EPS)
            .map(|(_, m)| m.since + self.timeout)
            .min()
    }

    /// The members (not away) that have not reported `next`, sorted.
    pub fn late(&self, next: f64) -> Vec<String> {
        let mut late: Vec<String> = self
            .members
            .iter()
            .filter(|(id, m)| !self.away.contains(*id) && m.reported < next - STAMP_EPS)
            .map(|(id, _)| id.clone())
            .collect();
        late.sort_unstable();
        late
    }

    /// Drops, at `now`, the members that have not reported `next` within the timeout; returns
    /// their ids, sorted.
    pub fn drop_late(&mut self, next: f64, now: Instant) -> Vec<String> {
        let timeout = self.timeout;
        let mut late: Vec<String> = self
            .members
            .iter()
            .filter(|(id, m)| {
                m.reported < next - STAMP_EPS
                    && m.since + timeout <= now
                    && !self.away.contains(*id)
            })
            .map(|(id, _)| id.clone())
            .collect();
        late.sort_unstable();
        for id in &late {
            self.members.remove(id);
            self.silent.insert(id.clone());
        }
        late
    }

    /// How long a member may stay silent.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// Whether the barrier has no member (the clock runs free).
    pub fn is_empty(&self) -> bool {
        self.members.is_empty()
    }

    /// How many robots reported at least once.
    pub fn robots_seen(&self) -> usize {
        self.latest.len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tick_waits_for_live_members_and_drops_a_silent_one_until_it_reports() {
        let timeout = Duration::from_secs(2);
        let mut b = Barrier::new(["r1", "r2"], timeout);
        assert_eq!(b.up("ghost".into()), Change::Unknown);
        assert_eq!(b.up("r1".into()), Change::Up);
        assert!(!b.all_up());
        assert_eq!(b.missing(), ["r2"]);
        b.up("r2".into());
        let t0 = Instant::now();
        b.begin(t0);
        assert!(!b.complete(0.1));
        b.reported("r1", 0.1, t0);
        assert!(!b.complete(0.1), "r2 not yet");
        assert_eq!(b.deadline(0.1), Some(t0 + timeout));
        assert!(b.drop_late(0.1, t0 + Duration::from_secs(1)).is_empty());
        assert_eq!(b.drop_late(0.1, t0 + timeout), ["r2"]);
        assert!(b.complete(0.1), "without the silent one");
        // The next tick does not wait for r2 ...
        let t1 = t0 + timeout;
        b.begin(t1);
        b.reported("r1", 0.2, t1);
        assert!(b.complete(0.2));
        // ... until it reports again.
        b.reported("r2", 0.25, t1);
        assert!(b.complete(0.2));
        assert!(!b.complete(0.3));
        assert_eq!(b.down("r2"), Change::Left);
        assert_eq!(b.down("r2"), Change::Gone);
        assert_eq!(b.robots_seen(), 2);
    }

    #[test]
    fn a_supervised_member_is_waited_for_through_its_restart() {
        let timeout = Duration::from_secs(1);
        let mut b = Barrier::new(["r1", "r2"], timeout);
        b.up("r1".into());
        b.up("r2".into());
        b.supervise("r2", true);
        let t0 = Instant::now();
        b.begin(t0);
        b.reported("r1", 0.1, t0);
        b.reported("r2", 0.1, t0);
        b.begin(t0);
        b.reported("r1", 0.2, t0);
        assert_eq!(b.down("r2"), Change::Away);
        assert_eq!(b.away(), ["r2"]);
        assert!(!b.complete(0.2), "the clock waits for the restart");
        let later = t0 + 10 * timeout;
        assert!(b.drop_late(0.2, later).is_empty(), "away is not silent");
        assert_eq!(b.deadline(0.2), None, "r1 reported, r2 is away");
        assert_eq!(b.deadline(0.3), Some(t0 + timeout), "r1 still times out");
        // Back: it answers and the tick completes.
        assert_eq!(b.up("r2".into()), Change::Up);
        assert!(b.away().is_empty());
        b.begin(later);
        b.reported("r2", 0.2, later);
        assert!(b.complete(0.2));
        // Without the supervisor, a death leaves the barrier again.
        b.supervise("r2", false);
        assert_eq!(b.down("r2"), Change::Left);
        // A supervisor that goes while its robot is away releases the clock.
        b.supervise("r1", true);
        assert_eq!(b.down("r1"), Change::Away);
        b.supervise("r1", false);
        assert!(b.is_empty());
    }

    #[test]
    fn with_no_member_the_clock_runs_free() {
        let mut b = Barrier::new(["r1"], Duration::from_secs(1));
        let now = Instant::now();
        b.begin(now);
        assert!(b.is_empty() && b.complete(10.0));
        assert_eq!(b.deadline(10.0), None);
        // A supervised tracker being restarted holds even a free clock.
        b.supervise_tracker(true);
        assert!(!b.complete(10.0));
        b.tracker("t1", true);
        assert!(b.complete(10.0));
        b.tracker("t1", false);
        assert!(b.tracker_away());
        b.supervise_tracker(false);
        assert!(b.complete(10.0));
    }
}
