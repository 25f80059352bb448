//! The inputs of a tick and the barrier that waits for them.
//!
//! [`Inputs`] is what the agent knows of the world: the latest track batch, the last few
//! states of every robot, and the latest odometry of its own. [`Barrier`] decides, on the
//! lockstep clock, what a tick still waits for: the odometry of its robots at the tick, the
//! tracks of the tick when a sensor reading was due at it (by the scenario's `[sensors]`
//! schedule, and only while a tracker is alive), and the state of every other robot whose
//! agent is alive at the tick before (its answer to that tick). An input that does not come in
//! time is given up for that tick and not waited for again until it comes back. Both are
//! plain data: the async loop in [`crate::service`] feeds them.

use std::cell::Cell;
use std::collections::{BTreeMap, HashMap, HashSet, VecDeque};

use proto::msg::{Odometry, RobotState, TrackBatch};
use proto::settings::{ReadingSchedule, Sensors};
use tracing::warn;
use transport::{Discs, Incoming, Liveliness};

/// Stamps this close count as equal.
const STAMP_EPS: f64 = 1e-9;

/// States kept per peer.
const PEER_HISTORY: usize = 4;

/// Track batches kept at most: those a robot of the fleet may be ahead of this agent by
/// (a robot runs up to a minute of fleet time ahead of the world; batches come at most every
/// tick).
const MAX_BATCHES: usize = 2048;

/// An input of a tick, as the fan-in of the agent's subscriptions delivers it.
#[derive(Debug)]
pub enum Input {
    /// A track batch from the tracker.
    Tracks(TrackBatch),
    /// Another robot's state.
    Peer(RobotState),
    /// The odometry of a robot of this agent, as it came.
    Odometry(Incoming<Odometry>),
}

/// What the agent knows of the world besides its own robots. The messages were checked when
/// they were decoded.
#[derive(Debug, Default)]
pub struct Inputs {
    /// The track batches taken in, oldest first: the tracks of a tick are the newest batch
    /// stamped at or before it ([`Inputs::tracks_of`]). Robots run on their own times, so the
    /// tracker may already have answered ticks this agent has not reached.
    tracks: VecDeque<TrackBatch>,
    /// Track batches taken in so far (older ones too).
    batches: u64,
    /// The latest few states of each other robot, oldest first. A quick peer may already have
    /// answered the tick being handled; its state at the tick is the one used, so that the
    /// outcome does not depend on who was faster.
    peers: BTreeMap<String, VecDeque<RobotState>>,
    /// The latest odometry of each robot of this agent.
    odometry: HashMap<String, Odometry>,
    /// Odometry samples refused: undecodable, bad values, a robot other than its key's.
    pub refused: u64,
}

impl Inputs {
    /// Takes in one input: a track batch replaces an older one, a peer's state joins its
    /// history when it is newer than the last.
    pub fn take(&mut self, input: Input) {
        match input {
            Input::Tracks(batch) => {
                self.batches += 1;
                match self.tracks.back() {
                    Some(last) if batch.stamp < last.stamp => {}
                    Some(last) if batch.stamp == last.stamp => {
                        if let Some(last) = self.tracks.back_mut() {
                            *last = batch;
                        }
                    }
                    _ => {
                        self.tracks.push_back(batch);
                        if self.tracks.len() > MAX_BATCHES {
                            self.tracks.pop_front();
                        }
                    }
                }
            }
            Input::Peer(state) => {
                // A peer known already costs no copy of its id.
                let history = match self.peers.get_mut(&state.robot) {
                    Some(history) => history,
                    None => self.peers.entry(state.robot.clone()).or_default(),
                };
                if history.back().is_none_or(|s| state.stamp > s.stamp) {
                    history.push_back(state);
                    if history.len() > PEER_HISTORY {
                        history.pop_front();
                    }
                }
            }
            Input::Odometry(Incoming::Message { key, message }) => {
                if proto::keys::robot_of(&key) != Some(message.robot.as_str()) {
                    self.refused += 1;
                    warn!(%key, robot = %message.robot, "refused odometry for another robot than its key's");
                    return;
                }
                let newer = self
                    .odometry
                    .get(&message.robot)
                    .is_none_or(|o| message.stamp > o.stamp);
                if newer {
                    self.odometry.insert(message.robot.clone(), message);
                }
            }
            Input::Odometry(Incoming::Malformed { key, error }) => {
                self.refused += 1;
                warn!(%key, %error, "refused an odometry sample");
            }
        }
    }

