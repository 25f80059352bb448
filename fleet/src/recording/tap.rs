//! The bus tapped: one subscription to every key of a namespace (or the keys asked for) that
//! feeds a recording ([`crate::recording::mcap`]) and the live view ([`crate::recording::live`]), through the
//! scene ([`crate::recording::scene`]).
//!
//! `fleet run --record/--foxglove` starts a tap before any child, so it hears every message of
//! the run; `fleet record` starts one on a live fleet.

use std::net::SocketAddr;
use std::path::PathBuf;

use proto::keys::Keys;
use proto::scenario::Scenario;
use tokio_util::sync::CancellationToken;
use tracing::info;
use transport::{Bus, RawInbox, RawSample};

use crate::FleetError;
use crate::recording::live::LiveView;
use crate::recording::mcap::{CHUNK_WALL, RecordStats, Recorder, nanos};
use crate::recording::scene::{Scene, SceneMessage};

/// Samples waiting for the tap before it drops and counts them.
const BACKLOG: usize = 1 << 16;

/// What a tap feeds.
#[derive(Clone, Debug, Default)]
pub struct TapOptions {
    /// Record to this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve the live view on this address.
    pub foxglove: Option<SocketAddr>,
    /// The keys to hear (default: every key of the namespace, `fleet/<ns>/**`).
    pub keys: Option<String>,
    /// The fleet's scenario, for the map, the movers' shapes and the robots' footprints.
    pub scenario: Option<Scenario>,
    /// Where the live view's clients' goal poses go (none: clients cannot publish).
    pub poses: Option<tokio::sync::mpsc::Sender<crate::launch::goal_pose::GoalPose>>,
}

impl TapOptions {
    /// Whether there is anything to feed.
    pub fn any(&self) -> bool {
        self.record.is_some() || self.foxglove.is_some()
    }
}

/// A tap that has subscribed, created its file and started its server, ready to run.
pub struct Tap {
    inbox: RawInbox,
    keys: Keys,
    scene: Scene,
    recorder: Option<Recorder>,
    live: Option<LiveView>,
}

impl Tap {
    /// Subscribes on `bus`, then creates the recording and starts the live view. Every sample
    /// published after this returns is heard.
    ///
    /// # Errors
    /// The subscription, the file or the server fails.
    pub async fn start(bus: &Bus, options: &TapOptions) -> Result<Tap, FleetError> {
        let everything = bus.keys().everything();
        let expr = options.keys.as_deref().unwrap_or(&everything);
        // Subscribed first: once the file is there, the tap hears the bus.
        let inbox = bus.subscribe_raw(expr, BACKLOG).await?;
        let namespace = &bus.config().namespace;
        let recorder = match &options.record {
            Some(path) => {
                let r = Recorder::create(path, namespace)?;
                info!(file = %path.display(), keys = expr, "recording");
                Some(r)
            }
            None => None,
        };
        let live = match options.foxglove {
            Some(addr) => Some(
                LiveView::start(addr, &format!("fleet {namespace}"), options.poses.clone()).await?,
            ),
            None => None,
        };
        Ok(Tap {
            inbox,
            keys: bus.keys().clone(),
            scene: Scene::new(options.scenario.as_ref()),
            recorder,
            live,
        })
    }

    /// The live view, if it serves one.
    pub fn live(&self) -> Option<&LiveView> {
        self.live.as_ref()
    }

    fn take(&mut self, sample: &RawSample) -> Result<(), FleetError> {
        if let Some(r) = &mut self.recorder {
            r.record(sample)?;
        }
        let (Some(topic), Some(encoding)) = (self.keys.topic(&sample.key), sample.encoding) else {
            return Ok(());
        };
        let log_time = nanos(sample.received);
        let scene = self
            .scene
            .update(topic, &sample.key, &sample.payload, encoding, log_time);
        self.emit(&scene)
    }

    fn emit(&mut self, scene: &[SceneMessage]) -> Result<(), FleetError> {
        for m in scene {
            if let Some(r) = &mut self.recorder {
                r.write_scene(m)?;
            }
            if let Some(l) = &mut self.live {
                l.send(m);
            }
        }
        Ok(())
    }

    /// Runs until `stop`, then finishes the file and stops the server. Samples already
    /// received when `stop` comes are taken. Returns what the recording took, if there was
    /// one.
    ///
    /// # Errors
    /// The file cannot be written.
    pub async fn run(mut self, stop: CancellationToken) -> Result<Option<RecordStats>, FleetError> {
        let mut tick = tokio::time::interval(CHUNK_WALL);
        let result = loop {
            tokio::select! {
                biased;
                sample = self.inbox.recv() => match sample {
                    Some(s) => if let Err(e) = self.take(&s) { break Err(e) },
                    None => break Ok(()),
                },
                _ = tick.tick() => if let Some(r) = &mut self.recorder && let Err(e) = r.flush() {
                    break Err(e)
                },
                _ = stop.cancelled() => break Ok(()),
            }
        };
        let result = result.and_then(|()| {
            while let Some(s) = self.inbox.try_recv() {
                self.take(&s)?;
            }
            // The robots' last states.
            let last = self.scene.flush(nanos(std::time::SystemTime::now()));
            self.emit(&last)
        });
        if let Some(live) = self.live.take() {
            live.stop().await;
        }
        result?;
        let Some(recorder) = self.recorder.take() else {
            return Ok(None);
        };
        let stats = recorder.finish(self.inbox.overflowed())?;
        info!(
            messages = stats.messages,
            scene = stats.scene_messages,
            malformed = stats.malformed,
            foreign = stats.foreign,
            overflowed = stats.overflowed,
            "recording finished"
        );
        Ok(Some(stats))
    }
}
