//! Recording the bus to MCAP: a run recorded with `--record` reads back whole with the Rust
//! MCAP reader (channels, schemas, every tick once, log times in order, every message valid);
//! `fleet record` on a live run writes a complete file on Ctrl-C, and one killed with SIGKILL
//! leaves a file that reads back to its last chunk. The scene channels (Foxglove's protobuf
//! schemas) decode, and show the map, the movers, the tracks, the robot, its arc, its path and
//! its frame.

// A system test may be a long story; the 100-line rule is for the code it tests.
#![allow(clippy::too_many_lines)]

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use proto::keys::Keys;
use tests::launcher::{DEADLINE, report, run_ok, start, wait, wait_until_driving};
use tests::{Child, TempDir, binary, unique_namespace, workspace_root};

/// The messages of a recording, read as a stream of records: (key, log time, JSON), and
/// whether the stream ended cleanly (an interrupted file ends in an error).
fn messages(path: &Path) -> (Vec<(String, u64, serde_json::Value)>, bool) {
    let bytes = std::fs::read(path).expect("the recording");
    let mut out = Vec::new();
    // An interrupted file has no end magic: read up to where it stops.
    let options = mcap::read::Options::IgnoreEndMagic | mcap::read::Options::ValidateChunkCrcs;
    let Ok(stream) = mcap::MessageStream::new_with_options(&bytes, options) else {
        return (out, false);
    };
    for m in stream {
        match m {
            // The bus channels; the scene channels are protobuf (see `scene`).
            Ok(m) if m.channel.message_encoding == "json" => {
                let json = serde_json::from_slice(&m.data).expect("a JSON message");
                out.push((m.channel.topic.clone(), m.log_time, json));
            }
            Ok(_) => {}
            Err(_) => return (out, false),
        }
    }
    (out, true)
}

/// The scene messages of a recording, in order: (topic, schema name, log time, protobuf).
fn scene(path: &Path) -> Vec<(String, String, u64, Vec<u8>)> {
    let bytes = std::fs::read(path).expect("the recording");
    mcap::MessageStream::new(&bytes)
        .expect("a readable file")
        .map(|m| m.expect("a message"))
        .filter(|m| m.channel.message_encoding == "protobuf")
        .map(|m| {
            let schema = m.channel.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "protobuf");
            (
                m.channel.topic.clone(),
                schema.name.clone(),
                m.log_time,
                m.data.to_vec(),
            )
        })
        .collect()
}

/// Checks what every recording holds: known topics only, each message valid for its topic,
/// log times that never go back. Returns the messages per key.
fn check(ns: &str, msgs: &[(String, u64, serde_json::Value)]) -> BTreeMap<String, usize> {
    let keys = Keys::new(ns).expect("namespace");
    let mut per_key = BTreeMap::new();
    let mut last = 0;
    for (key, log_time, json) in msgs {
        let topic = keys
            .topic(key)
            .unwrap_or_else(|| panic!("unknown key {key}"));
        topic
            .check_json(json)
            .unwrap_or_else(|e| panic!("{key}: {e}: {json}"));
        assert!(*log_time >= last, "log time went back on {key}");
        last = *log_time;
        *per_key.entry(key.clone()).or_insert(0) += 1;
    }
    per_key
}

/// The ticks of the clock messages, in order.
fn ticks(ns: &str, msgs: &[(String, u64, serde_json::Value)]) -> Vec<u64> {
    let clock = Keys::new(ns).expect("namespace").clock();
    msgs.iter()
        .filter(|(k, _, _)| *k == clock)
        .map(|(_, _, j)| j["tick"].as_u64().expect("tick"))
        .collect()
}