    /// The latest odometry of robot `id` (of this agent).
    pub fn odometry(&self, id: &str) -> Option<&Odometry> {
        self.odometry.get(id)
    }

    /// Whether robot `id`'s odometry of time `t` (or later) is in.
    pub fn odometry_at(&self, id: &str, t: f64) -> bool {
        self.odometry
            .get(id)
            .is_some_and(|o| o.stamp >= t - STAMP_EPS)
    }

    /// Whether the tracks of time `t` (or later) are in.
    pub fn tracks_at(&self, t: f64) -> bool {
        self.tracks.back().is_some_and(|b| b.stamp >= t - STAMP_EPS)
    }

    /// The tracks of time `t`: the newest batch stamped at or before it, else the oldest (an
    /// agent that came up late has only batches after it).
    pub fn tracks_of(&self, t: f64) -> Option<&TrackBatch> {
        self.tracks
            .iter()
            .rev()
            .find(|b| b.stamp <= t + STAMP_EPS)
            .or_else(|| self.tracks.front())
    }

    /// Forgets the batches older than the tracks of time `t` (ticks come in order).
    pub fn forget_tracks_before(&mut self, t: f64) {
        while self.tracks.get(1).is_some_and(|b| b.stamp <= t + STAMP_EPS) {
            self.tracks.pop_front();
        }
    }

    /// Robot `id`'s newest state.
    pub fn latest(&self, id: &str) -> Option<&RobotState> {
        self.peers.get(id).and_then(VecDeque::back)
    }

    /// Whether robot `id`'s state at `t` (or later) is in.
    pub fn peer_at(&self, id: &str, t: f64) -> bool {
        self.peers
            .get(id)
            .and_then(VecDeque::back)
            .is_some_and(|s| s.stamp >= t - STAMP_EPS)
    }

    /// Each peer's state at `t`: the latest stamped at or before it (else its oldest), in the
    /// order of the robots' ids.
    pub fn peers_at(&self, t: f64) -> impl Iterator<Item = &RobotState> {
        self.peers.values().filter_map(move |h| {
            h.iter()
                .rev()
                .find(|s| s.stamp <= t + STAMP_EPS)
                .or_else(|| h.front())
        })
    }

    /// Whether the tracks of `t` are fresh: at most `stale_after` seconds old.
    pub fn fresh_at(&self, t: f64, stale_after: f64) -> bool {
        self.tracks_of(t)
            .is_some_and(|b| b.stamp >= t - stale_after - STAMP_EPS)
    }
}

/// What a tick still waits for.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Missing {
    /// Peers whose state of the tick before is not in.
    pub peers: Vec<String>,
    /// Robots of this agent whose odometry at the tick is not in.
    pub odometry: Vec<String>,
    /// The tick's tracks are due and not in.
    pub tracks: bool,
}

impl Missing {
    /// Nothing is missing.
    pub fn is_empty(&self) -> bool {
        self.peers.is_empty() && self.odometry.is_empty() && !self.tracks
    }
}

/// How far a peer's body reaches and how fast it can go at most: what decides whether it can
/// matter to a tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeerBound {
    /// Its body radius.
    pub radius: f64,
    /// The most it moves per second (above its cruise speed, with room to spare).
    pub speed: f64,
    /// How far it looks in a tick (see [`Look`]): a pair of robots is near when either may
    /// see the other, so that neither runs ahead of a robot it matters to.
    pub look: f64,
}

/// Where a robot of this agent looks in a tick: everything it takes into account is within
/// `radius` of `centre` (centre to a body's edge).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Look {
    /// The robot's position, `[x, y]`.
    pub centre: [f64; 2],
    /// How far it looks, with what it may move before the tick.
    pub radius: f64,
}

