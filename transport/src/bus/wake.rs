//! How shared-memory samples wake their readers: one iceoryx2 event service per namespace, one
//! notifier and one reader thread per process.
//!
//! Each hot stream has an event id, a hash of its key ([`event_of`]). A publisher notifies the
//! namespace's event service with its stream's id after each sample ([`Waker`]). Every process
//! that reads hot streams through shared memory has one listener on that service and one
//! thread ([`Reader`]) that drains the iceoryx2 subscribers of the streams whose ids fired,
//! and all of them after a [`SWEEP`] with none and every [`FULL_SWEEP`], in case a
//! notification went missing. Two streams whose
//! ids collide only cost a look at an empty subscriber.
//!
//! iceoryx2 sends a listener one datagram while it has not drained the ones before, so a burst
//! of samples costs a reader one wake-up, and [`Waker::hold`] makes the burst explicit: an
//! agent publishes the states of all its robots of a tick and notifies once per stream at the
//! end. Before this, every subscription had a thread and a listener of its own: with 100 robots
//! and 10 agents, 90 threads per agent, each woken once per robot and tick, took half of the
//! agents' time.
//!
//! The state board wakes nobody: every robot's state on one service, each publish notifying
//! every process of the host, cost a hundred single-robot agents a hundred wake-ups of each
//! reader and tick (a third of the machine went into switching threads). Its readers drain it
//! when they need the states ([`Pull`]: an agent at each tick, before it looks at what it
//! still waits for), and the reader thread drains it with every other stream and at each
//! sweep, so that a state never sits longer than a [`SWEEP`] in shared memory.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::EventId;
use tracing::{debug, warn};

use crate::TransportError;
use crate::ipc::{S, shm_err};

/// Event ids of the wake service: a stream's id is its key's hash modulo this.
pub(crate) const EVENT_IDS: usize = 1024;

/// The longest the reader waits before it looks at new subscriptions and at its stop flag;
/// after a wait this long with no wake-up it drains every stream.
pub(crate) const SWEEP: Duration = Duration::from_millis(50);

/// The longest a sample waits in shared memory when its notification went missing on a busy
/// host, where the reader never waits a whole [`SWEEP`]: every stream is drained this often.
pub(crate) const FULL_SWEEP: Duration = Duration::from_millis(500);

/// The event id of the hot stream on `key`: FNV-1a of the key, modulo [`EVENT_IDS`].
pub(crate) fn event_of(key: &str) -> usize {
    (crate::ipc::fnv1a(key.as_bytes()) % EVENT_IDS as u64) as usize
}

/// The notifier of a process: wakes the readers of a stream, now or when the holds end.
pub(crate) struct Waker {
    notifier: Notifier<S>,
    /// Holds alive, and the events they held back.
    held: Mutex<(usize, Vec<usize>)>,
}

impl Waker {
    pub(crate) fn new(notifier: Notifier<S>) -> Waker {
        Waker {
            notifier,
            held: Mutex::new((0, Vec::new())),
        }
    }

    /// Wakes the readers of stream `event`, or queues the wake-up while a hold lasts.
    pub(crate) fn wake(&self, event: usize) {
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        if held.0 > 0 {
            if !held.1.contains(&event) {
                held.1.push(event);
            }
        } else {
            self.notify(event);
        }
    }

    /// Holds wake-ups back until the matching [`Waker::release`].
    pub(crate) fn hold(&self) {
        self.held.lock().unwrap_or_else(|e| e.into_inner()).0 += 1;
    }

    /// Ends a hold; the last one sends what was held back, each stream once.
    pub(crate) fn release(&self) {
        let mut held = self.held.lock().unwrap_or_else(|e| e.into_inner());
        held.0 = held.0.saturating_sub(1);
        if held.0 == 0 {
            for event in std::mem::take(&mut held.1) {
                self.notify(event);
            }
        }
    }

    fn notify(&self, event: usize) {
        if let Err(e) = self
            .notifier
            .notify_with_custom_event_id(EventId::new(event))
        {
            debug!(cause = ?e, "iceoryx2 notify");
        }
    }
}