#[test]
fn a_recorded_run_reads_back_whole() {
    let dir = TempDir::new("rec-run");
    let out = dir.0.join("run");
    let ns = unique_namespace("rec");
    let r = run_ok("scenarios/paper-dynamic.toml", &out, &ns, &["--record"]);
    let file = out.join("run.mcap");
    let bytes = std::fs::read(&file).expect("run.mcap");
    // The summary: one schema per message type (JSON schema), one channel per key.
    let summary = mcap::Summary::read(&bytes)
        .expect("a readable summary")
        .expect("a summary: the run ended gracefully");
    let mut schemas: Vec<(String, String)> = summary
        .schemas
        .values()
        .map(|s| (s.name.clone(), s.encoding.clone()))
        .collect();
    schemas.sort();
    let names: Vec<&str> = schemas.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "Clock",
            "DetectionBatch",
            "GroundTruth",
            "Odometry",
            "Plan",
            "PlanExchange",
            "RobotState",
            "TrackBatch",
            "VelocityCommand",
            "foxglove.FrameTransforms",
            "foxglove.PosesInFrame",
            "foxglove.SceneUpdate",
        ]
    );
    for (name, encoding) in &schemas {
        let expected = if name.starts_with("foxglove.") {
            "protobuf"
        } else {
            "jsonschema"
        };
        assert_eq!(encoding, expected, "{name}");
    }
    for s in summary
        .schemas
        .values()
        .filter(|s| s.encoding == "jsonschema")
    {
        let schema: serde_json::Value = serde_json::from_slice(&s.data).expect("JSON schema");
        assert_eq!(schema["title"], s.name.as_str());
    }
    let keys = Keys::new(&ns).expect("namespace");
    let mut topics: Vec<String> = summary.channels.values().map(|c| c.topic.clone()).collect();
    topics.sort();
    let mut expected = vec![
        keys.clock(),
        keys.detections("sim").expect("key"),
        keys.robot_path("r1").expect("key"),
        keys.robot_state("r1").expect("key"),
        keys.robot_cmd("r1").expect("key"),
        keys.robot_odom("r1").expect("key"),
        keys.tracks(),
        keys.truth(),
        keys.plan_exchanges(),
        "/robots/r1/path".to_owned(),
        "/scene/map".to_owned(),
        "/scene/movers".to_owned(),
        "/scene/robots".to_owned(),
        "/scene/tracks".to_owned(),
        "/tf".to_owned(),
    ];
    expected.sort();
    assert_eq!(topics, expected);
    for c in summary.channels.values() {
        let expected = if c.topic.starts_with('/') {
            "protobuf"
        } else {
            "json"
        };
        assert_eq!(c.message_encoding, expected, "{}", c.topic);
    }
    check_scene(&file, &r);
    let (msgs, clean) = messages(&file);
    assert!(clean, "the file reads to its end");
    let per_key = check(&ns, &msgs);
    // Every tick once, in order, from 0 to the last: nothing lost, nothing twice.
    let t = ticks(&ns, &msgs);
    assert_eq!(
        t,
        (0..t.len() as u64).collect::<Vec<_>>(),
        "every tick once"
    );
    // What the report counts, the recording has.
    let rec = &r["recording"];
    assert_eq!(rec["messages"].as_u64(), Some(msgs.len() as u64));
    assert_eq!(rec["malformed"], 0);
    assert_eq!(rec["overflowed"], 0);
    for (key, n) in &per_key {
        assert_eq!(rec["per_key"][key].as_u64(), Some(*n as u64), "{key}");
    }
    // The robot's states: one per tick it drove, as many as the ground truth's ticks.
    let states = per_key[&keys.robot_state("r1").expect("key")];
    assert!(
        states + 2 >= t.len() && states <= t.len() + 2,
        "{states} states, {} ticks",
        t.len()
    );
    assert_eq!(per_key[&keys.truth()], t.len(), "a ground truth per tick");
    // The plan exchanges: each request of r1 with the plan it got, as many as its paths.
    let exchanges: Vec<&serde_json::Value> = msgs
        .iter()
        .filter(|(k, _, _)| *k == keys.plan_exchanges())
        .map(|(_, _, j)| j)
        .collect();
    assert_eq!(
        exchanges.len(),
        per_key[&keys.robot_path("r1").expect("key")]
    );
    for e in &exchanges {
        assert_eq!(e["request"]["robot"], "r1");
        assert!(
            e["plan"]["waypoints"]
                .as_array()
                .is_some_and(|w| w.len() >= 2)
        );
        assert!(e["error"].is_null());
    }
    let scene_messages = r["recording"]["scene_messages"].as_u64().expect("counted");
    assert_eq!(
        summary.stats.as_ref().map(|s| s.message_count),
        Some(msgs.len() as u64 + scene_messages)
    );
}