/// The lockstep tick barrier of one agent: who is alive, what was given up, when tracks are
/// due.
#[derive(Debug)]
pub struct Barrier {
    /// The other robots of the fleet (not hosted here).
    peer_ids: Vec<String>,
    /// Their bounds, in the order of `peer_ids` (none: always waited for).
    bounds: Vec<PeerBound>,
    /// Where this agent's robots look in the coming tick; `None`: everywhere.
    look: Option<Discs>,
    /// The shortest of those looks' radii.
    shortest_look: f64,
    /// The peers (indices of `peer_ids`) the tick being handled may wait for.
    needed: Vec<usize>,
    /// The first of `needed` that may still be missing: the peers before it are in (a state
    /// in stays in), so a check after each input does not scan them again.
    cursor: Cell<usize>,
    /// Robots whose agents are alive.
    peers_up: HashSet<String>,
    /// Trackers alive.
    trackers_up: HashSet<String>,
    /// Peers given up, with the tick they were given up at: not waited for again until their
    /// state of that tick (or a later one) is in.
    late_peers: HashMap<String, f64>,
    /// Tracks given up at this tick: not waited for again until tracks of it (or later) are
    /// in. A tracker that is late by a tick is thus waited for again at the next one.
    tracks_late: Option<f64>,
    /// A tracker came up whose tracks have not come yet: the detections of a tick may go out
    /// before its subscription reaches the simulator, so it is not waited for until a batch
    /// of it has come.
    new_tracker: NewTracker,
    /// Whether a tick has begun. A tracker up before the first tick is waited for at once:
    /// the fleet starts it, and waits for it, before the clock.
    ticked: bool,
    schedule: ReadingSchedule,
    /// Whether tracks are due at the tick being handled.
    want_tracks: bool,
    /// How far behind the tick the peers' states are waited for: a peer answers tick `k`
    /// with its state at `t_k`, so tick `k + 1` waits for that one.
    peer_lag: f64,
    /// The robots of this agent, whose odometry at the tick is waited for.
    hosted: Vec<String>,
    /// Robots of this agent whose odometry was given up, with the tick it was given up at.
    late_odometry: HashMap<String, f64>,
    /// The tick each robot of this agent was last commanded at, by this process.
    commanded: HashMap<String, f64>,
}

impl Barrier {
    /// The barrier for the robots `peer_ids` hosted elsewhere, with the sensors' schedule.
    pub fn new(peer_ids: Vec<String>, sensors: &Sensors) -> Barrier {
        Barrier {
            peer_ids,
            bounds: Vec::new(),
            look: None,
            shortest_look: 0.0,
            needed: Vec::new(),
            cursor: Cell::new(0),
            peers_up: HashSet::new(),
            trackers_up: HashSet::new(),
            late_peers: HashMap::new(),
            tracks_late: None,
            new_tracker: NewTracker::No,
            ticked: false,
            schedule: ReadingSchedule::new(sensors),
            want_tracks: false,
            peer_lag: 0.0,
            hosted: Vec::new(),
            late_odometry: HashMap::new(),
            commanded: HashMap::new(),
        }
    }

    /// Waits for the peers' states `lag` seconds before the tick (none before time 0), and
    /// for the odometry of the robots `hosted` at the tick.
    pub fn with_odometry(mut self, lag: f64, hosted: Vec<String>) -> Barrier {
        self.peer_lag = lag;
        self.hosted = hosted;
        self
    }

    /// The peers' bounds, in the order of the ids given to [`Barrier::new`]: with them a
    /// tick waits only for the peers that may come near where its robots look.
    pub fn with_bounds(mut self, bounds: Vec<PeerBound>) -> Barrier {
        self.bounds = bounds;
        self
    }

    /// Where this agent's robots look in the ticks that begin from now on.
    pub fn look_at(&mut self, look: Vec<Look>) {
        self.shortest_look = look
            .iter()
            .map(|l| l.radius)
            .reduce(f64::min)
            .unwrap_or(0.0);
        self.look = Some(Discs::new(
            look.into_iter().map(|l| (l.centre, l.radius)).collect(),
        ));
    }

    /// Whether peer `i` may be near enough to matter at tick `t`: its newest state, moved on
    /// (or back, for a peer ahead of `t`) at its speed bound until `t`, may reach a disc looked
    /// at, or this robot may be within the peer's own look, when that is the longer. The bound
    /// is a promise: a peer that breaks it (a state faster than it) may be left out of a tick
    /// it comes into the reach of, which then takes it from an older state, moved on at its
    /// velocity, as it takes a peer given up.
    ///
    /// Judged alike from both sides, this keeps two robots that matter to each other within a
    /// tick of each other, each robot on its own time: a peer ahead never needs this robot's
    /// states of the ticks it passed, and never comes within this robot's look on them.
    fn may_matter(&self, i: usize, t: f64, inputs: &Inputs) -> bool {
        let (Some(look), Some(bound)) = (&self.look, self.bounds.get(i)) else {
            return true;
        };
        let Some(s) = inputs.latest(&self.peer_ids[i]) else {
            return true;
        };
        // Not a number (never from a checked state) counts as near.
        look.near(
            s.position,
            bound.speed * (t - s.stamp).abs()
                + bound.radius
                + (bound.look - self.shortest_look).max(0.0),
        )
    }

