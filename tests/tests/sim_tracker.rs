//! The simulator and the obstacle tracker as real processes: tracks checked against ground
//! truth; the simulator swapped for a live JSON source; bad input beside a valid stream.

// A system test may be a long story; the 100-line rule is for the code it tests.
#![allow(clippy::too_many_lines)]

use std::collections::HashMap;
use std::process::{Command, Stdio};
use std::time::Duration;

use proto::keys::Role;
use proto::msg::{Detection, DetectionBatch, GroundTruth, PROTOCOL_VERSION, Track, TrackBatch};
use tests::{Child, TempDir, binary, example, listening_bus, unique_namespace};
use transport::Incoming;
use zenoh::bytes::Encoding;

const DEADLINE: Duration = Duration::from_secs(60);

const SCENARIO: &str = r#"
[world]
bounds = [0.0, 0.0, 200.0, 200.0]
[[obstacles]]
shape = "circle"
center = [100.0, 100.0]
radius = 10.0
[[moving]]
id = "A"
radius = 2.0
path = [[20.0, 150.0], [180.0, 150.0]]
speed = 3.0
[[moving]]
id = "B"
shape = "polygon"
points = [[-2.0, -2.0], [2.0, -2.0], [2.0, 2.0], [-2.0, 2.0]]
path = [[40.0, 20.0], [40.0, 120.0]]
speed = 2.0
mode = "loop"
[sensors]
rate_hz = 10.0
noise_std = 0.5
dropout = 0.1
seed = 5
[clock]
mode = "scaled"
factor = 4.0
step = 0.1
"#;

fn tracker(ns: &str, endpoint: &str) -> Child {
    let mut cmd = Command::new(binary("obstacle-tracker", "obstacle-tracker"));
    cmd.args(tests::hub_args(ns, endpoint))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    Child(cmd.spawn().expect("tracker starts"))
}

fn nearest(tracks: &[Track], p: [f64; 2]) -> Option<(&Track, f64)> {
    tracks
        .iter()
        .map(|t| (t, (t.position[0] - p[0]).hypot(t.position[1] - p[1])))
        .min_by(|a, b| a.1.total_cmp(&b.1))
}

/// Stops the tracker with Ctrl-C and returns its counters line.
fn tracker_counters(mut child: Child) -> String {
    let status = child.interrupt(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "tracker exits cleanly: {status:?}"
    );
    let mut err = String::new();
    if let Some(mut stderr) = child.0.stderr.take() {
        use std::io::Read;
        let _ = stderr.read_to_string(&mut err);
    }
    err.lines()
        .find(|l| l.starts_with("obstacle-tracker:"))
        .unwrap_or_default()
        .to_owned()
}

