//! The robots' streams in stamp order: what the run record measures, whatever the order the
//! processes' messages come in.
//!
//! On the lockstep clock each robot runs on its own time: a robot far from the others may be
//! many ticks ahead of them, so its states and odometry reach the launcher before theirs of
//! the same stamps. [`InOrder`] holds each message until every robot that reports has reported
//! its stamp, then gives them out by stamp (then robot, then kind). A run that ends when the
//! last robot arrives thus measures every robot up to that stamp and no further, the same on
//! every run of the same seed. A robot silent for [`SILENT`] seconds of fleet time behind the
//! newest (its agent gone) is not waited for.

use std::collections::BTreeMap;

/// Seconds of fleet time a robot may be behind the newest before it is not waited for: more
/// than a robot may run ahead of the world (the simulator's `MAX_LEAD`).
pub const SILENT: f64 = 90.0;

/// Messages of the robots `0..n`, held until every robot that reports has reached their stamp.
#[derive(Debug)]
pub struct InOrder<T> {
    /// By (stamp in microseconds, robot, kind).
    pending: BTreeMap<(i64, usize, u8), T>,
    /// The newest stamp each robot reported (its states), `-inf` before the first.
    newest: Vec<f64>,
}

/// A stamp as the key of its messages.
pub fn key(stamp: f64) -> i64 {
    (stamp * 1e6).round() as i64
}

impl<T> InOrder<T> {
    /// Nothing held, for `robots` robots.
    pub fn new(robots: usize) -> InOrder<T> {
        InOrder {
            pending: BTreeMap::new(),
            newest: vec![f64::NEG_INFINITY; robots],
        }
    }

    /// The newest stamp robot `i` reported.
    pub fn newest(&self, i: usize) -> f64 {
        self.newest.get(i).copied().unwrap_or(f64::NEG_INFINITY)
    }

    /// Holds `item` of robot `i` stamped `stamp`; `reports`: it says how far the robot got
    /// (a state), rather than riding along (odometry, `kind` orders the two at one stamp).
    pub fn push(&mut self, i: usize, stamp: f64, kind: u8, item: T, reports: bool) {
        if reports && let Some(n) = self.newest.get_mut(i) {
            *n = n.max(stamp);
        }
        self.pending.insert((key(stamp), i, kind), item);
    }

    /// The stamp every robot that reports has reached: the oldest newest stamp, leaving out the
    /// robots [`SILENT`] behind the newest (one that has not reported yet counts as at 0, the
    /// start of a simulated run).
    fn reached(&self) -> Option<i64> {
        let top = self
            .newest
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max);
        self.newest
            .iter()
            .map(|&t| t.max(0.0))
            .filter(|&t| t >= top - SILENT)
            .reduce(f64::min)
            .map(key)
    }

    /// The next message every robot has reached the stamp of, with its stamp's key.
    pub fn pop(&mut self) -> Option<(i64, T)> {
        let reached = self.reached()?;
        let first = *self.pending.keys().next()?;
        if first.0 > reached {
            return None;
        }
        self.pending.remove(&first).map(|item| (first.0, item))
    }

    /// Every message held, in order, whatever the robots reached (the run is over).
    pub fn drain(&mut self) -> impl Iterator<Item = (i64, T)> {
        std::mem::take(&mut self.pending)
            .into_iter()
            .map(|((k, _, _), item)| (k, item))
    }

    /// Forgets every message held.
    pub fn clear(&mut self) {
        self.pending.clear();
    }

    /// How many messages are held.
    pub fn len(&self) -> usize {
        self.pending.len()
    }

    /// Whether none is held.
    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_come_out_once_every_robot_reached_their_stamp_in_stamp_order() {
        let mut o = InOrder::new(2);
        // Robot 1 runs ahead; robot 0 has not reported yet: it counts as at 0.
        for t in [0.1, 0.2, 0.3] {
            o.push(1, t, 1, format!("r1@{t}"), true);
        }
        assert_eq!(o.pop(), None, "robot 0 is not there yet");
        o.push(0, 0.1, 0, "odom r0@0.1".to_owned(), false);
        assert_eq!(
            o.pop(),
            None,
            "odometry says nothing of how far the robot got"
        );
        o.push(0, 0.1, 1, "r0@0.1".to_owned(), true);
        let out: Vec<String> = std::iter::from_fn(|| o.pop()).map(|(_, s)| s).collect();
        assert_eq!(out, ["odom r0@0.1", "r0@0.1", "r1@0.1"]);
        o.push(0, 0.2, 1, "r0@0.2".to_owned(), true);
        let out: Vec<String> = std::iter::from_fn(|| o.pop()).map(|(_, s)| s).collect();
        assert_eq!(out, ["r0@0.2", "r1@0.2"]);
        assert_eq!(o.len(), 1);
        // Robot 0 falls silent: past SILENT behind, robot 1 is not held back by it.
        o.push(1, 0.2 + SILENT + 1.0, 1, "late".to_owned(), true);
        let out: Vec<String> = std::iter::from_fn(|| o.pop()).map(|(_, s)| s).collect();
        assert_eq!(out, ["r1@0.3", "late"]);
        assert!(o.is_empty());
    }
}