/// The scene channels of paper-dynamic's recording: every message decodes with its
/// Foxglove schema, and together they show the run.
fn check_scene(file: &Path, report: &serde_json::Value) {
    use foxglove::Decode;
    use foxglove::messages::{FrameTransforms, PosesInFrame, SceneUpdate};
    let scene = scene(file);
    assert_eq!(
        report["recording"]["scene_messages"].as_u64(),
        Some(scene.len() as u64)
    );
    let (mut map, mut movers, mut tracks, mut robots, mut arcs, mut paths, mut frames) =
        (0, 0, 0, 0, 0, 0, 0);
    let mut last = 0;
    for (topic, schema, log_time, data) in &scene {
        assert!(*log_time >= last, "log time went back on {topic}");
        last = *log_time;
        match schema.as_str() {
            "foxglove.SceneUpdate" => {
                let u = SceneUpdate::decode(data.as_slice()).expect("a SceneUpdate");
                assert!(u.entities.iter().all(|e| e.frame_id == "map"));
                match topic.as_str() {
                    "/scene/map" => {
                        map += 1;
                        // paper-dynamic: the bounds and its static obstacles.
                        assert!(u.entities.len() > 1, "{u:?}");
                    }
                    "/scene/movers" => {
                        movers += 1;
                        let ids: Vec<&str> = u.entities.iter().map(|e| e.id.as_str()).collect();
                        assert_eq!(ids, ["mover:A", "mover:B"]);
                    }
                    "/scene/tracks" => tracks += usize::from(!u.entities.is_empty()),
                    "/scene/robots" => {
                        robots += 1;
                        assert_eq!(u.entities.len(), 1, "one update a tick");
                        assert_eq!(u.entities[0].id, "r1");
                        assert_eq!(u.entities[0].cylinders.len(), 1, "the footprint");
                        arcs += u.entities[0].lines.len();
                    }
                    other => panic!("a SceneUpdate on {other}"),
                }
            }
            "foxglove.PosesInFrame" => {
                assert_eq!(topic, "/robots/r1/path");
                let p = PosesInFrame::decode(data.as_slice()).expect("PosesInFrame");
                assert!(p.poses.len() >= 2);
                paths += 1;
            }
            "foxglove.FrameTransforms" => {
                let f = FrameTransforms::decode(data.as_slice()).expect("FrameTransforms");
                assert_eq!(f.transforms[0].parent_frame_id, "map");
                assert_eq!(f.transforms[0].child_frame_id, "r1");
                frames += 1;
            }
            other => panic!("schema {other}"),
        }
    }
    assert!(map >= 10, "the map again every second: {map}");
    assert!(movers > 100 && tracks > 100 && robots > 100 && frames == robots);
    assert!(arcs > 0, "r1 avoids A and B: the arcs it chose are drawn");
    assert!(paths >= 1);
}

/// `fleet record` of namespace `ns` (`extra`: more flags) connected to `socket`.
fn recorder(ns: &str, socket: &str, file: &Path, extra: &[&str]) -> Child {
    let mut cmd = Command::new(binary("fleet", "fleet"));
    cmd.current_dir(workspace_root())
        .args(["record", "--namespace", ns, "--connect", socket, "--out"])
        .arg(file)
        .args(extra);
    Child::spawn(cmd)
}