    /// The stamp of the peers' states tick `t` waits for; `None` before the first.
    fn peer_time(&self, t: f64) -> Option<f64> {
        let tp = t - self.peer_lag;
        (tp >= -STAMP_EPS).then_some(tp)
    }

    /// Whether tick `t` waits for robot `id`'s odometry: none is in at `t` (or later), and
    /// the base is not waiting for this process either. A base whose latest odometry is
    /// newer than this process's latest command to it waits for a command (it is behind:
    /// a restarted agent's robots may be a tick apart): it gets one now, which answers its
    /// tick as well, and no wait would bring its odometry on.
    fn odometry_missing(&self, id: &str, t: f64, inputs: &Inputs) -> bool {
        let owed = || {
            inputs.odometry(id).is_some_and(|o| {
                self.commanded
                    .get(id)
                    .is_none_or(|&c| o.stamp > c + STAMP_EPS)
            })
        };
        !self.late_odometry.contains_key(id) && !inputs.odometry_at(id, t) && !owed()
    }

    /// Robot `id` of this agent was commanded at tick `t`.
    pub fn commanded(&mut self, id: &str, t: f64) {
        self.commanded.insert(id.to_owned(), t);
    }

    /// An agent's liveliness changed.
    ///
    /// A peer that goes down is still waited for, until the tick gives it up
    /// ([`Barrier::give_up`]): its agent may be restarted where it was, and a robot near it
    /// that drove on in its own time meanwhile would come back to it from a future the
    /// restarted agent did not see (each would avoid a robot that did not avoid it). Peers
    /// never seen up are not waited for.
    pub fn follow_agents(&mut self, change: Liveliness) {
        if let Liveliness::Up(id) = change {
            // A peer up again may be missing before the cursor.
            self.cursor.set(0);
            self.peers_up.insert(id);
        }
    }

    /// A tracker's liveliness changed.
    pub fn follow_trackers(&mut self, change: Liveliness) {
        if let Liveliness::Up(id) = &change
            && self.ticked
            && !self.trackers_up.contains(id)
        {
            self.new_tracker = NewTracker::Up;
        }
        follow(&mut self.trackers_up, change);
    }

    /// Starts tick `t` (ticks in increasing order) with `inputs`: decides whether its tracks
    /// are waited for, and which peers may be.
    pub fn begin(&mut self, t: f64, inputs: &Inputs) {
        self.ticked = true;
        self.needed = (0..self.peer_ids.len())
            .filter(|&i| self.may_matter(i, t, inputs))
            .collect();
        self.cursor.set(0);
        self.new_tracker = match self.new_tracker {
            NewTracker::Up => NewTracker::Since(inputs.batches),
            NewTracker::Since(n) if inputs.batches > n => NewTracker::No,
            other => other,
        };
        let due = self.schedule.due(t);
        self.want_tracks = due
            && !self.trackers_up.is_empty()
            && self.tracks_late.is_none()
            && self.new_tracker == NewTracker::No;
    }

    /// Whether tick `t` still waits for anything, given `inputs`: [`Barrier::missing`] is not
    /// empty. It stops at the first input missing, for the loop that asks after every input.
    pub fn waiting(&self, t: f64, inputs: &Inputs) -> bool {
        (self.want_tracks && !self.trackers_up.is_empty() && !inputs.tracks_at(t))
            || self
                .hosted
                .iter()
                .any(|id| self.odometry_missing(id, t, inputs))
            || self
                .peer_time(t)
                .is_some_and(|tp| self.peers_waiting(tp, inputs))
    }

    /// Whether a peer needed is missing its state of `tp`, from the cursor on (which moves
    /// past the peers that are in).
    fn peers_waiting(&self, tp: f64, inputs: &Inputs) -> bool {
        let mut k = self.cursor.get();
        while let Some(&i) = self.needed.get(k) {
            if self.peer_missing(&self.peer_ids[i], tp, inputs) {
                break;
            }
            k += 1;
        }
        self.cursor.set(k);
        k < self.needed.len()
    }

    fn peer_missing(&self, id: &str, t: f64, inputs: &Inputs) -> bool {
        self.peers_up.contains(id) && !self.late_peers.contains_key(id) && !inputs.peer_at(id, t)
    }

