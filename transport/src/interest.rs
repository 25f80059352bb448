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
    /// Where it looks; `None`: everywhere.
    look: Option<Discs>,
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
        let discs = Discs::new(discs);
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
        let near = look.as_ref().is_none_or(|discs| discs.near(position, 0.0));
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

/// Discs `(centre, radius)` in a uniform grid, so that whether a point is near one of them
/// costs the same for one disc or a hundred.
#[derive(Clone, Debug, Default)]
pub struct Discs {
    discs: Vec<([f64; 2], f64)>,
    /// The side of a cell: the largest radius (at least 1).
    cell: f64,
    /// The discs (indices) by the cell of their centre.
    cells: HashMap<(i64, i64), Vec<u32>>,
    largest: f64,
}

impl Discs {
    /// The index of `discs`.
    pub fn new(discs: Vec<([f64; 2], f64)>) -> Discs {
        let largest = discs.iter().map(|d| d.1).fold(0.0_f64, f64::max);
        let cell = if largest.is_finite() {
            largest.max(1.0)
        } else {
            1.0
        };
        let mut cells: HashMap<(i64, i64), Vec<u32>> = HashMap::new();
        for (i, (c, _)) in discs.iter().enumerate() {
            cells.entry(cell_of(*c, cell)).or_default().push(i as u32);
        }
        Discs {
            discs,
            cell,
            cells,
            largest,
        }
    }

    /// Whether `p` is within a disc's radius plus `extra` of its centre. A value that is
    /// not a number (of `p`, `extra`, or a disc) counts as near.
    pub fn near(&self, p: [f64; 2], extra: f64) -> bool {
        let within = |&(c, r): &([f64; 2], f64)| {
            let d = (p[0] - c[0]).hypot(p[1] - c[1]);
            d.partial_cmp(&(r + extra)) != Some(std::cmp::Ordering::Greater)
        };
        let reach = self.largest + extra;
        if !(p[0].is_finite() && p[1].is_finite() && reach.is_finite()) {
            return !self.discs.is_empty() || reach.is_nan();
        }
        let lo = cell_of([p[0] - reach, p[1] - reach], self.cell);
        let hi = cell_of([p[0] + reach, p[1] + reach], self.cell);
        let span = |a: i64, b: i64| b.saturating_sub(a).saturating_add(1);
        if span(lo.0, hi.0).saturating_mul(span(lo.1, hi.1)) > self.cells.len() as i64 {
            return self.discs.iter().any(within);
        }
        (lo.0..=hi.0).any(|x| {
            (lo.1..=hi.1).any(|y| {
                self.cells
                    .get(&(x, y))
                    .is_some_and(|ids| ids.iter().any(|&i| within(&self.discs[i as usize])))
            })
        })
    }
}

/// The cell of `p` in a grid of `side`-wide cells (saturating: a point far away lands in an
/// edge cell).
fn cell_of(p: [f64; 2], side: f64) -> (i64, i64) {
    ((p[0] / side).floor() as i64, (p[1] / side).floor() as i64)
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

    #[test]
    fn the_grid_of_discs_finds_what_a_scan_finds() {
        let discs: Vec<([f64; 2], f64)> = (0..60)
            .map(|i| {
                let a = f64::from(i) * 0.61;
                let r = f64::from(i);
                (
                    [a.cos() * r * 3.0, a.sin() * r * 3.0],
                    2.0 + f64::from(i % 5),
                )
            })
            .collect();
        let index = Discs::new(discs.clone());
        let mut near = 0;
        for x in -40..40 {
            for y in -40..40 {
                let p = [f64::from(x) * 5.0 + 0.3, f64::from(y) * 5.0 - 0.7];
                for extra in [0.0, 3.0, 40.0] {
                    let scan = discs
                        .iter()
                        .any(|(c, r)| (p[0] - c[0]).hypot(p[1] - c[1]) <= r + extra);
                    assert_eq!(index.near(p, extra), scan, "{p:?} {extra}");
                    near += usize::from(scan);
                }
            }
        }
        assert!(near > 1000 && near < 3 * 6400, "{near}");
        assert!(!Discs::new(Vec::new()).near([0.0, 0.0], 5.0));
        assert!(index.near([f64::NAN, 0.0], 0.0));
        assert!(index.near([0.0, 0.0], f64::INFINITY));
    }
}
