//! The planner service as deployed: the real `planner serve` process, clients over zenoh.

// A system test may be a long story; the 100-line rule is for the code it tests.
#![allow(clippy::too_many_lines)]

use std::process::Command;
use std::time::Duration;

use proto::codec::WireEncoding;
use proto::keys::Role;
use proto::msg::{ErrorCode, Plan, PlanError, PlanRequest};
use tests::{Child, TempDir, binary, unique_namespace, workspace_root};
use transport::{Bus, Liveliness, PlanCallError, TransportConfig};
use zenoh::bytes::Encoding;

const DEADLINE: Duration = Duration::from_secs(30);

fn serve(ns: &str, endpoint: &str, extra: &[&str]) -> Child {
    let mut cmd = Command::new(binary("planner", "planner"));
    cmd.current_dir(workspace_root())
        .args([
            "serve",
            "--scenario",
            "scenarios/env2.toml",
            "--namespace",
            ns,
            "--listen",
            endpoint,
        ])
        .args(extra);
    Child::spawn(cmd)
}

async fn client(ns: &str, endpoint: &str, encoding: WireEncoding) -> Bus {
    let mut config = TransportConfig::new(ns);
    config.connect = vec![endpoint.to_owned()];
    config.encoding = encoding;
    config.shm = false;
    Bus::open(config, Role::Client).await.expect("client bus")
}

fn request() -> PlanRequest {
    PlanRequest {
        iterations: Some(2000),
        ..PlanRequest::new("r1", [30.0, 30.0], [160.0, 160.0])
    }
}

/// Sends raw bytes with a raw encoding; returns Ok(reply payload) or Err(error payload).
async fn raw_query(
    bus: &Bus,
    payload: &[u8],
    encoding: Encoding,
) -> Result<(Vec<u8>, Encoding), (Vec<u8>, Encoding)> {
    let replies = bus
        .session()
        .get(bus.keys().plan())
        .payload(payload.to_vec())
        .encoding(encoding)
        .timeout(DEADLINE)
        .await
        .expect("query");
    let reply = replies.recv_async().await.expect("a reply, not a timeout");
    match reply.result() {
        Ok(s) => Ok((s.payload().to_bytes().into_owned(), s.encoding().clone())),
        Err(e) => Err((e.payload().to_bytes().into_owned(), e.encoding().clone())),
    }
}

