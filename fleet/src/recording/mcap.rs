//! Recording the bus to MCAP: `fleet run --record` and `fleet record`.
//!
//! A recording holds every sample on the namespace's keys (`fleet/<ns>/**`, or the `--keys`
//! given) as it crossed the bus: one MCAP channel per key (`fleet/ns/robots/r1/state`, …),
//! message encoding `json` (the message as the JSON wire encoding sends it, whatever encoding
//! it crossed in), and per message type one schema of encoding `jsonschema`
//! ([`proto::keys::Topic::json_schema`]), so that any MCAP reader decodes it. A message's log
//! time is when the recorder received it (wall clock, never earlier than the one before it);
//! its publish time is its fleet-time stamp in nanoseconds (a path, which has none, takes its
//! log time).
//!
//! Nothing is lost: the file is written in chunks closed at least every [`CHUNK_WALL`], so a
//! recorder killed with SIGKILL leaves a file whose closed chunks read back (as a stream of
//! records, without its summary); a recorder stopped gracefully (Ctrl-C, the end of a run)
//! writes the summary and the indexes. Samples that are not messages of a known topic are
//! counted and left out: the recording decodes completely.
//!
//! Beside the bus channels, a recording has the scene channels of [`crate::recording::scene`]
//! (`/scene/*`, `/robots/<id>/path`, `/tf`) in Foxglove's well-known protobuf schemas, so that
//! the run shows in Foxglove's 3D panel as it is.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use proto::keys::{Keys, Topic};
use serde::Serialize;
use tracing::warn;
use transport::RawSample;

use crate::FleetError;
use crate::recording::scene::{SceneMessage, SceneSchema};

/// The longest a chunk stays open (wall time).
pub const CHUNK_WALL: Duration = Duration::from_secs(1);

/// What a recording took.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RecordStats {
    /// The file.
    pub file: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Messages written per key.
    pub per_key: BTreeMap<String, u64>,
    /// Samples left out: a payload that is no valid message of its topic.
    pub malformed: u64,
    /// Samples left out: a key of no known topic, or an encoding that is not ours.
    pub foreign: u64,
    /// Samples dropped because the recorder fell behind.
    pub overflowed: u64,
    /// Scene messages written (the Foxglove channels, not counted in `messages`).
    pub scene_messages: u64,
}

/// An MCAP file being written.
pub struct Recorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    keys: Keys,
    schemas: HashMap<Topic, u16>,
    channels: HashMap<String, u16>,
    scene_schemas: HashMap<SceneSchema, u16>,
    scene_channels: HashMap<String, u16>,
    sequence: u32,
    last_log: u64,
    chunk_since: Instant,
    stats: RecordStats,
}

