//! Spatial interest in the robot states of this host's state board: which of them a reader
//! takes in.
//!
//! The board carries the state of every robot of the namespace on this host, each tick, to
//! every reader. A reader that looks only at some places (an agent: round its robots) says
//! where with [`StateInterest::look_at`]; a state outside every disc is then skipped before it
//! is decoded, copied or queued, but one of each robot every [`StateInterest::new`]`(every)`
//! seconds of its stamps is still taken, so the reader always knows, to within that time,
//! where every robot is (and can tell when one may come near). Which states are skipped
//! depends on when the reader drains the board; the reader must leave room for that (its
//! discs wider than where it looks by what a robot covers in `every`). Before the first
//! `look_at` every state is taken.

use std::collections::HashMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// Where a reader of the state board looks; shared between it and the board's reader thread.
#[derive(Debug)]
pub struct StateInterest {
    inner: Mutex<Inner>,
    skipped: AtomicU64,
}

#[derive(Debug)]
struct Inner {
    /// Discs `(centre, radius)`; `None`: everywhere.
    look: Option<Vec<([f64; 2], f64)>>,
    every: f64,
    /// The stamp of the last state taken of each robot.
    taken: HashMap<String, f64>,
}

impl StateInterest {
    /// An interest that takes every state until [`StateInterest::look_at`], and one state of
    /// each robot every `every` seconds of stamps besides those within its discs.
    pub fn new(every: f64) -> StateInterest {
        StateInterest {
            inner: Mutex::new(Inner {
                look: None,
                every,
                taken: HashMap::new(),
            }),
            skipped: AtomicU64::new(0),
        }
    }

    /// From now on, takes the states within `radius` of a `centre` of `discs` (and one of
    /// each robot every `every` seconds).
    pub fn look_at(&self, discs: Vec<([f64; 2], f64)>) {
        if let Ok(mut inner) = self.inner.lock() {
            inner.look = Some(discs);
        }
    }

    /// States skipped so far.
    pub fn skipped(&self) -> u64 {
        self.skipped.load(Ordering::Relaxed)
    }

    /// Whether robot `id`'s state stamped `stamp` at `position` is taken (and notes it).
    /// Values that are not numbers are taken: the reader refuses them, and counts them.
    pub(crate) fn takes(&self, id: &str, stamp: f64, position: [f64; 2]) -> bool {
        let Ok(mut inner) = self.inner.lock() else {
            return true;
        };
        let Inner { look, every, taken } = &mut *inner;
        let near = look.as_ref().is_none_or(|discs| {
            discs.iter().any(|(c, r)| {
                let d = (position[0] - c[0]).hypot(position[1] - c[1]);
                d.partial_cmp(r) != Some(std::cmp::Ordering::Greater)
            })
        });
        let due = match taken.get_mut(id) {
            Some(last) => {
                // Not a number, or stamps going back (a robot resumed): taken.
                let due = (stamp - *last).partial_cmp(every) != Some(std::cmp::Ordering::Less)
                    || stamp < *last;
                if near || due {
                    *last = stamp;
                }
                due
            }
            None => {
                taken.insert(id.to_owned(), stamp);
                true
            }
        };
        let takes = near || due;
        if !takes {
            self.skipped.fetch_add(1, Ordering::Relaxed);
        }
        takes
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_far_away_are_taken_once_in_a_while_and_near_ones_always() {
        let interest = StateInterest::new(1.0);
        // Everywhere until told.
        assert!(interest.takes("r1", 0.0, [100.0, 0.0]));
        assert!(interest.takes("r1", 0.1, [100.0, 0.0]));
        interest.look_at(vec![([0.0, 0.0], 10.0)]);
        assert!(interest.takes("r2", 0.1, [5.0, 0.0]), "near");
        assert!(interest.takes("r2", 0.2, [5.0, 0.0]), "near again");
        assert!(
            interest.takes("r3", 0.2, [50.0, 0.0]),
            "the first of a robot"
        );
        let far: Vec<bool> = (3..=13)
            .map(|k| interest.takes("r3", f64::from(k) / 10.0, [50.0, 0.0]))
            .collect();
        // Taken at 0.2, then at 1.2 (a second on), not between.
        assert_eq!(far.iter().filter(|t| **t).count(), 1, "{far:?}");
        assert!(far[9], "1.2 s: {far:?}");
        assert_eq!(interest.skipped(), 10);
        assert!(interest.takes("r3", 1.3, [9.0, 0.0]), "came near");
        assert!(interest.takes("r3", 0.5, [50.0, 0.0]), "stamps going back");
        assert!(interest.takes("r3", f64::NAN, [50.0, 0.0]), "not a number");
        assert!(interest.takes("r4", 0.0, [f64::NAN, 0.0]));
        assert!(interest.takes("r4", 0.1, [f64::NAN, 0.0]));
    }
}