/// What the reader thread drains: one stream's iceoryx2 subscriber into its channel.
pub(crate) trait Drain: Send {
    /// Moves every waiting sample on; `false` once nobody reads the channel (the stream's
    /// subscriber was dropped), and the reader lets it go.
    fn drain(&mut self) -> bool;
}

/// A stream for the reader thread.
pub(crate) struct Stream {
    /// Its event id ([`event_of`]); `None` for a stream whose publishers notify nobody (the
    /// state board), drained at every wake-up.
    pub(crate) event: Option<usize>,
    /// Its subscriber and channel.
    pub(crate) drain: Box<dyn Drain>,
}

/// A stream its reader drains on demand ([`Pull::now`]) as well as through the reader thread:
/// for a stream whose publishers notify nobody.
#[derive(Clone)]
pub(crate) struct Pull(Arc<Mutex<dyn Drain>>);

impl Pull {
    /// The stream of `drain`, and its half for the reader thread.
    pub(crate) fn new(drain: impl Drain + 'static) -> (Pull, Box<dyn Drain>) {
        let pull = Pull(Arc::new(Mutex::new(drain)));
        (pull.clone(), Box::new(pull))
    }

    /// Moves every waiting sample on now; `false` once nobody reads the channel.
    pub(crate) fn now(&self) -> bool {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).drain()
    }
}

impl Drain for Pull {
    fn drain(&mut self) -> bool {
        self.now()
    }
}

/// The reader thread of a process and the way to give it streams. Dropping it stops the thread
/// and waits for it, so that every subscriber port is released before the node goes.
pub(crate) struct Reader {
    streams: Mutex<mpsc::Sender<Stream>>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Reader {
    /// Starts the thread on `listener`.
    pub(crate) fn start(listener: Listener<S>) -> Result<Reader, TransportError> {
        let (tx, rx) = mpsc::channel();
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            std::thread::Builder::new()
                .name("shm-reader".into())
                .spawn(move || read(&listener, &rx, &stop))
                .map_err(|e| shm_err("reader thread")(e.to_string()))?
        };
        Ok(Reader {
            streams: Mutex::new(tx),
            stop,
            thread: Some(thread),
        })
    }

    /// Hands `stream` to the thread; it is drained within one [`SWEEP`].
    pub(crate) fn add(&self, stream: Stream) -> Result<(), TransportError> {
        self.streams
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .send(stream)
            .map_err(|_| shm_err("reader thread")("it has stopped".into()))
    }
}

impl Drop for Reader {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The reader thread: waits for wake-ups, drains the streams that were woken, and all of them
/// when none came for a [`SWEEP`] or a [`FULL_SWEEP`] has passed.
fn read(listener: &Listener<S>, new: &mpsc::Receiver<Stream>, stop: &AtomicBool) {
    let mut streams: Vec<Stream> = Vec::new();
    let mut woken: Vec<usize> = Vec::new();
    let mut last_sweep = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        while let Ok(mut stream) = new.try_recv() {
            if stream.drain.drain() {
                streams.push(stream);
            }
        }
        woken.clear();
        if let Err(e) = listener.timed_wait(|a| woken.push(a.id.as_value()), SWEEP) {
            warn!(cause = ?e, "iceoryx2 listener");
            std::thread::sleep(SWEEP);
        }
        if woken.is_empty() || last_sweep.elapsed() >= FULL_SWEEP {
            last_sweep = Instant::now();
            streams.retain_mut(|s| s.drain.drain());
        } else {
            woken.sort_unstable();
            woken.dedup();
            streams.retain_mut(|s| {
                s.event.is_some_and(|e| woken.binary_search(&e).is_err()) || s.drain.drain()
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn event_ids_are_stable_and_in_range() {
        let a = event_of("fleet/ns/robots/r1/state");
        assert_eq!(a, event_of("fleet/ns/robots/r1/state"));
        assert!(a < EVENT_IDS);
        let distinct: std::collections::HashSet<usize> = (0..100)
            .map(|i| event_of(&format!("fleet/ns/robots/r{i}/state")))
            .collect();
        assert!(
            distinct.len() > 90,
            "100 streams share few ids: {}",
            distinct.len()
        );
    }
}
