//! Hot streams across processes: iceoryx2 on the host, zenoh otherwise, each sample once; and a
//! clean restart after `kill -9`.

use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

use proto::keys::Role;
use proto::msg::TrackBatch;
use tests::{Child, TempDir, binary, listening_bus, unique_namespace};
use transport::Bus;

const DEADLINE: Duration = Duration::from_secs(30);

fn publisher(ns: &str, endpoint: &str, count: u64, shm: bool, after: &str) -> Child {
    Child::spawn(publisher_command(ns, endpoint, count, shm, after, 8))
}

/// A `fleet-bus publish-tracks` command whose batches hold `tracks` tracks each, which tells
/// its samples from another publisher's.
fn publisher_command(
    ns: &str,
    endpoint: &str,
    count: u64,
    shm: bool,
    after: &str,
    tracks: usize,
) -> Command {
    let mut cmd = Command::new(binary("cli", "fleet-bus"));
    cmd.args(tests::hub_args(ns, endpoint))
        .args(["--id", "pub"]);
    if !shm {
        cmd.arg("--no-shm");
    }
    cmd.args([
        "publish-tracks",
        "--count",
        &count.to_string(),
        "--interval-ms",
        "5",
        "--tracks",
        &tracks.to_string(),
        "--after",
        after,
    ]);
    cmd
}

/// `cmd` in a mount namespace of its own with its own `/dev/shm` and `/tmp/iceoryx2`: a host of
/// its own as far as shared memory goes, with the same machine id and network (needs root).
fn in_own_shm_domain(cmd: &Command) -> Command {
    let mut wrapped = Command::new("unshare");
    wrapped
        .args(["--mount", "--propagation", "private", "sh", "-c"])
        .arg(
            "mount -t tmpfs tmpfs /dev/shm && mkdir -p /tmp/iceoryx2 && \
             mount -t tmpfs tmpfs /tmp/iceoryx2 && exec \"$0\" \"$@\"",
        )
        .arg(cmd.get_program())
        .args(cmd.get_args());
    wrapped
}

/// Receives until `count` distinct stamps arrived, then a little longer to catch duplicates;
/// returns stamp → (deliveries, via_shm of the first).
async fn collect(
    bus: &Bus,
    count: usize,
    spawn: impl FnOnce(&str, &str) -> Child,
) -> BTreeMap<u64, (usize, bool)> {
    let mut sub = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("subscriber");
    let _token = bus.announce(Role::Client, "listener").await.expect("token");
    let mut seen: BTreeMap<u64, (usize, bool)> = BTreeMap::new();
    let mut child = spawn(
        bus.keys().root().trim_start_matches("fleet/"),
        &bus.config().listen[0],
    );
    let until = tokio::time::Instant::now() + DEADLINE;
    while seen.len() < count {
        let r = tokio::time::timeout_at(until, sub.recv())
            .await
            .expect("all samples in time")
            .expect("open");
        seen.entry(r.message.stamp as u64)
            .or_insert((0, r.via_shm))
            .0 += 1;
    }
    // The publisher exits after its last sample; anything duplicated arrives before that.
    let _ = tokio::task::spawn_blocking(move || child.0.wait()).await;
    while let Ok(Some(r)) = tokio::time::timeout(Duration::from_millis(300), sub.recv()).await {
        seen.entry(r.message.stamp as u64)
            .or_insert((0, r.via_shm))
            .0 += 1;
    }
    seen
}

