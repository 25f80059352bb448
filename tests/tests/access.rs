//! Access control by role, on loopback TLS: crossing-8 with r5–r8 on "host B" (its agent
//! behind a `fleet router --scenario` holding B's certificate), while peers with certificates
//! of the same authority try what their roles do not grant. None of their samples reaches the
//! fleet (the run's recording has none), a source's own detections do, a viewer hears the
//! robots, and a certificate no entry names hears nothing.

// A system test may be a long story; the 100-line rule is for the code it tests.
#![allow(clippy::too_many_lines)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use proto::keys::{Keys, Role};
use proto::msg::{DetectionBatch, RobotMode, RobotState};
use tests::launcher::{DEADLINE, report, wait_until_driving};
use tests::{Child, TempDir, binary, free_port, unique_namespace, workspace_root};
use transport::{Bus, TlsIdentity, TransportConfig, ZenohMode};

/// Where the intruders put their robots: far outside the world, so a sample that got through
/// shows in the recording.
const MARK: f64 = 12_345.0;

const SECURITY: &str = r#"
[[security.peers]]
name = "host-a"
role = "launcher"

[[security.peers]]
name = "host-b"
role = "agent"
robots = ["r5", "r6", "r7", "r8"]

[[security.peers]]
name = "camera-1"
role = "source"

[[security.peers]]
name = "screen"
role = "viewer"
"#;

fn certs(dir: &Path) {
    let out = Command::new(binary("fleet", "fleet"))
        .arg("certs")
        .arg(dir)
        .args(["--name", "host-a", "--name", "host-b", "--name", "camera-1"])
        .args(["--name", "screen", "--name", "stranger"])
        .output()
        .expect("fleet certs runs");
    assert!(out.status.success(), "fleet certs: {out:?}");
}

