//! Track delivery latency, one way, from a publisher process to a subscriber process on this
//! host, for a batch of 256 tracks: iceoryx2 shared memory against zenoh, at 10 Hz and
//! back-to-back (the highest rate the publisher sustains).
//!
//! `cargo bench -p proto --bench transport`. The bench re-runs itself as the publisher process;
//! the send time travels in the first track's id (nanoseconds of the system clock, which both
//! processes share).

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use proto::keys::Role;
use proto::msg::{PROTOCOL_VERSION, Track, TrackBatch};
use transport::{Bus, TransportConfig};

const ROLE: &str = "FLEET_BENCH_PUBLISHER";

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

fn config(ns: &str, endpoint: &str, shm: bool, listen: bool) -> TransportConfig {
    let mut c = TransportConfig::new(ns);
    if listen {
        c.listen = vec![endpoint.to_owned()];
    } else {
        c.connect = vec![endpoint.to_owned()];
    }
    c.shm = shm;
    c
}

/// The publisher process: `ns endpoint shm count interval_us`.
async fn publish(args: &[String]) {
    let [ns, endpoint, shm, count, interval_us] = args else {
        return;
    };
    let bus = Bus::open(config(ns, endpoint, shm == "1", false), Role::Client)
        .await
        .expect("bus");
    let publisher = bus
        .hot_publisher::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("publisher");
    // Wait for the subscriber's token.
    while bus
        .alive(Role::Client)
        .await
        .expect("alive")
        .iter()
        .all(|c| c != "bench-sub")
    {}
    let (count, interval) = (
        count.parse::<u64>().unwrap_or(0),
        Duration::from_micros(interval_us.parse().unwrap_or(0)),
    );
    for i in 0..count {
        let batch = TrackBatch {
            version: PROTOCOL_VERSION,
            stamp: i as f64,
            tracks: (0..256)
                .map(|k| Track {
                    id: if k == 0 { now_ns() } else { k },
                    position: [k as f64, 1.0],
                    velocity: [0.5, 0.0],
                    radius: 1.0,
                    covariance: None,
                })
                .collect(),
        };
        publisher.publish(&batch).await.expect("publish");
        if !interval.is_zero() {
            tokio::time::sleep(interval).await;
        }
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    bus.close().await;
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// How the subscriber reads.
#[derive(Clone, Copy, PartialEq)]
enum Path {
    /// iceoryx2 through the `HotSubscriber` (reader thread woken by an event, then a channel).
    Shm,
    /// iceoryx2 through a `HotPoller` that this thread spins on: no wake-up at all.
    ShmPolled,
    /// zenoh only.
    Zenoh,
}

async fn measure(path: Path, count: u64, interval_us: u64) -> (usize, f64, f64, f64) {
    let shm = path != Path::Zenoh;
    let dir = std::env::temp_dir().join(format!(
        "fleet-bench-{}-{shm}-{interval_us}",
        std::process::id()
    ));
    std::fs::create_dir_all(&dir).expect("dir");
    let endpoint = format!("unixsock-stream/{}", dir.join("z.sock").display());
    let ns = format!(
        "bench-{}-{}-{interval_us}",
        std::process::id(),
        u8::from(shm)
    );
    let bus = Bus::open(config(&ns, &endpoint, shm, true), Role::Client)
        .await
        .expect("bus");
    let mut sub = bus
        .hot_subscriber::<TrackBatch>(&bus.keys().tracks())
        .await
        .expect("subscriber");
    let poller = (path == Path::ShmPolled).then(|| {
        bus.hot_poller::<TrackBatch>(&bus.keys().tracks())
            .expect("poller")
    });
    let _token = bus
        .announce(Role::Client, "bench-sub")
        .await
        .expect("token");
    let exe = std::env::current_exe().expect("exe");
    let mut child = std::process::Command::new(exe)
        .env(ROLE, "1")
        .args([
            ns.as_str(),
            endpoint.as_str(),
            if shm { "1" } else { "0" },
            &count.to_string(),
            &interval_us.to_string(),
        ])
        .spawn()
        .expect("publisher");
    let started = std::time::Instant::now();
    let mut latencies = Vec::new();
    let (mut first, mut last) = (None, None);
    let mut quiet = std::time::Instant::now();
    loop {
        let message = match &poller {
            Some(p) => match p.try_recv() {
                Some(m) => {
                    quiet = std::time::Instant::now();
                    m
                }
                None if quiet.elapsed() > Duration::from_secs(5) => break,
                None => {
                    std::hint::spin_loop();
                    continue;
                }
            },
            None => match tokio::time::timeout(Duration::from_secs(5), sub.recv()).await {
                Ok(Some(r)) => r.message,
                _ => break,
            },
        };
        let sent = message.tracks.first().map(|t| t.id).unwrap_or(0);
        latencies.push(now_ns().saturating_sub(sent) as f64 / 1e3);
        first.get_or_insert_with(std::time::Instant::now);
        last = Some(std::time::Instant::now());
        if latencies.len() as u64 == count {
            break;
        }
    }
    // From the first sample to the last one received (not to the end of the wait for samples
    // that were dropped).
    let span = match (first, last) {
        (Some(f), Some(l)) => (l - f).as_secs_f64(),
        _ => 0.0,
    }
    .max(1e-9);
    let _ = child.wait();
    let _ = started;
    bus.close().await;
    let _ = std::fs::remove_dir_all(&dir);
    latencies.sort_by(f64::total_cmp);
    let rate = latencies.len() as f64 / span;
    (
        latencies.len(),
        percentile(&latencies, 0.5),
        percentile(&latencies, 0.99),
        rate,
    )
}

fn main() {
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| a != "--bench")
        .collect();
    if std::env::var_os(ROLE).is_some() {
        runtime.block_on(publish(&args));
        return;
    }
    println!("track batch of 256 tracks, one way, publisher process -> subscriber process");
    println!(
        "{:<9} {:<14} {:>8} {:>10} {:>10} {:>12}",
        "path", "rate", "received", "p50 µs", "p99 µs", "achieved Hz"
    );
    for (name, path) in [
        ("iceoryx2", Path::Shm),
        ("iox2-poll", Path::ShmPolled),
        ("zenoh", Path::Zenoh),
    ] {
        for (label, count, interval_us) in [("10 Hz", 60u64, 100_000u64), ("back-to-back", 3000, 0)]
        {
            let (n, p50, p99, rate) = runtime.block_on(measure(path, count, interval_us));
            println!(
                "{:<9} {:<14} {:>4}/{:<4} {:>10.1} {:>10.1} {:>12.0}",
                name, label, n, count, p50, p99, rate
            );
        }
    }
}