    /// What tick `t` still waits for, given `inputs`.
    pub fn missing(&self, t: f64, inputs: &Inputs) -> Missing {
        let peers = match self.peer_time(t) {
            Some(tp) => self
                .needed
                .iter()
                .map(|&i| &self.peer_ids[i])
                .filter(|id| self.peer_missing(id, tp, inputs))
                .cloned()
                .collect(),
            None => Vec::new(),
        };
        Missing {
            peers,
            odometry: self
                .hosted
                .iter()
                .filter(|id| self.odometry_missing(id, t, inputs))
                .cloned()
                .collect(),
            // Due at the tick, and a tracker is still alive to send them.
            tracks: self.want_tracks && !self.trackers_up.is_empty() && !inputs.tracks_at(t),
        }
    }

    /// Gives up what is `missing` for tick `t`: not waited for again until it comes.
    pub fn give_up(&mut self, t: f64, missing: Missing) {
        if missing.tracks {
            self.tracks_late = Some(t);
            self.want_tracks = false;
        }
        let tp = self.peer_time(t).unwrap_or(t);
        self.late_peers
            .extend(missing.peers.into_iter().map(|id| (id, tp)));
        self.late_odometry
            .extend(missing.odometry.into_iter().map(|id| (id, t)));
    }

    /// Ends a tick: inputs given up that have come since (those of the tick they were given
    /// up at, or later ones) are waited for again.
    pub fn end(&mut self, inputs: &Inputs) {
        if self.tracks_late.is_some_and(|g| inputs.tracks_at(g)) {
            self.tracks_late = None;
        }
        self.late_peers.retain(|id, g| !inputs.peer_at(id, *g));
        self.late_odometry
            .retain(|id, g| !inputs.odometry_at(id, *g));
    }
}

/// Whether a tracker that came up has been heard from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum NewTracker {
    /// No tracker waits for its first batch.
    No,
    /// One came up; no tick has begun since.
    Up,
    /// One came up when `n` batches had come; waiting for one more.
    Since(u64),
}

/// Applies a liveliness change to a set of ids alive.
fn follow(alive: &mut HashSet<String>, change: Liveliness) {
    match change {
        Liveliness::Up(id) => alive.insert(id),
        Liveliness::Down(id) => alive.remove(&id),
    };
}

#[cfg(test)]
mod tests {
    use super::*;
    use proto::msg::PROTOCOL_VERSION;

    /// What `barrier` misses at `t`, checked against [`Barrier::waiting`].
    fn missing_at(barrier: &Barrier, t: f64, inputs: &Inputs) -> Missing {
        let m = barrier.missing(t, inputs);
        assert_eq!(barrier.waiting(t, inputs), !m.is_empty(), "at {t}: {m:?}");
        m
    }

    fn state(robot: &str, stamp: f64) -> RobotState {
        RobotState {
            velocity: [1.0, 0.0],
            ..RobotState::at(robot, stamp, [stamp, 0.0])
        }
    }

    fn tracks(stamp: f64) -> TrackBatch {
        TrackBatch {
            version: PROTOCOL_VERSION,
            stamp,
            tracks: Vec::new(),
        }
    }

    #[test]
    fn a_peer_is_taken_at_the_tick_even_when_it_is_ahead() {
        let mut inputs = Inputs::default();
        for s in [0.0, 0.1, 0.2] {
            inputs.take(Input::Peer(state("r2", s)));
        }
        // Out of order: ignored.
        inputs.take(Input::Peer(state("r2", 0.15)));
        let at: Vec<f64> = inputs.peers_at(0.1).map(|s| s.stamp).collect();
        assert_eq!(at, vec![0.1]);
        assert!(inputs.peer_at("r2", 0.2) && !inputs.peer_at("r2", 0.3));
        for s in 1..10 {
            inputs.take(Input::Peer(state("r2", 0.2 + f64::from(s))));
        }
        assert_eq!(inputs.peers["r2"].len(), PEER_HISTORY);
        // Older than the history: its oldest state.
        assert_eq!(inputs.peers_at(0.0).next().map(|s| s.stamp), Some(6.2));
    }

    #[test]
    fn tracks_are_fresh_until_stale_after() {
        let mut inputs = Inputs::default();
        assert!(!inputs.fresh_at(0.0, 0.5));
        inputs.take(Input::Tracks(tracks(1.0)));
        inputs.take(Input::Tracks(tracks(0.5)));
        assert_eq!(inputs.tracks_of(1.2).map(|t| t.stamp), Some(1.0));
        assert!(inputs.fresh_at(1.5, 0.5));
        assert!(!inputs.fresh_at(1.6, 0.5));
        // A batch ahead of the tick is not the tick's.
        inputs.take(Input::Tracks(tracks(3.0)));
        assert_eq!(inputs.tracks_of(1.2).map(|t| t.stamp), Some(1.0));
        assert!(inputs.tracks_at(2.0));
        inputs.forget_tracks_before(1.2);
        assert_eq!(inputs.tracks_of(1.2).map(|t| t.stamp), Some(1.0));
        inputs.forget_tracks_before(3.0);
        assert_eq!(
            inputs.tracks_of(1.2).map(|t| t.stamp),
            Some(3.0),
            "only a later one is left"
        );
    }