/// A client session of namespace `ns` to `endpoint`, with certificate `tls` (none on a unix
/// socket), no shared memory; tried until the endpoint answers.
async fn client(ns: &str, endpoint: &str, tls: Option<TlsIdentity>) -> Bus {
    let until = Instant::now() + Duration::from_secs(60);
    loop {
        let mut config = TransportConfig::new(ns);
        config.connect = vec![endpoint.to_owned()];
        config.mode = Some(ZenohMode::Client);
        config.shm = false;
        config.tls = tls.clone();
        match Bus::open(config, Role::Client).await {
            Ok(bus) => return bus,
            Err(e) => assert!(Instant::now() < until, "{endpoint}: {e}"),
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

fn state(robot: &str) -> RobotState {
    RobotState {
        version: proto::msg::PROTOCOL_VERSION,
        robot: robot.into(),
        stamp: 1.0,
        position: [MARK, MARK],
        velocity: [0.0, 0.0],
        heading: 0.0,
        mode: RobotMode::Following,
        radius: 0.5,
        arc: None,
        intent: None,
        goal: None,
    }
}

/// Puts `robot`'s forged state on `bus` every 100 ms until `stop`.
async fn forge(bus: &Bus, robot: &str, stop: &tokio_util::sync::CancellationToken) {
    let key = bus.keys().robot_state(robot).expect("key");
    let publisher = bus.publisher::<RobotState>(&key).await.expect("publisher");
    while !stop.is_cancelled() {
        let _ = publisher.put(&state(robot)).await;
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// The recording's bus messages: (key, JSON).
fn recorded(file: &Path) -> Vec<(String, serde_json::Value)> {
    let bytes = std::fs::read(file).expect("run.mcap");
    mcap::MessageStream::new(&bytes)
        .expect("a readable recording")
        .filter_map(|m| {
            let m = m.expect("a whole recording");
            (m.channel.message_encoding == "json").then(|| {
                let json = serde_json::from_slice(&m.data).expect("JSON");
                (m.channel.topic.clone(), json)
            })
        })
        .collect()
}

/// `fleet router` for host B: its socket, linked to host A with B's certificate, enforcing
/// `scenario`'s `[security]`.
fn host_b_router(dir: &TempDir, a: &str, certs: &Path, scenario: &Path) -> (Child, String) {
    let socket = dir.endpoint("host-b");
    let mut cmd = Command::new(binary("fleet", "fleet"));
    cmd.args(["router", "--listen", &socket, "--connect", a, "--tls"])
        .arg(certs.join("host-b"))
        .arg("--scenario")
        .arg(scenario);
    (Child::spawn(cmd), socket)
}

fn host_b_agent(dir: &TempDir, scenario: &Path, ns: &str, socket: &str) -> Child {
    let config = dir.0.join("agent.json5");
    std::fs::write(
        &config,
        "{ mode: \"client\", connect: { timeout_ms: { client: 60000 }, \
         exit_on_failure: { client: true } }, scouting: { multicast: { enabled: false } } }",
    )
    .expect("the agent's zenoh file");
    let mut cmd = Command::new(binary("robot-agent", "robot-agent"));
    cmd.arg("--scenario")
        .arg(scenario)
        .args(["--robots", "r5,r6,r7,r8", "--namespace", ns, "--no-shm"])
        .args(["--connect", socket, "--config"])
        .arg(&config)
        .current_dir(workspace_root());
    Child::spawn(cmd)
}

#[tokio::test(flavor = "multi_thread")]
async fn peers_say_only_what_their_roles_grant() {
    let dir = TempDir::new("access");
    let certs_dir = dir.0.join("certs");
    certs(&certs_dir);
    let scenario = dir.0.join("crossing-8-secured.toml");
    let base = std::fs::read_to_string(workspace_root().join("scenarios/crossing-8.toml"))
        .expect("crossing-8");
    std::fs::write(&scenario, format!("{base}\n{SECURITY}")).expect("scenario");
    let ns = unique_namespace("access");
    let a = format!("tls/127.0.0.1:{}", free_port());
    let out = dir.0.join("run");
    let log = dir.0.join("launcher.log");
    let mut launcher = Command::new(binary("fleet", "fleet"));
    launcher
        .current_dir(workspace_root())
        .arg("run")
        .arg(&scenario)
        .args(["--quiet", "--namespace", &ns, "--record", "--out"])
        .arg(&out)
        .args(["--external-agents", "r5,r6,r7,r8", "--listen", &a, "--tls"])
        .arg(certs_dir.join("host-a"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).expect("log"));
    let mut fleet = Child(launcher.spawn().expect("the launcher"));
    let (mut router, socket) = host_b_router(&dir, &a, &certs_dir, &scenario);
    let mut agent = host_b_agent(&dir, &scenario, &ns, &socket);
    tokio::task::block_in_place(|| wait_until_driving(&mut fleet, &out));

    // The intruders: a process of host B (behind its router, so with B's certificate at A)
    // forging r1, a viewer forging r2, a source forging r3 beside its own detections, and a
    // certificate of the authority that no entry names forging r4 and listening to it all.
    let id = |name: &str| Some(TlsIdentity::at(&certs_dir.join(name)));
    let on_b = client(&ns, &socket, None).await;
    // Each listens on a session of its own: a session hears its own puts without the router.
    let viewer = client(&ns, &a, id("screen")).await;
    let viewer_forging = client(&ns, &a, id("screen")).await;
    let camera = client(&ns, &a, id("camera-1")).await;
    let stranger = client(&ns, &a, id("stranger")).await;
    let stranger_forging = client(&ns, &a, id("stranger")).await;
    let keys = Keys::new(&ns).expect("keys");
    let mut seen_by_viewer = viewer
        .subscribe::<RobotState>(&keys.all_robot_states(), 65_536)
        .await
        .expect("the viewer subscribes");
    let mut seen_by_stranger = stranger
        .subscribe_raw(&keys.everything(), 65_536)
        .await
        .expect("the stranger subscribes");
    let stop = tokio_util::sync::CancellationToken::new();
    let detections = keys.detections("camera-1").expect("key");
    let own = camera
        .publisher::<DetectionBatch>(&detections)
        .await
        .expect("publisher");
    let forging = async {
        tokio::join!(
            forge(&on_b, "r1", &stop),
            forge(&viewer_forging, "r2", &stop),
            forge(&camera, "r3", &stop),
            forge(&stranger_forging, "r4", &stop),
            async {
                while !stop.is_cancelled() {
                    let batch = DetectionBatch {
                        version: proto::msg::PROTOCOL_VERSION,
                        source: "camera-1".into(),
                        stamp: 1.0,
                        detections: Vec::new(),
                    };
                    let _ = own.put(&batch).await;
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            }
        )
    };
    let waiting = async {
        let until = Instant::now() + DEADLINE;
        let status = loop {
            if let Ok(Some(status)) = fleet.0.try_wait() {
                break status;
            }
            assert!(Instant::now() < until, "the run did not end in time");
            tokio::time::sleep(Duration::from_millis(100)).await;
        };
        stop.cancel();
        status
    };
    let (_, status) = tokio::join!(forging, waiting);

    let r = report(&out);
    assert!(status.success(), "the secured run failed ({status}): {r:#}");
    let robots = r["robots"].as_array().expect("robots");
    assert_eq!(robots.len(), 8);
    for robot in robots {
        assert_eq!(robot["arrived"], true, "{robot:#}");
        assert_eq!(robot["collisions"], 0, "{robot:#}");
    }
    let access = &r["access"];
    assert!(access["refused_messages"].as_u64() > Some(0), "{access}");
    assert!(access["peers_shut_out"].as_u64() >= Some(1), "{access}");
    let text = std::fs::read_to_string(&log).expect("the launcher's log");
    if std::env::var_os("ACCESS_LOG").is_some() {
        eprintln!("{text}\n{r:#}");
    }
    let r1 = format!("fleet/{ns}/robots/r1/state");
    assert!(
        text.lines()
            .any(|l| l.contains("access refused") && l.contains("host-b") && l.contains(&r1)),
        "the refusal of host B's forgery names the peer and the key:\n{text}"
    );

    let messages = recorded(&out.join("run.mcap"));
    let forged = messages
        .iter()
        .filter(|(_, m)| m["position"][0].as_f64() == Some(MARK))
        .count();
    assert_eq!(forged, 0, "no forged state reached the fleet");
    let states = messages
        .iter()
        .filter(|(k, _)| k.ends_with("/state"))
        .count();
    assert!(
        states > 1000,
        "the recording has the robots' states ({states})"
    );
    let from_camera = messages.iter().filter(|(k, _)| *k == detections).count();
    assert!(
        from_camera > 0,
        "the source's own detections reached the fleet"
    );

    let mut heard = 0;
    while let Some(s) = seen_by_viewer.try_recv() {
        if let transport::Incoming::Message { message, .. } = s {
            assert_ne!(message.position[0], MARK, "the viewer heard a forgery");
            heard += 1;
        }
    }
    assert!(heard > 100, "the viewer hears the robots ({heard})");
    let mut strange = 0;
    while seen_by_stranger.try_recv().is_some() {
        strange += 1;
    }
    assert_eq!(strange, 0, "a certificate no entry names hears nothing");

    for bus in [
        on_b,
        viewer,
        viewer_forging,
        camera,
        stranger,
        stranger_forging,
    ] {
        bus.close().await;
    }
    let stopped = agent.interrupt(Duration::from_secs(60));
    assert!(
        stopped.is_some_and(|s| s.success()),
        "host B's agent: {stopped:?}"
    );
    let stopped = router.interrupt(Duration::from_secs(30));
    assert!(
        stopped.is_some_and(|s| s.success()),
        "host B's router: {stopped:?}"
    );
}

/// The keys the table test puts and reads, under `fleet/<ns>/`.
const KEYS: [&str; 10] = [
    "robots/r5/state",
    "robots/r1/state",
    "robots/r5/odom",
    "robots/r1/cmd",
    "detections/camera-1",
    "detections/sim",
    "tracks",
    "clock",
    "truth",
    "planner/exchanges",
];

/// What each role may publish and read of [`KEYS`], written out here, apart from the code
/// that grants it.
const TABLE: [(&str, proto::security::PeerRole, &[&str], &[&str]); 5] = {
    use proto::security::PeerRole::*;
    [
        (
            "host-b",
            Agent,
            &["robots/r5/state", "robots/r5/odom"],
            &[
                "robots/r5/state",
                "robots/r1/state",
                "robots/r5/odom",
                "tracks",
                "clock",
            ],
        ),
        ("camera-1", Source, &["detections/camera-1"], &["clock"]),
        (
            "trk",
            Tracker,
            &["tracks"],
            &["detections/camera-1", "detections/sim", "clock"],
        ),
        ("pln", Planner, &["planner/exchanges"], &["clock"]),
        (
            "sim",
            Simulator,
            &[
                "robots/r5/odom",
                "detections/camera-1",
                "detections/sim",
                "clock",
                "truth",
            ],
            &["robots/r5/state", "robots/r1/state", "robots/r1/cmd"],
        ),
    ]
};

type Heard = std::sync::Arc<std::sync::Mutex<std::collections::BTreeSet<String>>>;

/// Subscribes `bus` to each of `keys` of `ns` apart; what arrives is put in the set.
async fn hear(bus: &Bus, ns: &str, keys: &[&str]) -> (Heard, Vec<zenoh::pubsub::Subscriber<()>>) {
    let heard = Heard::default();
    let mut subscribers = Vec::new();
    for k in keys {
        let h = heard.clone();
        let s = bus
            .session()
            .declare_subscriber(format!("fleet/{ns}/{k}"))
            .callback(move |sample| {
                let key = sample.key_expr().as_str();
                let rest = key.splitn(3, '/').nth(2).unwrap_or(key).to_owned();
                h.lock().expect("lock").insert(rest);
            })
            .await
            .expect("subscriber");
        subscribers.push(s);
    }
    (heard, subscribers)
}

/// Puts every key of `ns` from `bus` until `heard` holds `expected`; then `heard` must be
/// exactly `expected` (what is refused never comes, and the allowed came after it).
async fn put_until(bus: &Bus, ns: &str, heard: &Heard, expected: &[&str], what: &str) {
    let until = Instant::now() + Duration::from_secs(30);
    let want: std::collections::BTreeSet<String> =
        expected.iter().map(|k| (*k).to_owned()).collect();
    loop {
        for k in KEYS {
            let _ = bus.session().put(format!("fleet/{ns}/{k}"), "x").await;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
        let got = heard.lock().expect("lock").clone();
        if want.is_subset(&got) {
            assert_eq!(got, want, "{what}");
            return;
        }
        assert!(Instant::now() < until, "{what}: only {got:?} of {want:?}");
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn each_role_publishes_and_reads_what_the_table_says() {
    let dir = TempDir::new("access-table");
    let certs_dir = dir.0.join("certs");
    let mut cmd = Command::new(binary("fleet", "fleet"));
    cmd.arg("certs").arg(&certs_dir);
    for name in [
        "host-a", "host-b", "camera-1", "trk", "pln", "sim", "screen",
    ] {
        cmd.args(["--name", name]);
    }
    assert!(cmd.output().expect("fleet certs").status.success());
    let mut peers: Vec<proto::security::Peer> = TABLE
        .iter()
        .map(|(name, role, _, _)| proto::security::Peer {
            name: (*name).to_owned(),
            role: *role,
            robots: if *name == "host-b" {
                vec!["r5".into()]
            } else {
                Vec::new()
            },
        })
        .collect();
    peers.push(proto::security::Peer {
        name: "screen".into(),
        role: proto::security::PeerRole::Viewer,
        robots: Vec::new(),
    });
    let a = format!("tls/127.0.0.1:{}", free_port());
    let socket = dir.endpoint("host-a");
    let mut config = TransportConfig::new("table");
    config.mode = Some(ZenohMode::Router);
    config.listen = vec![a.clone(), socket.clone()];
    config.shm = false;
    config.tls = Some(TlsIdentity::at(&certs_dir.join("host-a")));
    config.access = Some(proto::security::Security { peers });
    let router = transport::router::Router::open(&config)
        .await
        .expect("router");
    let trusted = client("table", &socket, None).await;
    let id = |name: &str| Some(TlsIdentity::at(&certs_dir.join(name)));

    for (name, _, publishes, reads) in TABLE {
        let ns = unique_namespace("table");
        let peer = client(&ns, &a, id(name)).await;
        let (heard, _s) = hear(&trusted, &ns, &KEYS).await;
        put_until(&peer, &ns, &heard, publishes, &format!("{name} publishes")).await;
        let ns = unique_namespace("table");
        let (heard, _s) = hear(&peer, &ns, &KEYS).await;
        put_until(&trusted, &ns, &heard, reads, &format!("{name} reads")).await;
        peer.close().await;
    }
    let ns = unique_namespace("table");
    let viewer = client(&ns, &a, id("screen")).await;
    let (heard, _s) = hear(&viewer, &ns, &KEYS).await;
    put_until(&trusted, &ns, &heard, &KEYS, "a viewer reads everything").await;

    // The planner's queryable: a planner may serve it and an agent ask it; an agent may not
    // serve it, and a viewer may not ask.
    let ns = unique_namespace("table");
    let key = format!("fleet/{ns}/planner/plan");
    let serve = |bus: &Bus, answer: &'static str| {
        let key = key.clone();
        let session = bus.session().clone();
        async move {
            session
                .declare_queryable(&key)
                .callback(move |q| {
                    let _ = zenoh::Wait::wait(q.reply(q.key_expr().clone(), answer));
                })
                .await
                .expect("queryable")
        }
    };
    let answers = |bus: &Bus| {
        let (session, key) = (bus.session().clone(), key.clone());
        async move {
            let replies = session
                .get(&key)
                .target(zenoh::query::QueryTarget::All)
                .await
                .expect("get");
            let mut got = Vec::new();
            while let Ok(r) = replies.recv_async().await {
                if let Ok(s) = r.result() {
                    got.push(s.payload().try_to_string().expect("text").into_owned());
                }
            }
            got.sort();
            got
        }
    };
    let planner = client(&ns, &a, id("pln")).await;
    let agent = client(&ns, &a, id("host-b")).await;
    let _served = serve(&planner, "planner").await;
    let _forged = serve(&agent, "agent").await;
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let got = answers(&trusted).await;
        if got.contains(&"planner".to_owned()) {
            assert_eq!(got, ["planner"], "only the planner serves plans");
            break;
        }
        assert!(Instant::now() < until, "the planner's queryable never came");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // The router tells each session of the planner's queryable in its own time: the agent
    // asks until its query reaches the planner, within a deadline.
    let until = Instant::now() + Duration::from_secs(30);
    loop {
        let asked = answers(&agent).await;
        if asked.contains(&"planner".to_owned()) {
            break;
        }
        assert!(
            Instant::now() < until,
            "an agent asks the planner: {asked:?}"
        );
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let asked = answers(&viewer).await;
    assert!(asked.is_empty(), "a viewer may not ask: {asked:?}");
    for bus in [trusted, viewer, planner, agent] {
        bus.close().await;
    }
    router.close().await;
}