fn rejected(result: Result<Plan, PlanCallError>) -> ErrorCode {
    match result {
        Err(PlanCallError::Rejected(e)) => e.error,
        other => panic!("expected an error reply, got {other:?}"),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn rust_and_json_clients_get_plans() {
    let dir = TempDir::new("svc-clients");
    let (ns, ep) = (unique_namespace("clients"), dir.endpoint("z"));
    let _planner = serve(&ns, &ep, &[]);
    let bus = client(&ns, &ep, WireEncoding::Bincode).await;
    bus.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner alive");

    let reply = bus.request_plan(&request(), DEADLINE).await.expect("plan");
    assert!(reply.feasible);
    assert_eq!(reply.robot, "r1");
    assert_eq!(reply.waypoints.first(), Some(&[30.0, 30.0]));
    assert_eq!(reply.waypoints.last(), Some(&[160.0, 160.0]));

    // A JSON client: hand-written JSON, no version, answered in JSON.
    let text = br#"{"robot": "py", "start": [30, 30], "goal": [160, 160], "algorithm": "hs", "iterations": 1500}"#;
    let (payload, encoding) = raw_query(&bus, text, Encoding::APPLICATION_JSON)
        .await
        .expect("a plan");
    assert_eq!(encoding, Encoding::APPLICATION_JSON);
    let json: serde_json::Value = serde_json::from_slice(&payload).expect("JSON reply");
    for key in [
        "robot",
        "algorithm",
        "method",
        "seed",
        "waypoints",
        "length",
        "length_raw",
        "cost",
        "feasible",
        "iterations",
        "elapsed_ms",
    ] {
        assert!(json.get(key).is_some(), "missing {key}: {json}");
    }
    assert_eq!(json["robot"], "py");
    assert_eq!(json["algorithm"], "hs");

    // Custom obstacles instead of the loaded map.
    let mut r = request();
    r.obstacles = Some(vec![proto::Obstacle::Circle {
        center: [95.0, 95.0],
        radius: 20.0,
    }]);
    let reply = bus
        .request_plan(&r, DEADLINE)
        .await
        .expect("plan around the disc");
    assert!(reply.feasible && reply.length > 183.9);

    // The command-line client.
    let out = Command::new(binary("planner", "planner"))
        .args([
            "request",
            "--start",
            "30,30",
            "--goal",
            "160,160",
            "--json",
            "--iterations",
            "1000",
            "--namespace",
            &ns,
            "--connect",
            &ep,
        ])
        .output()
        .expect("planner request runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(json["feasible"], true);
    bus.close().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn every_bad_input_gets_an_error_code_and_the_service_keeps_serving() {
    let dir = TempDir::new("svc-bad");
    let (ns, ep) = (unique_namespace("bad"), dir.endpoint("z"));
    let _planner = serve(&ns, &ep, &["--max-iterations", "20000"]);
    let bus = client(&ns, &ep, WireEncoding::Bincode).await;
    bus.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner alive");

    let code_of = |r: Result<(Vec<u8>, Encoding), (Vec<u8>, Encoding)>| -> ErrorCode {
        let (payload, encoding) = r.expect_err("an error reply");
        transport::wire::decode_marked::<PlanError>(&payload, &encoding)
            .expect("a PlanError")
            .0
            .error
    };
    // Garbage bytes, in both encodings. In bincode the first byte reads as the version, so
    // arbitrary garbage may look like another version; after a valid version it is malformed.
    let code = code_of(
        raw_query(
            &bus,
            b"\xde\xad\xbe\xef garbage",
            transport::wire::encoding(WireEncoding::Bincode),
        )
        .await,
    );
    assert!(
        matches!(
            code,
            ErrorCode::InvalidRequest | ErrorCode::UnsupportedVersion
        ),
        "{code}"
    );
    assert_eq!(
        code_of(
            raw_query(
                &bus,
                b"\x01\xff\xff\xff\xff garbage",
                transport::wire::encoding(WireEncoding::Bincode)
            )
            .await
        ),
        ErrorCode::InvalidRequest
    );
    assert_eq!(
        code_of(raw_query(&bus, b"", transport::wire::encoding(WireEncoding::Bincode)).await),
        ErrorCode::InvalidRequest
    );
    assert_eq!(
        code_of(raw_query(&bus, b"{not json", Encoding::APPLICATION_JSON).await),
        ErrorCode::InvalidRequest
    );
    // A wrong encoding: answered in JSON.
    let (payload, encoding) = raw_query(&bus, b"hello", Encoding::TEXT_PLAIN)
        .await
        .expect_err("error");
    assert_eq!(encoding, Encoding::APPLICATION_JSON);
    let e: PlanError = serde_json::from_slice(&payload).expect("JSON error");
    assert_eq!(e.error, ErrorCode::UnsupportedEncoding);
    // A wrong protocol version.
    let v2 = br#"{"version": 2, "robot": "r", "start": [30, 30], "goal": [160, 160]}"#;
    assert_eq!(
        code_of(raw_query(&bus, v2, Encoding::APPLICATION_JSON).await),
        ErrorCode::UnsupportedVersion
    );
    let mut r = request();
    r.version = 9;
    assert_eq!(
        rejected(bus.request_plan(&r, DEADLINE).await),
        ErrorCode::UnsupportedVersion
    );
    // NaN and ∞ (bincode carries them; JSON cannot).
    for bad in [[f64::NAN, 30.0], [30.0, f64::INFINITY]] {
        let r = PlanRequest {
            start: bad,
            ..request()
        };
        assert_eq!(
            rejected(bus.request_plan(&r, DEADLINE).await),
            ErrorCode::InvalidRequest
        );
    }
    // Start or goal inside an obstacle or out of bounds (env2 has a disc at (95, 85), r 14).
    let cases = [
        (
            PlanRequest {
                start: [95.0, 85.0],
                ..request()
            },
            ErrorCode::StartInObstacle,
        ),
        (
            PlanRequest {
                goal: [95.0, 85.0],
                ..request()
            },
            ErrorCode::GoalInObstacle,
        ),
        (
            PlanRequest {
                start: [-5.0, 30.0],
                ..request()
            },
            ErrorCode::StartOutOfBounds,
        ),
        (
            PlanRequest {
                goal: [160.0, 260.0],
                ..request()
            },
            ErrorCode::GoalOutOfBounds,
        ),
        (
            PlanRequest {
                algorithm: Some("gradient-descent".into()),
                ..request()
            },
            ErrorCode::UnknownAlgorithm,
        ),
        (
            PlanRequest {
                iterations: Some(1_000_000),
                ..request()
            },
            ErrorCode::BudgetExceeded,
        ),
        (
            PlanRequest {
                radius: Some(-1.0),
                ..request()
            },
            ErrorCode::InvalidRequest,
        ),
        (
            PlanRequest {
                obstacles: Some(vec![proto::Obstacle::Polygon {
                    points: vec![[0.0, 0.0], [1.0, 1.0]],
                }]),
                ..request()
            },
            ErrorCode::InvalidRequest,
        ),
        (
            // A wall across the world: no path.
            PlanRequest {
                obstacles: Some(vec![proto::Obstacle::Polygon {
                    points: vec![[-10.0, 90.0], [210.0, 90.0], [210.0, 95.0], [-10.0, 95.0]],
                }]),
                ..request()
            },
            ErrorCode::NoFeasiblePath,
        ),
    ];
    for (r, code) in cases {
        assert_eq!(
            rejected(bus.request_plan(&r, DEADLINE).await),
            code,
            "{r:?}"
        );
    }
    // And a valid request still gets a valid plan.
    let reply = bus.request_plan(&request(), DEADLINE).await.expect("plan");
    assert!(reply.feasible);
    bus.close().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn past_the_queue_requests_get_overloaded_at_once() {
    let dir = TempDir::new("svc-load");
    let (ns, ep) = (unique_namespace("load"), dir.endpoint("z"));
    let _planner = serve(&ns, &ep, &["--workers", "1", "--queue", "1"]);
    let bus = std::sync::Arc::new(client(&ns, &ep, WireEncoding::Bincode).await);
    bus.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner alive");
    let heavy = PlanRequest {
        iterations: Some(60_000),
        ..request()
    };
    let mut tasks = Vec::new();
    for _ in 0..8 {
        let (bus, heavy) = (bus.clone(), heavy.clone());
        tasks.push(tokio::spawn(async move {
            bus.request_plan(&heavy, DEADLINE).await
        }));
    }
    let (mut plans, mut overloaded) = (0, 0);
    for t in tasks {
        match t.await.expect("task") {
            Ok(_) => plans += 1,
            Err(PlanCallError::Rejected(e)) if e.error == ErrorCode::Overloaded => overloaded += 1,
            Err(e) => panic!("every request gets an answer: {e}"),
        }
    }
    assert!(
        plans >= 1 && overloaded >= 1,
        "{plans} plans, {overloaded} overloaded"
    );
    assert_eq!(plans + overloaded, 8);
}

/// `n` small circles on a grid over env2's 200 × 200 world, none near the start (30, 30) or
/// the goal (160, 160) of [`request`].
fn grid_circles(n: usize) -> Vec<map::Obstacle> {
    let mut out = Vec::new();
    'grid: for i in 0..28 {
        for j in 0..28 {
            let c = [4.0 + 7.0 * f64::from(i), 4.0 + 7.0 * f64::from(j)];
            let near = |p: [f64; 2]| (c[0] - p[0]).hypot(c[1] - p[1]) < 5.0;
            if near([30.0, 30.0]) || near([160.0, 160.0]) {
                continue;
            }
            if out.len() == n {
                break 'grid;
            }
            out.push(map::Obstacle::Circle {
                center: c,
                radius: 1.5,
            });
        }
    }
    assert_eq!(out.len(), n, "the grid holds {n} circles");
    out
}

/// A regular polygon of `n` vertices around (100, 100).
fn polygon(n: usize) -> map::Obstacle {
    map::Obstacle::Polygon {
        points: (0..n)
            .map(|k| {
                let a = std::f64::consts::TAU * k as f64 / n as f64;
                [100.0 + 20.0 * a.cos(), 100.0 + 20.0 * a.sin()]
            })
            .collect(),
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_request_past_the_limits_gets_too_large_and_a_slow_one_deadline_exceeded() {
    let dir = TempDir::new("svc-bounds");
    let (ns, ep) = (unique_namespace("bounds"), dir.endpoint("z"));
    let limits = [
        "--workers",
        "1",
        "--max-obstacles",
        "600",
        "--max-vertices",
        "64",
        "--deadline",
        "0.3",
    ];
    let _planner = serve(&ns, &ep, &limits);
    let bus = client(&ns, &ep, WireEncoding::Bincode).await;
    bus.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner alive");
    let with = |obstacles: Vec<map::Obstacle>| PlanRequest {
        obstacles: Some(obstacles),
        ..request()
    };
    // Too many obstacles; too many vertices in one polygon; and a polygon of 200 000 vertices
    // (3.2 MB), refused before its shape would be checked (a check quadratic in its vertices).
    for (what, r) in [
        ("601 circles", with(grid_circles(601))),
        ("a 65-gon", with(vec![polygon(65)])),
        ("a 200 000-gon", with(vec![polygon(200_000)])),
    ] {
        let started = std::time::Instant::now();
        let code = rejected(bus.request_plan(&r, DEADLINE).await);
        assert_eq!(code, ErrorCode::TooLarge, "{what}");
        eprintln!("{what}: too_large after {:?}", started.elapsed());
    }
    // Within the limits but slow: the raw optimizer's 100 000 iterations among 600 circles
    // (seconds of planning with no deadline; the complete planner's graph finds its way
    // round them in a few hundred milliseconds).
    let slow = PlanRequest {
        iterations: Some(100_000),
        raw: Some(true),
        ..with(grid_circles(600))
    };
    let started = std::time::Instant::now();
    let code = rejected(bus.request_plan(&slow, DEADLINE).await);
    assert_eq!(code, ErrorCode::DeadlineExceeded);
    eprintln!(
        "600 circles: deadline_exceeded after {:?}",
        started.elapsed()
    );
    // The worker is free again: a small request is planned.
    let plan = bus
        .request_plan(&request(), DEADLINE)
        .await
        .expect("a plan");
    assert!(plan.feasible, "{plan:?}");
    eprintln!("then env2's own map: planned in {:.0} ms", plan.elapsed_ms);
}

#[tokio::test(flavor = "multi_thread")]
async fn a_killed_service_is_found_again_after_a_restart() {
    let dir = TempDir::new("svc-restart");
    let ns = unique_namespace("restart");
    // The client listens; the services connect to it, so the client outlives them.
    let ep = dir.endpoint("client");
    let mut config = TransportConfig::new(&ns);
    config.listen = vec![ep.clone()];
    config.shm = false;
    let bus = Bus::open(config, Role::Client).await.expect("bus");
    let start = |id: &str| {
        let mut cmd = Command::new(binary("planner", "planner"));
        cmd.current_dir(workspace_root()).args([
            "serve",
            "--scenario",
            "scenarios/env2.toml",
            "--namespace",
            &ns,
            "--connect",
            &ep,
            "--id",
            id,
        ]);
        Child::spawn(cmd)
    };
    // Followed by its liveliness changes: a query of who is alive can come back empty on a
    // loaded machine while the dead token is still there.
    let mut watch = bus.watch_alive(Role::Planner).await.expect("watch");
    let mut next = async || {
        tokio::time::timeout(DEADLINE, watch.recv())
            .await
            .expect("a liveliness change in time")
            .expect("open")
    };
    let mut first = start("first");
    assert_eq!(next().await, Liveliness::Up("first".into()));
    first.kill();
    // The token disappears with the process.
    assert_eq!(next().await, Liveliness::Down("first".into()));
    let _second = start("second");
    assert_eq!(next().await, Liveliness::Up("second".into()));
    assert!(
        bus.request_plan(&request(), DEADLINE)
            .await
            .expect("plan")
            .feasible
    );
    bus.close().await;
}

#[tokio::test(flavor = "multi_thread")]
async fn namespaces_do_not_see_each_other() {
    let dir = TempDir::new("svc-ns");
    let (a, b, ep) = (
        unique_namespace("ns-a"),
        unique_namespace("ns-b"),
        dir.endpoint("z"),
    );
    let _planner = serve(&a, &ep, &[]);
    let in_a = client(&a, &ep, WireEncoding::Bincode).await;
    let in_b = client(&b, &ep, WireEncoding::Json).await;
    in_a.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner in a");
    assert!(in_b.alive(Role::Planner).await.expect("query").is_empty());
    match in_b
        .request_plan(&request(), Duration::from_millis(800))
        .await
    {
        Err(PlanCallError::Transport(transport::TransportError::Timeout(_))) => {}
        other => panic!("namespace b must get no answer: {other:?}"),
    }
    assert!(
        in_a.request_plan(&request(), DEADLINE)
            .await
            .expect("plan in a")
            .feasible
    );
}

/// A service serving a map made by a robot (`[map]`: Nav2's warehouse) plans on its grid, and
/// goes round what a request adds beside its map (`extra_obstacles`, as a replan sends).
#[tokio::test(flavor = "multi_thread")]
async fn a_service_on_a_map_plans_on_the_grid_and_round_extra_obstacles() {
    let dir = TempDir::new("svc-map");
    let (ns, ep) = (unique_namespace("svcmap"), dir.endpoint("z"));
    let mut cmd = Command::new(binary("planner", "planner"));
    cmd.current_dir(workspace_root()).args([
        "serve",
        "--scenario",
        "scenarios/warehouse-8.toml",
        "--namespace",
        &ns,
        "--listen",
        &ep,
    ]);
    let _planner = Child::spawn(cmd);
    let bus = client(&ns, &ep, WireEncoding::Bincode).await;
    bus.wait_for(Role::Planner, DEADLINE)
        .await
        .expect("planner alive");
    let scenario = proto::Scenario::load(workspace_root().join("scenarios/warehouse-8.toml"))
        .expect("the scenario");
    let r1 = &scenario.robots[0];
    let mut request = PlanRequest::new("r1", r1.start, r1.goal());
    request.radius = Some(r1.radius);
    let plain = bus.request_plan(&request, DEADLINE).await.expect("a plan");
    assert!(plain.feasible);
    assert_eq!(plain.method, proto::msg::Method::GridSearch);
    // A mover on the middle of the path's longest segment.
    let w = &plain.waypoints;
    let k = (0..w.len() - 1)
        .max_by(|&a, &b| {
            let l = |i: usize| (w[i + 1][0] - w[i][0]).hypot(w[i + 1][1] - w[i][1]);
            l(a).total_cmp(&l(b))
        })
        .expect("a segment");
    let centre = map::Vector::new((w[k][0] + w[k + 1][0]) / 2.0, (w[k][1] + w[k + 1][1]) / 2.0);
    request.extra_obstacles = Some(vec![map::Obstacle::Circle {
        center: [centre.x, centre.y],
        radius: 0.5,
    }]);
    let round = bus
        .request_plan(&request, DEADLINE)
        .await
        .expect("a plan round it");
    assert!(round.feasible);
    for s in round.waypoints.windows(2) {
        let (a, b) = (map::to_vector(s[0]), map::to_vector(s[1]));
        let d = map::shape::point_segment_distance(centre, a, b);
        assert!(d > 0.5 + r1.radius, "{s:?} passes {d} from the mover");
    }
}

/// `planner bench service` as docs/performance.md shows it, with fewer requests: every one is
/// answered with a plan, and the figures are printed.
#[test]
fn the_service_bench_answers_every_request_it_sends() {
    let scenario = workspace_root().join("scenarios/env2.toml");
    let out = Command::new(binary("planner", "planner"))
        .args(["bench", "service", "--clients", "8", "--requests", "40"])
        .arg("--scenario")
        .arg(&scenario)
        .output()
        .expect("planner bench service runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("40 plans answered of 40 requests, 8 in flight at once"),
        "{text}"
    );
    assert!(text.contains("plans per second; round trip p50"), "{text}");
}