    #[test]
    fn the_barrier_waits_for_live_peers_and_due_tracks_and_gives_them_up_once() {
        let sensors = Sensors {
            rate_hz: 5.0,
            ..Sensors::default()
        };
        let mut barrier = Barrier::new(vec!["r2".into(), "r3".into()], &sensors);
        let mut inputs = Inputs::default();
        barrier.begin(0.0, &inputs);
        assert!(
            missing_at(&barrier, 0.0, &inputs).is_empty(),
            "nobody alive"
        );
        barrier.follow_agents(Liveliness::Up("r2".into()));
        barrier.follow_trackers(Liveliness::Up("tracker".into()));
        barrier.begin(0.1, &inputs);
        assert_eq!(
            missing_at(&barrier, 0.1, &inputs),
            Missing {
                peers: vec!["r2".into()],
                odometry: Vec::new(),
                tracks: false,
            },
            "no reading due at 0.1 s at 5 Hz"
        );
        // The tracker's first batch: from now on its tracks are waited for.
        inputs.take(Input::Tracks(tracks(0.1)));
        barrier.begin(0.2, &inputs);
        let missing = missing_at(&barrier, 0.2, &inputs);
        assert!(missing.tracks);
        barrier.give_up(0.2, missing);
        assert!(missing_at(&barrier, 0.2, &inputs).is_empty(), "given up");
        barrier.end(&inputs);
        barrier.begin(0.3, &inputs);
        assert!(
            missing_at(&barrier, 0.3, &inputs).is_empty(),
            "still given up"
        );
        // They come late, the tick after they were given up (each a tick behind): that is
        // enough to wait for them again.
        inputs.take(Input::Peer(state("r2", 0.2)));
        inputs.take(Input::Tracks(tracks(0.2)));
        barrier.end(&inputs);
        barrier.begin(0.4, &inputs);
        assert_eq!(
            missing_at(&barrier, 0.4, &inputs),
            Missing {
                peers: vec!["r2".into()],
                odometry: Vec::new(),
                tracks: true,
            },
            "back in the barrier once they came"
        );
        barrier.follow_agents(Liveliness::Down("r2".into()));
        assert_eq!(
            missing_at(&barrier, 0.4, &inputs).peers,
            vec!["r2"],
            "a peer gone down is waited for until it is given up"
        );
        let mut missing = barrier.missing(0.4, &inputs);
        missing.tracks = false;
        barrier.give_up(0.4, missing);
        assert!(missing_at(&barrier, 0.4, &inputs).peers.is_empty());
        barrier.follow_trackers(Liveliness::Down("tracker".into()));
        assert!(
            !missing_at(&barrier, 0.4, &inputs).tracks,
            "the tracker went away during the tick"
        );
        // A tracker that just came up is not waited for until a batch of it has come: the
        // detections of a tick may go out before it is subscribed.
        barrier.follow_trackers(Liveliness::Up("tracker-2".into()));
        barrier.begin(0.6, &inputs);
        assert!(!missing_at(&barrier, 0.6, &inputs).tracks);
        barrier.begin(0.8, &inputs);
        assert!(
            !missing_at(&barrier, 0.8, &inputs).tracks,
            "nothing of it yet"
        );
        inputs.take(Input::Tracks(tracks(0.8)));
        barrier.begin(1.0, &inputs);
        assert!(
            missing_at(&barrier, 1.0, &inputs).tracks,
            "heard from: waited for"
        );
        // A tracker up before the first tick (the fleet starts it first) is waited for at once.
        let mut fresh = Barrier::new(Vec::new(), &sensors);
        fresh.follow_trackers(Liveliness::Up("tracker".into()));
        fresh.begin(0.0, &Inputs::default());
        assert!(missing_at(&fresh, 0.0, &Inputs::default()).tracks);
    }