fn mcap_err(path: &Path) -> impl Fn(mcap::McapError) -> FleetError + '_ {
    move |e| FleetError::Recording {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

pub(crate) fn nanos(t: SystemTime) -> u64 {
    t.duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

impl Recorder {
    /// Creates `path` for the samples of namespace `namespace`.
    ///
    /// # Errors
    /// The file cannot be created, or the namespace is not a valid name.
    pub fn create(path: &Path, namespace: &str) -> Result<Recorder, FleetError> {
        let keys = Keys::new(namespace).map_err(transport::TransportError::from)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| FleetError::io(dir, e))?;
        }
        let file = File::create(path).map_err(|e| FleetError::io(path, e))?;
        let writer = mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("fleet ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(mcap_err(path))?;
        Ok(Recorder {
            path: path.to_owned(),
            writer,
            keys,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            scene_schemas: HashMap::new(),
            scene_channels: HashMap::new(),
            sequence: 0,
            last_log: 0,
            chunk_since: Instant::now(),
            stats: RecordStats {
                file: path.to_owned(),
                ..RecordStats::default()
            },
        })
    }

    /// The channel of `key` (topic `topic`), added with its schema the first time.
    fn channel(&mut self, key: &str, topic: Topic) -> Result<u16, FleetError> {
        if let Some(&id) = self.channels.get(key) {
            return Ok(id);
        }
        let schema = match self.schemas.get(&topic) {
            Some(&id) => id,
            None => {
                let data = serde_json::to_vec(&topic.json_schema()).unwrap_or_default();
                let id = self
                    .writer
                    .add_schema(topic.message_name(), "jsonschema", &data)
                    .map_err(mcap_err(&self.path))?;
                self.schemas.insert(topic, id);
                id
            }
        };
        let id = self
            .writer
            .add_channel(schema, key, "json", &BTreeMap::new())
            .map_err(mcap_err(&self.path))?;
        self.channels.insert(key.to_owned(), id);
        Ok(id)
    }

    /// Writes one scene message on its channel (added, with its schema, the first time).
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn write_scene(&mut self, m: &SceneMessage) -> Result<(), FleetError> {
        let channel_id = match self.scene_channels.get(&m.topic) {
            Some(&id) => id,
            None => {
                let schema = match self.scene_schemas.get(&m.schema) {
                    Some(&id) => id,
                    None => {
                        let schema = m.schema.schema();
                        let id = self
                            .writer
                            .add_schema(&schema.name, &schema.encoding, &schema.data)
                            .map_err(mcap_err(&self.path))?;
                        self.scene_schemas.insert(m.schema, id);
                        id
                    }
                };
                let id = self
                    .writer
                    .add_channel(schema, &m.topic, "protobuf", &BTreeMap::new())
                    .map_err(mcap_err(&self.path))?;
                self.scene_channels.insert(m.topic.clone(), id);
                id
            }
        };
        self.write(channel_id, m.log_time, None, &m.data)?;
        self.stats.scene_messages += 1;
        Ok(())
    }

    /// Writes a message on `channel_id`, logged at `log_time` (never earlier than the one
    /// before) and published at `stamp` (fleet seconds; the log time without one).
    fn write(
        &mut self,
        channel_id: u16,
        log_time: u64,
        stamp: Option<f64>,
        data: &[u8],
    ) -> Result<(), FleetError> {
        let log_time = log_time.max(self.last_log);
        self.last_log = log_time;
        let publish_time = stamp.map_or(log_time, |s| (s.max(0.0) * 1e9) as u64);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time,
                    publish_time,
                },
                data,
            )
            .map_err(mcap_err(&self.path))?;
        self.sequence = self.sequence.wrapping_add(1);
        Ok(())
    }

    /// Writes one sample as it crossed the bus; one that is no message of a known topic is
    /// counted and left out.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn record(&mut self, sample: &RawSample) -> Result<(), FleetError> {
        let (Some(topic), Some(encoding)) = (self.keys.topic(&sample.key), sample.encoding) else {
            self.stats.foreign += 1;
            return Ok(());
        };
        let message = match topic.to_json(&sample.payload, encoding) {
            Ok(m) => m,
            Err(e) => {
                self.stats.malformed += 1;
                warn!(key = %sample.key, error = %e, "not recorded: malformed sample");
                return Ok(());
            }
        };
        let channel_id = self.channel(&sample.key, topic)?;
        self.write(
            channel_id,
            nanos(sample.received),
            message.stamp,
            &message.json,
        )?;
        self.stats.messages += 1;
        match self.stats.per_key.get_mut(&sample.key) {
            Some(n) => *n += 1,
            None => {
                self.stats.per_key.insert(sample.key.clone(), 1);
            }
        }
        if self.chunk_since.elapsed() >= CHUNK_WALL {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the open chunk and writes it out, so that it reads back even if the process
    /// dies next.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn flush(&mut self) -> Result<(), FleetError> {
        self.writer.flush().map_err(mcap_err(&self.path))?;
        self.chunk_since = Instant::now();
        Ok(())
    }

    /// Writes the summary and the indexes, and closes the file.
    ///
    /// # Errors
    /// The file cannot be written.
    pub fn finish(mut self, overflowed: u64) -> Result<RecordStats, FleetError> {
        self.writer.finish().map_err(mcap_err(&self.path))?;
        self.stats.overflowed = overflowed;
        Ok(self.stats)
    }
}