/// Waits until `file` holds a closed chunk (a message that reads back).
fn wait_for_a_chunk(file: &Path) {
    let until = Instant::now() + Duration::from_secs(120);
    while std::fs::metadata(file).is_err() || messages(file).0.is_empty() {
        assert!(
            Instant::now() < until,
            "{}: no chunk written",
            file.display()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn a_live_recorder_stopped_or_killed_leaves_a_readable_file() {
    let dir = TempDir::new("rec-live");
    let out = dir.0.join("run");
    let ns = unique_namespace("reclive");
    let socket = dir.endpoint("extra");
    let mut fleet = start(
        "scenarios/crossing-8.toml",
        &out,
        &ns,
        &["--listen", &socket],
    );
    wait_until_driving(&mut fleet, &out);
    let (stopped, killed) = (dir.0.join("stopped.mcap"), dir.0.join("killed.mcap"));
    let mut a = recorder(&ns, &socket, &stopped, &[]);
    let mut b = recorder(&ns, &socket, &killed, &[]);
    // Chunks close every second: wait for one of each.
    wait_for_a_chunk(&stopped);
    wait_for_a_chunk(&killed);
    b.kill();
    let status = a.interrupt(Duration::from_secs(60));
    assert!(status.is_some_and(|s| s.success()), "{status:?}");
    // Ctrl-C: the whole file, with its summary.
    let bytes = std::fs::read(&stopped).expect("stopped.mcap");
    let summary = mcap::Summary::read(&bytes)
        .expect("readable")
        .expect("a summary after Ctrl-C");
    let (msgs, clean) = messages(&stopped);
    assert!(clean);
    assert!(!msgs.is_empty());
    check(&ns, &msgs);
    // Without a scenario the scene has no map, but robots, frames and tracks.
    let scene = scene(&stopped);
    assert!(scene.iter().any(|(topic, ..)| topic == "/scene/robots"));
    assert!(scene.iter().all(|(topic, ..)| topic != "/scene/map"));
    assert_eq!(
        summary.stats.map(|s| s.message_count),
        Some((msgs.len() + scene.len()) as u64)
    );
    let t = ticks(&ns, &msgs);
    assert!(
        t.windows(2).all(|w| w[1] == w[0] + 1),
        "every tick once from where it joined"
    );
    // SIGKILL: no summary, but the chunks written read back, every message valid.
    let (msgs, _) = messages(&killed);
    assert!(!msgs.is_empty(), "the closed chunks read back");
    check(&ns, &msgs);
    let status = wait(&mut fleet, DEADLINE);
    assert!(status.success(), "{:#}", report(&out));
}

/// The track batches of a recording, in order: (stamp, each track's id and position).
type Batches = Vec<(f64, Vec<(u64, f64, f64)>)>;

fn track_batches(ns: &str, msgs: &[(String, u64, serde_json::Value)]) -> Batches {
    let key = Keys::new(ns).expect("namespace").tracks();
    msgs.iter()
        .filter(|(k, _, _)| *k == key)
        .map(|(_, _, j)| {
            let tracks = j["tracks"]
                .as_array()
                .expect("tracks")
                .iter()
                .map(|t| {
                    (
                        t["id"].as_u64().expect("id"),
                        t["position"][0].as_f64().expect("x"),
                        t["position"][1].as_f64().expect("y"),
                    )
                })
                .collect();
            (j["stamp"].as_f64().expect("stamp"), tracks)
        })
        .collect()
}

#[test]
fn a_tracker_fed_a_replay_of_recorded_detections_gives_the_recorded_tracks() {
    let dir = TempDir::new("rec-replay");
    let out = dir.0.join("run");
    let ns = unique_namespace("recsrc");
    run_ok("scenarios/paper-dynamic.toml", &out, &ns, &["--record"]);
    let file = out.join("run.mcap");
    // The replay listens; a tracker and a recorder of its tracks join it in another namespace.
    let ns2 = unique_namespace("recdst");
    let socket = dir.endpoint("replay");
    let mut replay = Command::new(binary("fleet", "fleet"));
    replay
        .current_dir(workspace_root())
        .arg("replay")
        .arg(&file)
        .args(["--namespace", &ns2, "--listen", &socket, "--rate", "20"])
        .args([
            "--keys",
            &format!("fleet/{ns}/detections/**"),
            "--wait",
            "60",
        ]);
    let mut replay = Child::spawn(replay);
    // Clients give up at once when nothing listens: wait for the replay's socket.
    let until = Instant::now() + Duration::from_secs(60);
    while !dir.0.join("replay.sock").exists() {
        assert!(Instant::now() < until, "the replay does not listen");
        std::thread::sleep(Duration::from_millis(20));
    }
    let scenario = proto::Scenario::load(workspace_root().join("scenarios/paper-dynamic.toml"))
        .expect("scenario");
    // As the launcher starts it with the simulator (`fleet::spec::ChildSpec::tracker`).
    let std = format!("{}", scenario.sensors.noise_std.max(0.05));
    // The recorder takes the tracks only, so that the replay waits for the tracker (the one
    // subscriber of the detections); its file is there once it has subscribed.
    let replayed = dir.0.join("replayed.mcap");
    let tracks = Keys::new(&ns2).expect("namespace").tracks();
    let mut rec = recorder(&ns2, &socket, &replayed, &["--keys", &tracks]);
    while !replayed.exists() {
        assert!(Instant::now() < until, "the recorder does not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut tracker = Command::new(binary("obstacle-tracker", "obstacle-tracker"));
    tracker
        .current_dir(workspace_root())
        .args(["--measurement-std", &std])
        .args(tests::hub_args(&ns2, &socket));
    let mut tracker = Child::spawn(tracker);
    let status = wait(&mut replay, DEADLINE);
    assert!(status.success(), "fleet replay: {status}");
    // The tracker may still be at work: wait for the tracks of the last recorded batch (the
    // recorder closes a chunk every second).
    let (original, _) = messages(&file);
    let last = track_batches(&ns, &original)
        .last()
        .expect("recorded tracks")
        .0;
    let until = Instant::now() + Duration::from_secs(120);
    while track_batches(&ns2, &messages(&replayed).0)
        .last()
        .is_none_or(|b| b.0 < last)
    {
        assert!(Instant::now() < until, "the tracker did not get to {last}");
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = tracker.interrupt(Duration::from_secs(30));
    let status = rec.interrupt(Duration::from_secs(30));
    assert!(status.is_some_and(|s| s.success()), "{status:?}");
    let (again, clean) = messages(&replayed);
    assert!(clean);
    let (a, b) = (track_batches(&ns, &original), track_batches(&ns2, &again));
    // The recorder may join after the first batches: from the first it has, every batch is
    // the recorded one, the same ids at the same positions, to the last.
    let first = b.first().expect("replayed tracks").0;
    let from = a
        .iter()
        .position(|(stamp, _)| *stamp == first)
        .expect("the first replayed batch was recorded");
    assert!(from * 2 <= a.len(), "joined at batch {from} of {}", a.len());
    let again = &a[from..];
    for (i, (x, y)) in again.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "batch {} of {}", from + i, a.len());
    }
    // Every recorded batch is there again (the replay may have one more at the end: the run
    // stopped recording as its last robot arrived).
    assert!(
        b.len() >= again.len(),
        "every batch to the last: recorded {:?}..{:?} from {from}, again {:?}..{:?}",
        a.first().map(|x| x.0),
        a.last().map(|x| x.0),
        b.first().map(|x| x.0),
        b.last().map(|x| x.0)
    );
    assert!(b.iter().any(|(_, t)| !t.is_empty()), "tracks to compare");
}

#[test]
fn a_looped_replay_plays_the_recording_again_until_interrupted() {
    let dir = TempDir::new("rec-loop");
    let out = dir.0.join("run");
    let ns = unique_namespace("recloop");
    run_ok("scenarios/paper-dynamic.toml", &out, &ns, &["--record"]);
    let ns2 = unique_namespace("recloop2");
    let socket = dir.endpoint("replay");
    let mut replay = Command::new(binary("fleet", "fleet"));
    replay
        .arg("replay")
        .arg(out.join("run.mcap"))
        .args([
            "--namespace",
            &ns2,
            "--listen",
            &socket,
            "--rate",
            "4",
            "--loop",
        ])
        .args(["--keys", &format!("fleet/{ns}/clock"), "--wait", "60"]);
    let mut replay = Child::spawn(replay);
    let until = Instant::now() + DEADLINE;
    while !dir.0.join("replay.sock").exists() {
        assert!(Instant::now() < until, "the replay does not listen");
        std::thread::sleep(Duration::from_millis(20));
    }
    let rt = tokio::runtime::Runtime::new().expect("runtime");
    rt.block_on(async {
        let mut config = transport::TransportConfig::new(&ns2);
        config.connect = vec![socket.clone()];
        config.mode = Some(transport::ZenohMode::Client);
        config.shm = false;
        let bus = transport::Bus::open(config, proto::keys::Role::Client)
            .await
            .expect("bus");
        let mut clock = bus
            .subscribe::<proto::msg::Clock>(&bus.keys().clock(), 4096)
            .await
            .expect("clock");
        // The replay waits for this subscriber; looped, the first tick comes again after the
        // last one.
        let until = tokio::time::Instant::now() + DEADLINE;
        let mut last: Option<u64> = None;
        loop {
            match tokio::time::timeout_at(until, clock.recv()).await {
                Ok(Some(transport::Incoming::Message { message, .. })) => {
                    if last.is_some_and(|l| message.tick < l) {
                        break;
                    }
                    last = Some(message.tick);
                }
                Ok(Some(_)) => {}
                _ => panic!("no second round in time (last tick {last:?})"),
            }
        }
        bus.close().await;
    });
    assert!(
        replay.interrupt(DEADLINE).is_some(),
        "the looped replay stops on Ctrl-C"
    );
}