    /// Each robot on its own time: a peer far ahead is judged from where it may have been at
    /// the tick (its speed bound, back in time), and a peer that looks farther than this
    /// robot waits for it as far out as it looks, so this robot waits for it as far too.
    #[test]
    fn nearness_is_judged_alike_from_both_sides_and_for_a_peer_ahead() {
        let ids = ["ahead", "far-ahead", "long", "short"];
        let bound = |look: f64| PeerBound {
            radius: 0.5,
            speed: 1.0,
            look,
        };
        let mut barrier = Barrier::new(
            ids.iter().map(|s| (*s).to_owned()).collect(),
            &Sensors::default(),
        )
        .with_odometry(0.1, Vec::new())
        .with_bounds(vec![bound(10.0), bound(10.0), bound(30.0), bound(10.0)]);
        for id in ids {
            barrier.follow_agents(Liveliness::Up(id.into()));
        }
        barrier.look_at(vec![Look {
            centre: [0.0, 0.0],
            radius: 10.0,
        }]);
        let mut inputs = Inputs::default();
        // At 5.0, 14 away: at tick 1.0 it may have been 4 + 0.5 nearer, within the look.
        inputs.take(Input::Peer(RobotState::at("ahead", 5.0, [14.0, 0.0])));
        // At 5.0, 20 away: it was 15.5 away at least.
        inputs.take(Input::Peer(RobotState::at("far-ahead", 5.0, [20.0, 0.0])));
        // 25 away at the tick before: beyond this robot's look, within its own.
        inputs.take(Input::Peer(RobotState::at("long", 0.9, [25.0, 0.0])));
        inputs.take(Input::Peer(RobotState::at("short", 0.9, [25.0, 0.0])));
        barrier.begin(1.0, &inputs);
        assert!(
            !barrier.waiting(1.0, &inputs),
            "a peer ahead has answered the tick"
        );
        assert_eq!(barrier.needed.len(), 2, "{:?}", barrier.needed);
        assert_eq!(
            barrier.needed.iter().map(|&i| ids[i]).collect::<Vec<_>>(),
            vec!["ahead", "long"]
        );
    }

    #[test]
    fn a_tick_waits_only_for_the_peers_that_may_come_near_where_its_robots_look() {
        let ids = ["near", "far", "old", "new", "edge"];
        let bound = PeerBound {
            radius: 0.5,
            speed: 1.0,
            look: 0.0,
        };
        let mut barrier = Barrier::new(
            ids.iter().map(|s| (*s).to_owned()).collect(),
            &Sensors::default(),
        )
        .with_odometry(0.1, Vec::new())
        .with_bounds(vec![bound; ids.len()]);
        for id in ids {
            barrier.follow_agents(Liveliness::Up(id.into()));
        }
        let mut inputs = Inputs::default();
        let at = |robot: &str, stamp: f64, x: f64, vx: f64| {
            Input::Peer(RobotState {
                velocity: [vx, 0.0],
                ..RobotState::at(robot, stamp, [x, 0.0])
            })
        };
        // A robot here at the origin looks 10 around it.
        barrier.look_at(vec![Look {
            centre: [0.0, 0.0],
            radius: 10.0,
        }]);
        // States of the tick before the one waited for (0.9).
        inputs.take(at("near", 0.8, 9.0, 0.0));
        // 20 away: at most 0.2 + its radius nearer by the tick.
        inputs.take(at("far", 0.8, 20.0, 0.0));
        // 15 away but heard of 5 s ago: it may be anywhere within 5.5 of there by now.
        inputs.take(at("old", -4.0, 15.0, 0.0));
        // "new" has said nothing yet: it may be anywhere.
        // 10.5 away: its body may reach the disc, at its bound, by the tick.
        inputs.take(at("edge", 0.8, 10.5, -1.0));
        barrier.begin(1.0, &inputs);
        assert_eq!(
            missing_at(&barrier, 1.0, &inputs).peers,
            vec!["near", "old", "new", "edge"]
        );
        inputs.take(at("near", 0.9, 9.0, 0.0));
        inputs.take(at("old", 0.9, 15.0, 0.0));
        assert_eq!(
            missing_at(&barrier, 1.0, &inputs).peers,
            vec!["new", "edge"],
            "the ones in are not waited for"
        );
        for id in ["new", "edge"] {
            inputs.take(at(id, 0.9, 30.0, 0.0));
        }
        assert!(missing_at(&barrier, 1.0, &inputs).is_empty());
        // Next tick: only the one near is.
        barrier.end(&inputs);
        barrier.begin(1.1, &inputs);
        assert_eq!(missing_at(&barrier, 1.1, &inputs).peers, vec!["near"]);
        inputs.take(at("near", 1.0, 9.0, 0.0));
        assert!(missing_at(&barrier, 1.1, &inputs).is_empty());
        // A peer whose agent went down is still waited for (until it is given up).
        barrier.follow_agents(Liveliness::Down("near".into()));
        barrier.end(&inputs);
        barrier.begin(1.2, &inputs);
        assert_eq!(missing_at(&barrier, 1.2, &inputs).peers, vec!["near"]);
        barrier.follow_agents(Liveliness::Up("near".into()));
        inputs.take(at("near", 1.1, 9.0, 0.0));
        assert!(missing_at(&barrier, 1.2, &inputs).is_empty(), "up again");
        // Without a place to look, everyone.
        let mut everywhere = Barrier::new(vec!["far".into()], &Sensors::default())
            .with_odometry(0.1, Vec::new())
            .with_bounds(vec![bound]);
        everywhere.follow_agents(Liveliness::Up("far".into()));
        everywhere.begin(2.0, &inputs);
        assert_eq!(missing_at(&everywhere, 2.0, &inputs).peers, vec!["far"]);
    }