#[tokio::test(flavor = "multi_thread")]
async fn each_sample_arrives_once_through_the_right_side() {
    let dir = TempDir::new("hot-once");
    for (sub_shm, pub_shm, expect_shm) in [
        (true, true, true),
        (false, true, false),
        (true, false, false),
    ] {
        let ns = unique_namespace("hot");
        let bus = listening_bus(&ns, &dir.endpoint(&ns), sub_shm).await;
        let seen = collect(&bus, 40, |ns, ep| {
            publisher(ns, ep, 40, pub_shm, "listener")
        })
        .await;
        assert_eq!(seen.len(), 40, "sub shm {sub_shm}, pub shm {pub_shm}");
        for (stamp, (n, via_shm)) in &seen {
            assert_eq!(
                *n, 1,
                "stamp {stamp} delivered {n} times (sub shm {sub_shm}, pub shm {pub_shm})"
            );
            assert_eq!(
                *via_shm, expect_shm,
                "stamp {stamp} (sub shm {sub_shm}, pub shm {pub_shm})"
            );
        }
        bus.close().await;
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_start_after_kill_9_cleans_the_dead_node_and_works() {
    let dir = TempDir::new("hot-kill");
    let ns = unique_namespace("kill");
    let bus = listening_bus(&ns, &dir.endpoint("z"), true).await;
    let mut sub = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("subscriber");
    let _token = bus.announce(Role::Client, "listener").await.expect("token");
    let endpoint = bus.config().listen[0].clone();
    // A publisher that runs until killed.
    let mut first = publisher(&ns, &endpoint, 0, true, "listener");
    let r = tokio::time::timeout(DEADLINE, sub.recv())
        .await
        .expect("a sample")
        .expect("open");
    assert!(r.via_shm);
    let pid = i64::from(first.0.id());
    first.kill();
    // It left its iceoryx2 node behind. Other tests run beside this one and may leave dead
    // nodes of their own, so only the killed publisher's pid is looked at.
    let until = std::time::Instant::now() + DEADLINE;
    while !transport::shm::dead_nodes().contains(&pid) {
        assert!(
            std::time::Instant::now() < until,
            "the killed node never showed as dead"
        );
        tokio::task::yield_now().await;
    }
    // The next start cleans it and publishes through shared memory again. Its batches hold
    // fewer tracks, so a sample of the killed publisher still queued is not taken for its.
    let mut second = Child::spawn(publisher_command(&ns, &endpoint, 0, true, "listener", 3));
    let until = tokio::time::Instant::now() + DEADLINE;
    loop {
        let r = tokio::time::timeout_at(until, sub.recv())
            .await
            .expect("samples of the second")
            .expect("open");
        if r.via_shm && r.message.tracks.len() == 3 {
            break; // the second publisher's sample, zero-copy
        }
    }
    // The second start removed the dead node's resources, or waited for another process of the
    // tests beside this one that was removing them; either way they go.
    let until = std::time::Instant::now() + DEADLINE;
    while transport::shm::dead_nodes().contains(&pid) {
        assert!(
            std::time::Instant::now() < until,
            "the dead node's resources were never removed"
        );
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
    // A graceful stop (SIGINT) removes the publisher's shared memory.
    let status = second.interrupt(DEADLINE);
    assert!(
        status.is_some_and(|s| s.success()),
        "fleet-bus stops on SIGINT: {status:?}"
    );
    bus.close().await;
}

/// A publisher whose `/dev/shm` and `/tmp/iceoryx2` are not the subscriber's shares its machine
/// id: its zenoh copies must still be delivered, since its shared memory cannot reach here.
/// Mount namespaces need root, so the test is ignored by default; CI runs it as root
/// (`cargo test -p tests --test hot_streams -- --ignored`).
#[tokio::test(flavor = "multi_thread")]
#[ignore = "needs root (a mount namespace): cargo test -p tests --test hot_streams -- --ignored"]
async fn a_publisher_with_its_own_shared_memory_is_heard_through_zenoh() {
    let dir = TempDir::new("hot-domain");
    let ns = unique_namespace("domain");
    let bus = listening_bus(&ns, &dir.endpoint("z"), true).await;
    let seen = collect(&bus, 20, |ns, ep| {
        let cmd = publisher_command(ns, ep, 20, true, "listener", 8);
        Child::spawn(in_own_shm_domain(&cmd))
    })
    .await;
    assert_eq!(seen.len(), 20);
    for (stamp, (n, via_shm)) in &seen {
        assert_eq!(*n, 1, "stamp {stamp} delivered {n} times");
        assert!(!via_shm, "stamp {stamp} came through zenoh");
    }
    bus.close().await;
}

/// The states of many robots published in held bursts, as an agent publishes those of its
/// robots each tick, reach another process's fan-in through the state board: every state once,
/// none lost while its wake-up waited for the end of the burst. A process with more robots
/// than its `shm_burst` sends the rest through zenoh, and a reader of one robot's own key gets
/// its states through zenoh: each state still once.
#[tokio::test(flavor = "multi_thread")]
async fn held_bursts_of_robot_states_arrive_whole_and_once() {
    use proto::msg::RobotState;
    use transport::{FanIn, TransportConfig, ZenohMode};

    let dir = TempDir::new("hot-burst");
    let ns = unique_namespace("burst");
    let hub = listening_bus(&ns, &dir.endpoint("z"), true).await;
    let mut config = TransportConfig::new(&ns);
    config.connect = hub.config().listen.clone();
    config.mode = Some(ZenohMode::Client);
    config.shm_burst = 8;
    let agent = Bus::open(config, Role::Agent).await.expect("agent bus");
    assert!(hub.shm_enabled() && agent.shm_enabled());

    let ids: Vec<String> = (0..12).map(|i| format!("r{i}")).collect();
    let id_refs: Vec<&str> = ids.iter().map(String::as_str).collect();
    let mut fan = FanIn::new(1024);
    fan.add_robot_states(&hub, id_refs.iter().copied(), |s: RobotState| s)
        .await
        .expect("subscribed");
    let mut board = hub
        .robot_states_subscriber(&id_refs)
        .await
        .expect("board subscriber");
    let mut one = hub
        .hot_subscriber::<RobotState>(&hub.keys().robot_state("r0").expect("key"))
        .await
        .expect("one robot's subscriber");
    let mut publishers = Vec::new();
    for id in &ids {
        publishers.push(agent.robot_state_publisher(id).await.expect("publisher"));
    }
    const TICKS: usize = 5;
    for tick in 1..=TICKS {
        let burst = agent.hold_wakeups();
        for (id, publisher) in ids.iter().zip(&publishers) {
            let state = RobotState::at(id, tick as f64 * 0.1, [tick as f64, 0.0]);
            publisher.publish(&state).await.expect("published");
        }
        drop(burst);
    }
    let mut seen: BTreeMap<(String, u64), usize> = BTreeMap::new();
    let until = tokio::time::Instant::now() + DEADLINE;
    while seen.len() < ids.len() * TICKS {
        let s = tokio::time::timeout_at(until, fan.recv())
            .await
            .expect("every state in time")
            .expect("open");
        *seen
            .entry((s.robot, (s.stamp * 10.0).round() as u64))
            .or_default() += 1;
    }
    let mut ways: BTreeMap<(String, u64), Vec<bool>> = BTreeMap::new();
    while ways.len() < ids.len() * TICKS {
        let r = tokio::time::timeout_at(until, board.recv())
            .await
            .expect("every state in time")
            .expect("open");
        ways.entry((r.message.robot, (r.message.stamp * 10.0).round() as u64))
            .or_default()
            .push(r.via_shm);
    }
    let mut mine = Vec::new();
    while mine.len() < TICKS {
        let r = tokio::time::timeout_at(until, one.recv())
            .await
            .expect("r0's states in time")
            .expect("open");
        mine.push((r.message.stamp, r.via_shm));
    }
    let quiet = Duration::from_millis(300);
    while let Ok(Some(s)) = tokio::time::timeout(quiet, fan.recv()).await {
        *seen
            .entry((s.robot, (s.stamp * 10.0).round() as u64))
            .or_default() += 1;
    }
    while let Ok(Some(r)) = tokio::time::timeout(quiet, board.recv()).await {
        ways.entry((r.message.robot, (r.message.stamp * 10.0).round() as u64))
            .or_default()
            .push(r.via_shm);
    }
    while let Ok(Some(r)) = tokio::time::timeout(quiet, one.recv()).await {
        mine.push((r.message.stamp, r.via_shm));
    }
    assert_eq!(seen.len(), ids.len() * TICKS);
    assert!(
        seen.values().all(|&n| n == 1),
        "a state came twice: {seen:?}"
    );
    assert_eq!(fan.refused(), 0);
    // The first 8 robots took the agent's seats on the board; r8..r11 went through zenoh.
    for ((robot, _), via) in &ways {
        let seated = robot[1..].parse::<usize>().expect("rN") < 8;
        assert_eq!(via, &[seated], "{robot}: {via:?}");
    }
    assert_eq!(mine.len(), TICKS, "r0's own key: {mine:?}");
    assert!(mine.iter().all(|(_, via_shm)| !via_shm), "{mine:?}");
    drop((fan, board, one));
    drop(publishers);
    agent.close().await;
    hub.close().await;
}

/// A reader of the state board that says where it looks takes every state near there and one
/// state a second (of stamps) of each robot farther away, skipping the rest before decoding
/// them; a robot that comes near is taken again at once.
#[tokio::test(flavor = "multi_thread")]
async fn a_reader_of_the_board_takes_the_states_near_where_it_looks_and_now_and_then_the_rest() {
    use proto::msg::RobotState;
    use std::sync::Arc;
    use transport::{FanIn, StateInterest, TransportConfig, ZenohMode};

    let dir = TempDir::new("hot-interest");
    let ns = unique_namespace("interest");
    let hub = listening_bus(&ns, &dir.endpoint("z"), true).await;
    let mut config = TransportConfig::new(&ns);
    config.connect = hub.config().listen.clone();
    config.mode = Some(ZenohMode::Client);
    let agent = Bus::open(config, Role::Agent).await.expect("agent bus");
    assert!(hub.shm_enabled() && agent.shm_enabled());
    let interest = Arc::new(StateInterest::new(1.0));
    interest.look_at(vec![([0.0, 0.0], 5.0)]);
    let mut fan = FanIn::new(1024);
    fan.add_board_robot_states(
        &hub,
        ["near", "far"],
        |s: RobotState| s,
        Some(interest.clone()),
    )
    .await
    .expect("subscribed");
    let near = agent
        .robot_state_publisher("near")
        .await
        .expect("publisher");
    let far = agent.robot_state_publisher("far").await.expect("publisher");
    // Stamps 0.1 .. 2.5; "far" stands 100 away until its last state, which is near. One
    // tick at a time, as agents publish (the board buffers a few samples per reader): "far"
    // first, so that once "near" has come, "far" of the tick has been read too (one publisher,
    // in order).
    const TICKS: u32 = 25;
    let mut got: BTreeMap<String, Vec<u32>> = BTreeMap::new();
    let until = tokio::time::Instant::now() + DEADLINE;
    for tick in 1..=TICKS {
        let t = f64::from(tick) / 10.0;
        let x = if tick == TICKS { 2.0 } else { 100.0 };
        far.publish(&RobotState::at("far", t, [x, 0.0]))
            .await
            .expect("published");
        near.publish(&RobotState::at("near", t, [1.0, 0.0]))
            .await
            .expect("published");
        while got.get("near").and_then(|n| n.last()) != Some(&tick) {
            assert!(tokio::time::Instant::now() < until, "in time: {got:?}");
            // The board wakes nobody: read it now.
            fan.pull();
            if let Ok(s) = tokio::time::timeout(Duration::from_millis(50), fan.recv()).await {
                let s = s.expect("open");
                got.entry(s.robot)
                    .or_default()
                    .push((s.stamp * 10.0).round() as u32);
            }
        }
    }
    fan.pull();
    while let Ok(Some(s)) = tokio::time::timeout(Duration::from_millis(300), fan.recv()).await {
        got.entry(s.robot)
            .or_default()
            .push((s.stamp * 10.0).round() as u32);
    }
    assert_eq!(got["near"], (1..=TICKS).collect::<Vec<_>>());
    assert_eq!(got["far"], [1, 11, 21, 25], "a second apart, then near");
    assert_eq!(interest.skipped(), u64::from(TICKS) - 4);
    drop((fan, near, far));
    agent.close().await;
    hub.close().await;
}