fn counter(line: &str, name: &str) -> u64 {
    line.split(',')
        .find(|part| part.trim().ends_with(name))
        .and_then(|part| part.split_whitespace().rev().nth(1))
        .and_then(|n| n.parse().ok())
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread")]
async fn tracks_from_the_simulator_match_ground_truth() {
    let dir = TempDir::new("sim-track");
    let ns = unique_namespace("simtrack");
    let endpoint = dir.endpoint("z");
    let scenario = dir.0.join("dynamic.toml");
    std::fs::write(&scenario, SCENARIO).expect("scenario");
    let bus = listening_bus(&ns, &endpoint, true).await;
    let mut truth = bus
        .subscribe::<GroundTruth>(&bus.keys().truth(), 4096)
        .await
        .expect("truth");
    let mut tracks = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("tracks");
    let tracker = tracker(&ns, &endpoint);
    bus.wait_for(Role::Tracker, DEADLINE)
        .await
        .expect("tracker up");
    let mut cmd = Command::new(binary("simulator", "simulator"));
    cmd.args(tests::hub_args(&ns, &endpoint))
        .args(["--until", "12"])
        .args(["--encoding", "json"]) // the tracker reads either
        .arg("--scenario")
        .arg(&scenario);
    let mut sim = Child::spawn(cmd);

    // Ground truth by stamp (in tenths of a second), tracks compared at the same stamp.
    let mut truths: HashMap<i64, GroundTruth> = HashMap::new();
    let mut checked = 0;
    let mut ids: HashMap<String, u64> = HashMap::new();
    let mut pending: Vec<TrackBatch> = Vec::new();
    let until = tokio::time::Instant::now() + DEADLINE;
    while checked < 40 {
        tokio::select! {
            t = truth.recv() => {
                if let Some(Incoming::Message { message, .. }) = t {
                    truths.insert((message.stamp * 10.0).round() as i64, message);
                }
            }
            r = tracks.recv() => {
                let Some(r) = r else { break };
                pending.push(r.message);
            }
            _ = tokio::time::sleep_until(until) => panic!("only {checked} track batches checked in time ({} truths, {} pending, e.g. {:?})", truths.len(), pending.len(), pending.first().map(|b| (b.stamp, b.tracks.len()))),
        }
        pending.retain(|batch| {
            let Some(gt) = truths.get(&((batch.stamp * 10.0).round() as i64)) else {
                return true; // its ground truth has not arrived yet
            };
            if batch.stamp < 2.0 {
                return false; // tracks are being born
            }
            for o in &gt.obstacles {
                let (track, error) = nearest(&batch.tracks, o.position)
                    .unwrap_or_else(|| panic!("t = {}: no track for {}", batch.stamp, o.id));
                assert!(
                    error < 1.0,
                    "t = {}: {} is {error:.2} from its track",
                    batch.stamp,
                    o.id
                );
                let dv =
                    (track.velocity[0] - o.velocity[0]).hypot(track.velocity[1] - o.velocity[1]);
                assert!(
                    dv < 1.0,
                    "t = {}: {} velocity off by {dv:.2}",
                    batch.stamp,
                    o.id
                );
                assert!(
                    (track.radius - o.radius).abs() < 0.5,
                    "radius {} vs {}",
                    track.radius,
                    o.radius
                );
                let id = *ids.entry(o.id.clone()).or_insert(track.id);
                assert_eq!(
                    id, track.id,
                    "t = {}: the track of {} changed id",
                    batch.stamp, o.id
                );
            }
            checked += 1;
            false
        });
    }
    assert_ne!(ids["A"], ids["B"]);
    let status = sim.interrupt(Duration::from_secs(10));
    assert!(
        status.is_some_and(|s| s.success()),
        "simulator exits cleanly: {status:?}"
    );
    let counters = tracker_counters(tracker);
    assert_eq!(counter(&counters, "malformed"), 0, "{counters}");
    assert_eq!(counter(&counters, "refused"), 0, "{counters}");
    bus.close().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn a_live_json_source_replaces_the_simulator_and_bad_input_is_dropped() {
    let dir = TempDir::new("live-track");
    let ns = unique_namespace("live");
    let endpoint = dir.endpoint("z");
    let bus = listening_bus(&ns, &endpoint, true).await;
    let mut tracks = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("tracks");
    let tracker = tracker(&ns, &endpoint);
    bus.wait_for(Role::Tracker, DEADLINE)
        .await
        .expect("tracker up");
    // The documented example: an obstacle on a circle of radius 20 around (100, 100), one
    // revolution a minute, JSON at 20 Hz, no noise.
    let (center, radius, period) = ([100.0, 100.0], 20.0, 60.0);
    let mut cmd = Command::new(example("obstacle-tracker", "circle_obstacle"));
    cmd.args(tests::hub_args(&ns, &endpoint)).args([
        "--center",
        "100,100",
        "--radius",
        "20",
        "--period",
        "60",
        "--rate",
        "20",
        "--duration",
        "50",
    ]);
    let _source = Child::spawn(cmd);

    let on_circle = |t: &Track| {
        let r = (t.position[0] - center[0]).hypot(t.position[1] - center[1]);
        let speed = t.velocity[0].hypot(t.velocity[1]);
        (
            (r - radius).abs(),
            (speed - std::f64::consts::TAU * radius / period).abs(),
        )
    };
    let check = |batch: &TrackBatch| {
        assert_eq!(batch.tracks.len(), 1, "one obstacle, one track: {batch:?}");
        let (dr, dv) = on_circle(&batch.tracks[0]);
        assert!(
            dr < 1.0 && dv < 0.5,
            "off the circle: dr {dr:.2}, dv {dv:.2}: {batch:?}"
        );
        batch.tracks[0].id
    };
    let until = tokio::time::Instant::now() + DEADLINE;
    // Wait for the track to settle (1 s of the source's time, which is UNIX time).
    let mut first: Option<f64> = None;
    let (id, now) = loop {
        let r = tokio::time::timeout_at(until, tracks.recv())
            .await
            .expect("tracks in time")
            .expect("open");
        let since = r.message.stamp - *first.get_or_insert(r.message.stamp);
        if since > 1.0 && !r.message.tracks.is_empty() {
            break (check(&r.message), r.message.stamp);
        }
    };

    // Bad input on other sources, beside the valid stream.
    let bad = bus.keys().detections("bad").expect("key");
    let json = Encoding::APPLICATION_JSON;
    let bincode = transport::wire::encoding(proto::codec::WireEncoding::Bincode);
    bus.put_raw(&bad, b"\x00\xffgarbage".to_vec(), json.clone())
        .await
        .expect("put");
    bus.put_raw(
        &bad,
        br#"{"version": 99, "source": "bad", "stamp": 1.0, "detections": []}"#.to_vec(),
        json.clone(),
    )
    .await
    .expect("put");
    let batch = |stamp: f64, detections: Vec<Detection>| DetectionBatch {
        version: PROTOCOL_VERSION,
        source: "bad".into(),
        stamp,
        detections,
    };
    // Stamps near the live source's own: one valid batch ahead (its detection far away, a
    // tentative track that is never confirmed), then one going backwards.
    let nan = batch(
        now,
        vec![Detection {
            position: [f64::NAN, 3.0],
            radius: 1.0,
            id: None,
        }],
    );
    let burst = batch(
        now,
        vec![
            Detection {
                position: [1.0, 1.0],
                radius: 1.0,
                id: None
            };
            100_000
        ],
    );
    let ahead = batch(
        now + 0.05,
        vec![Detection {
            position: [150.0, 150.0],
            radius: 1.0,
            id: None,
        }],
    );
    let behind = batch(
        now - 1.0,
        vec![Detection {
            position: [150.0, 150.0],
            radius: 1.0,
            id: None,
        }],
    );
    for b in [&nan, &burst, &ahead, &behind] {
        let payload = proto::codec::encode(b, proto::codec::WireEncoding::Bincode).expect("encode");
        bus.put_raw(&bad, payload, bincode.clone())
            .await
            .expect("put");
    }
    // The valid stream goes on, with the same track, for another two seconds of its time.
    let resume = now;
    loop {
        let r = tokio::time::timeout_at(until, tracks.recv())
            .await
            .expect("tracks")
            .expect("open");
        assert_eq!(check(&r.message), id, "the track kept its id");
        if r.message.stamp > resume + 2.0 {
            break;
        }
    }
    let counters = tracker_counters(tracker);
    // Garbage, another version and the NaN detection fail decoding (a message checks its
    // values when decoded); the burst and the batch going backwards are refused by the
    // tracker.
    assert_eq!(counter(&counters, "malformed"), 3, "{counters}");
    assert_eq!(counter(&counters, "refused"), 2, "{counters}");
    bus.close().await;
}

/// The docs' own set-up (docs/simulator-and-tracker.md): the tracker listens, the simulator
/// and `fleet-bus listen-tracks --full` connect to it; on the shipped `scenarios/moving.toml`
/// every mover has a track near it.
#[tokio::test(flavor = "multi_thread")]
async fn on_the_shipped_moving_scenario_every_mover_gets_a_track() {
    let dir = TempDir::new("sim-moving");
    let ns = unique_namespace("simmoving");
    let endpoint = dir.endpoint("tracker");
    let file = tests::workspace_root().join("scenarios/moving.toml");
    let scenario = proto::Scenario::load(&file).expect("the shipped scenario");
    let mut cmd = Command::new(binary("obstacle-tracker", "obstacle-tracker"));
    cmd.args(["--namespace", &ns, "--listen", &endpoint])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    let _tracker = Child::spawn(cmd);
    let mut config = transport::TransportConfig::new(&ns);
    config.connect = vec![endpoint.clone()];
    let bus = transport::Bus::open(config, Role::Client)
        .await
        .expect("bus");
    bus.wait_for(Role::Tracker, DEADLINE)
        .await
        .expect("tracker up");
    let watcher = Command::new(binary("cli", "fleet-bus"))
        .args(["--namespace", &ns, "--connect", &endpoint])
        .args([
            "listen-tracks",
            "--full",
            "--count",
            "30",
            "--timeout",
            "60",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("fleet-bus starts");
    let mut cmd = Command::new(binary("simulator", "simulator"));
    cmd.args(["--namespace", &ns, "--connect", &endpoint, "--until", "60"])
        .arg("--scenario")
        .arg(&file);
    let _sim = Child::spawn(cmd);
    let out = tokio::task::spawn_blocking(move || watcher.wait_with_output())
        .await
        .expect("joined")
        .expect("fleet-bus output");
    let batches: Vec<TrackBatch> = String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("a TrackBatch per line"))
        .collect();
    assert_eq!(batches.len(), 30, "fleet-bus stopped early");
    // Past the first seconds (tracks being born; noise 0.5, 10 % dropout).
    let late: Vec<&TrackBatch> = batches.iter().filter(|b| b.stamp >= 2.0).collect();
    assert!(late.len() >= 10, "only {} batches past 2 s", late.len());
    for batch in late {
        for m in &scenario.moving {
            let at = m.state_at(batch.stamp).position;
            let (_, error) = nearest(&batch.tracks, at)
                .unwrap_or_else(|| panic!("t = {}: no track for {}", batch.stamp, m.id));
            assert!(
                error < 2.0,
                "t = {}: {} is {error:.2} from its track",
                batch.stamp,
                m.id
            );
        }
    }
}