    #[test]
    fn a_tick_waits_for_its_robots_odometry_and_the_peers_answers_to_the_tick_before() {
        let mut barrier = Barrier::new(vec!["r2".into()], &Sensors::default())
            .with_odometry(0.1, vec!["r1".into()]);
        barrier.follow_agents(Liveliness::Up("r2".into()));
        let mut inputs = Inputs::default();
        barrier.begin(0.0, &inputs);
        assert_eq!(
            missing_at(&barrier, 0.0, &inputs),
            Missing {
                peers: Vec::new(),
                odometry: vec!["r1".into()],
                tracks: false,
            },
            "no peer state before time 0"
        );
        let odom = |robot: &str, stamp: f64| {
            Input::Odometry(Incoming::Message {
                key: format!("fleet/ns/robots/{robot}/odom"),
                message: Odometry::new(robot, stamp, Default::default(), Default::default()),
            })
        };
        inputs.take(odom("r1", 0.0));
        assert!(missing_at(&barrier, 0.0, &inputs).is_empty());
        barrier.end(&inputs);
        barrier.begin(0.1, &inputs);
        inputs.take(odom("r1", 0.1));
        assert_eq!(missing_at(&barrier, 0.1, &inputs).peers, vec!["r2"]);
        inputs.take(Input::Peer(state("r2", 0.0)));
        assert!(missing_at(&barrier, 0.1, &inputs).is_empty());
        // Odometry of another robot on r1's key is refused.
        inputs.take(Input::Odometry(Incoming::Message {
            key: "fleet/ns/robots/r1/odom".into(),
            message: Odometry::new("r9", 5.0, Default::default(), Default::default()),
        }));
        assert_eq!(inputs.refused, 1);
        assert!(!inputs.odometry_at("r1", 5.0));
    }

    #[test]
    fn a_robot_a_tick_behind_its_agent_is_not_waited_for_but_one_the_base_owes_is() {
        let odom = |robot: &str, stamp: f64| {
            Input::Odometry(Incoming::Message {
                key: format!("fleet/ns/robots/{robot}/odom"),
                message: Odometry::new(robot, stamp, Default::default(), Default::default()),
            })
        };
        let mut barrier = Barrier::new(Vec::new(), &Sensors::default())
            .with_odometry(0.1, vec!["r3".into(), "r4".into()]);
        let mut inputs = Inputs::default();
        // A restarted agent: r3 was commanded at 4.2 and stepped, r4 was not.
        inputs.take(odom("r3", 4.3));
        barrier.begin(4.3, &inputs);
        assert_eq!(missing_at(&barrier, 4.3, &inputs).odometry, vec!["r4"]);
        // r4's base waits at 4.2 for a command that this process never sent: it gets one now.
        inputs.take(odom("r4", 4.2));
        assert!(missing_at(&barrier, 4.3, &inputs).is_empty());
        barrier.commanded("r3", 4.3);
        barrier.commanded("r4", 4.3);
        barrier.end(&inputs);
        // Once commanded, its base owes the next odometry, which is waited for.
        inputs.take(odom("r3", 4.4));
        barrier.begin(4.4, &inputs);
        assert_eq!(missing_at(&barrier, 4.4, &inputs).odometry, vec!["r4"]);
        inputs.take(odom("r4", 4.4));
        assert!(missing_at(&barrier, 4.4, &inputs).is_empty());
    }
}
